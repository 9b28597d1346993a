//! Geometry on the wgpu compute path (docs/GEOMETRY.md, "wgpu"): the depth peel
//! (`wgsl/peel.wgsl`, a compute pass per frame, twin of opencl/peel.cl: per-pixel watertight
//! ray/triangle tests over the flattened hierarchies of `geometry::flat`) and the bind groups
//! of the ray caster through its layers (`wgsl/layers.wgsl`).
//!
//! Limits: single pass only (multi-pass and the fragment path refuse geometry), the peel's
//! (`flat::MAX_CLIPS` clips, 16 layers), and the layers are a compute peel, not the raster
//! depth peeling of the issue (docs/GEOMETRY.md "wgpu: status" says what is left).

use super::context::GpuContext;
use crate::error::{Error, Result};
use crate::geometry::flat::FlatGeometry;
use crate::geometry::{Geometry, GpuLayers};
use crate::scene::Scene;
use bytemuck::{Pod, Zeroable};

/// The peel's uniform. Twin: `struct PeelParams` in wgsl/peel.wgsl (`LayerParams` in
/// wgsl/layers.wgsl).
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, PartialEq)]
pub struct PeelParams {
    pub n_layers: u32,
    pub any_opaque: u32,
    /// The surface hierarchy's root node, `u32::MAX` without meshes.
    pub surface_root: u32,
    pub n_clips: u32,
    /// x: +inf (WGSL has no infinity literal); yzw unused.
    pub inf: [f32; 4],
}

/// Workgroup shape of `peel_main` (`@workgroup_size(8, 8, 1)` in wgsl/peel.wgsl).
pub const PEEL_WORKGROUP: [u32; 2] = [8, 8];

/// The peel's output for one image size and layer count (kept between frames).
struct Outputs {
    width: u32,
    height: u32,
    n: u32,
    depth: wgpu::Buffer,
    rgba: wgpu::Buffer,
    clip: wgpu::Buffer,
}

/// Layouts, the uniform and the output buffers of the geometry stages.
pub struct PeelResources {
    /// Group 0 of the peel: the frame parameters only.
    pub bgl_frame: wgpu::BindGroupLayout,
    /// Group 1 of the peel: the flattened geometry.
    pub bgl_inputs: wgpu::BindGroupLayout,
    /// Group 2 of both stages: the layers (written by the peel, read by the ray caster).
    pub bgl_layers: wgpu::BindGroupLayout,
    pub peel_layout: wgpu::PipelineLayout,
    /// The ray caster's layouts, non-filtering and filtering group 0.
    pub cast_layouts: [wgpu::PipelineLayout; 2],
    params: wgpu::Buffer,
    outputs: Option<Outputs>,
    /// Whether the last frame peeled (else `last_layers` is None).
    pub fresh: bool,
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
    pub fn new(ctx: &GpuContext, group0: &[wgpu::BindGroupLayout; 2], group_skip: &wgpu::BindGroupLayout) -> PeelResources {
        let d = &ctx.device;
        let bgl = |label, entries: &[wgpu::BindGroupLayoutEntry]| {
            d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some(label), entries })
        };
        let bgl_frame = bgl("peel.bgl.frame", &[uniform_entry(0)]);
        let bgl_inputs = bgl("peel.bgl.inputs", &(0..5).map(|b| storage_entry(b, true)).collect::<Vec<_>>());
        let bgl_layers = bgl(
            "peel.bgl.layers",
            &[storage_entry(0, false), storage_entry(1, false), storage_entry(2, false), uniform_entry(3)],
        );
        let layout = |label, groups: &[&wgpu::BindGroupLayout]| {
            let groups: Vec<Option<&wgpu::BindGroupLayout>> = groups.iter().map(|g| Some(*g)).collect();
            d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor { label: Some(label), bind_group_layouts: &groups, immediate_size: 0 })
        };
        let peel_layout = layout("peel.layout", &[&bgl_frame, &bgl_inputs, &bgl_layers]);
        let cast_layouts = [
            layout("raycast_layers.layout.nonfiltering", &[&group0[0], group_skip, &bgl_layers]),
            layout("raycast_layers.layout.filtering", &[&group0[1], group_skip, &bgl_layers]),
        ];
        let params = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("peel.params"),
            size: std::mem::size_of::<PeelParams>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        PeelResources { bgl_frame, bgl_inputs, bgl_layers, peel_layout, cast_layouts, params, outputs: None, fresh: false }
    }

    /// The output buffers for `w x h` pixels and `n` layers, checked against the device.
    fn ensure_outputs(&mut self, ctx: &GpuContext, w: u32, h: u32, n: u32) -> Result<()> {
        if matches!(&self.outputs, Some(o) if o.width == w && o.height == h && o.n == n) {
            return Ok(());
        }
        self.outputs = None;
        let plane = w as u64 * h as u64;
        let lim = &ctx.limits;
        let max = (lim.max_storage_buffer_binding_size as u64).min(lim.max_buffer_size);
        let buf = |label: &str, size: u64| -> Result<wgpu::Buffer> {
            if size > max {
                return Err(Error::DeviceLimit(format!(
                    "{label} for {w}x{h} pixels and {n} layers needs {size} bytes; {} allows {max} in one binding",
                    ctx.info.name
                )));
            }
            Ok(ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: size.max(16),
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            }))
        };
        let nl = n as u64;
        self.outputs = Some(Outputs {
            width: w,
            height: h,
            n,
            depth: buf("peel.depth", 4 * (nl + 1) * plane)?,
            rgba: buf("peel.rgba", 16 * (nl + 1) * plane)?,
            clip: buf("peel.clip", 4 * nl * plane)?,
        });
        Ok(())
    }

    /// Flattens and uploads the scene's geometry and records the peel into `enc`; returns the
    /// layers bind group the ray caster reads. `params`: the frame's `raycast.params`.
    pub fn encode(
        &mut self,
        ctx: &GpuContext,
        scene: &Scene,
        params: &wgpu::Buffer,
        pipeline: &wgpu::ComputePipeline,
        enc: &mut wgpu::CommandEncoder,
        timestamps: Option<wgpu::ComputePassTimestampWrites>,
    ) -> Result<wgpu::BindGroup> {
        let (w, h, n) = (scene.width, scene.height, scene.layers);
        self.ensure_outputs(ctx, w, h, n)?;
        let flat = FlatGeometry::new(&Geometry::from_scene(scene))
            .map_err(|m| Error::Scene(format!("[[mesh]] / [[clip]] geometry on wgpu: {}", m.replace("OpenCL", "GPU"))))?;
        let pp = PeelParams {
            n_layers: n,
            any_opaque: u32::from(flat.any_opaque),
            surface_root: flat.surface_root,
            n_clips: flat.clip_count,
            inf: [f32::INFINITY, 0.0, 0.0, 0.0],
        };
        ctx.queue.write_buffer(&self.params, 0, bytemuck::bytes_of(&pp));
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
        let out = self.outputs.as_ref().expect("made above");
        let bind_frame = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("peel.bind.frame"),
            layout: &self.bgl_frame,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: params.as_entire_binding() }],
        });
        let entries: Vec<wgpu::BindGroupEntry> =
            inputs.iter().enumerate().map(|(i, b)| wgpu::BindGroupEntry { binding: i as u32, resource: b.as_entire_binding() }).collect();
        let bind_inputs = d.create_bind_group(&wgpu::BindGroupDescriptor { label: Some("peel.bind.inputs"), layout: &self.bgl_inputs, entries: &entries });
        let bind_layers = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("peel.bind.layers"),
            layout: &self.bgl_layers,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: out.depth.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: out.rgba.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 2, resource: out.clip.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 3, resource: self.params.as_entire_binding() },
            ],
        });
        let groups = [w.div_ceil(PEEL_WORKGROUP[0]), h.div_ceil(PEEL_WORKGROUP[1])];
        let maxg = lim.max_compute_workgroups_per_dimension;
        if groups[0] > maxg || groups[1] > maxg {
            return Err(Error::DeviceLimit(format!("the peel of {w}x{h} needs {}x{} workgroups; the device allows {maxg}", groups[0], groups[1])));
        }
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("peel.pass"), timestamp_writes: timestamps });
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, &bind_frame, &[]);
            pass.set_bind_group(1, &bind_inputs, &[]);
            pass.set_bind_group(2, &bind_layers, &[]);
            pass.dispatch_workgroups(groups[0], groups[1], 1);
        }
        self.fresh = true;
        Ok(bind_layers)
    }

    /// The last geometry frame's layers read back (None if the last frame had none).
    pub fn read(&self, ctx: &GpuContext) -> Result<Option<GpuLayers>> {
        let Some(out) = self.outputs.as_ref().filter(|_| self.fresh) else { return Ok(None) };
        let d = &ctx.device;
        let mut enc = d.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("peel.readback") });
        let staging = |label, src: &wgpu::Buffer, enc: &mut wgpu::CommandEncoder| {
            let b = d.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: src.size(),
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            enc.copy_buffer_to_buffer(src, 0, &b, 0, src.size());
            b
        };
        let depth = staging("peel.depth.read", &out.depth, &mut enc);
        let rgba = staging("peel.rgba.read", &out.rgba, &mut enc);
        let clip = staging("peel.clip.read", &out.clip, &mut enc);
        ctx.queue.submit([enc.finish()]);
        let plane = out.width as usize * out.height as usize;
        let nl = out.n as usize;
        let floats = |b: &wgpu::Buffer, len: usize| -> Result<Vec<f32>> {
            let bytes = ctx.read_buffer(b)?;
            Ok(bytemuck::cast_slice::<u8, f32>(&bytes)[..len].to_vec())
        };
        let depth = floats(&depth, (nl + 1) * plane)?;
        let rgba_f = floats(&rgba, 4 * (nl + 1) * plane)?;
        let clip = floats(&clip, nl * plane)?;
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
