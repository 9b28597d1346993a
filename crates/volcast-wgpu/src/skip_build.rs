//! Skip structures built on the GPU (`nn_build = "gpu"`): cell min/max once per volume, the
//! visibility classification, the 8^3 empty blocks, and the omni and octant distance maps as
//! exact separable distance transforms, equal value for value to the CPU's `nn_build = "fast"`
//! (README "Skip structures built on the GPU"; wgsl/skip_*.wgsl, one file per stage), and
//! nn-view's map: the CPU's cone march over the omni map in f32, safe on its own and never above
//! the CPU's f64 map where the marches visit the same cells (`skip::gpu_view` says how it
//! rounds, and why the walks can part at a cell face).
//!
//! Exactness. Min/max runs on order-preserving integer keys of the raw voxels (u8 and u16 as
//! they are, i8 and i16 offset by 128 and 32768), so a cell's min and max key are its min and
//! max voxel. The classification rule (`VisibleRule::can_be_visible` on the window's f64 map of
//! the range) only widens with the range, so for each min key `a` there is a least max key
//! `H(a)` that makes the cell visible, and `H` does not decrease with `a`: the CPU tabulates it
//! per TF with that very function (two pointers over the keys the volume holds), and the GPU
//! compares `max >= H(min)`, an integer test. The transforms are integer-only (skip_edt.wgsl)
//! and saturate at 255^2, where the CPU's u8 maps store 255 anyway: squared distances are
//! `min(d2, CAP)` of the CPU's on every pass (a saturated input only feeds values >= CAP).
//!
//! 32-bit volumes (u32 as they are, i32 with the sign bit flipped, f32's sign-magnitude bits
//! made order-preserving: negatives flipped whole, positives' sign bit set) have 2^32 keys, too
//! many for a table, so min/max keeps both full keys (two words a cell) and `H` is uploaded as
//! its steps (`skip::gpu_build::threshold_steps`), found on the CPU with the same f64 rule over
//! the volume's `[kmin, kmax]`. Write `R(a, b)` for the rule on keys `a <= b`; widening holds it,
//! so it is monotone in `b` (up) and in `a` (down). (1) A key `a` that is invisible on its own:
//! `H(a) = h > a` is found by bisection over `b`, and the step is `[a, e]` with `e` the last
//! `a' < h` with `R(a', h)`, by bisection over `a'`; every `a'` there has `H(a') <= h` (`R(a',
//! h)`) and `>= h` (`H` does not decrease), and every later min has `H > h`. (2) A key visible
//! on its own: any max works (threshold 0), but `H(a') = a'` there, one step per key, so the
//! run is found another way: the rule's answer on a one-key range depends on its *point
//! signature* alone (`VisibleRule::point_signature`: the first and last TF table entry the
//! widened range reads, or iso mode's counts of values below and at the widened range), each
//! part monotone in the key, so the keys of one signature are an interval (bisection) of one
//! answer. Not decided by a signature: a one-key range that reaches the exact TF (a spike
//! inside one table bin); the CPU classifies then, and when a TF makes more than `MAX_STEPS`
//! steps. The kernel binary searches the last step starting at or below a cell's min key and
//! compares its max with the threshold: the CPU's answer for every (min, max) pair the volume
//! can produce, bit for bit. Volumes hold no NaN or infinity (`Volume::new` refuses them), so
//! every key of the range is a finite value.
//!
//! Limits: f64 volumes are classified on the CPU (no 32-bit order-preserving key; the same
//! function) and their visibility uploaded, the rest still builds here; so are 32-bit volumes
//! in the cases above and where their two-word min/max exceeds the storage binding size
//! (`Built::cpu_classified_why` says why). Lines of more than `MAX_LINE` cells and buffers past the
//! device's storage binding size fall back to the CPU build (`fallback` says why). Scratch: 4
//! bytes a cell each (min/max of 32-bit keys: 8) for min/max, visibility and two transform buffers (nn-view: three), plus
//! the packed maps (`memory`).

use super::bindings as bind;
use super::context::GpuContext;
use crate::context::Create;
use bytemuck::{Pod, Zeroable};
use std::sync::Arc;
use volcast_core::error::{Error, Result};
use volcast_core::scene::{Scene, SkipMode};
use volcast_core::skip::classify::{classify_with, VisibleRule};
use volcast_core::skip::gpu_build::{keys_of, threshold_steps, threshold_table, wide_keys_of, KeyKind, MinMax, SLAB_VOXELS};
pub use volcast_core::skip::gpu_build::{GpuMaps, CAP, MAX_LINE};
use volcast_core::skip::{cell_dims, BLOCK_SIZE};
use volcast_core::volume::Volume;

/// Twin of `SkipBuildParams` in wgsl/skip_build.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, PartialEq, Default)]
pub struct SkipBuildParams {
    pub cells: [u32; 4],
    pub dims: [u32; 4],
    pub pass_info: [u32; 4],
    pub extra: [u32; 4],
    pub pack: [u32; 4],
    pub cone: [f32; 4],
    pub cone_margin: [f32; 4],
}

/// Uniform slots: one per dispatch of a build (at most 1 + 8 * 4: classification, and per
/// octant map three transform passes and the pack).
const SLOTS: u64 = 48;

/// The stages, in wgsl/ file order.
const STAGES: [&str; 6] = ["skip_minmax", "skip_classify", "skip_blocks", "skip_edt", "skip_pack", "skip_view"];

/// The bytes each GPU-build buffer takes for a volume of `dims` (names as their labels); none
/// for the modes that build on the CPU. `wide`: 32-bit keys, two min/max words a cell.
pub fn memory(dims: [u32; 3], mode: SkipMode, wide: bool) -> Vec<(String, u64)> {
    let c = cell_dims(dims);
    let cells = c.iter().map(|&x| x as u64).product::<u64>();
    let b = c.map(|x| x.div_ceil(BLOCK_SIZE));
    let padded = |g: [u32; 3]| pitch(g) * g[1] as u64 * g[2] as u64;
    let (grid, count) = match mode {
        SkipMode::Block => (b, 1),
        SkipMode::NnOmni | SkipMode::NnView => (c, 1),
        SkipMode::NnOctant => (c, 8),
        _ => return Vec::new(),
    };
    let work: &[&str] = if mode == SkipMode::NnView {
        &["minmax", "vis", "work_a", "work_b", "work_c"]
    } else {
        &["minmax", "vis", "work_a", "work_b"]
    };
    let mut v: Vec<(String, u64)> =
        work.iter().map(|&n| (format!("skip_build.{n}"), if n == "minmax" && wide { 8 * cells } else { 4 * cells })).collect();
    // One packed buffer per map: the storage binding limit holds for each.
    v.extend((0..count).map(|i| (format!("skip_build.packed{i}"), padded(grid))));
    v
}

/// What a build made: the renderer's textures and the times.
pub struct Built {
    /// Block grid view and its dims (block mode).
    pub block: Option<(wgpu::TextureView, [u32; 3])>,
    /// Distance maps (omni, view: one, octant: eight in `octant_of` order, or their atlas).
    pub maps: Vec<wgpu::TextureView>,
    /// nn-view: the cone the map was built for (unit axis, half-angle).
    pub cone: Option<([f64; 3], f64)>,
    /// `maps` is nn-octant's atlas (one texture, octant o at z offset o x cells).
    pub atlas: bool,
    /// GPU time of the build's compute pass (timestamps), ms.
    pub gpu_ms: Option<f64>,
    /// Host time of the whole build (table, uploads, submit, wait), ms.
    pub wall_ms: f64,
    /// Whether the min/max pass ran for this build (a new volume).
    pub minmax_ran: bool,
    pub classified_on_gpu: bool,
    /// Why the CPU classified (the visibility uploaded), when it did.
    pub cpu_classified_why: Option<String>,
}

struct Scratch {
    cells: [u32; 3],
    /// `minmax` holds two words a cell (32-bit keys).
    wide: bool,
    minmax: wgpu::Buffer,
    vis: wgpu::Buffer,
    a: wgpu::Buffer,
    b: wgpu::Buffer,
    /// nn-view's third transform buffer (the octant map beside the omni map), made on demand.
    c: Option<wgpu::Buffer>,
}

struct Timer {
    queries: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    read: wgpu::Buffer,
}

pub struct GpuSkipBuilder {
    compiled: Option<Arc<Compiled>>,
    params: wgpu::Buffer,
    stride: u64,
    dummy: wgpu::Buffer,
    scratch: Option<Scratch>,
    minmax: Option<MinMax>,
    /// One packed buffer per grid of the last build (block grid, or each map).
    packed: Vec<wgpu::Buffer>,
    textures: Vec<([u32; 3], wgpu::Texture, wgpu::TextureView)>,
    timer: Option<Timer>,
    /// The grids the last build packed, one per `packed` buffer.
    regions: Vec<[u32; 3]>,
    /// Why the last scene could not build here (it built on the CPU), if it could not.
    pub fallback: Option<String>,
}

fn storage(device: &wgpu::Device, label: &str, size: u64, extra: wgpu::BufferUsages) -> wgpu::Buffer {
    device.make_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: size.max(4).next_multiple_of(4),
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST | extra,
        mapped_at_creation: false,
    })
}

/// Bytes per padded row of a packed grid.
fn pitch(g: [u32; 3]) -> u64 {
    (g[0] as u64).next_multiple_of(256)
}

/// The build's bind group layout and pipelines, compiled once per device for the process (a
/// backend is often short-lived; compiling five pipelines takes seconds on lavapipe).
struct Compiled {
    device: wgpu::Device,
    layout: wgpu::BindGroupLayout,
    pipelines: Vec<wgpu::ComputePipeline>,
}

fn compiled(ctx: &GpuContext) -> Arc<Compiled> {
    static ALL: std::sync::Mutex<Vec<Arc<Compiled>>> = std::sync::Mutex::new(Vec::new());
    let mut all = ALL.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(c) = all.iter().find(|c| c.device == ctx.device) {
        return c.clone();
    }
    let device = &ctx.device;
    let mut entries = vec![bind::compute(0, bind::uniform_dynamic(None))];
    entries.extend((1..8).map(|binding| bind::compute(binding, bind::storage(false))));
    let layout =
        device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some("skip_build.bgl"), entries: &entries });
    let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("skip_build.layout"),
        bind_group_layouts: &[Some(&layout)],
        immediate_size: 0,
    });
    let pipelines = STAGES
        .iter()
        .map(|stage| {
            let comp = super::shaders::compose(stage, false);
            let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(&comp.name()),
                source: wgpu::ShaderSource::Wgsl(comp.source.into()),
            });
            device.make_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(stage),
                layout: Some(&pl),
                module: &module,
                entry_point: Some(stage),
                compilation_options: Default::default(),
                cache: None,
            })
        })
        .collect();
    let c = Arc::new(Compiled { device: device.clone(), layout, pipelines });
    all.push(c.clone());
    c
}

impl GpuSkipBuilder {
    pub fn new(ctx: &GpuContext) -> GpuSkipBuilder {
        let device = &ctx.device;
        let stride = (std::mem::size_of::<SkipBuildParams>() as u64)
            .next_multiple_of(ctx.limits.min_uniform_buffer_offset_alignment as u64);
        let params = device.make_buffer(&wgpu::BufferDescriptor {
            label: Some("skip_build.params"),
            size: stride * SLOTS,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let timer = ctx.timestamps.then(|| Timer {
            queries: device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("skip_build.timestamps"),
                ty: wgpu::QueryType::Timestamp,
                count: 2,
            }),
            resolve: device.make_buffer(&wgpu::BufferDescriptor {
                label: Some("skip_build.timestamps.resolve"),
                size: 16,
                usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            }),
            read: device.make_buffer(&wgpu::BufferDescriptor {
                label: Some("skip_build.timestamps.read"),
                size: 16,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
        });
        GpuSkipBuilder {
            compiled: None,
            params,
            stride,
            dummy: storage(device, "skip_build.dummy", 4, wgpu::BufferUsages::empty()),
            scratch: None,
            minmax: None,
            packed: Vec::new(),
            textures: Vec::new(),
            timer,
            regions: Vec::new(),
            fallback: None,
        }
    }

    /// Whether `scene` builds here; Err names why not (it then builds on the CPU).
    pub fn check(ctx: &GpuContext, scene: &Scene) -> std::result::Result<(), String> {
        volcast_core::skip::gpu_build::check_scene(scene)?;
        let max = ctx.limits.max_storage_buffer_binding_size.min(ctx.limits.max_buffer_size);
        // 32-bit keys' wider min/max is checked apart: over the limit, the CPU classifies.
        if let Some((name, bytes)) = memory(scene.volume.dims, scene.skip, false).into_iter().find(|(_, b)| *b > max) {
            return Err(format!("{name} needs {bytes} bytes; {} binds at most {max}", ctx.info.name));
        }
        if ctx.limits.max_storage_buffers_per_shader_stage < 7 {
            return Err(format!("{} binds fewer than 7 storage buffers per stage", ctx.info.name));
        }
        Ok(())
    }

    fn ensure_pipelines(&mut self, ctx: &GpuContext) {
        if self.compiled.is_none() {
            self.compiled = Some(compiled(ctx));
        }
    }

    fn ensure_scratch(&mut self, ctx: &GpuContext, cells: [u32; 3], wide: bool) {
        if self.scratch.as_ref().is_some_and(|s| s.cells == cells && s.wide == wide) {
            return;
        }
        self.scratch = None;
        self.minmax = None;
        let n = cells.iter().map(|&x| x as u64).product::<u64>() * 4;
        let d = &ctx.device;
        let rw = wgpu::BufferUsages::COPY_SRC;
        self.scratch = Some(Scratch {
            cells,
            wide,
            minmax: storage(d, "skip_build.minmax", if wide { 2 * n } else { n }, rw),
            vis: storage(d, "skip_build.vis", n, rw),
            a: storage(d, "skip_build.work_a", n, rw),
            b: storage(d, "skip_build.work_b", n, rw),
            c: None,
        });
    }

    /// A bind group of the seven storage bindings (None: the dummy), params at slot offsets.
    fn bind(&self, ctx: &GpuContext, label: &str, bufs: [Option<&wgpu::Buffer>; 7]) -> wgpu::BindGroup {
        let mut entries = vec![wgpu::BindGroupEntry {
            binding: 0,
            resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                buffer: &self.params,
                offset: 0,
                size: std::num::NonZeroU64::new(std::mem::size_of::<SkipBuildParams>() as u64),
            }),
        }];
        for (i, b) in bufs.iter().enumerate() {
            entries.push(wgpu::BindGroupEntry { binding: i as u32 + 1, resource: b.unwrap_or(&self.dummy).as_entire_binding() });
        }
        let layout = &self.compiled.as_ref().expect("pipelines made first").layout;
        ctx.device.create_bind_group(&wgpu::BindGroupDescriptor { label: Some(label), layout, entries: &entries })
    }

    /// Min/max of every cell, once per volume (all but f64 volumes), in z slabs of keys.
    fn ensure_minmax(&mut self, ctx: &GpuContext, vol: &Arc<Volume>, kind: KeyKind) -> bool {
        if self.minmax.as_ref().is_some_and(|m| m.is_of(vol)) {
            return false;
        }
        let dims = vol.dims;
        let cells = cell_dims(dims);
        let slice = dims[0] as u64 * dims[1] as u64;
        let per_slab = ((SLAB_VOXELS / slice.max(1)).saturating_sub(1)).max(1) as u32;
        let slab_slices = (per_slab + 1).min(dims[2]);
        let keys = storage(&ctx.device, "skip_build.keys", slab_slices as u64 * slice * 4, wgpu::BufferUsages::empty());
        let scratch = self.scratch.as_ref().expect("scratch made first");
        let bind = self.bind(ctx, "skip_build.minmax.bind", [Some(&keys), Some(&scratch.minmax), None, None, None, None, None]);
        let (mut kmin, mut kmax) = (u32::MAX, 0u32);
        let mut k0 = 0u32;
        while k0 < cells[2] {
            let layers = per_slab.min(cells[2] - k0);
            let last = (k0 + layers).min(dims[2] - 1);
            let range = (k0 as u64 * slice) as usize..((last as u64 + 1) * slice) as usize;
            let k: Vec<u32> = if kind.wide() { wide_keys_of(&vol.data, range) } else { keys_of(&vol.data, range) };
            for &x in &k {
                kmin = kmin.min(x);
                kmax = kmax.max(x);
            }
            ctx.queue.write_buffer(&keys, 0, bytemuck::cast_slice(&k));
            let p = SkipBuildParams {
                cells: [cells[0], cells[1], cells[2], 0],
                dims: [dims[0], dims[1], dims[2], k0],
                pass_info: [0, 0, 0, k0],
                extra: [0, 0, 0, kind.wide() as u32],
                ..Default::default()
            };
            ctx.queue.write_buffer(&self.params, 0, bytemuck::bytes_of(&p));
            let mut enc = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("skip_build.minmax") });
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("skip_build.minmax"),
                    timestamp_writes: None,
                });
                pass.set_pipeline(&self.compiled.as_ref().expect("made first").pipelines[0]);
                pass.set_bind_group(0, &bind, &[0]);
                pass.dispatch_workgroups(cells[0].div_ceil(8), cells[1].div_ceil(8), layers.div_ceil(4));
            }
            ctx.queue.submit([enc.finish()]);
            k0 += layers;
        }
        // The voxels beyond the last cell layer's k + 1 are none: every voxel was in a slab.
        self.minmax = Some(MinMax { source: vol.clone(), kind, kmin, kmax });
        true
    }

    /// Builds `scene`'s structures; Ok(None) when it cannot build here (`fallback` says why).
    /// `atlas`: nn-octant's 8 maps go into one texture, octant o at z offset o x cells
    /// (`skip_res::wants_atlas`), and `Built::maps` holds that one. `view_margin`: nn-view's map
    /// is built for the view's cone widened by this half-angle (radians; `skip::built_view_cone`).
    pub fn build(&mut self, ctx: &GpuContext, scene: &Scene, atlas: bool, view_margin: f64) -> Result<Option<Built>> {
        if let Err(why) = Self::check(ctx, scene) {
            self.fallback = Some(why);
            return Ok(None);
        }
        self.fallback = None;
        let start = std::time::Instant::now();
        let vol = &scene.volume;
        let cells = cell_dims(vol.dims);
        let total = cells.iter().map(|&x| x as u64).product::<u64>();
        self.ensure_pipelines(ctx);
        let rule = VisibleRule::of(scene);
        // The key kind the GPU classifies by, or why the CPU does.
        let max = ctx.limits.max_storage_buffer_binding_size.min(ctx.limits.max_buffer_size);
        let kind = match KeyKind::of(&vol.data) {
            None => Err("f64 voxels have no 32-bit order-preserving key".to_string()),
            Some(k) if k.wide() && 8 * total > max => {
                Err(format!("skip_build.minmax needs {} bytes for 32-bit keys; {} binds at most {max}", 8 * total, ctx.info.name))
            }
            Some(k) => Ok(k),
        };
        self.ensure_scratch(ctx, cells, kind.as_ref().is_ok_and(|k| k.wide()));
        let cone = (scene.skip == SkipMode::NnView).then(|| volcast_core::skip::built_view_cone(scene, view_margin));
        if cone.is_some() {
            let s = self.scratch.as_mut().expect("made above");
            if s.c.is_none() {
                s.c = Some(storage(&ctx.device, "skip_build.work_c", total * 4, wgpu::BufferUsages::COPY_SRC));
            }
        }
        let minmax_ran = match &kind {
            Ok(k) => self.ensure_minmax(ctx, vol, *k),
            Err(_) => false,
        };
        // The threshold table or its steps (GPU classification: words, entries, 32-bit keys),
        // or why the CPU classifies.
        let table = match (&self.minmax, &kind) {
            (Some(m), Ok(k)) if k.wide() => threshold_steps(&rule, scene.window, m.kind, m.kmin, m.kmax)
                .map(|st| (st.iter().flatten().copied().collect::<Vec<u32>>(), st.len() as u32, true)),
            (Some(m), Ok(_)) => {
                let t = threshold_table(&rule, scene.window, m.kind, m.kmin, m.kmax);
                let n = t.len() as u32;
                Ok((t, n, false))
            }
            (_, Err(why)) => Err(why.clone()),
            (None, Ok(_)) => unreachable!("min/max made above"),
        };
        let scratch = self.scratch.as_ref().expect("made above");
        let table_buf = match &table {
            Ok((t, _, _)) => {
                let b = storage(&ctx.device, "skip_build.threshold", t.len() as u64 * 4, wgpu::BufferUsages::empty());
                ctx.queue.write_buffer(&b, 0, bytemuck::cast_slice(t));
                Some(b)
            }
            Err(_) => {
                let v = classify_with(vol, scene.window, &rule);
                let f: Vec<u32> = v.visible.iter().map(|&x| if x { 0 } else { CAP }).collect();
                ctx.queue.write_buffer(&scratch.vis, 0, bytemuck::cast_slice(&f));
                None
            }
        };
        // The grids to pack, each into its own buffer.
        let blocks = cells.map(|c| c.div_ceil(BLOCK_SIZE));
        let grids: Vec<[u32; 3]> = match scene.skip {
            SkipMode::Block => vec![blocks],
            SkipMode::NnOmni | SkipMode::NnView => vec![cells],
            _ => vec![cells; 8],
        };
        if self.regions != grids {
            self.packed = grids
                .iter()
                .enumerate()
                .map(|(i, &g)| {
                    let size = pitch(g) * g[1] as u64 * g[2] as u64;
                    storage(&ctx.device, &format!("skip_build.packed{i}"), size, wgpu::BufferUsages::COPY_SRC)
                })
                .collect();
            self.regions = grids.clone();
        }
        // Dispatches: (pipeline, params, bind group, workgroups).
        let base = SkipBuildParams { cells: [cells[0], cells[1], cells[2], total as u32], ..Default::default() };
        let mut plan: Vec<(usize, SkipBuildParams, wgpu::BindGroup, [u32; 3])> = Vec::new();
        let s = scratch;
        if let (Some(t), Some(m), Ok((_, len, wide))) = (&table_buf, &self.minmax, &table) {
            let mut p = base;
            p.extra = [m.kmin, *len, 0, *wide as u32];
            let groups = total.div_ceil(256);
            let x = groups.min(ctx.limits.max_compute_workgroups_per_dimension as u64);
            let bind =
                self.bind(ctx, "skip_build.classify.bind", [None, Some(&s.minmax), Some(t), Some(&s.vis), None, None, None]);
            plan.push((1, p, bind, [x as u32, groups.div_ceil(x) as u32, 1]));
        }
        let pack = |p: &mut SkipBuildParams, region: usize, raw: bool| {
            let g = self.regions[region];
            p.extra = [0, 0, (pitch(g) / 4) as u32, 0];
            p.pack = [g[0], g[1], g[2], raw as u32];
            [(pitch(g) / 4).div_ceil(64) as u32, g[1], g[2]]
        };
        if scene.skip == SkipMode::Block {
            let mut p = base;
            p.pack = [blocks[0], blocks[1], blocks[2], 1];
            let bind = self.bind(ctx, "skip_build.blocks.bind", [None, None, None, Some(&s.vis), None, Some(&s.a), None]);
            plan.push((2, p, bind, blocks.map(|b| b.div_ceil(4))));
            let mut p = base;
            let groups = pack(&mut p, 0, true);
            let bind = self.bind(ctx, "skip_build.pack.bind", [None, None, None, None, Some(&s.a), None, Some(&self.packed[0])]);
            plan.push((4, p, bind, groups));
        } else if let Some((axis, half)) = cone {
            // omni: vis -> a -> b -> a; the cone's octant map: vis -> c -> b -> c; the march
            // (a, c) -> b; b -> packed, raw.
            let stage = volcast_core::skip::gpu_view::ViewStage::new(cells, axis, half);
            let c = s.c.as_ref().expect("made above");
            let mut edt = |octant: Option<usize>, steps: [(u32, &wgpu::Buffer, &wgpu::Buffer); 3]| {
                for (axis, from, to) in steps {
                    let mut p = base;
                    let back = octant.is_some_and(|o| (o >> axis) & 1 == 0);
                    p.pass_info = [axis, back as u32, octant.is_some() as u32, 0];
                    let bind = self.bind(ctx, "skip_build.edt.bind", [None, None, None, None, Some(from), Some(to), None]);
                    plan.push((3, p, bind, edt_groups(cells, axis)));
                }
            };
            edt(None, [(0, &s.vis, &s.a), (1, &s.a, &s.b), (2, &s.b, &s.a)]);
            if stage.octant.is_some() {
                edt(stage.octant, [(0, &s.vis, c), (1, c, &s.b), (2, &s.b, c)]);
            }
            let mut p = base;
            (p.cone, p.cone_margin) = stage.params();
            let octant_map = stage.octant.map(|_| c);
            let bind = self.bind(ctx, "skip_build.view.bind", [None, None, None, octant_map, Some(&s.a), Some(&s.b), None]);
            let groups = total.div_ceil(64);
            let x = groups.min(ctx.limits.max_compute_workgroups_per_dimension as u64);
            plan.push((5, p, bind, [x as u32, groups.div_ceil(x) as u32, 1]));
            let mut p = base;
            let groups = pack(&mut p, 0, true);
            let bind = self.bind(ctx, "skip_build.pack.bind", [None, None, None, None, Some(&s.b), None, Some(&self.packed[0])]);
            plan.push((4, p, bind, groups));
        } else {
            let octant = scene.skip == SkipMode::NnOctant;
            for (region, _) in grids.iter().enumerate() {
                // vis -> a (x), a -> b (y), b -> a (z), a -> packed.
                let steps = [(0u32, &s.vis, &s.a), (1, &s.a, &s.b), (2, &s.b, &s.a)];
                for (axis, from, to) in steps {
                    let mut p = base;
                    let back = octant && (region >> axis) & 1 == 0;
                    p.pass_info = [axis, back as u32, octant as u32, 0];
                    let bind = self.bind(ctx, "skip_build.edt.bind", [None, None, None, None, Some(from), Some(to), None]);
                    plan.push((3, p, bind, edt_groups(cells, axis)));
                }
                let mut p = base;
                let groups = pack(&mut p, region, false);
                let bind = self.bind(
                    ctx,
                    "skip_build.pack.bind",
                    [None, None, None, None, Some(&s.a), None, Some(&self.packed[region])],
                );
                plan.push((4, p, bind, groups));
            }
        }
        for (i, (_, p, _, _)) in plan.iter().enumerate() {
            ctx.queue.write_buffer(&self.params, i as u64 * self.stride, bytemuck::bytes_of(p));
        }
        let compiled = self.compiled.clone().expect("made above");
        let mut enc = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("skip_build") });
        {
            let timestamp_writes = self.timer.as_ref().map(|t| wgpu::ComputePassTimestampWrites {
                query_set: &t.queries,
                beginning_of_pass_write_index: Some(0),
                end_of_pass_write_index: Some(1),
            });
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("skip_build"), timestamp_writes });
            for (i, (stage, _, bind, g)) in plan.iter().enumerate() {
                pass.set_pipeline(&compiled.pipelines[*stage]);
                pass.set_bind_group(0, bind, &[(i as u64 * self.stride) as u32]);
                pass.dispatch_workgroups(g[0], g[1], g[2]);
            }
        }
        // The renderer's R8Uint textures, reused while their dims hold: one per grid, or the
        // atlas of nn-octant's 8 maps stacked along z.
        let atlas = atlas && grids.len() == 8 && grids.iter().all(|g| *g == grids[0]);
        let textures: Vec<[u32; 3]> = if atlas { vec![[grids[0][0], grids[0][1], 8 * grids[0][2]]] } else { grids.clone() };
        if self.textures.len() != textures.len() || self.textures.iter().zip(&textures).any(|(t, g)| t.0 != *g) {
            self.textures.clear();
            for (i, &g) in textures.iter().enumerate() {
                let label = if atlas { "skip_build.atlas".to_string() } else { format!("skip_build.map{i}") };
                let (tex, view) = r8_texture(ctx, &label, g)?;
                self.textures.push((g, tex, view));
            }
        }
        for (i, &g) in self.regions.iter().enumerate() {
            let (tex, z) = if atlas { (&self.textures[0].1, i as u32 * g[2]) } else { (&self.textures[i].1, 0) };
            enc.copy_buffer_to_texture(
                wgpu::TexelCopyBufferInfo {
                    buffer: &self.packed[i],
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(pitch(g) as u32),
                        rows_per_image: Some(g[1]),
                    },
                },
                wgpu::TexelCopyTextureInfo {
                    texture: tex,
                    mip_level: 0,
                    origin: wgpu::Origin3d { x: 0, y: 0, z },
                    aspect: wgpu::TextureAspect::All,
                },
                wgpu::Extent3d { width: g[0], height: g[1], depth_or_array_layers: g[2] },
            );
        }
        if let Some(t) = &self.timer {
            enc.resolve_query_set(&t.queries, 0..2, &t.resolve, 0);
            enc.copy_buffer_to_buffer(&t.resolve, 0, &t.read, 0, 16);
        }
        ctx.queue.submit([enc.finish()]);
        let gpu_ms = match &self.timer {
            Some(t) => Some(ctx.read_timestamp_spans(&t.read, 1)?),
            None => {
                ctx.wait()?;
                None
            }
        };
        let views: Vec<wgpu::TextureView> = self.textures.iter().map(|t| t.2.clone()).collect();
        let (block, maps) =
            if scene.skip == SkipMode::Block { (Some((views[0].clone(), blocks)), Vec::new()) } else { (None, views) };
        Ok(Some(Built {
            block,
            maps,
            cone,
            atlas,
            gpu_ms,
            wall_ms: start.elapsed().as_secs_f64() * 1e3,
            minmax_ran,
            classified_on_gpu: table.is_ok(),
            cpu_classified_why: table.err(),
        }))
    }

    /// The last build's visibility (per cell) and packed grids, read back (tests compare them
    /// with the CPU's structures).
    pub fn read_back(&self, ctx: &GpuContext) -> Result<(Vec<bool>, Vec<Vec<u8>>)> {
        let s = self.scratch.as_ref().ok_or_else(|| Error::Device("skip_build: nothing built yet".into()))?;
        let vis: Vec<u32> = bytemuck::cast_slice(&copy_out(ctx, &s.vis, s.vis.size())?).to_vec();
        let n = s.cells.iter().map(|&x| x as usize).product::<usize>();
        let visible = vis[..n].iter().map(|&v| v == 0).collect();
        let mut grids = Vec::new();
        for (buf, &g) in self.packed.iter().zip(&self.regions) {
            let bytes = copy_out(ctx, buf, buf.size())?;
            let p = pitch(g) as usize;
            let mut out = Vec::with_capacity(g.iter().map(|&x| x as usize).product());
            for row in 0..(g[1] * g[2]) as usize {
                out.extend_from_slice(&bytes[row * p..row * p + g[0] as usize]);
            }
            grids.push(out);
        }
        Ok((visible, grids))
    }
}

/// Workgroups of a transform pass along `axis`: one invocation per line, 16 x 16 a group.
fn edt_groups(cells: [u32; 3], axis: u32) -> [u32; 3] {
    let (u, v) = match axis {
        0 => (cells[1], cells[2]),
        1 => (cells[0], cells[2]),
        _ => (cells[0], cells[1]),
    };
    [u.div_ceil(16), v.div_ceil(16), 1]
}

fn copy_out(ctx: &GpuContext, buf: &wgpu::Buffer, size: u64) -> Result<Vec<u8>> {
    let read = ctx.device.make_buffer(&wgpu::BufferDescriptor {
        label: Some("skip_build.read"),
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut enc = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("skip_build.read") });
    enc.copy_buffer_to_buffer(buf, 0, &read, 0, size);
    ctx.queue.submit([enc.finish()]);
    ctx.read_buffer(&read)
}

fn r8_texture(ctx: &GpuContext, label: &str, dims: [u32; 3]) -> Result<(wgpu::Texture, wgpu::TextureView)> {
    let max = ctx.limits.max_texture_dimension_3d;
    if dims.iter().any(|&d| d > max) {
        return Err(Error::DeviceLimit(format!("{label} {dims:?} exceeds the 3-D texture limit {max}")));
    }
    let tex = ctx.device.make_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size: wgpu::Extent3d { width: dims[0], height: dims[1], depth_or_array_layers: dims[2] },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D3,
        format: wgpu::TextureFormat::R8Uint,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    let view = tex.create_view(&wgpu::TextureViewDescriptor { label: Some(label), ..Default::default() });
    Ok((tex, view))
}

/// The GPU build of `scene`'s structures on the shared context, read back.
pub fn gpu_skip_maps(scene: &Scene) -> Result<GpuMaps> {
    gpu_skip_maps_with(scene, 0.0)
}

/// [`gpu_skip_maps`] with nn-view's cone widened by `view_margin` radians, as a backend builds it.
pub fn gpu_skip_maps_with(scene: &Scene, view_margin: f64) -> Result<GpuMaps> {
    // One builder for the process: its pipelines compile once (seconds on lavapipe).
    static BUILDER: std::sync::Mutex<Option<GpuSkipBuilder>> = std::sync::Mutex::new(None);
    let ctx = GpuContext::shared()?;
    let mut guard = BUILDER.lock().unwrap_or_else(|p| p.into_inner());
    let b = guard.get_or_insert_with(|| GpuSkipBuilder::new(&ctx));
    let built = b
        .build(&ctx, scene, false, view_margin)?
        .ok_or_else(|| Error::Device(format!("no GPU build: {}", b.fallback.clone().unwrap_or_default())))?;
    let (visible, grids) = b.read_back(&ctx)?;
    let (block, maps) = if built.block.is_some() { (grids.into_iter().next(), Vec::new()) } else { (None, grids) };
    Ok(GpuMaps { visible, block, maps, classified_on_gpu: built.classified_on_gpu, cone: built.cone })
}
