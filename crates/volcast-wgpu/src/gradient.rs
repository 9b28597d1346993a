//! The precomputed gradient texture, built on the GPU at load by `wgsl/gradient.wgsl` (one
//! dispatch over the voxels) when a scene asks for `gradient = "precomputed"`, and cached with
//! the volume upload: rebuilt only for another volume or another window (the gradient is of
//! the windowed, normalised values). Other frames bind a 1x1x1 dummy at group 0 binding 7.

use super::bindings as bind;
use super::context::GpuContext;
use super::shaders::compose;
use super::upload::VolumeTexture;
use crate::context::Create;
use bytemuck::{Pod, Zeroable};
use std::sync::Arc;
use volcast_core::error::Result;
use volcast_core::volume::{Volume, Window};

/// Twin of `GradientParams` in wgsl/gradient.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, PartialEq)]
pub struct GradientParams {
    /// xyz: volume dims.
    pub dims: [u32; 4],
    /// x, y: s = clamp(texel * x + y, 0, 1) (`RaycastParams::norm_scale`, `norm_offset`).
    pub norm: [f32; 4],
}

/// The texture's format (why: wgsl/gradient.wgsl's header).
pub const GRADIENT_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba16Float;

struct Built {
    source: Arc<Volume>,
    window: Window,
    view: wgpu::TextureView,
}

pub struct GradientResources {
    dummy: wgpu::TextureView,
    built: Option<Built>,
    layout: wgpu::BindGroupLayout,
    pipeline: Option<wgpu::ComputePipeline>,
    /// Milliseconds of the last build on the host's clock (None: the last ensure reused it).
    pub last_build_ms: Option<f64>,
}

impl GradientResources {
    pub fn new(ctx: &GpuContext) -> GradientResources {
        let device = &ctx.device;
        let dummy = device
            .make_texture(&wgpu::TextureDescriptor {
                label: Some("gradient.dummy"),
                size: wgpu::Extent3d { width: 1, height: 1, depth_or_array_layers: 1 },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D3,
                format: GRADIENT_FORMAT,
                usage: wgpu::TextureUsages::TEXTURE_BINDING,
                view_formats: &[],
            })
            .create_view(&wgpu::TextureViewDescriptor { label: Some("gradient.dummy.view"), ..Default::default() });
        use wgpu::TextureViewDimension::D3;
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("gradient.bgl"),
            entries: &[
                bind::compute(0, bind::uniform()),
                bind::compute(1, bind::float_texture(D3, false)),
                bind::compute(2, bind::storage_texture_write(GRADIENT_FORMAT, D3)),
            ],
        });
        GradientResources { dummy, built: None, layout, pipeline: None, last_build_ms: None }
    }

    /// The view for group 0 binding 7: the built texture if `precomputed` and it is current,
    /// the dummy otherwise.
    pub fn view(&self, precomputed: bool) -> &wgpu::TextureView {
        match (&self.built, precomputed) {
            (Some(b), true) => &b.view,
            _ => &self.dummy,
        }
    }

    /// Builds the texture for `vol` under `window` unless the cached one is for them;
    /// `norm` is the frame's `RaycastParams::{norm_scale, norm_offset, tf_size}` (the texel-to-s map of this upload).
    pub fn ensure(&mut self, ctx: &GpuContext, tex: &VolumeTexture, window: Window, norm: [f32; 4]) -> Result<()> {
        self.last_build_ms = None;
        if matches!(&self.built, Some(b) if Arc::ptr_eq(&b.source, &tex.source) && b.window == window) {
            return Ok(());
        }
        let start = std::time::Instant::now();
        self.built = None;
        let device = &ctx.device;
        let pipeline = self.pipeline.get_or_insert_with(|| {
            let comp = compose("gradient", false);
            let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(&comp.name()),
                source: wgpu::ShaderSource::Wgsl(comp.source.into()),
            });
            let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("gradient.layout"),
                bind_group_layouts: &[Some(&self.layout)],
                immediate_size: 0,
            });
            device.make_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some("gradient"),
                layout: Some(&layout),
                module: &module,
                entry_point: Some("gradient"),
                compilation_options: Default::default(),
                cache: None,
            })
        });
        let [nx, ny, nz] = tex.source.dims;
        let texture = device.make_texture(&wgpu::TextureDescriptor {
            label: Some("gradient.texture"),
            size: wgpu::Extent3d { width: nx, height: ny, depth_or_array_layers: nz },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D3,
            format: GRADIENT_FORMAT,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::STORAGE_BINDING,
            view_formats: &[],
        });
        let view = texture.create_view(&wgpu::TextureViewDescriptor { label: Some("gradient.view"), ..Default::default() });
        let params = GradientParams { dims: [nx, ny, nz, 0], norm };
        let uniform = device.make_buffer(&wgpu::BufferDescriptor {
            label: Some("gradient.params"),
            size: std::mem::size_of::<GradientParams>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        ctx.queue.write_buffer(&uniform, 0, bytemuck::bytes_of(&params));
        let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("gradient.bind"),
            layout: &self.layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: uniform.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::TextureView(&tex.view) },
                wgpu::BindGroupEntry { binding: 2, resource: wgpu::BindingResource::TextureView(&view) },
            ],
        });
        let mut enc = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("gradient.build") });
        {
            let mut pass =
                enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("gradient.build"), timestamp_writes: None });
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, &bind, &[]);
            pass.dispatch_workgroups(nx.div_ceil(4), ny.div_ceil(4), nz.div_ceil(4));
        }
        ctx.queue.submit([enc.finish()]);
        self.built = Some(Built { source: tex.source.clone(), window, view });
        self.last_build_ms = Some(start.elapsed().as_secs_f64() * 1e3);
        Ok(())
    }
}
