//! The fragment (raster) path against the compute path on the same device: images, counts,
//! the invocations that only the raster path has, its occlusion-query early stop, the camera
//! inside the box (back faces), row padding of the readback, and the up-front texture limit.
//! (Every claim against the CPU reference runs on the fragment path too, through
//! `for_each_gpu_backend!` in agreement.rs, known_answers.rs, hard_cases.rs, skip_safety.rs.)

use crate::common;
use common::tolerance::FRAGMENT_COMPUTE_TOL;
use common::*;
use volcast::backend::wgpu::{Readback, WgpuBackend};
use volcast::backend::Frame;
use volcast::compare::compare;
use volcast::scene::{Filter, Mode, Passes, SkipMode};
use volcast::transfer::TransferFunction;
use volcast::Scene;

fn sparse_scene(size: u32) -> Scene {
    let vol = volcast::volume::procedural::phantom("marschner-lobb", [33, 33, 33]).unwrap();
    let mut sc = scene(vol, look_from([1.1, 0.7, 1.4], 40.0), size);
    sc.transfer = TransferFunction::new(vec![
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [0.55, 0.0, 0.0, 0.0, 0.0],
        [0.7, 0.9, 0.6, 0.3, 0.3],
        [1.0, 1.0, 1.0, 1.0, 0.9],
    ])
    .unwrap();
    sc
}

fn both(b: &mut WgpuBackend, sc: &Scene) -> (Frame, Frame) {
    let c = b.render_with(sc, Readback::Full).expect("compute frame");
    let f = b.render_fragment(sc, Readback::Full).expect("fragment frame");
    (c, f)
}

fn assert_same(c: &Frame, f: &Frame, what: &str) {
    let cmp = compare(f, c, FRAGMENT_COMPUTE_TOL, ("fragment", "compute"));
    if let Err(m) = cmp.check(&format!("fragment-vs-compute-{what}")) {
        panic!("{what}: {m}");
    }
    // Same functions, same positions, same device: every counter is equal, pass by pass.
    assert_eq!(f.counters, c.counters, "{what}: counters");
    assert_eq!(f.passes, c.passes, "{what}: per-pass counts");
}

#[test]
fn fragment_matches_compute_in_every_mode_skip_and_pass_structure() {
    let mut b = WgpuBackend::new().unwrap();
    let base = sparse_scene(40);
    for mode in [Mode::Composite, Mode::Mip, Mode::Xray] {
        for filter in [Filter::Hardware, Filter::Exact] {
            for skip in SkipMode::ALL {
                for passes in [Passes::Single, Passes::Multi] {
                    let mut sc = base.clone();
                    (sc.mode, sc.filter, sc.skip, sc.passes) = (mode, filter, skip, passes);
                    let (c, f) = both(&mut b, &sc);
                    assert_same(&c, &f, &format!("{}-{filter:?}-{}-{passes:?}", mode.name(), skip.name()));
                }
            }
        }
    }
}

#[test]
fn fragment_matches_compute_on_shared_volumes() {
    let Some(dir) = shared_volumes() else { return };
    let mut b = WgpuBackend::new().unwrap();
    for file in ["neghip_66x66x66_uint8.nhdr", "engine_256x256x128_uint8.nhdr"] {
        let vol = volcast::volume::nrrd::load(&dir.join(file)).unwrap();
        let mut sc = scene(vol, look_from([1.2, 0.9, 1.4], 40.0), 48);
        sc.camera.up = glam::DVec3::Z;
        sc.transfer =
            TransferFunction::new(vec![[0.0, 0.0, 0.0, 0.0, 0.0], [0.1, 0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0, 1.0]]).unwrap();
        for skip in [SkipMode::Ert, SkipMode::Block, SkipMode::NnOctant] {
            for passes in [Passes::Single, Passes::Multi] {
                (sc.skip, sc.passes) = (skip, passes);
                let (c, f) = both(&mut b, &sc);
                assert_same(&c, &f, &format!("{file}-{}-{passes:?}", skip.name()));
            }
        }
    }
}

/// The intermediate pass writes depth, so the depth test cannot cull it (the thesis's early-z
/// limitation, which its depth-bounds test lifted): it is invoked for every pixel the proxy box
/// covers in every pass run, exactly the pixels the single-pass proxy covers. The main pass,
/// with the early depth test forced, is invoked exactly for the rays it processes.
#[test]
fn intermediate_runs_on_every_covered_pixel_and_main_only_on_due_rays() {
    let mut b = WgpuBackend::new().unwrap();
    let mut sc = sparse_scene(40);
    sc.passes = Passes::Single;
    let single = b.render_fragment(&sc, Readback::CountersOnly).unwrap();
    let covered = single.fragment.as_ref().unwrap().single_invocations;
    assert!(covered >= single.counters.hits, "the proxy must cover every hit pixel");
    assert!(covered < (40 * 40) as u64, "the proxy box covers only part of this view");
    for skip in [SkipMode::None, SkipMode::Ert, SkipMode::NnOmni] {
        sc.skip = skip;
        sc.passes = Passes::Multi;
        let f = b.render_fragment(&sc, Readback::CountersOnly).unwrap();
        let st = f.fragment.as_ref().unwrap();
        for p in 0..f.passes.len() {
            let expect = if (p as u32) < st.passes_run { covered } else { 0 };
            assert_eq!(st.intermediate_invocations[p], expect, "{} pass {p}", skip.name());
            if st.early_depth_test {
                assert_eq!(st.main_invocations[p], f.passes[p].main, "{} pass {p}: main invocations", skip.name());
            } else {
                assert!(st.main_invocations[p] >= f.passes[p].main);
            }
            if !st.main_occlusion.is_empty() {
                // Occlusion results are only guaranteed zero / non-zero.
                assert_eq!(st.main_occlusion[p] > 0, f.passes[p].main > 0, "{} pass {p}: occlusion", skip.name());
            }
        }
    }
}

/// The occlusion probe stops the frame once no ray is left: the passes it skipped had no work
/// in the compute path (which runs them all; trailing empty passes are dropped from the
/// counts), and it stops within one probe interval (8 passes) of the last pass with work.
#[test]
fn occlusion_probe_stops_after_the_last_ray_and_loses_no_work() {
    let mut b = WgpuBackend::new().unwrap();
    let mut sc = sparse_scene(40);
    sc.passes = Passes::Multi;
    sc.skip = SkipMode::Ert;
    // Opaque enough that most rays terminate early: many trailing passes are empty.
    sc.transfer =
        TransferFunction::new(vec![[0.0, 0.0, 0.0, 0.0, 0.0], [0.3, 0.5, 0.5, 0.5, 0.5], [1.0, 1.0, 1.0, 1.0, 1.0]]).unwrap();
    let (c, f) = both(&mut b, &sc);
    let st = f.fragment.as_ref().unwrap();
    let total = sc.pass_count();
    let last_busy = c.passes.iter().rposition(|p| p.intermediate > 0 || p.main > 0).unwrap() as u32;
    assert!(st.passes_run < total, "the probe must stop early here ({} of {total})", st.passes_run);
    assert!(st.passes_run > last_busy, "stopped at {} before pass {last_busy} had work", st.passes_run);
    assert!(st.passes_run <= last_busy + 1 + 8, "stopped late: {} after last work at {last_busy}", st.passes_run);
    assert_same(&c, &f, "early-stop");
}

#[test]
fn camera_inside_the_box_draws_back_faces_and_matches_compute() {
    let mut b = WgpuBackend::new().unwrap();
    let mut sc = sparse_scene(36);
    sc.camera = look_from([0.1, 0.05, 0.2], 70.0);
    for passes in [Passes::Single, Passes::Multi] {
        sc.passes = passes;
        let (c, f) = both(&mut b, &sc);
        assert_eq!(c.counters.hits, 36 * 36, "every ray starts inside the box");
        assert_same(&c, &f, &format!("inside-{passes:?}"));
    }
}

/// 37 pixels of Rgba32Float are 592 bytes, not a multiple of the 256-byte copy row alignment:
/// the readback must strip the padding row by row.
#[test]
fn odd_width_readback_strips_row_padding() {
    let mut b = WgpuBackend::new().unwrap();
    let mut sc = sparse_scene(37);
    sc.height = 23;
    sc.passes = Passes::Single;
    let (c, f) = both(&mut b, &sc);
    assert_eq!(f.rgb.len(), 37 * 23);
    assert_same(&c, &f, "odd-width");
}

#[test]
fn image_wider_than_the_texture_limit_is_refused_up_front() {
    let mut b = WgpuBackend::new().unwrap();
    let limit = b.context().limits.max_texture_dimension_2d;
    let mut sc = sparse_scene(8);
    sc.width = limit + 1;
    sc.height = 1;
    let err = b.render_fragment(&sc, Readback::CountersOnly).expect_err("must refuse");
    let msg = err.to_string();
    assert!(msg.contains("device limit") && msg.contains(&limit.to_string()), "unclear error: {msg}");
}
