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
