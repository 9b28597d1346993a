//! The wgpu compute backend: the main path. One dispatch per frame of `wgsl/raycast.wgsl`,
//! pipelines specialised by `FeatureKey` and cached, GPU time from timestamp queries.
//!
//! The context (device, queue) is shared process-wide; a backend keeps its pipelines, the
//! uploaded volume and TF, and its frame buffers, and re-creates only what a new scene changes.
//!
//! Scenes with meshes or clips run the peel (`peel.rs`, `wgsl/peel.wgsl`) first; the same
//! `raycast.wgsl` or multi-pass stages then march through its layers, composed with
//! `wgsl/layers_tex.wgsl` as the layer source (`shaders.rs`; docs/GEOMETRY.md, "wgpu").

mod bindings;
pub mod context;
pub mod fragment;
mod frame;
pub mod gradient;
pub mod iso;
pub mod limit;
pub mod multipass;
pub mod peel;
pub mod preint;
pub mod shaders;
pub mod skip_build;
pub mod skip_res;
pub mod upload;

use crate::context::Create;
use bindings as bind;
use context::GpuContext;
use shaders::PipelineCache;
use skip_res::SkipResources;
use std::sync::Arc;
use upload::{TfTexture, VolumeTexture};
use volcast_core::backend::{Backend, Frame, SkipBuiltOn};
use volcast_core::error::{Error, Result};
use volcast_core::layout::{FeatureKey, OctantLookup, RaycastParams, ShadeParams, WgCounters};
use volcast_core::scene::{Filter, Gradient, Mode, Passes, Scene, SkipMode};

/// What `render_with` reads back.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Readback {
    /// Image, counters and timestamps.
    Full,
    /// Counters and timestamps only (benchmarks: no 16 MiB image copy per frame).
    CountersOnly,
}

/// Most compute passes (batches of multi-pass passes) a frame's timestamps can cover; a frame
/// with more passes makes its batches longer.
const MAX_BATCHES: u32 = 1024;

/// What `prepare` settled for a frame.
struct Prepared {
    key: FeatureKey,
    filterable: bool,
    multi: bool,
    passes: u32,
}

/// Buffers that depend only on the image size.
struct FrameBuffers {
    width: u32,
    height: u32,
    out: wgpu::Buffer,
    out_read: wgpu::Buffer,
    counters: wgpu::Buffer,
    counters_read: wgpu::Buffer,
}

struct Timer {
    queries: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    read: wgpu::Buffer,
}

pub struct WgpuBackend {
    ctx: Arc<GpuContext>,
    /// Group 0 layouts (non-filtering, filtering sampler) and the skip / state / args groups.
    group0: [wgpu::BindGroupLayout; 2],
    group_skip: wgpu::BindGroupLayout,
    group_state: wgpu::BindGroupLayout,
    group_args: wgpu::BindGroupLayout,
    /// Pipeline layouts by (filterable, number of groups).
    pipeline_layouts: std::collections::HashMap<(bool, usize), wgpu::PipelineLayout>,
    skip: SkipResources,
    mp: Option<multipass::MultiPassBuffers>,
    pipelines: PipelineCache,
    params: wgpu::Buffer,
    /// The frame's `ShadeParams` (group 0 binding 6; read only by lit and iso pipelines).
    shade: wgpu::Buffer,
    /// Group 0 binding 7: the precomputed gradient texture (a 1x1x1 dummy for frames that do
    /// not ask for it).
    gradient: gradient::GradientResources,
    /// Group 0 binding 10: the pre-integration table (a 2x2 placeholder for frames that do
    /// not integrate segments).
    preint: preint::PreintResources,
    /// Iso frames: hit records, the shading list and the deferred shading pass.
    iso: iso::IsoResources,
    linear_sampler: wgpu::Sampler,
    nearest_sampler: wgpu::Sampler,
    volume: Option<VolumeTexture>,
    tf: Option<TfTexture>,
    frame: Option<FrameBuffers>,
    timer: Option<Timer>,
    /// The key the last frame actually ran with (hardware filter can fall back to exact).
    pub last_key: Option<FeatureKey>,
    /// The frame's nn-octant octant while `last_key.octant` is `Bound` (bound in slot 0).
    frame_octant: Option<u32>,
    /// The raster pipeline's layouts, pipelines and buffers, made on its first frame.
    frag: Option<fragment::FragmentResources>,
    /// The geometry stages' layouts and the peel's output.
    peel: peel::PeelResources,
    /// Peel the surfaces by raster depth peeling (wgsl/peel_raster.wgsl) instead of the
    /// compute peel's ray tests, whatever the scene's `[render] peel` says (off by default:
    /// its coverage follows the rasteriser, not the watertight test; docs/GEOMETRY.md "wgpu").
    pub raster_peel: bool,
    /// Whether the fragment path counts (its counters are atomics per fragment; off: every
    /// count reads 0, to time the path without them).
    pub fragment_counters: bool,
}

impl WgpuBackend {
    /// A backend on the shared process-wide context.
    pub fn new() -> Result<WgpuBackend> {
        Self::with_context(GpuContext::shared()?)
    }

    pub fn with_context(ctx: Arc<GpuContext>) -> Result<WgpuBackend> {
        let device = &ctx.device;
        // The multi-pass cull binds the most storage buffers: group 0's four (image, counters,
        // iso hits, iso list), the state group's seven and the candidate lists' arguments.
        let need = 4 + 7 + 1;
        if ctx.limits.max_storage_buffers_per_shader_stage < need {
            return Err(Error::DeviceLimit(format!(
                "{} allows {} storage buffers per shader stage; the ray caster binds {need}",
                ctx.info.name, ctx.limits.max_storage_buffers_per_shader_stage
            )));
        }
        let group0 = [false, true].map(|filterable| bind_group_layout(device, filterable, wgpu::ShaderStages::COMPUTE));
        let group_skip = skip_group_layout(device, wgpu::ShaderStages::COMPUTE);
        let group_state = multipass::state_group_layout(device);
        let group_args = multipass::args_group_layout(device);
        let mut pipeline_layouts = std::collections::HashMap::new();
        for filterable in [false, true] {
            for groups in 2..=4usize {
                let all = [&group0[filterable as usize], &group_skip, &group_state, &group_args];
                let bgls: Vec<Option<&wgpu::BindGroupLayout>> = all[..groups].iter().map(|b| Some(*b)).collect();
                let label = format!("raycast.layout.{}.{groups}", if filterable { "filtering" } else { "nonfiltering" });
                let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                    label: Some(&label),
                    bind_group_layouts: &bgls,
                    immediate_size: 0,
                });
                pipeline_layouts.insert((filterable, groups), pl);
            }
        }
        let skip = SkipResources::new(&ctx)?;
        let peel = peel::PeelResources::new(&ctx, &group0, &group_skip, &group_state);
        let params = device.make_buffer(&wgpu::BufferDescriptor {
            label: Some("raycast.params"),
            size: std::mem::size_of::<RaycastParams>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let shade = device.make_buffer(&wgpu::BufferDescriptor {
            label: Some("raycast.shade"),
            size: std::mem::size_of::<ShadeParams>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let gradient = gradient::GradientResources::new(&ctx);
        let preint = preint::PreintResources::new(&ctx);
        let iso = iso::IsoResources::new(&ctx, &group0);
        let sampler = |filter, label| {
            device.create_sampler(&wgpu::SamplerDescriptor {
                label: Some(label),
                address_mode_u: wgpu::AddressMode::ClampToEdge,
                address_mode_v: wgpu::AddressMode::ClampToEdge,
                address_mode_w: wgpu::AddressMode::ClampToEdge,
                mag_filter: filter,
                min_filter: filter,
                ..Default::default()
            })
        };
        let timer = ctx.timestamps.then(|| Timer {
            queries: device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("raycast.timestamps"),
                ty: wgpu::QueryType::Timestamp,
                count: 2 * MAX_BATCHES,
            }),
            resolve: device.make_buffer(&wgpu::BufferDescriptor {
                label: Some("raycast.timestamps.resolve"),
                size: 16 * MAX_BATCHES as u64,
                usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            }),
            read: device.make_buffer(&wgpu::BufferDescriptor {
                label: Some("raycast.timestamps.read"),
                size: 16 * MAX_BATCHES as u64,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
        });
        Ok(WgpuBackend {
            linear_sampler: sampler(wgpu::FilterMode::Linear, "raycast.sampler.linear"),
            nearest_sampler: sampler(wgpu::FilterMode::Nearest, "raycast.sampler.nearest"),
            ctx,
            group0,
            group_skip,
            group_state,
            group_args,
            pipeline_layouts,
            skip,
            mp: None,
            pipelines: PipelineCache::default(),
            params,
            shade,
            gradient,
            preint,
            iso,
            volume: None,
            tf: None,
            frame: None,
            timer,
            last_key: None,
            frame_octant: None,
            frag: None,
            peel,
            raster_peel: false,
            fragment_counters: true,
        })
    }

    pub fn context(&self) -> &Arc<GpuContext> {
        &self.ctx
    }

    /// Number of pipelines built so far (each feature key compiles once).
    pub fn pipeline_count(&self) -> usize {
        self.pipelines.len()
    }

    /// Build time of the skip structures in the last frame, if they were rebuilt for it.
    pub fn skip_build_ms(&self) -> Option<f64> {
        self.skip.last_build_ms
    }

    /// nn-view: build GPU maps for the view's cone widened by `radians` of half-angle (default
    /// `skip::VIEW_CONE_MARGIN`); a map is kept while the view's cone stays inside its cone.
    /// 0 rebuilds on every view change. Takes effect at the next rebuild.
    pub fn set_view_cone_margin(&mut self, radians: f64) {
        self.skip.view_margin = radians.max(0.0);
    }

    fn ensure_volume(&mut self, scene: &Scene) -> Result<()> {
        // The same volume with an upload window that serves the window in force is kept.
        let fresh = !matches!(&self.volume, Some(v) if v.serves(&scene.volume, scene.window));
        if fresh {
            self.volume = None;
            self.volume = Some(upload::upload_volume_for(&self.ctx, &scene.volume, scene.window)?);
        }
        if !matches!(&self.tf, Some(t) if t.source == scene.transfer) {
            let rewritten = self.tf.as_mut().is_some_and(|t| upload::rewrite_transfer(&self.ctx, t, &scene.transfer));
            if !rewritten {
                self.tf = Some(upload::upload_transfer(&self.ctx, &scene.transfer)?);
            }
        }
        Ok(())
    }

    fn ensure_frame(&mut self, w: u32, h: u32) -> Result<()> {
        if matches!(&self.frame, Some(f) if f.width == w && f.height == h) {
            return Ok(());
        }
        let out_size = w as u64 * h as u64 * 16;
        let lim = &self.ctx.limits;
        let max = lim.max_storage_buffer_binding_size.min(lim.max_buffer_size);
        if out_size > max {
            return Err(Error::DeviceLimit(format!(
                "image {w}x{h} needs a {out_size}-byte output buffer; {} allows {max}",
                self.ctx.info.name
            )));
        }
        // One counter slot per 64 pixels: the default tile's and the multi-pass setup's need;
        // `ensure_counter_slots` grows it for smaller tiles.
        let counter_size = (w as u64 * h as u64).div_ceil(64).max(1) * std::mem::size_of::<WgCounters>() as u64;
        let d = &self.ctx.device;
        let buf = |label, size, usage| {
            d.make_buffer(&wgpu::BufferDescriptor { label: Some(label), size, usage, mapped_at_creation: false })
        };
        use wgpu::BufferUsages as U;
        self.frame = Some(FrameBuffers {
            width: w,
            height: h,
            out: buf("raycast.out", out_size, U::STORAGE | U::COPY_SRC),
            out_read: buf("raycast.out.read", out_size, U::MAP_READ | U::COPY_DST),
            counters: buf("raycast.counters", counter_size, U::STORAGE | U::COPY_SRC | U::COPY_DST),
            counters_read: buf("raycast.counters.read", counter_size, U::MAP_READ | U::COPY_DST),
        });
        Ok(())
    }

    /// Uploads what the scene changed (volume, TF, skip structures, frame buffers) and writes
    /// the frame's parameters; shared by the compute and the fragment paths. `naive`: launch
    /// every ray in each multi-pass stage instead of the compacted lists (compute only).
    fn prepare(&mut self, scene: &Scene, naive: bool) -> Result<Prepared> {
        scene.validate()?;
        self.iso.ensure(&self.ctx, scene.width * scene.height, scene.mode == Mode::Iso)?;
        self.ensure_volume(scene)?;
        self.ensure_frame(scene.width, scene.height)?;
        self.skip.ensure(&self.ctx, scene)?;
        let vol = self.volume.as_ref().expect("volume uploaded above");
        let tf = self.tf.as_ref().expect("tf uploaded above");
        let mut key = FeatureKey::of(scene);
        if !vol.filterable {
            // The texture unit cannot filter this format here: blend in the shader instead.
            key.filter = Filter::Exact;
        }
        if key.octant == OctantLookup::Atlas && !self.skip.atlas {
            // 8 x cells exceeds the 3-D texture depth here: the maps stay apart.
            key.octant = OctantLookup::Switch;
        }
        self.last_key = Some(key);
        self.frame_octant = if key.octant == OctantLookup::Bound { scene.frame_octant() } else { None };
        let params = RaycastParams::new(scene, vol.texel_affine, tf.size);
        self.ctx.queue.write_buffer(&self.params, 0, bytemuck::bytes_of(&params));
        self.ctx.queue.write_buffer(&self.shade, 0, bytemuck::bytes_of(&ShadeParams::new(scene)));
        if key.lights > 0 && key.gradient == Gradient::Precomputed {
            self.gradient.ensure(&self.ctx, vol, scene.window, [params.norm_scale, params.norm_offset, params.tf_size, 0.0])?;
        }
        if key.preint {
            // dt / dref is the step itself (in voxels of the finest axis).
            self.preint.ensure(&self.ctx, &scene.transfer, tf, scene.step)?;
        }
        let multi = scene.passes == Passes::Multi;
        let passes = if multi { multipass::pass_count(scene) } else { 0 };
        let skip_params = self.skip.params(scene, passes, multi && naive);
        self.ctx.queue.write_buffer(&self.skip.params, 0, bytemuck::bytes_of(&skip_params));
        Ok(Prepared { key, filterable: vol.filterable, multi, passes })
    }

    /// The frame (group 0) and skip (group 1) bind groups for layouts `g0` and `gskip` (the
    /// compute and the fragment pipelines each have their own, differing in visibility).
    fn frame_bind_groups(
        &self,
        g0: &wgpu::BindGroupLayout,
        gskip: &wgpu::BindGroupLayout,
        filterable: bool,
    ) -> (wgpu::BindGroup, wgpu::BindGroup) {
        let device = &self.ctx.device;
        let vol = self.volume.as_ref().expect("prepare uploaded the volume");
        let tf = self.tf.as_ref().expect("prepare uploaded the TF");
        let frame = self.frame.as_ref().expect("prepare made the frame buffers");
        let sampler = if filterable { &self.linear_sampler } else { &self.nearest_sampler };
        let precomputed = self.last_key.is_some_and(|k| k.lights > 0 && k.gradient == Gradient::Precomputed);
        let bind0 = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("raycast.bind.frame"),
            layout: g0,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: self.params.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::TextureView(&vol.view) },
                wgpu::BindGroupEntry { binding: 2, resource: wgpu::BindingResource::Sampler(sampler) },
                wgpu::BindGroupEntry { binding: 3, resource: wgpu::BindingResource::TextureView(&tf.view) },
                wgpu::BindGroupEntry { binding: 4, resource: frame.out.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 5, resource: frame.counters.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 6, resource: self.shade.as_entire_binding() },
                wgpu::BindGroupEntry {
                    binding: 7,
                    resource: wgpu::BindingResource::TextureView(self.gradient.view(precomputed)),
                },
                wgpu::BindGroupEntry { binding: 8, resource: self.iso.hits.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 9, resource: self.iso.list.as_entire_binding() },
                wgpu::BindGroupEntry {
                    binding: 10,
                    resource: wgpu::BindingResource::TextureView(self.preint.view(self.last_key.is_some_and(|k| k.preint))),
                },
            ],
        });
        // nn-octant with the frame's map bound (OctantLookup::Bound): binding 2 (slot 0) holds
        // the map of the frame's octant, as the thesis binds one map per view.
        let bound = self.last_key.filter(|k| k.octant == OctantLookup::Bound).and(self.frame_octant);
        let slot_of = |b: usize| match bound {
            Some(o) if b == 2 => 2 + o as usize,
            _ => b,
        };
        let skip_entries: Vec<wgpu::BindGroupEntry> =
            std::iter::once(wgpu::BindGroupEntry { binding: 0, resource: self.skip.params.as_entire_binding() })
                .chain((1..10).map(|b| wgpu::BindGroupEntry {
                    binding: b,
                    resource: wgpu::BindingResource::TextureView(self.skip.view(slot_of(b as usize))),
                }))
                .collect();
        let bind1 = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("raycast.bind.skip"),
            layout: gskip,
            entries: &skip_entries,
        });
        (bind0, bind1)
    }

    /// Grows the per-workgroup counter buffers to hold `slots` entries.
    fn ensure_counter_slots(&mut self, slots: u64) -> Result<()> {
        let need = slots.max(1) * std::mem::size_of::<WgCounters>() as u64;
        let max = self.ctx.limits.max_storage_buffer_binding_size.min(self.ctx.limits.max_buffer_size);
        let frame = self.frame.as_mut().expect("ensure_frame ran");
        if need <= frame.counters.size() {
            return Ok(());
        }
        if need > max {
            return Err(Error::DeviceLimit(format!("{slots} workgroup counters need {need} bytes; the device allows {max}")));
        }
        let d = &self.ctx.device;
        use wgpu::BufferUsages as U;
        frame.counters = d.make_buffer(&wgpu::BufferDescriptor {
            label: Some("raycast.counters"),
            size: need,
            usage: U::STORAGE | U::COPY_SRC | U::COPY_DST,
            mapped_at_creation: false,
        });
        frame.counters_read = d.make_buffer(&wgpu::BufferDescriptor {
            label: Some("raycast.counters.read"),
            size: need,
            usage: U::MAP_READ | U::COPY_DST,
            mapped_at_creation: false,
        });
        Ok(())
    }

    /// Renders one frame; `readback` says whether the image comes back.
    pub fn render_with(&mut self, scene: &Scene, readback: Readback) -> Result<Frame> {
        let before = context::resources_created();
        let mut f = self.render_frame(scene, readback)?;
        f.resources_created = Some(context::resources_created() - before);
        Ok(f)
    }
}

/// Workgroups of the single-pass dispatch for `tile`, with the device's limits checked: the
/// tile's shape against the workgroup limits, the count against the per-dimension limit.
pub(crate) fn dispatch_groups(ctx: &GpuContext, w: u32, h: u32, tile: volcast_core::scene::Tile) -> Result<[u32; 2]> {
    let lim = &ctx.limits;
    let [tx, ty] = tile.size;
    if tx > lim.max_compute_workgroup_size_x
        || ty > lim.max_compute_workgroup_size_y
        || tx * ty > lim.max_compute_invocations_per_workgroup
    {
        return Err(Error::DeviceLimit(format!(
            "tile {}: {} allows workgroups of at most {}x{} and {} invocations",
            tile.label(),
            ctx.info.name,
            lim.max_compute_workgroup_size_x,
            lim.max_compute_workgroup_size_y,
            lim.max_compute_invocations_per_workgroup
        )));
    }
    let max = lim.max_compute_workgroups_per_dimension;
    let groups = if tile.order == volcast_core::scene::PixelOrder::Linear {
        // Fold the 1-D strip count into x and y, as the shader unfolds it.
        let g = (w as u64 * h as u64).div_ceil(tx as u64 * ty as u64);
        let x = g.min(max as u64);
        [x as u32, g.div_ceil(x.max(1)) as u32]
    } else {
        [w.div_ceil(tx), h.div_ceil(ty)]
    };
    if groups[0] > max || groups[1] > max {
        return Err(Error::DeviceLimit(format!(
            "image {w}x{h} with tile {} needs {}x{} workgroups; the device allows {max} per dimension",
            tile.label(),
            groups[0],
            groups[1]
        )));
    }
    Ok(groups)
}

impl Backend for WgpuBackend {
    fn name(&self) -> &'static str {
        "wgpu"
    }
    fn device_name(&self) -> String {
        self.ctx.adapter_name()
    }
    fn render(&mut self, scene: &Scene) -> Result<Frame> {
        self.render_with(scene, Readback::Full)
    }
    fn last_layers(&self) -> Result<Option<volcast_core::geometry::GpuLayers>> {
        WgpuBackend::last_layers(self)
    }
    fn skip_built_on(&self) -> Option<SkipBuiltOn> {
        self.skip.built_on.clone()
    }
    fn skip_gpu_build_bytes(&self, dims: [u32; 3], mode: SkipMode, wide: bool) -> Option<Vec<(String, u64)>> {
        Some(skip_build::memory(dims, mode, wide))
    }
    fn last_feature_key(&self) -> Option<FeatureKey> {
        self.last_key
    }
}

impl WgpuBackend {
    /// The layers the last frame's peel found (`GpuLayers`: depths from the GPU rays'
    /// origins), read back from the device; None when the last frame had no geometry.
    pub fn last_layers(&self) -> Result<Option<volcast_core::geometry::GpuLayers>> {
        self.peel.read(&self.ctx)
    }

    /// The last pre-integrated frame's table (entry i + PREINT_SIDE * j: front s = i / (P - 1),
    /// back j / (P - 1)), read back; None before any pre-integrated frame.
    pub fn preint_table(&self) -> Option<Vec<[f32; 4]>> {
        self.preint.read(&self.ctx)
    }

    /// Transparent layers the last frame's raster peel peeled before a pass found nothing
    /// (None: the last frame used the compute peel or had no geometry).
    pub fn last_raster_layers(&self) -> Option<u32> {
        self.peel.last_raster_layers.filter(|_| self.peel.fresh)
    }
}

/// Group 0 (frame) layout. `stages`: COMPUTE for the compute path, FRAGMENT for the raster path
/// (whose vertex stage also reads the parameters, binding 0).
fn bind_group_layout(device: &wgpu::Device, filterable: bool, stages: wgpu::ShaderStages) -> wgpu::BindGroupLayout {
    use wgpu::{ShaderStages as S, TextureViewDimension as Dim};
    let entry = |binding, ty| {
        let visibility = if binding == 0 && stages.contains(S::FRAGMENT) { stages | S::VERTEX } else { stages };
        bind::visible(binding, visibility, ty)
    };
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(match (filterable, stages.contains(S::FRAGMENT)) {
            (false, false) => "raycast.bgl.nonfiltering",
            (true, false) => "raycast.bgl.filtering",
            (false, true) => "fragment.bgl.nonfiltering",
            (true, true) => "fragment.bgl.filtering",
        }),
        entries: &[
            entry(0, bind::uniform()),
            entry(1, bind::float_texture(Dim::D3, filterable)),
            entry(2, bind::sampler(filterable)),
            entry(3, bind::float_texture(Dim::D1, false)),
            entry(4, bind::storage(false)),
            entry(5, bind::storage(false)),
            // ShadeParams (wgsl/shade.wgsl), the precomputed gradient texture (filtered like the
            // volume), and iso mode's hit records and shading list (wgsl/iso.wgsl).
            entry(6, bind::uniform()),
            entry(7, bind::float_texture(Dim::D3, filterable)),
            entry(8, bind::storage(false)),
            entry(9, bind::storage(false)),
            // The pre-integration table (wgsl/preint.wgsl), read by textureLoad.
            entry(10, bind::float_texture(Dim::D2, false)),
        ],
    })
}

fn skip_group_layout(device: &wgpu::Device, stages: wgpu::ShaderStages) -> wgpu::BindGroupLayout {
    let mut entries = vec![bind::visible(0, stages, bind::uniform())];
    entries.extend((1..10).map(|b| bind::visible(b, stages, bind::uint_texture(wgpu::TextureViewDimension::D3))));
    let label = if stages.contains(wgpu::ShaderStages::FRAGMENT) { "fragment.skip.bgl" } else { "skip.bgl" };
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some(label), entries: &entries })
}
