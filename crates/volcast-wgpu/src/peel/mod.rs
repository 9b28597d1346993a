//! Geometry on the wgpu compute path (docs/GEOMETRY.md, "wgpu"): the depth peel
//! (`wgsl/peel.wgsl`, a compute pass per frame, twin of opencl/peel.cl: per-pixel watertight
//! ray/triangle tests over the flattened hierarchies of `geometry::flat`) and the bind groups
//! of the ray casters through its layers (`wgsl/layers_tex.wgsl`, group 3).
//!
//! Opt-in (`WgpuBackend::raster_peel`): raster depth peeling of the surfaces
//! (`wgsl/peel_raster.wgsl`), a render pass per slice with an occlusion query for the early
//! stop; the compute peel then adds only the clip flips.
//!
//! Limits: single pass only (multi-pass and the fragment path refuse geometry), the peel's
//! (`flat::MAX_CLIPS` clips, 16 layers); the raster peel's coverage is the rasteriser's
//! (docs/GEOMETRY.md section 10 and "wgpu: status").

use super::bindings as bind;
use super::context::GpuContext;
use crate::context::Create;
use raster::Raster;
use volcast_core::error::{Error, Result};
use volcast_core::geometry::flat::FlatGeometry;
use volcast_core::geometry::{Geometry, GpuLayers};
use volcast_core::layout::PeelParams;
use volcast_core::scene::Scene;

mod raster;
pub use raster::raster_source;

/// Workgroup shape of `peel` (`@workgroup_size(8, 8, 1)` in wgsl/peel.wgsl).
pub const PEEL_WORKGROUP: [u32; 2] = [8, 8];

/// The peel's output for one image size and layer count (kept between frames).
/// The layers in 2-D array textures, one layer per slice (`GpuLayers`' slices): the peel and
/// the raster resolve write them as storage textures, the ray casters read them as sampled
/// ones. `opaque`: the raster resolve's opaque depth per pixel for peel's flips.
struct Outputs {
    width: u32,
    height: u32,
    n: u32,
    depth: LayerTexture,
    rgba: LayerTexture,
    clip: LayerTexture,
    /// Bound only through `write_group`; held here with the textures it belongs to.
    _opaque: wgpu::Buffer,
    /// The textures as the peel and the raster resolve write them (`peel.bgl.layers`), and as
    /// the ray casters read them (`peel.bgl.cast`): made with the textures, reused every frame.
    write_group: wgpu::BindGroup,
    cast_group: wgpu::BindGroup,
}

struct LayerTexture {
    texture: wgpu::Texture,
    view: wgpu::TextureView,
    /// Bytes of one texel (R32Float 4, Rgba32Float 16), for readback.
    texel: u32,
}

/// The layer textures' formats: depth and clip one f32, rgba four.
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Float;
const RGBA_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba32Float;

/// Layouts, the uniform and the output buffers of the geometry stages.
pub struct PeelResources {
    /// Group 0 of the peel: the frame parameters only.
    pub bgl_frame: wgpu::BindGroupLayout,
    /// Group 1 of the peel: the flattened geometry.
    pub bgl_inputs: wgpu::BindGroupLayout,
    /// Group 2 of the peel and the raster resolve: the layer textures as storage (written).
    pub bgl_layers: wgpu::BindGroupLayout,
    /// The ray casters' layers group: the same textures, sampled (read), and the parameters.
    pub bgl_cast: wgpu::BindGroupLayout,
    pub peel_layout: wgpu::PipelineLayout,
    /// The ray caster's layouts, non-filtering and filtering group 0.
    pub cast_layouts: [wgpu::PipelineLayout; 2],
    /// The multi-pass geometry stages' layouts (frame, skip, ray state, layers), non-filtering
    /// and filtering group 0.
    pub multi_layouts: [wgpu::PipelineLayout; 2],
    params: wgpu::Buffer,
    outputs: Option<Outputs>,
    raster: Option<Raster>,
    /// Whether the last frame peeled (else `last_layers` is None).
    pub fresh: bool,
    /// Transparent passes the last raster peel ran before one peeled nothing (occlusion
    /// query), None for a compute peel.
    pub last_raster_layers: Option<u32>,
    /// The flattened geometry last uploaded, by `FlatGeometry::fingerprint`: frames that move
    /// only the camera reuse it instead of rebuilding the hierarchies (milliseconds a frame).
    inputs: Option<UploadedGeometry>,
}

/// One scene's flattened geometry on the device.
struct UploadedGeometry {
    fingerprint: u64,
    any_opaque: bool,
    surface_root: u32,
    clip_count: u32,
    group: wgpu::BindGroup,
}

/// A pipeline layout of these bind groups (None: an empty slot), for the peel's and the
/// geometry ray casters' pipelines and the raster peel's.
pub(super) fn pipeline_layout(d: &wgpu::Device, label: &str, groups: &[Option<&wgpu::BindGroupLayout>]) -> wgpu::PipelineLayout {
    d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some(label),
        bind_group_layouts: groups,
        immediate_size: 0,
    })
}

impl PeelResources {
    /// `group0` and `group_skip`: the compute ray caster's own group 0 (non-filtering,
    /// filtering) and skip layouts, which the layers ray caster shares.
    pub fn new(
        ctx: &GpuContext,
        group0: &[wgpu::BindGroupLayout; 2],
        group_skip: &wgpu::BindGroupLayout,
        group_state: &wgpu::BindGroupLayout,
    ) -> PeelResources {
        use wgpu::TextureViewDimension::D2Array;
        let d = &ctx.device;
        let bgl = |label, entries: &[wgpu::BindGroupLayoutEntry]| {
            d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some(label), entries })
        };
        let bgl_frame = bgl("peel.bgl.frame", &[bind::compute(0, bind::uniform())]);
        let bgl_inputs = bgl("peel.bgl.inputs", &(0..5).map(|b| bind::compute(b, bind::storage(true))).collect::<Vec<_>>());
        let bgl_layers = bgl(
            "peel.bgl.layers",
            &[
                bind::compute(0, bind::storage_texture_write(DEPTH_FORMAT, D2Array)),
                bind::compute(1, bind::storage_texture_write(RGBA_FORMAT, D2Array)),
                bind::compute(2, bind::storage_texture_write(DEPTH_FORMAT, D2Array)),
                bind::compute(3, bind::uniform()),
                bind::compute(4, bind::storage(false)),
            ],
        );
        let bgl_cast = bgl(
            "peel.bgl.cast",
            &[
                bind::compute(0, bind::float_texture(D2Array, false)),
                bind::compute(1, bind::float_texture(D2Array, false)),
                bind::compute(2, bind::float_texture(D2Array, false)),
                bind::compute(3, bind::uniform()),
            ],
        );
        let peel_layout = pipeline_layout(d, "peel.layout", &[Some(&bgl_frame), Some(&bgl_inputs), Some(&bgl_layers)]);
        // Group 2 of the single-pass caster stays empty: the layers are group 3 in every marching
        // stage (layers_tex.wgsl), whose multi-pass layouts have the ray state in group 2.
        const CAST: [&str; 2] = ["raycast.layers.layout.nonfiltering", "raycast.layers.layout.filtering"];
        const MULTI: [&str; 2] = ["multipass.layers.layout.nonfiltering", "multipass.layers.layout.filtering"];
        let cast_layouts =
            [0, 1].map(|f| pipeline_layout(d, CAST[f], &[Some(&group0[f]), Some(group_skip), None, Some(&bgl_cast)]));
        let multi_layouts = [0, 1]
            .map(|f| pipeline_layout(d, MULTI[f], &[Some(&group0[f]), Some(group_skip), Some(group_state), Some(&bgl_cast)]));
        let params = d.make_buffer(&wgpu::BufferDescriptor {
            label: Some("peel.params"),
            size: std::mem::size_of::<PeelParams>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        PeelResources {
            bgl_frame,
            bgl_inputs,
            bgl_layers,
            bgl_cast,
            peel_layout,
            cast_layouts,
            multi_layouts,
            params,
            outputs: None,
            raster: None,
            inputs: None,
            fresh: false,
            last_raster_layers: None,
        }
    }

    /// The layer textures for `w x h` pixels and `n` layers, checked against the device.
    fn ensure_outputs(&mut self, ctx: &GpuContext, w: u32, h: u32, n: u32) -> Result<()> {
        if matches!(&self.outputs, Some(o) if o.width == w && o.height == h && o.n == n) {
            return Ok(());
        }
        self.outputs = None;
        let lim = &ctx.limits;
        if w > lim.max_texture_dimension_2d || h > lim.max_texture_dimension_2d || n + 1 > lim.max_texture_array_layers {
            return Err(Error::DeviceLimit(format!(
                "the layer textures for {w}x{h} pixels and {n} layers exceed {}: 2-D textures of at most {} texels a side and {} array layers",
                ctx.info.name, lim.max_texture_dimension_2d, lim.max_texture_array_layers
            )));
        }
        let texture = |label: &str, format: wgpu::TextureFormat, layers: u32, texel: u32| {
            let texture = ctx.device.make_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d { width: w, height: h, depth_or_array_layers: layers },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::STORAGE_BINDING
                    | wgpu::TextureUsages::TEXTURE_BINDING
                    | wgpu::TextureUsages::COPY_SRC,
                view_formats: &[],
            });
            // An explicit array view: a one-slice texture would otherwise default to D2.
            let view = texture.create_view(&wgpu::TextureViewDescriptor {
                label: Some(label),
                dimension: Some(wgpu::TextureViewDimension::D2Array),
                ..Default::default()
            });
            LayerTexture { texture, view, texel }
        };
        let plane = w as u64 * h as u64;
        let max = lim.max_storage_buffer_binding_size.min(lim.max_buffer_size);
        if 4 * plane > max {
            return Err(Error::DeviceLimit(format!(
                "peel.opaque for {w}x{h} pixels needs {} bytes; {} allows {max}",
                4 * plane,
                ctx.info.name
            )));
        }
        let (depth, rgba, clip) = (
            texture("peel.depth", DEPTH_FORMAT, n + 1, 4),
            texture("peel.rgba", RGBA_FORMAT, n + 1, 16),
            texture("peel.clip", DEPTH_FORMAT, n, 4),
        );
        let opaque = ctx.device.make_buffer(&wgpu::BufferDescriptor {
            label: Some("peel.opaque"),
            size: (4 * plane).max(16),
            usage: wgpu::BufferUsages::STORAGE,
            mapped_at_creation: false,
        });
        fn tex(binding: u32, t: &LayerTexture) -> wgpu::BindGroupEntry<'_> {
            wgpu::BindGroupEntry { binding, resource: wgpu::BindingResource::TextureView(&t.view) }
        }
        let write_group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("peel.bind.layers"),
            layout: &self.bgl_layers,
            entries: &[
                tex(0, &depth),
                tex(1, &rgba),
                tex(2, &clip),
                wgpu::BindGroupEntry { binding: 3, resource: self.params.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 4, resource: opaque.as_entire_binding() },
            ],
        });
        let cast_group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("peel.bind.cast"),
            layout: &self.bgl_cast,
            entries: &[
                tex(0, &depth),
                tex(1, &rgba),
                tex(2, &clip),
                wgpu::BindGroupEntry { binding: 3, resource: self.params.as_entire_binding() },
            ],
        });
        self.outputs = Some(Outputs { width: w, height: h, n, depth, rgba, clip, _opaque: opaque, write_group, cast_group });
        Ok(())
    }

    /// Flattens the scene's geometry and uploads it (`peel.bind.inputs`).
    fn upload_geometry(&self, ctx: &GpuContext, scene: &Scene, fingerprint: u64) -> Result<UploadedGeometry> {
        let flat = FlatGeometry::new(&Geometry::from_scene(scene))
            .map_err(|m| Error::Scene(format!("[[mesh]] / [[clip]] geometry on wgpu: {}", m.replace("OpenCL", "GPU"))))?;
        let d = &ctx.device;
        let lim = &ctx.limits;
        let max = lim.max_storage_buffer_binding_size.min(lim.max_buffer_size);
        let upload = |label: &str, bytes: &[u8]| -> Result<wgpu::Buffer> {
            if bytes.len() as u64 > max {
                return Err(Error::DeviceLimit(format!(
                    "{label}: {} bytes; {} allows {max} in one binding",
                    bytes.len(),
                    ctx.info.name
                )));
            }
            let b = d.make_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes.len() as u64,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            ctx.queue.write_buffer(&b, 0, bytes);
            Ok(b)
        };
        let inputs = [
            upload("peel.nodes", bytemuck::cast_slice(&flat.nodes))?,
            upload("peel.triangles", bytemuck::cast_slice(&flat.tris))?,
            upload("peel.colors", bytemuck::cast_slice(&flat.colors))?,
            upload("peel.clip_meta", bytemuck::cast_slice(&flat.clip_meta))?,
            upload("peel.clip_planes", bytemuck::cast_slice(&flat.clip_plane))?,
        ];
        let entries: Vec<wgpu::BindGroupEntry> = inputs
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry { binding: i as u32, resource: b.as_entire_binding() })
            .collect();
        let group = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("peel.bind.inputs"),
            layout: &self.bgl_inputs,
            entries: &entries,
        });
        Ok(UploadedGeometry {
            fingerprint,
            any_opaque: flat.any_opaque,
            surface_root: flat.surface_root,
            clip_count: flat.clip_count,
            group,
        })
    }

    /// Uploads the scene's geometry when it changed and records the peel into `enc`; returns
    /// the layers bind group the ray caster reads. `params`: the frame's `raycast.params`.
    /// (What one frame's peel needs, from three owners: the context, the scene and the frame.)
    #[allow(clippy::too_many_arguments)]
    pub fn encode(
        &mut self,
        ctx: &GpuContext,
        scene: &Scene,
        params: &wgpu::Buffer,
        pipeline: &wgpu::ComputePipeline,
        enc: &mut wgpu::CommandEncoder,
        timestamps: Option<wgpu::ComputePassTimestampWrites>,
        raster: bool,
    ) -> Result<wgpu::BindGroup> {
        let (w, h, n) = (scene.width, scene.height, scene.layers);
        self.ensure_outputs(ctx, w, h, n)?;
        self.last_raster_layers = None;
        if raster {
            self.raster_peel(ctx, scene, params)?;
        }
        let fingerprint = FlatGeometry::fingerprint(scene);
        if self.inputs.as_ref().is_none_or(|g| g.fingerprint != fingerprint) {
            self.inputs = None;
            self.inputs = Some(self.upload_geometry(ctx, scene, fingerprint)?);
        }
        let g = self.inputs.as_ref().expect("uploaded above");
        let pp = PeelParams {
            n_layers: n,
            any_opaque: u32::from(g.any_opaque),
            surface_root: g.surface_root,
            n_clips: g.clip_count,
            inf: f32::INFINITY,
            raster_wrote: if raster { 1.0 } else { 0.0 },
            _pad0: 0.0,
            _pad1: 0.0,
        };
        ctx.queue.write_buffer(&self.params, 0, bytemuck::bytes_of(&pp));
        let d = &ctx.device;
        let lim = &ctx.limits;
        let bind_frame = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("peel.bind.frame"),
            layout: &self.bgl_frame,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: params.as_entire_binding() }],
        });
        let out = self.outputs.as_ref().expect("ensure_outputs ran");
        let groups = [w.div_ceil(PEEL_WORKGROUP[0]), h.div_ceil(PEEL_WORKGROUP[1])];
        let maxg = lim.max_compute_workgroups_per_dimension;
        if groups[0] > maxg || groups[1] > maxg {
            return Err(Error::DeviceLimit(format!(
                "the peel of {w}x{h} needs {}x{} workgroups; the device allows {maxg}",
                groups[0], groups[1]
            )));
        }
        {
            let mut pass =
                enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("peel.pass"), timestamp_writes: timestamps });
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, &bind_frame, &[]);
            pass.set_bind_group(1, &g.group, &[]);
            pass.set_bind_group(2, &out.write_group, &[]);
            pass.dispatch_workgroups(groups[0], groups[1], 1);
        }
        self.fresh = true;
        Ok(out.cast_group.clone())
    }

    /// The last geometry frame's layers read back (None if the last frame had none).
    pub fn read(&self, ctx: &GpuContext) -> Result<Option<GpuLayers>> {
        let Some(out) = self.outputs.as_ref().filter(|_| self.fresh) else { return Ok(None) };
        let d = &ctx.device;
        let mut enc = d.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("peel.readback") });
        let (w, h) = (out.width, out.height);
        // Texture-to-buffer copies want rows padded to 256 bytes; `floats` strips the padding.
        let padded =
            |t: &LayerTexture| (w * t.texel).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let staging = |label, t: &LayerTexture, enc: &mut wgpu::CommandEncoder| {
            let layers = t.texture.depth_or_array_layers();
            let b = d.make_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: padded(t) as u64 * h as u64 * layers as u64,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            enc.copy_texture_to_buffer(
                t.texture.as_image_copy(),
                wgpu::TexelCopyBufferInfo {
                    buffer: &b,
                    layout: wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(padded(t)), rows_per_image: Some(h) },
                },
                wgpu::Extent3d { width: w, height: h, depth_or_array_layers: layers },
            );
            b
        };
        let depth = staging("peel.depth.read", &out.depth, &mut enc);
        let rgba = staging("peel.rgba.read", &out.rgba, &mut enc);
        let clip = staging("peel.clip.read", &out.clip, &mut enc);
        ctx.queue.submit([enc.finish()]);
        // Slice-major, rows top down, padding dropped: GpuLayers' layout.
        let floats = |b: &wgpu::Buffer, t: &LayerTexture| -> Result<Vec<f32>> {
            let bytes = ctx.read_buffer(b)?;
            let row = (w * t.texel) as usize;
            Ok(bytes
                .chunks_exact(padded(t) as usize)
                .flat_map(|r| bytemuck::cast_slice::<u8, f32>(&r[..row]).iter().copied())
                .collect())
        };
        let depth = floats(&depth, &out.depth)?;
        let rgba_f = floats(&rgba, &out.rgba)?;
        let clip = floats(&clip, &out.clip)?;
        Ok(Some(GpuLayers {
            width: out.width,
            height: out.height,
            n_layers: out.n,
            depth,
            rgba: rgba_f.chunks_exact(4).map(|c| [c[0], c[1], c[2], c[3]]).collect(),
            clip,
        }))
    }
}
