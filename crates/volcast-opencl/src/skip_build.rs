//! Skip structures built on the OpenCL device (`nn_build = "gpu"`): cell min/max once per
//! volume, the visibility classification, the 8^3 empty blocks, the omni and octant distance
//! maps as exact separable distance transforms, and nn-view's map, the cone march over the omni
//! map in f32 (opencl/skip_build.cl, one kernel per stage), twin of `backend::wgpu::skip_build`
//! stage for stage (README "Skip structures built on the GPU").
//!
//! Exactness carries over from the WGSL build unchanged: the kernels are the same integer
//! algorithms (order-preserving 16-bit keys and the CPU-tabulated threshold table
//! `skip::gpu_build::threshold_table`, or for u32, i32 and f32 volumes 32-bit keys in `uint`
//! slabs, two min/max words a cell (`skip_minmax32`) and `H`'s steps
//! `skip::gpu_build::threshold_steps` searched per cell (`skip_classify_steps`), so that
//! classification is `max >= H(min)`; integer-only
//! transforms saturating at 255^2, an integer-corrected square root), so the block grid and the
//! omni and octant maps equal the CPU's `nn_build = "fast"` value for value. nn-view's march is
//! the WGSL's f32 operation for operation (no fast-math options, contraction off), with the
//! cone's parameters and the margin mu from the one `skip::gpu_view::ViewStage`: safe on its
//! own, and almost everywhere the CPU's f64 map. It is built for the view's cone widened by
//! `view_margin` (`skip::VIEW_CONE_MARGIN` unless set) and kept while the view's cone stays
//! inside that one (`skip::cone_holds`, through the key `ClBuilt::cone` gives), as on wgpu. The
//! block grid and the maps are written straight into the buffers opencl/skip.h reads
//! (nn-octant's eight maps one after another in one buffer).
//!
//! Limits: as on wgpu, f64 volumes (and 32-bit ones whose TF makes too many steps or a value
//! visible only through a spike inside one table bin, or whose two-word min/max exceeds one
//! allocation) are classified on the CPU and their visibility uploaded (`ClBuilt::
//! cpu_classified_why` says why); lines of more than `MAX_LINE` cells and buffers past the device's
//! CL_DEVICE_MAX_MEM_ALLOC_SIZE build on the CPU (`fallback` says why). Build time is the sum of
//! the per-TF kernels' profiled run times (min/max excluded: it runs once per volume; nn-view's
//! transforms and march included), or the wall time where the queue has no profiling info.

use super::device::{cl_err, kernel_time_ms};
use super::OpenClBackend;
use ocl::flags::MemFlags;
use ocl::{Buffer, Event, Kernel, Program};
use std::sync::Arc;
use volcast_core::error::{Error, Result};
use volcast_core::scene::{Scene, SkipMode};
use volcast_core::skip::classify::{classify_with, VisibleRule};
use volcast_core::skip::gpu_build::{
    check_scene, keys_of, threshold_steps, threshold_table, wide_keys_of, GpuMaps, KeyKind, MinMax, CAP, SLAB_VOXELS,
};
use volcast_core::skip::gpu_view::ViewStage;
use volcast_core::skip::{cell_dims, BLOCK_SIZE};
use volcast_core::volume::Volume;

/// The build's kernels (twin of wgsl/skip_*.wgsl).
pub const SKIP_BUILD_CL: &str = include_str!("../../../opencl/skip_build.cl");

/// The bytes each buffer of the build takes for a volume of `dims` (names as the errors call
/// them); none for the modes that build on the CPU. The block grid and maps are the renderer's
/// own buffers (`skip::structure_bytes`): OpenCL packs into them, so there is no packed copy.
/// `wide`: 32-bit keys (two min/max words a cell, four key bytes a voxel).
pub fn memory(dims: [u32; 3], mode: SkipMode, wide: bool) -> Vec<(String, u64)> {
    let work: &[&str] = match mode {
        SkipMode::Block | SkipMode::NnOmni | SkipMode::NnOctant => &["minmax", "vis", "work_a", "work_b"],
        // The cone's octant map beside the omni map.
        SkipMode::NnView => &["minmax", "vis", "work_a", "work_b", "work_c"],
        _ => return Vec::new(),
    };
    let cells = cell_dims(dims).iter().map(|&x| x as u64).product::<u64>();
    let mut v: Vec<(String, u64)> =
        work.iter().map(|&n| (format!("skip_build.{n}"), if n == "minmax" && wide { 8 * cells } else { 4 * cells })).collect();
    v.push(("skip_build.keys".into(), if wide { 4 } else { 2 } * slab(dims).1));
    v
}

/// Cell layers per min/max slab, and the voxels of the slab's key buffer.
fn slab(dims: [u32; 3]) -> (u32, u64) {
    let slice = dims[0] as u64 * dims[1] as u64;
    let per_slab = ((SLAB_VOXELS / slice.max(1)).saturating_sub(1)).max(1) as u32;
    (per_slab, (per_slab + 1).min(dims[2]) as u64 * slice)
}

/// What a build made: the buffers opencl/skip.h reads, and the times.
pub(super) struct ClBuilt {
    /// 1 per empty block (block mode), else one 0 byte.
    pub(super) block_empty: Buffer<u8>,
    /// The mode's maps one after another (octant: eight), else one 0 byte.
    pub(super) dist: Buffer<u8>,
    pub(super) blocks: [u32; 3],
    pub(super) cells: [u32; 3],
    /// nn-view: the cone the map was built for (unit axis, half-angle).
    pub(super) cone: Option<([f64; 3], f64)>,
    /// Profiled kernel time of the per-TF stages, ms (None without profiling info).
    pub(super) gpu_ms: Option<f64>,
    /// Host time of the whole build (table, uploads, launches, wait), ms.
    pub(super) wall_ms: f64,
    pub(super) classified_on_gpu: bool,
    /// Why the CPU classified (the visibility uploaded), when it did.
    pub(super) cpu_classified_why: Option<String>,
}

struct Scratch {
    cells: [u32; 3],
    /// `minmax` holds two words a cell (32-bit keys).
    wide: bool,
    minmax: Buffer<u32>,
    vis: Buffer<u32>,
    a: Buffer<u32>,
    b: Buffer<u32>,
    /// nn-view's third transform buffer (the octant map beside the omni map), made on demand.
    c: Option<Buffer<u32>>,
}

/// The build's state across frames: the program (built on first use), the scratch buffers
/// (kept while the cell dims hold) and the min/max of the last volume.
#[derive(Default)]
pub(super) struct ClSkipBuilder {
    program: Option<Program>,
    scratch: Option<Scratch>,
    minmax: Option<MinMax>,
    /// Why the last scene could not build here (it built on the CPU), if it could not.
    pub(super) fallback: Option<String>,
}

/// A work-item count as the global size of a launch.
/// Lines per work-group side of a transform pass (twin of wgsl/skip_edt.wgsl's 16 x 16, kept
/// smaller for PoCL's per-work-group stacks).
const EDT_GROUP: u32 = 8;

fn gws(n: [u32; 3]) -> [usize; 3] {
    n.map(|x| x as usize)
}

/// Enqueues `kernel` and keeps its event (`what` names it in errors).
fn enqueue(kernel: &Kernel, events: &mut Vec<Event>, what: &str) -> Result<()> {
    let mut event = Event::empty();
    // SAFETY: every kernel of skip_build.cl bounds-checks its global id against the grid it
    // writes, and every buffer passed is sized for that grid (`Scratch`, `ClBuilt`).
    unsafe { kernel.cmd().enew(&mut event).enq() }.map_err(cl_err(&format!("kernel launch ({what})")))?;
    events.push(event);
    Ok(())
}

impl ClSkipBuilder {
    /// Whether `scene` builds on `be`'s device; Err names why not (it then builds on the CPU).
    pub(super) fn check(be: &OpenClBackend, scene: &Scene) -> std::result::Result<(), String> {
        check_scene(scene)?;
        let cells = cell_dims(scene.volume.dims).iter().map(|&x| x as u64).product::<u64>();
        let maps = if scene.skip == SkipMode::NnOctant { 8 } else { 1 };
        // 32-bit keys' wider buffers are checked at build: over the limit, the CPU classifies.
        let mut bufs = memory(scene.volume.dims, scene.skip, false);
        bufs.push(("skip.distance".into(), maps * cells));
        let max = be.limits.max_alloc;
        if let Some((name, bytes)) = bufs.into_iter().find(|(_, b)| *b > max) {
            return Err(format!("{name} needs {bytes} bytes; {} allows {max} in one allocation", be.label));
        }
        Ok(())
    }

    fn buffer<T: ocl::traits::OclPrm>(be: &OpenClBackend, name: &str, len: u64) -> Result<Buffer<T>> {
        let bytes = len * std::mem::size_of::<T>() as u64;
        be.check_alloc(bytes, || format!("{name} needs {bytes} bytes"))?;
        be.device_buffer(name, len.max(1) as usize, MemFlags::new().read_write())
    }

    fn ensure_scratch(&mut self, be: &OpenClBackend, cells: [u32; 3], wide: bool) -> Result<()> {
        if self.scratch.as_ref().is_some_and(|s| s.cells == cells && s.wide == wide) {
            return Ok(());
        }
        self.scratch = None;
        self.minmax = None;
        let n = cells.iter().map(|&x| x as u64).product::<u64>();
        self.scratch = Some(Scratch {
            cells,
            wide,
            minmax: Self::buffer(be, "skip_build.minmax", if wide { 2 * n } else { n })?,
            vis: Self::buffer(be, "skip_build.vis", n)?,
            a: Self::buffer(be, "skip_build.work_a", n)?,
            b: Self::buffer(be, "skip_build.work_b", n)?,
            c: None,
        });
        Ok(())
    }

    fn kernel(&self, be: &OpenClBackend, name: &str) -> ocl::builders::KernelBuilder<'_> {
        let mut kb = Kernel::builder();
        kb.program(self.program.as_ref().expect("program built first")).name(name).queue(be.queue.clone());
        kb
    }

    /// Min/max of every cell, once per volume (all but f64 volumes), in z slabs of keys;
    /// returns whether it ran.
    fn ensure_minmax(&mut self, be: &OpenClBackend, vol: &Arc<Volume>, kind: KeyKind) -> Result<bool> {
        if self.minmax.as_ref().is_some_and(|m| m.is_of(vol)) {
            return Ok(false);
        }
        let dims = vol.dims;
        let cells = cell_dims(dims);
        let slice = dims[0] as u64 * dims[1] as u64;
        let (per_slab, slab_voxels) = slab(dims);
        // 16-bit keys as ushort, 32-bit keys as uint (skip_minmax32).
        let (keys16, keys32) = if kind.wide() {
            (None, Some(Self::buffer::<u32>(be, "skip_build.keys", slab_voxels)?))
        } else {
            (Some(Self::buffer::<u16>(be, "skip_build.keys", slab_voxels)?), None)
        };
        let s = self.scratch.as_ref().expect("scratch made first");
        let (mut kmin, mut kmax) = (u32::MAX, 0u32);
        let mut k0 = 0u32;
        let mut events = Vec::new();
        while k0 < cells[2] {
            let layers = per_slab.min(cells[2] - k0);
            let last = (k0 + layers).min(dims[2] - 1);
            let range = (k0 as u64 * slice) as usize..((last as u64 + 1) * slice) as usize;
            // Blocking: the host slab is reused by the next iteration.
            let mut kb = match (&keys16, &keys32) {
                (Some(keys), _) => {
                    let k: Vec<u16> = keys_of(&vol.data, range);
                    for &x in &k {
                        kmin = kmin.min(x as u32);
                        kmax = kmax.max(x as u32);
                    }
                    keys.write(&k[..]).queue(&be.queue).enq().map_err(cl_err("skip_build.keys upload"))?;
                    let mut kb = self.kernel(be, "skip_minmax");
                    kb.arg(keys);
                    kb
                }
                (None, Some(keys)) => {
                    let k = wide_keys_of(&vol.data, range);
                    for &x in &k {
                        kmin = kmin.min(x);
                        kmax = kmax.max(x);
                    }
                    keys.write(&k[..]).queue(&be.queue).enq().map_err(cl_err("skip_build.keys upload"))?;
                    let mut kb = self.kernel(be, "skip_minmax32");
                    kb.arg(keys);
                    kb
                }
                (None, None) => unreachable!("one key buffer made above"),
            };
            let kernel = kb
                .global_work_size(gws([cells[0], cells[1], layers]))
                .arg(&s.minmax)
                .arg(cells[0])
                .arg(cells[1])
                .arg(cells[2])
                .arg(dims[0])
                .arg(dims[1])
                .arg(dims[2])
                .arg(k0)
                .arg(k0)
                .build()
                .map_err(cl_err("kernel creation (skip_minmax)"))?;
            enqueue(&kernel, &mut events, "skip_minmax")?;
            be.queue.finish().map_err(cl_err("skip_minmax"))?;
            k0 += layers;
        }
        self.minmax = Some(MinMax { source: vol.clone(), kind, kmin, kmax });
        Ok(true)
    }

    /// The three passes of one distance transform (`steps`: axis, source, destination), the
    /// omni map's (`octant` None) or an octant map's (its local coordinates run backwards on
    /// the axes where the octant's sign is negative).
    fn edt(
        &self,
        be: &OpenClBackend,
        events: &mut Vec<Event>,
        cells: [u32; 3],
        octant: Option<u64>,
        steps: [(u32, &Buffer<u32>, &Buffer<u32>); 3],
    ) -> Result<()> {
        for (axis, from, to) in steps {
            let back = octant.is_some_and(|o| (o >> axis) & 1 == 0);
            let (u, v) = match axis {
                0 => (cells[1], cells[2]),
                1 => (cells[0], cells[2]),
                _ => (cells[0], cells[1]),
            };
            // Work-groups of EDT_GROUP^2 lines, the grid rounded up (the kernel bounds-checks):
            // left to itself PoCL takes the whole grid as one work-group (63 x 63 lines at 64^3
            // voxels), whose lines' private stacks (MAX_LINE words each) overflow its thread.
            let g = |n: u32| n.next_multiple_of(EDT_GROUP) as usize;
            let kernel = self
                .kernel(be, "skip_edt")
                .global_work_size([g(u), g(v)])
                .local_work_size([EDT_GROUP as usize, EDT_GROUP as usize])
                .arg(from)
                .arg(to)
                .arg(cells[0])
                .arg(cells[1])
                .arg(cells[2])
                .arg(axis)
                .arg(back as u32)
                .arg(octant.is_some() as u32)
                .build()
                .map_err(cl_err("kernel creation (skip_edt)"))?;
            enqueue(&kernel, events, "skip_edt")?;
        }
        Ok(())
    }

    /// nn-view's map into `out`: the omni transform (vis -> a -> b -> a), the cone's octant map
    /// where the cone lies in one octant (vis -> c -> b -> c), then the march over (a, c).
    fn view(
        &self,
        be: &OpenClBackend,
        events: &mut Vec<Event>,
        cells: [u32; 3],
        stage: &ViewStage,
        out: &Buffer<u8>,
    ) -> Result<()> {
        let s = self.scratch.as_ref().expect("scratch made first");
        let c = s.c.as_ref().expect("made with the cone");
        self.edt(be, events, cells, None, [(0, &s.vis, &s.a), (1, &s.a, &s.b), (2, &s.b, &s.a)])?;
        if let Some(o) = stage.octant {
            self.edt(be, events, cells, Some(o as u64), [(0, &s.vis, c), (1, c, &s.b), (2, &s.b, c)])?;
        }
        let total = cells.iter().map(|&x| x as u64).product::<u64>();
        let [ax, ay, az] = stage.axis;
        let kernel = self
            .kernel(be, "skip_view")
            .global_work_size(total as usize)
            .arg(&s.a)
            .arg(c)
            .arg(out)
            .arg(cells[0])
            .arg(cells[1])
            .arg(cells[2])
            .arg(total as u32)
            .arg(ax)
            .arg(ay)
            .arg(az)
            .arg(stage.kappa)
            .arg(stage.mu)
            .arg(stage.octant.is_some() as u32)
            .build()
            .map_err(cl_err("kernel creation (skip_view)"))?;
        enqueue(&kernel, events, "skip_view")
    }

    /// Builds `scene`'s structures on `be`'s device; Ok(None) when it cannot build there
    /// (`fallback` says why). `view_margin`: nn-view's map is built for the view's cone widened
    /// by this half-angle (radians; `skip::built_view_cone`), as wgpu's builder does.
    pub(super) fn build(&mut self, be: &OpenClBackend, scene: &Scene, view_margin: f64) -> Result<Option<ClBuilt>> {
        if let Err(why) = Self::check(be, scene) {
            self.fallback = Some(why);
            return Ok(None);
        }
        self.fallback = None;
        let start = std::time::Instant::now();
        if self.program.is_none() {
            let source = format!("#line 1 \"opencl/skip_build.cl\"\n{SKIP_BUILD_CL}\n");
            self.program = Some(be.build_source(&source, "", "skip_build")?);
        }
        let vol = &scene.volume;
        let cells = cell_dims(vol.dims);
        let total = cells.iter().map(|&x| x as u64).product::<u64>();
        let rule = VisibleRule::of(scene);
        // The key kind the device classifies by, or why the CPU does.
        let kind = match KeyKind::of(&vol.data) {
            None => Err("f64 voxels have no 32-bit order-preserving key".to_string()),
            Some(k) if k.wide() => match memory(vol.dims, scene.skip, true).into_iter().find(|(_, b)| *b > be.limits.max_alloc) {
                Some((name, bytes)) => Err(format!(
                    "{name} needs {bytes} bytes for 32-bit keys; {} allows {} in one allocation",
                    be.label, be.limits.max_alloc
                )),
                None => Ok(k),
            },
            Some(k) => Ok(k),
        };
        self.ensure_scratch(be, cells, kind.as_ref().is_ok_and(|k| k.wide()))?;
        let cone = (scene.skip == SkipMode::NnView).then(|| volcast_core::skip::built_view_cone(scene, view_margin));
        if cone.is_some() {
            let s = self.scratch.as_mut().expect("made above");
            if s.c.is_none() {
                s.c = Some(Self::buffer(be, "skip_build.work_c", total)?);
            }
        }
        if let Ok(k) = &kind {
            self.ensure_minmax(be, vol, *k)?;
        }
        let s = self.scratch.as_ref().expect("made above");
        let mut events = Vec::new();
        // The threshold table (GPU classification) or the CPU's visibility.
        let steps = match (&self.minmax, &kind) {
            (Some(m), Ok(k)) if k.wide() => Some(threshold_steps(&rule, scene.window, m.kind, m.kmin, m.kmax)),
            _ => None,
        };
        let cpu_classified_why = match (&self.minmax, &kind, &steps) {
            (Some(_), Ok(_), Some(Ok(st))) => {
                let flat: Vec<u32> = st.iter().flatten().copied().collect();
                let t = be.upload("skip_build.threshold", &flat)?;
                let kernel = self
                    .kernel(be, "skip_classify_steps")
                    .global_work_size(total as usize)
                    .arg(&s.minmax)
                    .arg(&t)
                    .arg(&s.vis)
                    .arg(total as u32)
                    .arg(st.len() as u32)
                    .build()
                    .map_err(cl_err("kernel creation (skip_classify_steps)"))?;
                enqueue(&kernel, &mut events, "skip_classify_steps")?;
                None
            }
            (Some(m), Ok(_), None) => {
                let table = threshold_table(&rule, scene.window, m.kind, m.kmin, m.kmax);
                let t = be.upload("skip_build.threshold", &table)?;
                let kernel = self
                    .kernel(be, "skip_classify")
                    .global_work_size(total as usize)
                    .arg(&s.minmax)
                    .arg(&t)
                    .arg(&s.vis)
                    .arg(total as u32)
                    .arg(m.kmin)
                    .arg(table.len() as u32)
                    .build()
                    .map_err(cl_err("kernel creation (skip_classify)"))?;
                enqueue(&kernel, &mut events, "skip_classify")?;
                None
            }
            (_, Err(why), _) | (_, _, Some(Err(why))) => {
                let v = classify_with(vol, scene.window, &rule);
                let f: Vec<u32> = v.visible.iter().map(|&x| if x { 0 } else { CAP }).collect();
                s.vis.write(&f[..]).queue(&be.queue).enq().map_err(cl_err("skip_build.vis upload"))?;
                Some(why.clone())
            }
            (None, Ok(_), _) => unreachable!("min/max made above"),
        };
        let classified_on_gpu = cpu_classified_why.is_none();
        let blocks = cells.map(|c| c.div_ceil(BLOCK_SIZE));
        let one_byte = || Self::buffer::<u8>(be, "skip.none", 1);
        let (block_empty, dist) = if scene.skip == SkipMode::Block {
            let nb = blocks.iter().map(|&x| x as u64).product::<u64>();
            let out = Self::buffer::<u8>(be, "skip.blocks", nb)?;
            let kernel = self
                .kernel(be, "skip_blocks")
                .global_work_size(gws(blocks))
                .arg(&s.vis)
                .arg(&out)
                .arg(cells[0])
                .arg(cells[1])
                .arg(cells[2])
                .arg(blocks[0])
                .arg(blocks[1])
                .arg(blocks[2])
                .build()
                .map_err(cl_err("kernel creation (skip_blocks)"))?;
            enqueue(&kernel, &mut events, "skip_blocks")?;
            (out, one_byte()?)
        } else if let Some((axis, half)) = cone {
            let out = Self::buffer::<u8>(be, "skip.distance", total)?;
            self.view(be, &mut events, cells, &ViewStage::new(cells, axis, half), &out)?;
            (one_byte()?, out)
        } else {
            let octant = scene.skip == SkipMode::NnOctant;
            let maps = if octant { 8u64 } else { 1 };
            let out = Self::buffer::<u8>(be, "skip.distance", maps * total)?;
            for region in 0..maps {
                // vis -> a (x), a -> b (y), b -> a (z), a -> the map's bytes.
                let steps = [(0u32, &s.vis, &s.a), (1, &s.a, &s.b), (2, &s.b, &s.a)];
                self.edt(be, &mut events, cells, octant.then_some(region), steps)?;
                let kernel = self
                    .kernel(be, "skip_pack")
                    .global_work_size(total as usize)
                    .arg(&s.a)
                    .arg(&out)
                    .arg(region * total)
                    .arg(total as u32)
                    .build()
                    .map_err(cl_err("kernel creation (skip_pack)"))?;
                enqueue(&kernel, &mut events, "skip_pack")?;
            }
            (one_byte()?, out)
        };
        be.queue.finish().map_err(cl_err("skip_build"))?;
        Ok(Some(ClBuilt {
            block_empty,
            dist,
            blocks,
            cells,
            cone,
            gpu_ms: kernel_time_ms(&events),
            wall_ms: start.elapsed().as_secs_f64() * 1e3,
            classified_on_gpu,
            cpu_classified_why,
        }))
    }

    /// The last build's visibility (per cell), read back.
    fn read_visibility(&self, be: &OpenClBackend) -> Result<Vec<bool>> {
        let s = self.scratch.as_ref().ok_or_else(|| Error::Device("skip_build: nothing built yet".into()))?;
        let mut vis = vec![0u32; s.vis.len()];
        s.vis.read(&mut vis).queue(&be.queue).enq().map_err(cl_err("skip_build.vis readback"))?;
        Ok(vis.iter().map(|&v| v == 0).collect())
    }
}

fn read_bytes(be: &OpenClBackend, buf: &Buffer<u8>, what: &str) -> Result<Vec<u8>> {
    let mut out = vec![0u8; buf.len()];
    buf.read(&mut out).queue(&be.queue).enq().map_err(cl_err(what))?;
    Ok(out)
}

impl OpenClBackend {
    /// The device build of `scene`'s structures, read back (tests compare it with the CPU's);
    /// an error where the scene does not build on the device.
    pub fn gpu_skip_maps(&mut self, scene: &Scene) -> Result<GpuMaps> {
        self.gpu_skip_maps_with(scene, 0.0)
    }

    /// [`Self::gpu_skip_maps`] with nn-view's cone widened by `view_margin` radians, as a
    /// frame builds it (`set_view_cone_margin`).
    pub fn gpu_skip_maps_with(&mut self, scene: &Scene, view_margin: f64) -> Result<GpuMaps> {
        let mut builder = std::mem::take(&mut self.skip_builder);
        let built = builder.build(self, scene, view_margin);
        let out = match built {
            Ok(Some(b)) => (|| {
                let visible = builder.read_visibility(self)?;
                let (block, maps) = if scene.skip == SkipMode::Block {
                    (Some(read_bytes(self, &b.block_empty, "skip.blocks readback")?), Vec::new())
                } else {
                    let all = read_bytes(self, &b.dist, "skip.distance readback")?;
                    let n = b.cells.iter().map(|&x| x as usize).product::<usize>();
                    (None, all.chunks(n).map(<[u8]>::to_vec).collect())
                };
                Ok(GpuMaps { visible, block, maps, classified_on_gpu: b.classified_on_gpu, cone: b.cone })
            })(),
            Ok(None) => Err(Error::Device(format!("no GPU build: {}", builder.fallback.clone().unwrap_or_default()))),
            Err(e) => Err(e),
        };
        self.skip_builder = builder;
        out
    }
}

/// `OpenClBackend::gpu_skip_maps` on one backend for the process (its program builds once).
pub fn gpu_skip_maps(scene: &Scene) -> Result<GpuMaps> {
    gpu_skip_maps_with(scene, 0.0)
}

/// [`gpu_skip_maps`] with nn-view's cone widened by `view_margin` radians, as a backend builds it.
pub fn gpu_skip_maps_with(scene: &Scene, view_margin: f64) -> Result<GpuMaps> {
    static BACKEND: std::sync::Mutex<Option<OpenClBackend>> = std::sync::Mutex::new(None);
    let mut guard = BACKEND.lock().unwrap_or_else(|p| p.into_inner());
    if guard.is_none() {
        *guard = Some(OpenClBackend::new(None)?);
    }
    guard.as_mut().expect("made above").gpu_skip_maps_with(scene, view_margin)
}
