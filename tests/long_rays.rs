//! Rays of more samples than a driver's loop limiter allows (llvmpipe cuts any shader loop at
//! 65,535 iterations): every backend takes every sample of a ray of about 130,000 and renders
//! the CPU reference's image. MIP and X-ray have no early termination, so every ray runs to the
//! end of the box; a march cut short shows in the samples counted and in the X-ray image.

use crate::common;
use common::tolerance::LONG_RAY_TOL;
use common::*;
use volcast::backend::BackendKind;
use volcast::compare::{compare, counters_within_bound};
use volcast::scene::{Filter, Mode};
use volcast::volume::procedural;

/// A ray along the view through a 128^3 phantom at the smallest step: 128,000 samples a side.
const STEP: f64 = volcast::scene::MIN_STEP;
/// Samples a ray may take beyond or short of the CPU's: one, where `ceil((t1 - t0) / dt)` rounds
/// the other way in f32. A ray cut by a limiter is short by tens of thousands.
const SAMPLES_PER_RAY_SLACK: u64 = 1;

fn long_rays_take_every_sample_and_match_the_cpu(kind: BackendKind) {
    let vol = procedural::phantom("marschner-lobb", [128, 128, 128]).unwrap();
    for mode in [Mode::Mip, Mode::Xray] {
        let mut sc = scene(vol.clone(), look_from([1.3, 0.9, 1.1], 30.0), 4);
        sc.mode = mode;
        sc.filter = Filter::Exact;
        sc.step = STEP;
        let want = cpu(&sc);
        let per_ray = want.counters.samples / want.counters.hits.max(1);
        assert!(per_ray > 65_536, "the test needs rays longer than the limiter: {per_ray} samples a ray");
        let got = render(kind, &sc);
        if let Err(m) = counters_within_bound(&want.counters, &got.counters) {
            panic!("{} {}: counters {:?} vs cpu {:?}: {m}", kind.name(), mode.name(), got.counters, want.counters);
        }
        let slack = want.counters.hits * SAMPLES_PER_RAY_SLACK;
        assert!(
            got.counters.samples.abs_diff(want.counters.samples) <= slack,
            "{} {}: {} samples, the cpu {} (at most {slack} apart)",
            kind.name(),
            mode.name(),
            got.counters.samples,
            want.counters.samples
        );
        let c = compare(&got, &want, LONG_RAY_TOL, (kind.name(), "cpu"));
        if let Err(m) = c.check(&format!("{}-long-{}", kind.name(), mode.name())) {
            panic!("{m}");
        }
    }
}

for_each_gpu_backend! {
    long_rays_take_every_sample_and_match_the_cpu => long_rays_take_every_sample_and_match_the_cpu;
}
