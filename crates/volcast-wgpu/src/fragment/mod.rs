//! The fragment-shader path: the same ray casting on wgpu's raster pipeline, for
//! compute-vs-fragment comparisons (`volcast compare`). Shares the compute backend's context,
//! uploads, skip structures and WGSL (see wgsl/fragment.wgsl for the depth encoding).
//!
//! Single pass rasterises the volume's box (front faces; back faces when the eye is inside it)
//! into an Rgba32Float target. Multi-pass runs the thesis's structure: a full-screen setup, then
//! per pass an intermediate pass that writes the resume pass as depth and a main pass culled by
//! the depth test; every `probe_every` passes an occlusion query over a depth-only draw says
//! whether any ray is left, and the frame stops when none is. Limits: image sides up to the
//! device's 2-D texture limit; `compaction = false` has no meaning here (the depth test is the
//! raster path's compaction) and is ignored.

use super::shaders::{compose, Composition};
use super::{Prepared, Readback, WgpuBackend};
pub use resources::FragmentResources;
use resources::{probe_every, read_counter_rows, read_timestamps};
use volcast_core::backend::{Backend, Counters, FragmentStats, Frame, PassCounts};
use volcast_core::error::Result;
use volcast_core::layout::{FeatureKey, FragPass};
use volcast_core::scene::{Scene, SkipMode};

mod resources;

/// The raster stages: entry points of wgsl/fragment.wgsl.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FragStage {
    /// Single pass: the whole ray per fragment, into the colour target.
    Raycast,
    /// Multi-pass setup over a full-screen triangle: ray states, first depth.
    Setup,
    /// The thesis's intermediate pass: writes each candidate's resume pass as depth.
    Intermediate,
    /// The thesis's main pass, culled by the depth test.
    March,
    /// Depth-only draw under an occlusion query: does any unfinished ray remain?
    Probe,
    /// Iso: the deferred shading of the recorded hits, a full-screen pass after the march.
    IsoShade,
}

impl FragStage {
    pub const ALL: [FragStage; 6] =
        [FragStage::Raycast, FragStage::Setup, FragStage::Intermediate, FragStage::March, FragStage::Probe, FragStage::IsoShade];

    pub fn vertex_entry(self) -> &'static str {
        match self {
            FragStage::Setup | FragStage::IsoShade => "vs_fullscreen",
            _ => "vs_box",
        }
    }
    pub fn fragment_entry(self) -> Option<&'static str> {
        match self {
            FragStage::Raycast => Some("fs_raycast"),
            FragStage::Setup => Some("fs_setup"),
            FragStage::Intermediate => Some("fs_intermediate"),
            FragStage::March => Some("fs_march"),
            FragStage::Probe => None,
            FragStage::IsoShade => Some("fs_iso_shade"),
        }
    }
    fn label(self) -> &'static str {
        match self {
            FragStage::Raycast => "fragment.raycast",
            FragStage::Setup => "fragment.setup",
            FragStage::Intermediate => "fragment.intermediate",
            FragStage::March => "fragment.march",
            FragStage::Probe => "fragment.probe",
            FragStage::IsoShade => "fragment.iso_shade",
        }
    }
}

/// The raster path's shader: the compute path's modules, then wgsl/fragment.wgsl and the main
/// stage's entry point; `early_depth` composes the one that forces the early depth test
/// (needs `Features::SHADER_EARLY_DEPTH_TEST`).
pub fn composition(early_depth: bool) -> Composition {
    compose(if early_depth { "fragment_march_early" } else { "fragment_march" }, false)
}

pub fn source(early_depth: bool) -> String {
    composition(early_depth).source
}

/// The key's override constants that the raster shader declares.
pub fn constants(key: &FeatureKey) -> Vec<(&'static str, f64)> {
    composition(false).constants(key)
}

fn eye_inside(scene: &Scene, margin: f64) -> bool {
    let (lo, hi) = scene.volume.world_box();
    let e = scene.camera.eye;
    (0..3).all(|a| e[a] >= lo[a] - margin && e[a] <= hi[a] + margin)
}

impl WgpuBackend {
    /// Renders one frame on the raster pipeline (see the module docs).
    pub fn render_fragment(&mut self, scene: &Scene, readback: Readback) -> Result<Frame> {
        let before = super::context::resources_created();
        let mut f = self.render_fragment_frame(scene, readback)?;
        f.resources_created = Some(super::context::resources_created() - before);
        Ok(f)
    }

    fn render_fragment_frame(&mut self, scene: &Scene, readback: Readback) -> Result<Frame> {
        // Rays longer than one invocation may march run as passes (volcast_core::backend).
        if let Some(long) = volcast_core::backend::long_ray_schedule(scene) {
            let mut f = self.render_fragment_frame(&long, readback)?;
            f.passes = Vec::new();
            return Ok(f);
        }
        let start = std::time::Instant::now();
        // The raster path has no piece loop yet (docs/GEOMETRY.md, "wgpu: status").
        volcast_core::backend::refuse_geometry(scene, "fragment")?;
        if self.frag.is_none() {
            self.frag = Some(FragmentResources::new(&self.ctx)?);
        }
        let Prepared { key, filterable, multi, passes } = self.prepare(scene, false)?;
        // The tile is the compute ray caster's launch shape; the raster path has none.
        let key = key.untiled();
        let (w, h) = (scene.width, scene.height);
        let ctx = self.ctx.clone();
        let mut fr = self.frag.take().expect("made above");
        let result = (|| {
            fr.ensure_buffers(&ctx, w, h, passes, multi)?;
            let (bind0, bind1) = self.frame_bind_groups(&fr.group0[filterable as usize], &fr.group_skip, filterable);
            // Grown by half a percent of the box so rasterisation covers every pixel whose ray
            // hits the box, whatever the rounding; the extra pixels' rays miss and cost little.
            let margin = 0.005 * scene.volume.world_box().1.iter().fold(0.0f64, |a, &b| a.max(b)) * 2.0;
            let back = eye_inside(scene, 2.0 * margin);
            let bufs = fr.bufs.as_ref().expect("made above");
            // All P + 1 slots in one upload, not one queue write per pass.
            let stride = bufs.uniform_stride as usize;
            let mut slots = vec![0u8; stride * (passes as usize + 1)];
            for p in 0..=passes {
                let slot = FragPass { index: p, passes, margin: margin as f32, _pad0: 0 };
                let at = p as usize * stride;
                slots[at..at + std::mem::size_of::<FragPass>()].copy_from_slice(bytemuck::bytes_of(&slot));
            }
            ctx.queue.write_buffer(&bufs.pass_uniform, 0, &slots);
            let inputs = FrameInputs { scene, key, filterable, back, bind0: &bind0, bind1: &bind1, readback };
            if multi {
                self.fragment_multi(&mut fr, inputs)
            } else {
                self.fragment_single(&mut fr, inputs)
            }
        })();
        self.frag = Some(fr);
        let mut frame = result?;
        frame.wall_time_ms = start.elapsed().as_secs_f64() * 1e3;
        Ok(frame)
    }

    fn fragment_single(&self, fr: &mut FragmentResources, inputs: FrameInputs<'_>) -> Result<Frame> {
        let FrameInputs { scene, key, filterable, back, bind0, bind1, readback } = inputs;
        let ctx = &self.ctx;
        let pipeline = fr.pipeline(&ctx.device, FragStage::Raycast, key, filterable, back, self.fragment_counters);
        let (w, h) = (scene.width, scene.height);
        let iso = key.mode == volcast_core::scene::Mode::Iso;
        let iso_shade = iso.then(|| fr.pipeline(&ctx.device, FragStage::IsoShade, key, filterable, back, self.fragment_counters));
        let bufs = fr.bufs.as_ref().expect("ensured by the caller");
        let mut enc = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("fragment.frame") });
        enc.clear_buffer(&bufs.counters, 0, None);
        if iso {
            self.iso.reset(&mut enc);
            self.iso.reset_hits(&mut enc);
        }
        {
            let bg = scene.background;
            let color = wgpu::RenderPassColorAttachment {
                view: &bufs.color_view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color { r: bg[0], g: bg[1], b: bg[2], a: 1.0 }),
                    store: wgpu::StoreOp::Store,
                },
            };
            let ts = bufs.timestamps.as_ref().map(|(q, _, _)| wgpu::RenderPassTimestampWrites {
                query_set: q,
                beginning_of_pass_write_index: Some(0),
                end_of_pass_write_index: Some(1),
            });
            let mut rp = render_pass(&mut enc, "fragment.raycast", Some(color), None, ts, None);
            rp.set_pipeline(&pipeline);
            rp.set_bind_group(0, bind0, &[]);
            rp.set_bind_group(1, bind1, &[]);
            rp.set_bind_group(2, &bufs.group, &[0]);
            rp.draw(0..36, 0..1);
        }
        if let Some(p) = &iso_shade {
            self.encode_iso_shade(&mut enc, p, bufs, bind0, bind1);
        }
        if readback == Readback::Full {
            enc.copy_texture_to_buffer(
                wgpu::TexelCopyTextureInfo {
                    texture: &bufs.color,
                    mip_level: 0,
                    origin: wgpu::Origin3d::ZERO,
                    aspect: wgpu::TextureAspect::All,
                },
                wgpu::TexelCopyBufferInfo {
                    buffer: &bufs.color_read,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(bufs.padded_row),
                        rows_per_image: Some(h),
                    },
                },
                wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
            );
        }
        enc.copy_buffer_to_buffer(&bufs.counters, 0, &bufs.counters_read, 0, bufs.counters.size());
        if let Some((q, resolve, read)) = &bufs.timestamps {
            enc.resolve_query_set(q, 0..2, resolve, 0);
            enc.copy_buffer_to_buffer(resolve, 0, read, 0, 16);
        }
        ctx.queue.submit([enc.finish()]);
        let rows = read_counter_rows(ctx, bufs)?;
        let counters = Counters { rays: w as u64 * h as u64, hits: rows[1], samples: rows[2], terminated: rows[3] };
        let gpu_time_ms = read_timestamps(ctx, bufs, 1)?;
        let rgb = if readback == Readback::Full {
            let bytes = ctx.read_buffer(&bufs.color_read)?;
            let mut rgb = Vec::with_capacity(w as usize * h as usize);
            for row in bytes.chunks_exact(bufs.padded_row as usize) {
                let px: &[[f32; 4]] = bytemuck::cast_slice(&row[..w as usize * 16]);
                rgb.extend(px.iter().map(|p| [p[0], p[1], p[2]]));
            }
            rgb
        } else {
            Vec::new()
        };
        let (iso_counts, depth) = self.iso.read_back(ctx, scene, iso, readback == Readback::Full)?;
        Ok(Frame {
            width: w,
            height: h,
            rgb,
            counters,
            passes: Vec::new(),
            layers: Vec::new(),
            skip_build_ms: self.skip.last_build_ms,
            fragment: Some(FragmentStats { early_depth_test: fr.early_depth, single_invocations: rows[4], ..Default::default() }),
            iso: iso_counts,
            depth,
            gpu_time_ms,
            wall_time_ms: 0.0,
            resources_created: None,
        })
    }

    fn fragment_multi(&self, fr: &mut FragmentResources, inputs: FrameInputs<'_>) -> Result<Frame> {
        let FrameInputs { scene, key, filterable, back, bind0, bind1, readback } = inputs;
        let ctx = &self.ctx;
        let device = &ctx.device;
        let setup = fr.pipeline(device, FragStage::Setup, key, filterable, back, self.fragment_counters);
        let inter = fr.pipeline(device, FragStage::Intermediate, key, filterable, back, self.fragment_counters);
        let march = fr.pipeline(device, FragStage::March, key, filterable, back, self.fragment_counters);
        let probe = fr.pipeline(device, FragStage::Probe, key, filterable, back, self.fragment_counters);
        let iso = key.mode == volcast_core::scene::Mode::Iso;
        let iso_shade = iso.then(|| fr.pipeline(device, FragStage::IsoShade, key, filterable, back, self.fragment_counters));
        let bufs = fr.bufs.as_ref().expect("ensured by the caller");
        let passes = bufs.passes;
        let every = probe_every(passes);
        let stride = bufs.uniform_stride;
        let depth_att = |load| {
            Some(wgpu::RenderPassDepthStencilAttachment {
                view: &bufs.depth_view,
                depth_ops: Some(wgpu::Operations { load, store: wgpu::StoreOp::Store }),
                stencil_ops: None,
            })
        };
        let ts = |begin: Option<u32>, end: Option<u32>| {
            bufs.timestamps.as_ref().and_then(|(q, _, _)| {
                (begin.is_some() || end.is_some()).then_some(wgpu::RenderPassTimestampWrites {
                    query_set: q,
                    beginning_of_pass_write_index: begin,
                    end_of_pass_write_index: end,
                })
            })
        };
        let draw = |rp: &mut wgpu::RenderPass, pipeline: &wgpu::RenderPipeline, slot: u32, vertices: u32| {
            rp.set_pipeline(pipeline);
            rp.set_bind_group(0, bind0, &[]);
            rp.set_bind_group(1, bind1, &[]);
            rp.set_bind_group(2, &bufs.group, &[slot * stride]);
            rp.draw(0..vertices, 0..1);
        };

        let mut enc = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("fragment.frame") });
        enc.clear_buffer(&bufs.counters, 0, None);
        if iso {
            self.iso.reset(&mut enc);
            self.iso.reset_hits(&mut enc);
        }
        {
            let mut rp =
                render_pass(&mut enc, "fragment.setup", None, depth_att(wgpu::LoadOp::Clear(1.0)), ts(Some(0), None), None);
            draw(&mut rp, &setup, 0, 3);
        }
        let mut passes_run = 0;
        let mut batch = 0u32;
        while passes_run < passes {
            let first = passes_run;
            let last = (first + every).min(passes);
            for p in first..last {
                {
                    let ts = ts((p == first && batch > 0).then_some(2 * batch), None);
                    let mut rp = render_pass(&mut enc, "fragment.intermediate", None, depth_att(wgpu::LoadOp::Load), ts, None);
                    draw(&mut rp, &inter, p, 36);
                }
                let occlusion = (p < bufs.main_queries).then_some(&bufs.occlusion);
                let mut rp = render_pass(&mut enc, "fragment.march", None, depth_att(wgpu::LoadOp::Load), None, occlusion);
                if p < bufs.main_queries {
                    rp.begin_occlusion_query(p);
                }
                draw(&mut rp, &march, p, 36);
                if p < bufs.main_queries {
                    rp.end_occlusion_query();
                }
            }
            let probe_query = bufs.main_queries + batch;
            {
                let ts = ts(None, Some(2 * batch + 1));
                let mut rp =
                    render_pass(&mut enc, "fragment.probe", None, depth_att(wgpu::LoadOp::Load), ts, Some(&bufs.occlusion));
                rp.begin_occlusion_query(probe_query);
                draw(&mut rp, &probe, passes, 36);
                rp.end_occlusion_query();
            }
            let probe_at = (bufs.main_queries as u64 * 8).next_multiple_of(256) + 256 * batch as u64;
            enc.resolve_query_set(&bufs.occlusion, probe_query..probe_query + 1, &bufs.occ_resolve, probe_at);
            enc.copy_buffer_to_buffer(&bufs.occ_resolve, probe_at, &bufs.probe_read, 0, 8);
            passes_run = last;
            batch += 1;
            let done = if passes_run < passes {
                ctx.queue.submit([enc.finish()]);
                enc = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("fragment.frame") });
                let b = ctx.read_buffer(&bufs.probe_read)?;
                u64::from_le_bytes(b[..8].try_into().expect("8 bytes")) == 0
            } else {
                true
            };
            if done {
                break;
            }
        }
        if let Some(p) = &iso_shade {
            self.encode_iso_shade(&mut enc, p, bufs, bind0, bind1);
        }
        if readback == Readback::Full {
            let frame = self.frame.as_ref().expect("prepare made the frame buffers");
            enc.copy_buffer_to_buffer(&frame.out, 0, &frame.out_read, 0, frame.out.size());
        }
        enc.copy_buffer_to_buffer(&bufs.counters, 0, &bufs.counters_read, 0, bufs.counters.size());
        if bufs.main_queries > 0 {
            enc.resolve_query_set(&bufs.occlusion, 0..bufs.main_queries, &bufs.occ_resolve, 0);
            enc.copy_buffer_to_buffer(&bufs.occ_resolve, 0, &bufs.occ_read, 0, bufs.main_queries as u64 * 8);
        }
        if let Some((q, resolve, read)) = &bufs.timestamps {
            enc.resolve_query_set(q, 0..2 * batch, resolve, 0);
            enc.copy_buffer_to_buffer(resolve, 0, read, 0, 16 * batch as u64);
        }
        ctx.queue.submit([enc.finish()]);

        let rows = read_counter_rows(ctx, bufs)?;
        let row = |p: u32, c: u32| rows[(2 + 6 * p + c) as usize];
        let mut pass_counts: Vec<PassCounts> =
            (0..passes).map(|p| PassCounts { intermediate: row(p, 0), main: row(p, 1), samples: row(p, 2) }).collect();
        // Trailing empty passes are dropped, as every backend does.
        while pass_counts.last().is_some_and(|p| *p == PassCounts::default()) {
            pass_counts.pop();
        }
        let counters = Counters {
            rays: rows[0],
            hits: rows[1],
            // Iso: setup's sample at t0, one per ray that hits the box (not a pass's).
            samples: pass_counts.iter().map(|p| p.samples).sum::<u64>() + if iso { rows[1] } else { 0 },
            terminated: (0..passes).map(|p| row(p, 3)).sum(),
        };
        let main_occlusion = if bufs.main_queries > 0 {
            let b = ctx.read_buffer(&bufs.occ_read)?;
            let all: &[u64] = bytemuck::cast_slice(&b);
            (0..passes).map(|p| if p < passes_run { all[p as usize] } else { 0 }).collect()
        } else {
            Vec::new()
        };
        let gpu_time_ms = read_timestamps(ctx, bufs, batch)?;
        let rgb = if readback == Readback::Full {
            ctx.read_rgb(&self.frame.as_ref().expect("prepare made the frame buffers").out_read)?
        } else {
            Vec::new()
        };
        let (iso_counts, depth) = self.iso.read_back(ctx, scene, iso, readback == Readback::Full)?;
        Ok(Frame {
            width: scene.width,
            height: scene.height,
            rgb,
            counters,
            passes: pass_counts,
            layers: Vec::new(),
            skip_build_ms: self.skip.last_build_ms,
            fragment: Some(FragmentStats {
                passes_run,
                intermediate_invocations: (0..passes).map(|p| row(p, 4)).collect(),
                main_invocations: (0..passes).map(|p| row(p, 5)).collect(),
                main_occlusion,
                early_depth_test: fr.early_depth,
                single_invocations: 0,
            }),
            iso: iso_counts,
            depth,
            gpu_time_ms,
            wall_time_ms: 0.0,
            resources_created: None,
        })
    }
}

impl WgpuBackend {
    /// Iso: the full-screen pass that shades the recorded hits into the colour target (and,
    /// multi-pass, into the image buffer), then the counts' copy.
    fn encode_iso_shade(
        &self,
        enc: &mut wgpu::CommandEncoder,
        pipeline: &wgpu::RenderPipeline,
        bufs: &resources::FragBuffers,
        bind0: &wgpu::BindGroup,
        bind1: &wgpu::BindGroup,
    ) {
        {
            let color = wgpu::RenderPassColorAttachment {
                view: &bufs.color_view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations { load: wgpu::LoadOp::Load, store: wgpu::StoreOp::Store },
            };
            let mut rp = render_pass(enc, "fragment.iso_shade", Some(color), None, None, None);
            rp.set_pipeline(pipeline);
            rp.set_bind_group(0, bind0, &[]);
            rp.set_bind_group(1, bind1, &[]);
            rp.set_bind_group(2, &bufs.group, &[0]);
            rp.draw(0..3, 0..1);
        }
        self.iso.copy_counts(enc);
    }
}

/// The raster path as a `Backend`: `--backend fragment`.
pub struct FragmentBackend {
    inner: WgpuBackend,
}

impl FragmentBackend {
    pub fn new() -> Result<FragmentBackend> {
        Ok(FragmentBackend { inner: WgpuBackend::new()? })
    }
    pub fn with_backend(inner: WgpuBackend) -> FragmentBackend {
        FragmentBackend { inner }
    }
    pub fn render_with(&mut self, scene: &Scene, readback: Readback) -> Result<Frame> {
        self.inner.render_fragment(scene, readback)
    }
}

impl Backend for FragmentBackend {
    fn name(&self) -> &'static str {
        "fragment"
    }
    fn device_name(&self) -> String {
        self.inner.ctx.adapter_name()
    }
    fn render(&mut self, scene: &Scene) -> Result<Frame> {
        self.inner.render_fragment(scene, Readback::Full)
    }
    fn skip_built_on(&self) -> Option<volcast_core::backend::SkipBuiltOn> {
        self.inner.skip_built_on()
    }
    fn skip_gpu_build_bytes(&self, dims: [u32; 3], mode: SkipMode, wide: bool) -> Option<Vec<(String, u64)>> {
        self.inner.skip_gpu_build_bytes(dims, mode, wide)
    }
}

/// What both frame shapes of the raster path take: the scene, its key, whether the eye is in
/// the box (back faces), and the bind groups prepared for it.
#[derive(Clone, Copy)]
struct FrameInputs<'a> {
    scene: &'a Scene,
    key: FeatureKey,
    filterable: bool,
    back: bool,
    bind0: &'a wgpu::BindGroup,
    bind1: &'a wgpu::BindGroup,
    readback: Readback,
}

/// One render pass of the raster path: the five (single pass; setup, intermediate, main and
/// probe of multi-pass) differ only in their label, attachments, timestamps and occlusion
/// queries.
fn render_pass<'e>(
    enc: &'e mut wgpu::CommandEncoder,
    label: &str,
    color: Option<wgpu::RenderPassColorAttachment<'_>>,
    depth: Option<wgpu::RenderPassDepthStencilAttachment<'_>>,
    timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
    occlusion_query_set: Option<&wgpu::QuerySet>,
) -> wgpu::RenderPass<'e> {
    // Depth-only passes have no colour slot at all (their pipelines have no targets).
    let colors = [color];
    let n = usize::from(colors[0].is_some());
    enc.begin_render_pass(&wgpu::RenderPassDescriptor {
        label: Some(label),
        color_attachments: &colors[..n],
        depth_stencil_attachment: depth,
        timestamp_writes,
        occlusion_query_set,
        multiview_mask: None,
    })
}
