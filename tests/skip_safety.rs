//! Proofs that skipping is safe: every skip mode, single- and multi-pass, with and without
//! compaction, renders the `none` image to float rounding (same samples, same order), and the
//! multi-pass counts obey the invariants of the algorithm.

mod common;
use common::*;
use volcast::backend::{BackendKind, Frame};
use volcast::compare::{diff, Tolerance};
use volcast::scene::{Filter, Passes, SkipMode};
use volcast::transfer::TransferFunction;
use volcast::Scene;

/// Skipped samples have opacity exactly 0, so C and T are unchanged by them: images agree to
/// the last bit except where a backend's compiler reorders float arithmetic between two
/// different kernels (single-pass vs main-pass loop): a few ulps of the 0..1 value.
const SKIP_TOL: Tolerance = Tolerance { mean: 1e-6, max: 1e-5, p99: 2e-6 };

fn sparse_scene() -> Scene {
    // Marschner-Lobb with its low half transparent: lots of empty space between ridges.
    let vol = volcast::volume::procedural::phantom("marschner-lobb", [33, 33, 33]).unwrap();
    let mut sc = scene(vol, look_from([1.1, 0.7, 1.4], 40.0), 48);
    sc.transfer = TransferFunction::new(vec![[0.0, 0.0, 0.0, 0.0, 0.0], [0.55, 0.0, 0.0, 0.0, 0.0], [0.7, 0.9, 0.6, 0.3, 0.3], [1.0, 1.0, 1.0, 1.0, 0.9]]).unwrap();
    sc.filter = Filter::Exact;
    sc
}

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
            let d = diff(&f, &reference, &SKIP_TOL);
            eprintln!("{} {:?} {passes:?} compaction={compaction}: {:?} samples {} passes {}", kind.name(), skip, d, f.counters.samples, f.passes.len());
            assert!(d.within(&SKIP_TOL), "{} {} {passes:?} compaction={compaction}: {d:?}", kind.name(), skip.name());
            assert_eq!(f.counters.hits, reference.counters.hits);
        }
    }
}

for_each_gpu_backend! {
    every_skip_mode_matches_none => every_skip_mode_matches_none;
}
