//! The compute frame's plan: what a frame runs, in order (`FramePlan`: single pass, single
//! pass through the peel's layers, or the multi-pass batches), the timestamp spans its compute
//! passes take (`Spans`), and the encoding of the single-pass dispatch and the multi-pass
//! schedule; `WgpuBackend::render_frame` (under `render_with`) prepares the frame, follows the
//! plan and reads the frame back.

use super::context::GpuContext;
use super::shaders::Stage;
use super::{dispatch_groups, multipass, Prepared, Readback, Timer, WgpuBackend, MAX_BATCHES};
use volcast_core::backend::{Counters, Frame};
use volcast_core::error::Result;
use volcast_core::layout::{FeatureKey, WgCounters};
use volcast_core::scene::{Mode, Scene};

/// The shape of a compute frame: what runs, in order. Each compute pass of the frame takes the
/// next timestamp span (`Spans`), so the frame's GPU time is the sum over its passes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum FramePlan {
    /// One dispatch of `raycast`.
    Single,
    /// The peel, then one dispatch of `raycast` through its layers.
    SingleLayers,
    /// The multi-pass schedule in batches of passes (after the peel, with `layers`).
    Multi { layers: bool },
}

impl FramePlan {
    pub(super) fn of(key: &FeatureKey, multi: bool) -> FramePlan {
        match (multi, key.geometry) {
            (true, layers) => FramePlan::Multi { layers },
            (false, true) => FramePlan::SingleLayers,
            (false, false) => FramePlan::Single,
        }
    }
    pub(super) fn peels(self) -> bool {
        matches!(self, FramePlan::SingleLayers | FramePlan::Multi { layers: true })
    }
}

/// Hands out the frame's timestamp spans in order: span k is query slots 2k (begin) and
/// 2k + 1 (end) of `Timer::queries`. Without timestamps every span is None.
pub(super) struct Spans<'t> {
    pub(super) timer: Option<&'t Timer>,
    pub(super) used: u32,
}

impl<'t> Spans<'t> {
    pub(super) fn next(&mut self) -> Option<wgpu::ComputePassTimestampWrites<'t>> {
        let t = self.timer?;
        let k = self.used;
        // The multi-pass schedule sizes its batches so a frame never needs more.
        assert!(k < MAX_BATCHES, "a frame asked for more than {MAX_BATCHES} timestamp spans");
        self.used += 1;
        Some(wgpu::ComputePassTimestampWrites {
            query_set: &t.queries,
            beginning_of_pass_write_index: Some(2 * k),
            end_of_pass_write_index: Some(2 * k + 1),
        })
    }
    /// Resolves the spans used into the readback buffer.
    pub(super) fn resolve(&self, enc: &mut wgpu::CommandEncoder) {
        if let Some(t) = self.timer {
            enc.resolve_query_set(&t.queries, 0..2 * self.used, &t.resolve, 0);
            enc.copy_buffer_to_buffer(&t.resolve, 0, &t.read, 0, 16 * self.used as u64);
        }
    }
}

/// One compute pass with one dispatch of `groups` over `pipeline` with `binds` (group, bind
/// group) set: the single-pass frame, with or without layers.
pub(super) fn encode_single(
    enc: &mut wgpu::CommandEncoder,
    label: &str,
    pipeline: &wgpu::ComputePipeline,
    binds: &[(u32, &wgpu::BindGroup)],
    timestamp_writes: Option<wgpu::ComputePassTimestampWrites<'_>>,
    groups: [u32; 2],
) {
    let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(label), timestamp_writes });
    pass.set_pipeline(pipeline);
    for (g, b) in binds {
        pass.set_bind_group(*g, *b, &[]);
    }
    pass.dispatch_workgroups(groups[0], groups[1], 1);
}

/// The multi-pass schedule: batches of passes, one compute pass (and span) each; after each
/// batch the host reads how many rays have finished and stops once all have. Returns the
/// encoder to finish the frame with (each batch but the last is submitted on its own).
#[allow(clippy::too_many_arguments)]
pub(super) fn encode_multi(
    ctx: &GpuContext,
    mp: &multipass::MultiPassBuffers,
    stages: &multipass::Pipelines,
    mut enc: wgpu::CommandEncoder,
    spans: &mut Spans<'_>,
    [bind0, bind1]: [&wgpu::BindGroup; 2],
    layers: Option<&wgpu::BindGroup>,
    rays: u32,
    passes: u32,
    compaction: bool,
) -> Result<wgpu::CommandEncoder> {
    // Batches long enough that the frame's spans fit the timer (with one for the peel).
    let per_batch = multipass::BATCH_PASSES.max(passes.div_ceil(MAX_BATCHES - 1));
    let mut first = 0;
    loop {
        let last = (first + per_batch).min(passes);
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("raycast.multipass"),
                timestamp_writes: spans.next(),
            });
            mp.encode(&mut pass, stages, bind0, bind1, layers, rays, first == 0, first..last, compaction);
        }
        first = last;
        if first >= passes {
            return Ok(enc);
        }
        // Every ray finished: the remaining passes would find nothing to do.
        mp.copy_finished(&mut enc);
        ctx.queue.submit([enc.finish()]);
        enc = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("raycast.frame") });
        if mp.finished_rays(ctx)? >= rays {
            return Ok(enc);
        }
    }
}

impl WgpuBackend {
    /// One frame of `scene`: prepare (pipelines, uploads, skip structures), encode the plan
    /// with its timestamp spans, submit, and read back counters, times and (`readback`) the
    /// image.
    pub(super) fn render_frame(&mut self, scene: &Scene, readback: Readback) -> Result<Frame> {
        if let Some(long) = volcast_core::backend::long_ray_schedule(scene) {
            let mut f = self.render_frame(&long, readback)?;
            (f.passes, f.layers) = (Vec::new(), Vec::new());
            return Ok(f);
        }
        let start = std::time::Instant::now();
        self.peel.fresh = false;
        // The default follows the adapter: compacted on a CPU (lavapipe), naive on a GPU.
        let compaction = scene.compaction_on(self.ctx.info.device_type == wgpu::DeviceType::Cpu);
        let Prepared { key, filterable, multi, passes } = self.prepare(scene, !compaction)?;
        let groups = dispatch_groups(&self.ctx, scene.width, scene.height, key.tile)?;
        self.ensure_counter_slots(groups[0] as u64 * groups[1] as u64)?;
        let (bind0, bind1) = self.frame_bind_groups(&self.group0[filterable as usize], &self.group_skip, filterable);
        let device = &self.ctx.device;
        let frame = self.frame.as_ref().expect("frame buffers made above");

        let mut enc = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("raycast.frame") });
        // Single pass fills one slot per 2-D workgroup, multi-pass setup one per 1-D workgroup:
        // a slot the other structure wrote in an earlier frame must not be counted again.
        enc.clear_buffer(&frame.counters, 0, None);
        let iso = key.mode == Mode::Iso;
        if iso {
            self.iso.reset(&mut enc);
            // The naive shading pass reads every pixel's `listed` flag.
            if !compaction {
                self.iso.reset_hits(&mut enc);
            }
        }
        let plan = FramePlan::of(&key, multi);
        let mut spans = Spans { timer: self.timer.as_ref(), used: 0 };
        // Geometry: the peel runs first (its own span), the ray caster reads its output.
        let layers = if plan.peels() {
            let raster = self.raster_peel || scene.peel == volcast_core::scene::Peel::Raster;
            let peel_pipeline = self.pipelines.get(device, Stage::Peel, key.untiled(), false, &self.peel.peel_layout).clone();
            Some(self.peel.encode(&self.ctx, scene, &self.params, &peel_pipeline, &mut enc, spans.next(), raster)?)
        } else {
            None
        };
        match plan {
            FramePlan::Multi { .. } => {
                let rays = scene.width * scene.height;
                if !matches!(&self.mp, Some(m) if m.fits(rays, passes)) {
                    self.mp =
                        Some(multipass::MultiPassBuffers::new(&self.ctx, rays, passes, &self.group_state, &self.group_args)?);
                }
                let mp = self.mp.as_ref().expect("made above");
                mp.reset(&mut enc);
                let layouts = &self.pipeline_layouts;
                let geo_layout = &self.peel.multi_layouts[filterable as usize];
                // A geometry frame's setup / intermediate / main stages march through the layers
                // (group 3); the key's geometry flag composes them with layers_tex.wgsl.
                let geo = layers.is_some();
                let mut pipe = |stage: Stage| -> wgpu::ComputePipeline {
                    let pl = if geo && stage.marches() { geo_layout } else { &layouts[&(filterable, stage.group_count())] };
                    self.pipelines.get(device, stage, key.untiled(), filterable, pl).clone()
                };
                let stages = multipass::Pipelines {
                    setup: pipe(Stage::RaySetup),
                    cull: pipe(Stage::Cull),
                    intermediate: pipe(Stage::Intermediate),
                    march: pipe(Stage::MarchPass),
                };
                let binds = [&bind0, &bind1];
                enc = encode_multi(&self.ctx, mp, &stages, enc, &mut spans, binds, layers.as_ref(), rays, passes, compaction)?;
            }
            FramePlan::SingleLayers => {
                let pl = &self.peel.cast_layouts[filterable as usize];
                let pipeline = self.pipelines.get(device, Stage::Raycast, key, filterable, pl);
                let layers = layers.as_ref().expect("the plan peeled");
                let binds = [(0, &bind0), (1, &bind1), (3, layers)];
                encode_single(&mut enc, "raycast.layers.dispatch", pipeline, &binds, spans.next(), groups);
            }
            FramePlan::Single => {
                let pl = &self.pipeline_layouts[&(filterable, Stage::Raycast.group_count())];
                let pipeline = self.pipelines.get(device, Stage::Raycast, key, filterable, pl);
                encode_single(&mut enc, "raycast.dispatch", pipeline, &[(0, &bind0), (1, &bind1)], spans.next(), groups);
            }
        }
        // Iso: the deferred shading pass lights the pixels whose ray ended on a surface.
        if iso {
            let every_pixel = (!compaction).then_some(scene.width * scene.height);
            self.iso.encode(device, &mut self.pipelines, key, filterable, &mut enc, &bind0, spans.next(), every_pixel);
        }
        if readback == Readback::Full {
            enc.copy_buffer_to_buffer(&frame.out, 0, &frame.out_read, 0, frame.out.size());
        }
        enc.copy_buffer_to_buffer(&frame.counters, 0, &frame.counters_read, 0, frame.counters.size());
        spans.resolve(&mut enc);
        if multi {
            self.mp.as_ref().expect("made above").copy_results(&mut enc);
        }
        self.ctx.queue.submit([enc.finish()]);

        let counter_bytes = self.ctx.read_buffer(&frame.counters_read)?;
        let mut counters: Counters = bytemuck::cast_slice::<u8, WgCounters>(&counter_bytes).iter().map(Counters::from).sum();
        let mut pass_counts = Vec::new();
        let mut sections = Vec::new();
        if multi {
            let mp = self.mp.as_ref().expect("made above");
            let (pc, terminated) = mp.read_results(&self.ctx, passes)?;
            counters.samples = pc.iter().map(|p| p.samples).sum();
            // Iso: setup's sample at t0, one per ray that hits the box (not a pass's).
            if iso {
                counters.samples += counters.hits;
            }
            counters.terminated = terminated;
            pass_counts = pc;
            if key.geometry {
                sections = mp.read_sections(&self.ctx, scene.layers + 1)?;
            }
        }
        let gpu_time_ms = match &self.timer {
            // The sum of the spans the plan used (multi-pass: one per batch of passes).
            Some(t) => Some(self.ctx.read_timestamp_spans(&t.read, spans.used)?),
            None => None,
        };
        let rgb = if readback == Readback::Full { self.ctx.read_rgb(&frame.out_read)? } else { Vec::new() };
        let (iso_counts, depth) = self.iso.read_back(&self.ctx, scene, iso, readback == Readback::Full)?;
        Ok(Frame {
            width: scene.width,
            height: scene.height,
            rgb,
            counters,
            passes: pass_counts,
            layers: sections,
            skip_build_ms: self.skip.last_build_ms,
            fragment: None,
            iso: iso_counts,
            depth,
            gpu_time_ms,
            wall_time_ms: start.elapsed().as_secs_f64() * 1e3,
            resources_created: None,
        })
    }
}
