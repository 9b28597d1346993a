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

use super::context::GpuContext;
use crate::error::{Error, Result};
use crate::geometry::flat::FlatGeometry;
use crate::layout::PeelParams;
use crate::geometry::{Geometry, GpuLayers};
use crate::scene::Scene;
use bytemuck::{Pod, Zeroable};


/// One raster peel pass's uniform. Twin: `struct RasterPass` in wgsl/peel_raster.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, PartialEq, Eq)]
pub struct RasterPass {
    /// 0: the nearest t; 1: the lowest triangle index at that t.
    pub stage: u32,
    /// The slice written (`n_layers`: the opaque one).
    pub slice: u32,
    pub n_layers: u32,
    pub pad: u32,
}

/// The raster peel's layouts and pipelines (made on its first frame).
struct Raster {
    bgl_frame: wgpu::BindGroupLayout,
    bgl_raster: wgpu::BindGroupLayout,
    pipeline: wgpu::RenderPipeline,
    resolve: wgpu::ComputePipeline,
    pass: wgpu::Buffer,
    query: wgpu::QuerySet,
    query_resolve: wgpu::Buffer,
    query_read: wgpu::Buffer,
}

/// The full source of the raster peel (wgsl/peel_raster.wgsl and its imports).
pub fn raster_source() -> String {
    super::shaders::compose("peel_raster", false).source
}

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

fn storage_texture_entry(binding: u32, format: wgpu::TextureFormat) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::StorageTexture {
            access: wgpu::StorageTextureAccess::WriteOnly,
            format,
            view_dimension: wgpu::TextureViewDimension::D2Array,
        },
        count: None,
    }
}

fn sampled_texture_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Texture {
            sample_type: wgpu::TextureSampleType::Float { filterable: false },
            view_dimension: wgpu::TextureViewDimension::D2Array,
            multisampled: false,
        },
        count: None,
    }
}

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

fn storage_entry(binding: u32, read_only: bool) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

fn uniform_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer { ty: wgpu::BufferBindingType::Uniform, has_dynamic_offset: false, min_binding_size: None },
        count: None,
    }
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
        let d = &ctx.device;
        let bgl = |label, entries: &[wgpu::BindGroupLayoutEntry]| {
            d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some(label), entries })
        };
        let bgl_frame = bgl("peel.bgl.frame", &[uniform_entry(0)]);
        let bgl_inputs = bgl("peel.bgl.inputs", &(0..5).map(|b| storage_entry(b, true)).collect::<Vec<_>>());
        let bgl_layers = bgl(
            "peel.bgl.layers",
            &[
                storage_texture_entry(0, DEPTH_FORMAT),
                storage_texture_entry(1, RGBA_FORMAT),
                storage_texture_entry(2, DEPTH_FORMAT),
                uniform_entry(3),
                storage_entry(4, false),
            ],
        );
        let bgl_cast = bgl("peel.bgl.cast", &[sampled_texture_entry(0), sampled_texture_entry(1), sampled_texture_entry(2), uniform_entry(3)]);
        let layout = |label, groups: &[&wgpu::BindGroupLayout]| {
            let groups: Vec<Option<&wgpu::BindGroupLayout>> = groups.iter().map(|g| Some(*g)).collect();
            d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor { label: Some(label), bind_group_layouts: &groups, immediate_size: 0 })
        };
        let peel_layout = layout("peel.layout", &[&bgl_frame, &bgl_inputs, &bgl_layers]);
        // Group 2 stays empty: the layers are group 3 in every marching stage (layers_tex.wgsl).
        let cast_layout = |label, g0: &wgpu::BindGroupLayout| {
            let groups = [Some(g0), Some(group_skip), None, Some(&bgl_cast)];
            d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor { label: Some(label), bind_group_layouts: &groups, immediate_size: 0 })
        };
        let cast_layouts = [
            cast_layout("raycast.layers.layout.nonfiltering", &group0[0]),
            cast_layout("raycast.layers.layout.filtering", &group0[1]),
        ];
        let multi_layouts = [
            layout("multipass.layers.layout.nonfiltering", &[&group0[0], group_skip, group_state, &bgl_cast]),
            layout("multipass.layers.layout.filtering", &[&group0[1], group_skip, group_state, &bgl_cast]),
        ];
        let params = d.create_buffer(&wgpu::BufferDescriptor {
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
            let texture = ctx.device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d { width: w, height: h, depth_or_array_layers: layers },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::STORAGE_BINDING | wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_SRC,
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
        let max = (lim.max_storage_buffer_binding_size as u64).min(lim.max_buffer_size);
        if 4 * plane > max {
            return Err(Error::DeviceLimit(format!("peel.opaque for {w}x{h} pixels needs {} bytes; {} allows {max}", 4 * plane, ctx.info.name)));
        }
        let (depth, rgba, clip) = (
            texture("peel.depth", DEPTH_FORMAT, n + 1, 4),
            texture("peel.rgba", RGBA_FORMAT, n + 1, 16),
            texture("peel.clip", DEPTH_FORMAT, n, 4),
        );
        let opaque = ctx.device.create_buffer(&wgpu::BufferDescriptor {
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
        let max = (lim.max_storage_buffer_binding_size as u64).min(lim.max_buffer_size);
        let upload = |label: &str, bytes: &[u8]| -> Result<wgpu::Buffer> {
            if bytes.len() as u64 > max {
                return Err(Error::DeviceLimit(format!("{label}: {} bytes; {} allows {max} in one binding", bytes.len(), ctx.info.name)));
            }
            let b = d.create_buffer(&wgpu::BufferDescriptor {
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
        let entries: Vec<wgpu::BindGroupEntry> =
            inputs.iter().enumerate().map(|(i, b)| wgpu::BindGroupEntry { binding: i as u32, resource: b.as_entire_binding() }).collect();
        let group = d.create_bind_group(&wgpu::BindGroupDescriptor { label: Some("peel.bind.inputs"), layout: &self.bgl_inputs, entries: &entries });
        Ok(UploadedGeometry { fingerprint, any_opaque: flat.any_opaque, surface_root: flat.surface_root, clip_count: flat.clip_count, group })
    }

    /// Uploads the scene's geometry when it changed and records the peel into `enc`; returns
    /// the layers bind group the ray caster reads. `params`: the frame's `raycast.params`.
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
            inf: [f32::INFINITY, if raster { 1.0 } else { 0.0 }, 0.0, 0.0],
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
            return Err(Error::DeviceLimit(format!("the peel of {w}x{h} needs {}x{} workgroups; the device allows {maxg}", groups[0], groups[1])));
        }
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("peel.pass"), timestamp_writes: timestamps });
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
        let padded = |t: &LayerTexture| (w * t.texel).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let staging = |label, t: &LayerTexture, enc: &mut wgpu::CommandEncoder| {
            let layers = t.texture.depth_or_array_layers();
            let b = d.create_buffer(&wgpu::BufferDescriptor {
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
            Ok(bytes.chunks_exact(padded(t) as usize).flat_map(|r| bytemuck::cast_slice::<u8, f32>(&r[..row]).iter().copied()).collect())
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

impl PeelResources {
    fn make_raster(&self, ctx: &GpuContext) -> Raster {
        use wgpu::ShaderStages as S;
        let d = &ctx.device;
        let entry = |binding, visibility, ty| wgpu::BindGroupLayoutEntry { binding, visibility, ty, count: None };
        let storage = |read_only| wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        };
        let uniform = wgpu::BindingType::Buffer { ty: wgpu::BufferBindingType::Uniform, has_dynamic_offset: false, min_binding_size: None };
        let bgl_frame = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("peel.raster.bgl.frame"),
            entries: &[entry(0, S::VERTEX | S::FRAGMENT | S::COMPUTE, uniform)],
        });
        // Writable storage is not allowed in the vertex stage: only the corners are read there.
        let bgl_raster = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("peel.raster.bgl"),
            entries: &[
                entry(0, S::VERTEX | S::FRAGMENT, storage(true)),
                entry(1, S::FRAGMENT | S::COMPUTE, storage(false)),
                entry(2, S::FRAGMENT | S::COMPUTE, uniform),
                entry(3, S::COMPUTE, storage(true)),
            ],
        });
        let module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("wgsl/peel_raster.wgsl"),
            source: wgpu::ShaderSource::Wgsl(raster_source().into()),
        });
        let layout = |label, groups: &[&wgpu::BindGroupLayout]| {
            let groups: Vec<Option<&wgpu::BindGroupLayout>> = groups.iter().map(|g| Some(*g)).collect();
            d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor { label: Some(label), bind_group_layouts: &groups, immediate_size: 0 })
        };
        let raster_layout = layout("peel.raster.layout", &[&bgl_frame, &bgl_raster]);
        let resolve_layout = layout("peel.resolve.layout", &[&bgl_frame, &bgl_raster, &self.bgl_layers]);
        let pipeline = d.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("peel.raster"),
            layout: Some(&raster_layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_peel"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState { cull_mode: None, ..Default::default() },
            // A depth attachment only (no colour): every fragment passes (Always, no writes), so
            // the occlusion query counts the fragments the shader did not discard.
            depth_stencil: Some(wgpu::DepthStencilState {
                format: wgpu::TextureFormat::Depth32Float,
                depth_write_enabled: Some(false),
                depth_compare: Some(wgpu::CompareFunction::Always),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs_peel"),
                compilation_options: Default::default(),
                targets: &[],
            }),
            multiview_mask: None,
            cache: None,
        });
        let resolve = d.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("peel.resolve"),
            layout: Some(&resolve_layout),
            module: &module,
            entry_point: Some("resolve"),
            compilation_options: Default::default(),
            cache: None,
        });
        let buf = |label, size, usage| d.create_buffer(&wgpu::BufferDescriptor { label: Some(label), size, usage, mapped_at_creation: false });
        use wgpu::BufferUsages as U;
        Raster {
            bgl_frame,
            bgl_raster,
            pipeline,
            resolve,
            pass: buf("peel.raster.pass", std::mem::size_of::<RasterPass>() as u64, U::UNIFORM | U::COPY_DST),
            query: d.create_query_set(&wgpu::QuerySetDescriptor { label: Some("peel.raster.occlusion"), ty: wgpu::QueryType::Occlusion, count: 1 }),
            query_resolve: buf("peel.raster.occlusion.resolve", 8, U::QUERY_RESOLVE | U::COPY_SRC),
            query_read: buf("peel.raster.occlusion.read", 8, U::MAP_READ | U::COPY_DST),
        }
    }

    /// Raster depth peeling of the surfaces into the output's depth and rgba slices: the
    /// opaque slice first (pass 0, pass 1), then each layer (pass 0, whose occlusion query
    /// says whether it peeled anything, then pass 1), then the resolve. Submits its own work.
    fn raster_peel(&mut self, ctx: &GpuContext, scene: &Scene, params: &wgpu::Buffer) -> Result<()> {
        if self.raster.is_none() {
            self.raster = Some(self.make_raster(ctx));
        }
        let r = self.raster.as_ref().expect("made above");
        let out = self.outputs.as_ref().expect("ensure_outputs ran");
        let (w, h, n) = (out.width, out.height, out.n);
        let d = &ctx.device;
        // Corners by triangle index over all meshes in scene order (the CPU's tie order),
        // rounded to f32 as geometry::flat rounds them; w of the first: 1 for opaque.
        let mut corners: Vec<[f32; 4]> = Vec::new();
        let mut colors: Vec<[f32; 4]> = Vec::new();
        for m in &scene.meshes {
            for i in 0..m.triangles.len() {
                let c = m.corners(i);
                let op = if m.opaque[i] { 1.0 } else { 0.0 };
                corners.push([c[0].x as f32, c[0].y as f32, c[0].z as f32, op]);
                corners.push([c[1].x as f32, c[1].y as f32, c[1].z as f32, 0.0]);
                corners.push([c[2].x as f32, c[2].y as f32, c[2].z as f32, 0.0]);
                colors.push(m.colors[i].map(|v| v as f32));
            }
        }
        let tris = colors.len() as u32;
        corners.resize(corners.len().max(3), [0.0; 4]);
        colors.resize(colors.len().max(1), [0.0; 4]);
        let plane = w as u64 * h as u64;
        let key_bytes = 8 * (n as u64 + 1) * plane;
        let max = (ctx.limits.max_storage_buffer_binding_size as u64).min(ctx.limits.max_buffer_size);
        if key_bytes > max || (corners.len() as u64) * 16 > max {
            return Err(Error::DeviceLimit(format!("the raster peel of {w}x{h} with {n} layers and {tris} triangles exceeds {} bytes a binding", max)));
        }
        let upload = |label, bytes: &[u8], usage| {
            let b = d.create_buffer(&wgpu::BufferDescriptor { label: Some(label), size: bytes.len() as u64, usage, mapped_at_creation: false });
            ctx.queue.write_buffer(&b, 0, bytes);
            b
        };
        use wgpu::BufferUsages as U;
        let corner_buf = upload("peel.vertices", bytemuck::cast_slice(&corners), U::STORAGE | U::COPY_DST);
        let color_buf = upload("peel.raster.colors", bytemuck::cast_slice(&colors), U::STORAGE | U::COPY_DST);
        let keys = d.create_buffer(&wgpu::BufferDescriptor { label: Some("peel.layers.keys"), size: key_bytes, usage: U::STORAGE | U::COPY_DST, mapped_at_creation: false });
        let depth_tex = d.create_texture(&wgpu::TextureDescriptor {
            label: Some("peel.raster.depth"),
            size: wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Depth32Float,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        });
        let depth_view = depth_tex.create_view(&Default::default());
        let bind_frame = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("peel.raster.bind.frame"),
            layout: &r.bgl_frame,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: params.as_entire_binding() }],
        });
        let bind = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("peel.raster.bind"),
            layout: &r.bgl_raster,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: corner_buf.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: keys.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 2, resource: r.pass.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 3, resource: color_buf.as_entire_binding() },
            ],
        });
        let mut enc = d.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("peel.raster") });
        enc.clear_buffer(&keys, 0, None);
        ctx.queue.submit([enc.finish()]);
        // One pass: draws every triangle with `rp`; `query`: count the surviving fragments.
        let run = |rp: RasterPass, query: bool| -> Result<u64> {
            ctx.queue.write_buffer(&r.pass, 0, bytemuck::bytes_of(&rp));
            let mut enc = d.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("peel.pass") });
            {
                let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("peel.pass"),
                    color_attachments: &[],
                    depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                        view: &depth_view,
                        depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Discard }),
                        stencil_ops: None,
                    }),
                    timestamp_writes: None,
                    occlusion_query_set: query.then_some(&r.query),
                    multiview_mask: None,
                });
                pass.set_pipeline(&r.pipeline);
                pass.set_bind_group(0, &bind_frame, &[]);
                pass.set_bind_group(1, &bind, &[]);
                if query {
                    pass.begin_occlusion_query(0);
                }
                pass.draw(0..3 * tris, 0..1);
                if query {
                    pass.end_occlusion_query();
                }
            }
            if query {
                enc.resolve_query_set(&r.query, 0..1, &r.query_resolve, 0);
                enc.copy_buffer_to_buffer(&r.query_resolve, 0, &r.query_read, 0, 8);
            }
            ctx.queue.submit([enc.finish()]);
            if !query {
                return Ok(0);
            }
            let b = ctx.read_buffer(&r.query_read)?;
            Ok(u64::from_le_bytes(b[..8].try_into().expect("8 bytes")))
        };
        let mut peeled = 0;
        if tris > 0 {
            run(RasterPass { stage: 0, slice: n, n_layers: n, pad: 0 }, false)?;
            run(RasterPass { stage: 1, slice: n, n_layers: n, pad: 0 }, false)?;
            for k in 0..n {
                // Stop early when a pass peels nothing: the layers behind stay empty.
                if run(RasterPass { stage: 0, slice: k, n_layers: n, pad: 0 }, true)? == 0 {
                    break;
                }
                run(RasterPass { stage: 1, slice: k, n_layers: n, pad: 0 }, false)?;
                peeled += 1;
            }
        }
        self.last_raster_layers = Some(peeled);
        // The resolve reads slice n's RasterPass.n_layers.
        ctx.queue.write_buffer(&r.pass, 0, bytemuck::bytes_of(&RasterPass { stage: 0, slice: n, n_layers: n, pad: 0 }));
        let pp = PeelParams { n_layers: n, any_opaque: 0, surface_root: 0, n_clips: 0, inf: [f32::INFINITY, 1.0, 0.0, 0.0] };
        ctx.queue.write_buffer(&self.params, 0, bytemuck::bytes_of(&pp));
        let bind_layers = &out.write_group;
        let mut enc = d.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("peel.resolve") });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("peel.resolve"), timestamp_writes: None });
            pass.set_pipeline(&r.resolve);
            pass.set_bind_group(0, &bind_frame, &[]);
            pass.set_bind_group(1, &bind, &[]);
            pass.set_bind_group(2, bind_layers, &[]);
            pass.dispatch_workgroups(w.div_ceil(PEEL_WORKGROUP[0]), h.div_ceil(PEEL_WORKGROUP[1]), 1);
        }
        ctx.queue.submit([enc.finish()]);
        Ok(())
    }
}
