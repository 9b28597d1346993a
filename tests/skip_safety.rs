//! Proofs that skipping is safe: every skip mode, single- and multi-pass, with and without
//! compaction, renders the `none` image to float rounding (same samples, same order), and the
//! multi-pass counts obey the invariants of the algorithm.

use crate::common;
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
    s.compaction = Some(compaction);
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

/// A MIP scene where skipping pays: the Shepp-Logan head, whose skull (s = 1) is brighter than
/// everything inside it, so a ray that has crossed the skull holds a maximum that no inner
/// block's bound reaches.
fn mip_head() -> Scene {
    let vol = volcast::volume::procedural::phantom("shepp-logan", [48, 48, 48]).unwrap();
    let mut sc = scene(vol, look_from([1.1, 0.7, 1.4], 40.0), 40);
    sc.mode = volcast::scene::Mode::Mip;
    sc
}

/// MIP skipping (skip::BlockMax): every skip mode from block on renders MIP's `none` image to
/// the bit, single and multi-pass (a skipped sample is at most the running maximum, so the
/// maximum, and its TF colour, are the same numbers), and takes under MIP_SKIP_SAMPLES of
/// ert's samples on the head (MIP never terminates early: ert takes every sample).
fn mip_skipping_renders_the_none_image_with_fewer_samples(kind: BackendKind) {
    let sc = mip_head();
    for passes in [Passes::Single, Passes::Multi] {
        let none = frame_of(kind, &sc, SkipMode::None, passes, true);
        let ert = frame_of(kind, &sc, SkipMode::Ert, passes, true);
        assert!(ert.rgb == none.rgb, "{} {passes:?}: ert differs from none", kind.name());
        for skip in [SkipMode::Block, SkipMode::NnOmni, SkipMode::NnOctant, SkipMode::NnView] {
            let f = frame_of(kind, &sc, skip, passes, true);
            let ratio = f.counters.samples as f64 / ert.counters.samples as f64;
            eprintln!(
                "{} {passes:?} {}: samples {} of ert's {} ({ratio:.3})",
                kind.name(),
                skip.name(),
                f.counters.samples,
                ert.counters.samples
            );
            assert!(f.rgb == none.rgb, "{} {passes:?} {}: MIP image differs from none", kind.name(), skip.name());
            assert_eq!(f.counters.hits, none.counters.hits);
            assert!(ratio < MIP_SKIP_SAMPLES, "{} {passes:?} {}: {ratio:.3} of ert's samples", kind.name(), skip.name());
        }
    }
}

/// The most of ert's samples MIP skipping may take on `mip_head`. Measured 0.846 single pass
/// (probing every skip::MIP_PROBE_EVERY segments; 0.801 probing after every sample) and 0.886
/// multi-pass (which asks only between passes), the same on lavapipe, the fragment path and
/// PoCL; a skip that never fired reads 1.0. The samples a ray takes in front of the
/// skull stay: its maximum there is the background's, which no block's bound is below.
const MIP_SKIP_SAMPLES: f64 = 0.9;

for_each_gpu_backend! {
    every_skip_mode_matches_none => every_skip_mode_matches_none;
    multipass_counts_match_cpu => multipass_counts_match_cpu;
    mip_skipping_renders_the_none_image_with_fewer_samples => mip_skipping_renders_the_none_image_with_fewer_samples;
}

/// The CPU twin of MIP skipping skips only samples that cannot raise the maximum (audited at
/// every sample of every ray), skips a good share, and renders the `none` image.
#[test]
fn mip_skips_only_samples_that_cannot_raise_the_maximum() {
    let sc = mip_head();
    let none = frame_of(BackendKind::Cpu, &sc, SkipMode::None, Passes::Single, true);
    for skip in [SkipMode::Block, SkipMode::NnOctant] {
        let mut s = sc.clone();
        s.skip = skip;
        let a = volcast::backend::cpu::audit_skips(&s);
        assert!(a.skipped > 1000, "{}: MIP must skip something ({a:?})", skip.name());
        assert_eq!(a.visible_skipped, 0, "{}: skipped samples above the running maximum ({a:?})", skip.name());
        let f = frame_of(BackendKind::Cpu, &sc, skip, Passes::Single, true);
        assert!(f.rgb == none.rgb, "{}: the CPU's MIP image differs from none", skip.name());
        assert!(
            f.counters.samples < none.counters.samples,
            "{}: {} samples, none {}",
            skip.name(),
            f.counters.samples,
            none.counters.samples
        );
    }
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

/// nn-octant's three ways of reading its maps (`nn_octant_bind`): the atlas (the default: one
/// texture, octant o at z offset o x cells), the frame's map bound once (the thesis binds one
/// map per view; only where every ray of the frame has that octant) and one of 8 per probe,
/// render exactly the same image and counts, single and multi-pass, compute and fragment,
/// since they read the same values; a view whose rays span octants keeps the per-probe choice
/// under `frame`.
#[test]
fn octant_map_lookups_render_the_per_ray_image_exactly() {
    use volcast::backend::wgpu::{Readback, WgpuBackend};
    use volcast::layout::OctantLookup;
    use volcast::scene::OctantBind;
    let mut b = WgpuBackend::new().unwrap();
    let mut sc = sparse_scene();
    sc.camera = look_from([1.4, 1.2, 1.6], 30.0);
    sc.skip = SkipMode::NnOctant;
    // Known answers: every ray of this view points to -x, -y, -z (octant 7); straight down the
    // z axis the rays' x and y change sign across the image; orthographic rays are parallel.
    assert_eq!(sc.frame_octant(), Some(7));
    let mut axis = sc.clone();
    axis.camera = look_from([0.0, 0.0, 2.0], 30.0);
    assert_eq!(axis.frame_octant(), None);
    let mut ortho = sc.clone();
    ortho.camera = ortho_from([-1.0, 1.0, 1.0], 1.0);
    assert_eq!(ortho.frame_octant(), Some(0b110));
    for s in [&sc, &axis, &ortho] {
        for passes in [Passes::Single, Passes::Multi] {
            let mut f = s.clone();
            f.passes = passes;
            f.octant_bind = OctantBind::Ray;
            let per_ray = b.render_with(&f, Readback::Full).unwrap();
            assert_eq!(b.last_key.unwrap().octant, OctantLookup::Switch);
            let frag_ray = b.render_fragment(&f, Readback::Full).unwrap();
            for bind in [OctantBind::Atlas, OctantBind::Frame] {
                f.octant_bind = bind;
                let other = b.render_with(&f, Readback::Full).unwrap();
                let expect = match bind {
                    OctantBind::Atlas => OctantLookup::Atlas,
                    _ if s.frame_octant().is_some() => OctantLookup::Bound,
                    _ => OctantLookup::Switch,
                };
                assert_eq!(b.last_key.unwrap().octant, expect, "{} {passes:?}", bind.name());
                let frag = b.render_fragment(&f, Readback::Full).unwrap();
                let what = format!("{} {:?} {passes:?}", bind.name(), s.frame_octant());
                assert!(other.rgb == per_ray.rgb, "{what}: compute image differs");
                assert_eq!(other.counters, per_ray.counters, "{what}: compute counts");
                assert_eq!(other.passes, per_ray.passes, "{what}: pass counts");
                assert!(frag.rgb == frag_ray.rgb, "{what}: fragment image differs");
                assert_eq!(frag.counters, frag_ray.counters, "{what}: fragment counts");
            }
        }
    }
}
