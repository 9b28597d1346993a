//! Raster depth peeling of the surfaces (docs/GEOMETRY.md section 10), the opt-in alternative
//! to the compute peel (`WgpuBackend::raster_peel`, `[render] peel = "raster"`): a render pass
//! per slice over `wgsl/peel_raster.wgsl`, the exact `t` recomputed per fragment, an occlusion
//! query per transparent pass for the early stop; the compute peel then adds only the clip
//! flips. Split from `peel/mod.rs`, whose resources (layouts, outputs) it draws into.

use super::{pipeline_layout, PeelResources, PEEL_WORKGROUP};
use crate::bindings as bind;
use crate::context::Create;
use crate::context::GpuContext;
use volcast_core::error::{Error, Result};
use volcast_core::layout::{PeelParams, RasterPass};
use volcast_core::scene::Scene;

/// The raster peel's layouts and pipelines (made on its first frame).
pub(super) struct Raster {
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
    crate::shaders::compose("peel_raster", false).source
}

impl PeelResources {
    fn make_raster(&self, ctx: &GpuContext) -> Raster {
        use wgpu::ShaderStages as S;
        let d = &ctx.device;
        use bind::{storage, uniform, visible as entry};
        let bgl_frame = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("peel.raster.bgl.frame"),
            entries: &[entry(0, S::VERTEX | S::FRAGMENT | S::COMPUTE, uniform())],
        });
        // Writable storage is not allowed in the vertex stage: only the corners are read there.
        let bgl_raster = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("peel.raster.bgl"),
            entries: &[
                entry(0, S::VERTEX | S::FRAGMENT, storage(true)),
                entry(1, S::FRAGMENT | S::COMPUTE, storage(false)),
                entry(2, S::FRAGMENT | S::COMPUTE, uniform()),
                entry(3, S::COMPUTE, storage(true)),
            ],
        });
        let module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("wgsl/peel_raster.wgsl"),
            source: wgpu::ShaderSource::Wgsl(raster_source().into()),
        });
        let raster_layout = pipeline_layout(d, "peel.raster.layout", &[Some(&bgl_frame), Some(&bgl_raster)]);
        let resolve_layout =
            pipeline_layout(d, "peel.resolve.layout", &[Some(&bgl_frame), Some(&bgl_raster), Some(&self.bgl_layers)]);
        let pipeline = d.make_render_pipeline(&wgpu::RenderPipelineDescriptor {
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
        let resolve = d.make_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("peel.resolve"),
            layout: Some(&resolve_layout),
            module: &module,
            entry_point: Some("resolve"),
            compilation_options: Default::default(),
            cache: None,
        });
        let buf = |label, size, usage| {
            d.make_buffer(&wgpu::BufferDescriptor { label: Some(label), size, usage, mapped_at_creation: false })
        };
        use wgpu::BufferUsages as U;
        Raster {
            bgl_frame,
            bgl_raster,
            pipeline,
            resolve,
            pass: buf("peel.raster.pass", std::mem::size_of::<RasterPass>() as u64, U::UNIFORM | U::COPY_DST),
            query: d.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("peel.raster.occlusion"),
                ty: wgpu::QueryType::Occlusion,
                count: 1,
            }),
            query_resolve: buf("peel.raster.occlusion.resolve", 8, U::QUERY_RESOLVE | U::COPY_SRC),
            query_read: buf("peel.raster.occlusion.read", 8, U::MAP_READ | U::COPY_DST),
        }
    }

    /// Raster depth peeling of the surfaces into the output's depth and rgba slices: the
    /// opaque slice first (pass 0, pass 1), then each layer (pass 0, whose occlusion query
    /// says whether it peeled anything, then pass 1), then the resolve. Submits its own work.
    pub(super) fn raster_peel(&mut self, ctx: &GpuContext, scene: &Scene, params: &wgpu::Buffer) -> Result<()> {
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
        let max = ctx.limits.max_storage_buffer_binding_size.min(ctx.limits.max_buffer_size);
        if key_bytes > max || (corners.len() as u64) * 16 > max {
            return Err(Error::DeviceLimit(format!(
                "the raster peel of {w}x{h} with {n} layers and {tris} triangles exceeds {} bytes a binding",
                max
            )));
        }
        let upload = |label, bytes: &[u8], usage| {
            let b = d.make_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes.len() as u64,
                usage,
                mapped_at_creation: false,
            });
            ctx.queue.write_buffer(&b, 0, bytes);
            b
        };
        use wgpu::BufferUsages as U;
        let corner_buf = upload("peel.vertices", bytemuck::cast_slice(&corners), U::STORAGE | U::COPY_DST);
        let color_buf = upload("peel.raster.colors", bytemuck::cast_slice(&colors), U::STORAGE | U::COPY_DST);
        let keys = d.make_buffer(&wgpu::BufferDescriptor {
            label: Some("peel.layers.keys"),
            size: key_bytes,
            usage: U::STORAGE | U::COPY_DST,
            mapped_at_creation: false,
        });
        let depth_tex = d.make_texture(&wgpu::TextureDescriptor {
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
            run(RasterPass { stage: 0, slice: n, n_layers: n, _pad0: 0 }, false)?;
            run(RasterPass { stage: 1, slice: n, n_layers: n, _pad0: 0 }, false)?;
            for k in 0..n {
                // Stop early when a pass peels nothing: the layers behind stay empty.
                if run(RasterPass { stage: 0, slice: k, n_layers: n, _pad0: 0 }, true)? == 0 {
                    break;
                }
                run(RasterPass { stage: 1, slice: k, n_layers: n, _pad0: 0 }, false)?;
                peeled += 1;
            }
        }
        self.last_raster_layers = Some(peeled);
        // The resolve reads slice n's RasterPass.n_layers.
        ctx.queue.write_buffer(&r.pass, 0, bytemuck::bytes_of(&RasterPass { stage: 0, slice: n, n_layers: n, _pad0: 0 }));
        let pp = PeelParams {
            n_layers: n,
            any_opaque: 0,
            surface_root: 0,
            n_clips: 0,
            inf: f32::INFINITY,
            raster_wrote: 1.0,
            _pad0: 0.0,
            _pad1: 0.0,
        };
        ctx.queue.write_buffer(&self.params, 0, bytemuck::bytes_of(&pp));
        let bind_layers = &out.write_group;
        let mut enc = d.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("peel.resolve") });
        {
            let mut pass =
                enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("peel.resolve"), timestamp_writes: None });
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
