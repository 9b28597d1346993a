//! The pre-integration table (docs/ACCURACY.md 2), built on the GPU by
//! `wgsl/preint_build.wgsl` (one dispatch over the PREINT_SIDE^2 entries) whenever a
//! pre-integrated scene's TF or step changes, and read by `wgsl/preint.wgsl` at group 0
//! binding 10. Other frames bind a 2x2 placeholder.

use super::bindings as bind;
use super::context::GpuContext;
use super::shaders::compose;
use super::upload::TfTexture;
use crate::context::Create;
use bytemuck::{Pod, Zeroable};
use volcast_core::error::Result;
use volcast_core::transfer::preint::{PREINT_BUILD_SUBSTEPS, PREINT_SIDE};
use volcast_core::transfer::TransferFunction;

/// Twin of `PreintParams` in wgsl/preint_build.wgsl and opencl/preint.cl (tests/shaders.rs
/// checks the WGSL one).
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, PartialEq)]
pub struct PreintParams {
    /// x: the step in reference lengths (dt / dref), y: TF table size.
    pub info: [f32; 4],
    /// x: table side, y: substeps per entry of |i - j|.
    pub side: [u32; 4],
}

/// The table's texel format: f32, so entries keep the precision the lookup blends in.
pub const PREINT_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba32Float;

struct Built {
    tf: TransferFunction,
    /// dt / dref, as its bits.
    rel_step: u64,
    texture: wgpu::Texture,
    view: wgpu::TextureView,
}

pub struct PreintResources {
    dummy: wgpu::TextureView,
    built: Option<Built>,
    layout: wgpu::BindGroupLayout,
    pipeline: Option<wgpu::ComputePipeline>,
    /// Milliseconds of the last build on the host's clock (None: the last ensure reused it).
    pub last_build_ms: Option<f64>,
}

fn table_texture(device: &wgpu::Device, label: &str, side: u32, usage: wgpu::TextureUsages) -> wgpu::Texture {
    device.make_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size: wgpu::Extent3d { width: side, height: side, depth_or_array_layers: 1 },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: PREINT_FORMAT,
        usage,
        view_formats: &[],
    })
}

impl PreintResources {
    pub fn new(ctx: &GpuContext) -> PreintResources {
        let device = &ctx.device;
        let dummy = table_texture(device, "preint.dummy", 2, wgpu::TextureUsages::TEXTURE_BINDING)
            .create_view(&wgpu::TextureViewDescriptor { label: Some("preint.dummy.view"), ..Default::default() });
        use wgpu::TextureViewDimension as Dim;
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("preint.bgl"),
            entries: &[
                bind::compute(0, bind::uniform()),
                bind::compute(1, bind::float_texture(Dim::D1, false)),
                bind::compute(2, bind::storage_texture_write(PREINT_FORMAT, Dim::D2)),
            ],
        });
        PreintResources { dummy, built: None, layout, pipeline: None, last_build_ms: None }
    }

    /// The view for group 0 binding 10: the built table if `on` and it is current, the
    /// placeholder otherwise.
    pub fn view(&self, on: bool) -> &wgpu::TextureView {
        match (&self.built, on) {
            (Some(b), true) => &b.view,
            _ => &self.dummy,
        }
    }

    /// Builds the table for `tf` (uploaded as `tf_tex`) at a step of `rel_step` reference
    /// lengths, unless the cached one is for them.
    pub fn ensure(&mut self, ctx: &GpuContext, tf: &TransferFunction, tf_tex: &TfTexture, rel_step: f64) -> Result<()> {
        self.last_build_ms = None;
        if matches!(&self.built, Some(b) if b.tf == *tf && b.rel_step == rel_step.to_bits()) {
            return Ok(());
        }
        let start = std::time::Instant::now();
        self.built = None;
        let device = &ctx.device;
        let pipeline = self.pipeline.get_or_insert_with(|| {
            let comp = compose("preint_build", false);
            let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(&comp.name()),
                source: wgpu::ShaderSource::Wgsl(comp.source.into()),
            });
            let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("preint.layout"),
                bind_group_layouts: &[Some(&self.layout)],
                immediate_size: 0,
            });
            device.make_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some("preint.build"),
                layout: Some(&layout),
                module: &module,
                entry_point: Some("preint_build"),
                compilation_options: Default::default(),
                cache: None,
            })
        });
        let side = PREINT_SIDE as u32;
        let texture = table_texture(
            device,
            "preint.table",
            side,
            wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::STORAGE_BINDING | wgpu::TextureUsages::COPY_SRC,
        );
        let view = texture.create_view(&wgpu::TextureViewDescriptor { label: Some("preint.table.view"), ..Default::default() });
        let params =
            PreintParams { info: [rel_step as f32, tf_tex.size as f32, 0.0, 0.0], side: [side, PREINT_BUILD_SUBSTEPS, 0, 0] };
        let uniform = device.make_buffer(&wgpu::BufferDescriptor {
            label: Some("preint.params"),
            size: std::mem::size_of::<PreintParams>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        ctx.queue.write_buffer(&uniform, 0, bytemuck::bytes_of(&params));
        let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("preint.bind"),
            layout: &self.layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: uniform.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::TextureView(&tf_tex.view) },
                wgpu::BindGroupEntry { binding: 2, resource: wgpu::BindingResource::TextureView(&view) },
            ],
        });
        let mut enc = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("preint.build") });
        {
            let mut pass =
                enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("preint.build"), timestamp_writes: None });
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, &bind, &[]);
            pass.dispatch_workgroups(side.div_ceil(8), side.div_ceil(8), 1);
        }
        ctx.queue.submit([enc.finish()]);
        self.built = Some(Built { tf: tf.clone(), rel_step: rel_step.to_bits(), texture, view });
        self.last_build_ms = Some(start.elapsed().as_secs_f64() * 1e3);
        Ok(())
    }

    /// The built table read back, row j (back value) by row, entry i (front value) within a
    /// row: for tests of the build against the rule.
    pub fn read(&self, ctx: &GpuContext) -> Option<Vec<[f32; 4]>> {
        let b = self.built.as_ref()?;
        let side = PREINT_SIDE as u32;
        // 16 bytes a texel: a row of 256 is 4096 bytes, a multiple of the 256-byte row alignment.
        let row = (side * 16).next_multiple_of(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT);
        let buf = ctx.device.make_buffer(&wgpu::BufferDescriptor {
            label: Some("preint.readback"),
            size: row as u64 * side as u64,
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        let mut enc = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("preint.readback") });
        enc.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &b.texture,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &buf,
                layout: wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(row), rows_per_image: Some(side) },
            },
            wgpu::Extent3d { width: side, height: side, depth_or_array_layers: 1 },
        );
        ctx.queue.submit([enc.finish()]);
        let slice = buf.slice(..);
        slice.map_async(wgpu::MapMode::Read, |_| {});
        ctx.device.poll(wgpu::PollType::wait_indefinitely()).ok()?;
        let data = slice.get_mapped_range().ok()?;
        let mut out = Vec::with_capacity((side * side) as usize);
        for r in data.chunks(row as usize) {
            let texels: &[[f32; 4]] = bytemuck::cast_slice(&r[..side as usize * 16]);
            out.extend_from_slice(texels);
        }
        Some(out)
    }
}
