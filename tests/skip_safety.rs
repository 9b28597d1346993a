//! Proofs that skipping is safe: every skip mode, single- and multi-pass, with and without
//! compaction, renders the `none` image to float rounding (same samples, same order), and the
//! multi-pass counts obey the invariants of the algorithm.

mod common;
use common::tolerance::{SKIP_MULTIPASS_CPU_TOL, SKIP_VS_NONE_TOL};
use common::*;
use volcast::backend::{BackendKind, Frame};
use volcast::compare::diff;
use volcast::scene::{Passes, SkipMode};
use volcast::Scene;

fn frame_of(kind: BackendKind, sc: &Scene, skip: SkipMode, passes: Passes, compaction: bool) -> Frame {
    let mut s = sc.clone();
    s.skip = skip;
    s.passes = passes;
    s.compaction = compaction;
    render(kind, &s)
}

fn every_skip_mode_matches_none(kind: BackendKind) {
    let sc = sparse_scene();
    let reference = frame_of(kind, &sc, SkipMode::None, Passes::Single, true);
    for skip in SkipMode::ALL {
        for (passes, compaction) in [(Passes::Single, true), (Passes::Multi, true), (Passes::Multi, false)] {
            let f = frame_of(kind, &sc, skip, passes, compaction);
            let d = diff(&f, &reference, &SKIP_VS_NONE_TOL);
            eprintln!(
                "{} {:?} {passes:?} compaction={compaction}: {:?} samples {} passes {}",
                kind.name(),
                skip,
                d,
                f.counters.samples,
                f.passes.len()
            );
            assert!(d.within(&SKIP_VS_NONE_TOL), "{} {} {passes:?} compaction={compaction}: {d:?}", kind.name(), skip.name());
            assert_eq!(f.counters.hits, reference.counters.hits);
        }
    }
}

/// CPU reference against the GPU backend, pass by pass. A float decision can flip between f32
/// and f64: a sample count ceil(L / dt), a termination test, or a skip length floor(D / step)
/// whose value lies within rounding of an integer. Each flip moves a ray's work by at most one
/// pass's worth, so the per-pass counts may differ by a small fraction of the rays.
fn multipass_counts_match_cpu(kind: BackendKind) {
    let mut sc = sparse_scene();
    sc.passes = Passes::Multi;
    for skip in SkipMode::ALL {
        sc.skip = skip;
        let a = cpu(&sc);
        let b = render(kind, &sc);
        let d = diff(&b, &a, &SKIP_MULTIPASS_CPU_TOL);
        assert!(d.within(&SKIP_MULTIPASS_CPU_TOL), "{} {}: image vs cpu {d:?}", kind.name(), skip.name());
        assert_eq!(a.counters.rays, b.counters.rays);
        assert_eq!(a.counters.hits, b.counters.hits);
        let bound = |x: u64| x / 50 + 4;
        assert!(
            a.passes.len().abs_diff(b.passes.len()) <= 1,
            "{}: pass count {} vs {}",
            skip.name(),
            a.passes.len(),
            b.passes.len()
        );
        for (p, (x, y)) in a.passes.iter().zip(&b.passes).enumerate() {
            assert!(
                x.intermediate.abs_diff(y.intermediate) <= bound(x.intermediate),
                "{} pass {p}: intermediate {x:?} vs {y:?}",
                skip.name()
            );
            assert!(x.main.abs_diff(y.main) <= bound(x.main), "{} pass {p}: main {x:?} vs {y:?}", skip.name());
            assert!(x.samples.abs_diff(y.samples) <= bound(x.samples) * 2, "{} pass {p}: samples {x:?} vs {y:?}", skip.name());
        }
    }
}

for_each_gpu_backend! {
    every_skip_mode_matches_none => every_skip_mode_matches_none;
    multipass_counts_match_cpu => multipass_counts_match_cpu;
}

#[test]
fn no_skipped_sample_is_visible_brute_force() {
    let mut sc = sparse_scene();
    sc.width = 40;
    sc.height = 40;
    for skip in [SkipMode::Block, SkipMode::NnOmni, SkipMode::NnOctant, SkipMode::NnView] {
        sc.skip = skip;
        for filter_view in [[1.1, 0.7, 1.4], [0.0, 0.05, 2.0], [-1.3, -0.4, -0.9]] {
            sc.camera = look_from(filter_view, 45.0);
            let a = volcast::backend::cpu::audit_skips(&sc);
            assert!(a.skipped > 1000, "{}: the structure must skip something ({a:?})", skip.name());
            assert_eq!(a.visible_skipped, 0, "{}: skipped visible samples ({a:?})", skip.name());
        }
    }
}
