//! The raster path's resources: bind-group and pipeline layouts, the render pipelines per
//! stage and key (cached), and the frame buffers (depth, colour target, counters, pass
//! uniforms, occlusion and timestamp queries), grown to the frame's size and pass count with
//! the device's limits checked first. Split from `fragment/mod.rs`, which encodes the frames.

use super::{constants, source, FragStage};
use crate::bindings as bind;
use crate::context::Create;
use crate::context::GpuContext;
use crate::{bind_group_layout, skip_group_layout};
use std::collections::HashMap;
use volcast_core::error::{Error, Result};
use volcast_core::layout::{FeatureKey, FragPass, RayState, FRAG_COUNTER_SLOTS};

/// Counter rows of a frame (see the C_* / P_* constants in wgsl/fragment.wgsl).
pub(super) fn counter_rows(passes: u32) -> u64 {
    (2 + 6 * passes as u64).max(5)
}

/// Passes between two occlusion probes: often enough to stop soon after the last ray, rarely
/// enough that the host round trip stays small; grown so the query sets stay within limits.
pub(super) fn probe_every(passes: u32) -> u32 {
    8.max(passes.div_ceil(1024))
}

pub(super) struct FragBuffers {
    pub(super) width: u32,
    pub(super) height: u32,
    pub(super) passes: u32,
    pub(super) multi: bool,
    pub(super) depth_view: wgpu::TextureView,
    pub(super) color: wgpu::Texture,
    pub(super) color_view: wgpu::TextureView,
    pub(super) color_read: wgpu::Buffer,
    pub(super) padded_row: u32,
    pub(super) counters: wgpu::Buffer,
    pub(super) counters_read: wgpu::Buffer,
    pub(super) pass_uniform: wgpu::Buffer,
    pub(super) uniform_stride: u32,
    pub(super) occlusion: wgpu::QuerySet,
    /// Main-pass queries recorded (0 when P plus the probes exceed one query set).
    pub(super) main_queries: u32,
    pub(super) occ_resolve: wgpu::Buffer,
    pub(super) occ_read: wgpu::Buffer,
    pub(super) probe_read: wgpu::Buffer,
    pub(super) timestamps: Option<(wgpu::QuerySet, wgpu::Buffer, wgpu::Buffer)>,
    pub(super) group: wgpu::BindGroup,
}

/// Layouts, pipelines and frame buffers of the raster path, kept in the `WgpuBackend`.
pub struct FragmentResources {
    pub(super) group0: [wgpu::BindGroupLayout; 2],
    pub(super) group_skip: wgpu::BindGroupLayout,
    pub(super) group_frag: wgpu::BindGroupLayout,
    pub(super) layouts: [wgpu::PipelineLayout; 2],
    pub(super) module: wgpu::ShaderModule,
    pub(super) early_depth: bool,
    pub(super) pipelines: HashMap<(FragStage, FeatureKey, bool, bool, bool), wgpu::RenderPipeline>,
    pub(super) bufs: Option<FragBuffers>,
}

impl FragmentResources {
    pub(super) fn new(ctx: &GpuContext) -> Result<FragmentResources> {
        let flags = ctx.adapter.get_downlevel_capabilities().flags;
        if !flags.contains(wgpu::DownlevelFlags::FRAGMENT_WRITABLE_STORAGE) {
            return Err(Error::DeviceLimit(format!(
                "{} cannot write storage buffers from fragment shaders, which the fragment path needs",
                ctx.info.name
            )));
        }
        let device = &ctx.device;
        let group0 = [false, true].map(|f| bind_group_layout(device, f, wgpu::ShaderStages::FRAGMENT));
        let group_skip = skip_group_layout(device, wgpu::ShaderStages::FRAGMENT);
        let storage = |binding| bind::visible(binding, wgpu::ShaderStages::FRAGMENT, bind::storage(false));
        let group_frag = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("fragment.state.bgl"),
            entries: &[
                storage(0),
                storage(4),
                bind::visible(
                    5,
                    wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
                    bind::uniform_dynamic(wgpu::BufferSize::new(std::mem::size_of::<FragPass>() as u64)),
                ),
            ],
        });
        let layouts = [0usize, 1].map(|f| {
            device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some(if f == 1 { "fragment.layout.filtering" } else { "fragment.layout.nonfiltering" }),
                bind_group_layouts: &[Some(&group0[f]), Some(&group_skip), Some(&group_frag)],
                immediate_size: 0,
            })
        });
        let early_depth = ctx.early_depth_test;
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("wgsl/fragment.wgsl"),
            source: wgpu::ShaderSource::Wgsl(source(early_depth).into()),
        });
        Ok(FragmentResources {
            group0,
            group_skip,
            group_frag,
            layouts,
            module,
            early_depth,
            pipelines: HashMap::new(),
            bufs: None,
        })
    }

    pub(super) fn pipeline(
        &mut self,
        device: &wgpu::Device,
        stage: FragStage,
        key: FeatureKey,
        filterable: bool,
        back_faces: bool,
        counters: bool,
    ) -> wgpu::RenderPipeline {
        let layout = &self.layouts[filterable as usize];
        let module = &self.module;
        self.pipelines
            .entry((stage, key, filterable, back_faces, counters))
            .or_insert_with(|| {
                let mut constants = constants(&key);
                constants.push(("FRAG_COUNTERS", if counters { 1.0 } else { 0.0 }));
                let opts = || wgpu::PipelineCompilationOptions { constants: &constants, zero_initialize_workgroup_memory: true };
                let depth = |write: bool, compare| wgpu::DepthStencilState {
                    format: wgpu::TextureFormat::Depth32Float,
                    depth_write_enabled: Some(write),
                    depth_compare: Some(compare),
                    stencil: Default::default(),
                    bias: Default::default(),
                };
                use wgpu::CompareFunction as C;
                let depth_stencil = match stage {
                    FragStage::Raycast | FragStage::IsoShade => None,
                    FragStage::Setup | FragStage::Intermediate => Some(depth(true, C::Always)),
                    FragStage::March | FragStage::Probe => Some(depth(false, C::GreaterEqual)),
                };
                let targets = [Some(wgpu::ColorTargetState {
                    format: wgpu::TextureFormat::Rgba32Float,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })];
                let fragment = stage.fragment_entry().map(|entry| wgpu::FragmentState {
                    module,
                    entry_point: Some(entry),
                    compilation_options: opts(),
                    targets: if matches!(stage, FragStage::Raycast | FragStage::IsoShade) { &targets } else { &[] },
                });
                let cull_mode = match stage {
                    FragStage::Setup | FragStage::IsoShade => None,
                    _ if back_faces => Some(wgpu::Face::Front),
                    _ => Some(wgpu::Face::Back),
                };
                let label = format!("{}.{}{}", stage.label(), key.label(), if back_faces { ".back" } else { "" });
                device.make_render_pipeline(&wgpu::RenderPipelineDescriptor {
                    label: Some(&label),
                    layout: Some(layout),
                    vertex: wgpu::VertexState {
                        module,
                        entry_point: Some(stage.vertex_entry()),
                        compilation_options: opts(),
                        buffers: &[],
                    },
                    primitive: wgpu::PrimitiveState {
                        topology: wgpu::PrimitiveTopology::TriangleList,
                        front_face: wgpu::FrontFace::Ccw,
                        cull_mode,
                        ..Default::default()
                    },
                    depth_stencil,
                    multisample: wgpu::MultisampleState::default(),
                    fragment,
                    multiview_mask: None,
                    cache: None,
                })
            })
            .clone()
    }

    pub(super) fn ensure_buffers(&mut self, ctx: &GpuContext, w: u32, h: u32, passes: u32, multi: bool) -> Result<()> {
        if matches!(&self.bufs, Some(b) if b.width == w && b.height == h && b.passes == passes && b.multi == multi) {
            return Ok(());
        }
        self.bufs = None;
        let lim = &ctx.limits;
        if w > lim.max_texture_dimension_2d || h > lim.max_texture_dimension_2d {
            return Err(Error::DeviceLimit(format!(
                "image {w}x{h}: the fragment path renders into 2-D textures, which {} limits to {} per side",
                ctx.info.name, lim.max_texture_dimension_2d
            )));
        }
        let max_binding = lim.max_storage_buffer_binding_size.min(lim.max_buffer_size);
        let rays = w as u64 * h as u64;
        let state_size = if multi { rays * std::mem::size_of::<RayState>() as u64 } else { 64 };
        let counter_size = counter_rows(passes) * FRAG_COUNTER_SLOTS as u64 * 4;
        for (what, size) in [("ray-state", state_size), ("counter", counter_size)] {
            if size > max_binding {
                return Err(Error::DeviceLimit(format!(
                    "image {w}x{h} with {passes} passes needs a {size}-byte {what} buffer; {} allows {max_binding}",
                    ctx.info.name
                )));
            }
        }
        let device = &ctx.device;
        let buf = |label, size, usage| {
            device.make_buffer(&wgpu::BufferDescriptor { label: Some(label), size, usage, mapped_at_creation: false })
        };
        use wgpu::BufferUsages as U;
        let tex = |label, format, usage| {
            device.make_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let depth = tex("fragment.depth", wgpu::TextureFormat::Depth32Float, wgpu::TextureUsages::RENDER_ATTACHMENT);
        let color = tex(
            "fragment.color",
            wgpu::TextureFormat::Rgba32Float,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        );
        // Texture-to-buffer copies need rows padded to 256 bytes; the reader strips the padding.
        let padded_row = (w * 16).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let states = buf("fragment.states", state_size, U::STORAGE);
        let counters = buf("fragment.counters", counter_size, U::STORAGE | U::COPY_SRC | U::COPY_DST);
        let counters_read = buf("fragment.counters.read", counter_size, U::MAP_READ | U::COPY_DST);
        let uniform_stride = (std::mem::size_of::<FragPass>() as u32).next_multiple_of(lim.min_uniform_buffer_offset_alignment);
        let pass_uniform = buf("fragment.pass", uniform_stride as u64 * (passes as u64 + 1), U::UNIFORM | U::COPY_DST);
        let batches = passes.div_ceil(probe_every(passes)).max(1);
        let main_queries = if passes + batches <= wgpu::QUERY_SET_MAX_QUERIES { passes } else { 0 };
        let occ_count = (main_queries + batches).max(1);
        let occlusion = device.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("fragment.occlusion"),
            ty: wgpu::QueryType::Occlusion,
            count: occ_count,
        });
        let occ_size = occ_count as u64 * 8;
        let occ_resolve = buf(
            "fragment.occlusion.resolve",
            occ_size.next_multiple_of(256) + 256 * batches as u64,
            U::QUERY_RESOLVE | U::COPY_SRC,
        );
        let occ_read = buf("fragment.occlusion.read", occ_size, U::MAP_READ | U::COPY_DST);
        let probe_read = buf("fragment.probe.read", 8, U::MAP_READ | U::COPY_DST);
        let timestamps = ctx.timestamps.then(|| {
            let n = 2 * batches.max(1);
            (
                device.create_query_set(&wgpu::QuerySetDescriptor {
                    label: Some("fragment.timestamps"),
                    ty: wgpu::QueryType::Timestamp,
                    count: n,
                }),
                buf("fragment.timestamps.resolve", n as u64 * 8, U::QUERY_RESOLVE | U::COPY_SRC),
                buf("fragment.timestamps.read", n as u64 * 8, U::MAP_READ | U::COPY_DST),
            )
        });
        let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("fragment.bind.state"),
            layout: &self.group_frag,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: states.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 4, resource: counters.as_entire_binding() },
                wgpu::BindGroupEntry {
                    binding: 5,
                    resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                        buffer: &pass_uniform,
                        offset: 0,
                        size: wgpu::BufferSize::new(std::mem::size_of::<FragPass>() as u64),
                    }),
                },
            ],
        });
        self.bufs = Some(FragBuffers {
            width: w,
            height: h,
            passes,
            multi,
            depth_view: depth.create_view(&Default::default()),
            color_view: color.create_view(&Default::default()),
            color,
            color_read: buf("fragment.color.read", padded_row as u64 * h as u64, U::MAP_READ | U::COPY_DST),
            padded_row,
            counters,
            counters_read,
            pass_uniform,
            uniform_stride,
            occlusion,
            main_queries,
            occ_resolve,
            occ_read,
            probe_read,
            timestamps,
            group,
        });
        Ok(())
    }
}

/// Whether the eye (perspective) or the image plane's centre (orthographic) lies inside the box
/// grown by `margin`: then the front faces may be missing and the back faces are drawn.
/// Sums each counter row over its slots, in u64.
pub(super) fn read_counter_rows(ctx: &GpuContext, bufs: &FragBuffers) -> Result<Vec<u64>> {
    let bytes = ctx.read_buffer(&bufs.counters_read)?;
    let words: &[u32] = bytemuck::cast_slice(&bytes);
    Ok(words.chunks_exact(FRAG_COUNTER_SLOTS as usize).map(|r| r.iter().map(|&v| v as u64).sum()).collect())
}

/// GPU time of the frame: the sum of its batches' begin-to-end spans (host waits between
/// batches are not GPU time).
pub(super) fn read_timestamps(ctx: &GpuContext, bufs: &FragBuffers, batches: u32) -> Result<Option<f64>> {
    bufs.timestamps.as_ref().map(|(_, _, read)| ctx.read_timestamp_spans(read, batches)).transpose()
}
