//! The compute frame's plan: what a frame runs, in order (`FramePlan`: single pass, single
//! pass through the peel's layers, or the multi-pass batches), the timestamp spans its compute
//! passes take (`Spans`), and the encoding of the single-pass dispatch and the multi-pass
//! schedule. `WgpuBackend::render_with` prepares the frame and follows the plan.

use super::context::GpuContext;
use super::{multipass, Timer, MAX_BATCHES};
use volcast_core::error::Result;
use volcast_core::layout::FeatureKey;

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
