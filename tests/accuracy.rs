//! The accuracy options of `[render]` (docs/ACCURACY.md): pre-integrated segments, jittered
//! sample positions, the volume's stored precision and the iso refinement's step count. Each is
//! checked against the CPU reference under the same setting on every GPU backend, against a
//! known answer where the rule has one, for every skip mode's image, and in the scene file.

use crate::common;
use common::tolerance::*;
use common::*;
use volcast::backend::cpu::audit_skips;
use volcast::backend::BackendKind;
use volcast::compare::diff;
use volcast::scene::{Filter, Integration, Jitter, Mode, Passes, Precision, SkipMode};
use volcast::transfer::preint::{rescale, segment, Segment, PREINT_SIDE};
use volcast::transfer::TransferFunction;
use volcast::volume::procedural;
use volcast::{Frame, Scene};

/// A TF with a sharp opacity ramp (0.1 in s from 0 to 0.6): the case pre-integration is for.
fn sharp_tf() -> TransferFunction {
    TransferFunction::new(vec![
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [0.45, 0.0, 0.0, 0.0, 0.0],
        [0.55, 1.0, 0.6, 0.2, 0.6],
        [0.7, 0.2, 0.5, 1.0, 0.3],
        [1.0, 1.0, 1.0, 1.0, 0.9],
    ])
    .unwrap()
}

/// The sphere phantom (s falls smoothly from the centre) under `tf`, exact filter.
fn sphere(tf: TransferFunction, size: u32) -> Scene {
    let vol = procedural::phantom("sphere", [32, 32, 32]).unwrap();
    let mut sc = scene(vol, look_from([1.3, 0.9, 1.1], 40.0), size);
    sc.transfer = tf;
    sc.filter = Filter::Exact;
    sc
}

fn preintegrated(mut sc: Scene, step: f64) -> Scene {
    sc.integration = Integration::Preintegrated;
    sc.step = step;
    sc
}

fn jittered(mut sc: Scene, seed: u32) -> Scene {
    sc.jitter = Jitter { on: true, seed };
    sc
}

/// 32x32: the skip-mode checks render twelve frames a backend.
fn small(mut sc: Scene) -> Scene {
    sc.width = 32;
    sc.height = 32;
    sc
}

fn check(kind: BackendKind, got: &Frame, want: &Frame, tol: &volcast::compare::Tolerance, what: &str) {
    assert_finite(got, what);
    let d = diff(got, want, tol);
    assert!(d.within(tol), "{}: {what}: {d:?}", kind.name());
}

// ------------------------------------------------------------------ pre-integration: the rule

/// A segment whose ends hold the same value has a constant integrand: it is exactly the
/// midpoint rule's segment (model section 4), opacity 1 included.
#[test]
fn preintegrated_segment_with_equal_ends_is_the_midpoint_segment() {
    let tf = sharp_tf();
    for s in [0.0, 0.3, 0.5, 0.52, 0.61, 0.9, 1.0] {
        for rel_len in [0.05, 0.5, 1.0, 4.0] {
            let c = tf.eval(s);
            let alpha = 1.0 - (1.0 - c[3]).powf(rel_len);
            let seg = segment(&tf, s, s, rel_len);
            assert!((seg.alpha - alpha).abs() <= 1e-15, "s {s}, L {rel_len}: {} vs {alpha}", seg.alpha);
            for (ch, (got, colour)) in seg.rgb.iter().zip(c).enumerate() {
                assert!((got - colour * alpha).abs() <= 1e-15, "s {s}, L {rel_len}, channel {ch}");
            }
        }
    }
    let opaque = TransferFunction::constant([0.2, 0.4, 0.6, 1.0]);
    let seg = segment(&opaque, 0.3, 0.3, 0.01);
    assert_eq!(seg.alpha, 1.0);
    assert_eq!(seg.rgb, [0.2, 0.4, 0.6]);
}

/// Against a closed form: under a TF of constant colour c and opacity a linear in s from 0 to
/// 1, a segment from s = 0 to s = 1 of L reference lengths has optical depth
/// L * integral_0^1 -ln(1 - 0.9 s) ds, so opacity 1 - exp(-that) and colour c times it; and a
/// shorter segment's opacity is the rescaled one's exactly (a linear ramp's depth grows with
/// its length), its colour too where the colour is constant.
#[test]
fn preintegrated_segment_matches_the_closed_form_and_rescales_exactly() {
    let tf = TransferFunction::new(vec![[0.0, 0.3, 0.6, 0.9, 0.0], [1.0, 0.3, 0.6, 0.9, 0.9]]).unwrap();
    // integral_0^1 -ln(1 - k s) ds = ((1 - k) ln(1 - k) + k) / k, k = 0.9.
    let k: f64 = 0.9;
    let depth = ((1.0 - k) * (1.0 - k).ln() + k) / k;
    for rel_len in [0.25, 1.0, 3.0] {
        let want = 1.0 - (-depth * rel_len).exp();
        let seg = segment(&tf, 0.0, 1.0, rel_len);
        assert!((seg.alpha - want).abs() < 1e-6, "L {rel_len}: {} vs closed form {want}", seg.alpha);
        assert!((seg.rgb[1] - 0.6 * want).abs() < 1e-6, "L {rel_len}: colour {:?}", seg.rgb);
        let short = rescale(segment(&tf, 0.0, 1.0, 1.0), rel_len);
        assert!((short.alpha - seg.alpha).abs() < 1e-6, "rescaled to {rel_len}: {} vs {}", short.alpha, seg.alpha);
        assert!((short.rgb[2] - seg.rgb[2]).abs() < 1e-6);
    }
    assert_eq!(rescale(Segment { rgb: [0.0; 3], alpha: 0.0 }, 0.5).alpha, 0.0);
}

/// The GPU's table (wgpu builds it on every pre-integrated frame) against the rule at its
/// entries: the diagonal is the midpoint segment to f32 rounding, the rest within
/// `PREINT_TABLE_TOL` (the build integrates through the baked table in f32 substeps).
#[test]
fn wgpu_preintegration_table_matches_the_rule_at_its_entries() {
    let sc = preintegrated(sphere(sharp_tf(), 8), 1.0);
    let mut b = volcast::backend::wgpu::WgpuBackend::new().unwrap();
    volcast::Backend::render(&mut b, &sc).unwrap();
    let table = b.preint_table().expect("a pre-integrated frame builds the table");
    assert_eq!(table.len(), PREINT_SIDE * PREINT_SIDE);
    let last = (PREINT_SIDE - 1) as f64;
    let mut worst: f64 = 0.0;
    for j in (0..PREINT_SIDE).step_by(5) {
        for i in (0..PREINT_SIDE).step_by(3) {
            let want = segment(&sc.transfer, i as f64 / last, j as f64 / last, sc.step);
            let got = table[i + PREINT_SIDE * j];
            let err =
                (got[3] as f64 - want.alpha).abs().max((0..3).map(|c| (got[c] as f64 - want.rgb[c]).abs()).fold(0.0, f64::max));
            if i == j {
                assert!(err < 2e-6, "diagonal entry {i}: {got:?} vs {want:?}");
            }
            worst = worst.max(err);
        }
    }
    assert!(worst < PREINT_TABLE_TOL, "worst table entry off by {worst}");
}

// ------------------------------------------------------------ pre-integration: every backend

/// Pre-integrated frames against the CPU's f64 integral of the same rule, at a fine and a
/// coarse step, single and multi-pass; a constant volume on a table entry (s = 100 / 255) is a
/// known answer: its segments have equal ends, so the image is the midpoint rule's.
fn preintegration_matches_the_cpu_reference(kind: BackendKind) {
    for step in [0.5, 2.0] {
        for passes in [Passes::Single, Passes::Multi] {
            let mut sc = preintegrated(sphere(sharp_tf(), 32), step);
            sc.passes = passes;
            check(kind, &render(kind, &sc), &cpu(&sc), &PREINT_GPU_CPU_TOL, &format!("step {step}, {passes:?}"));
        }
    }
    let mut flat = scene(uniform_u8([12, 12, 12], 100), look_from([1.1, 0.8, 1.4], 40.0), 24);
    flat.transfer = sharp_tf();
    flat.filter = Filter::Exact;
    let mid = render(kind, &flat);
    let pre = render(kind, &preintegrated(flat.clone(), 0.5));
    check(kind, &pre, &mid, &GPU_CPU_EXACT_TOL, "constant volume: pre-integrated vs midpoint");
    check(kind, &pre, &cpu(&flat), &GPU_CPU_EXACT_TOL, "constant volume: pre-integrated vs the CPU's midpoint");
}

/// Pre-integrated, every skip mode renders the `none` image (the skip is asked at segment
/// boundaries and the classification widened to the table's grid).
fn preintegrated_skip_modes_render_the_none_image(kind: BackendKind) {
    let mut sc = preintegrated(small(sparse_scene()), 1.0);
    sc.transfer = sharp_tf();
    assert_skip_modes_render_the_none_image(kind, &sc);
}

// ------------------------------------------------------------------------------------ jitter

/// Jittered frames against the CPU under the same seed; another seed moves the samples by more
/// than the bound (so the seed reaches the GPU), and jitter-free it is the midpoint image.
fn jitter_matches_the_cpu_reference(kind: BackendKind) {
    let base = sphere(sharp_tf(), 32);
    for passes in [Passes::Single, Passes::Multi] {
        let mut sc = jittered(base.clone(), 7);
        sc.passes = passes;
        check(kind, &render(kind, &sc), &cpu(&sc), &GPU_CPU_EXACT_TOL, &format!("seed 7, {passes:?}"));
    }
    let a = render(kind, &jittered(base.clone(), 7));
    let b = cpu(&jittered(base.clone(), 8));
    let d = diff(&a, &b, &GPU_CPU_EXACT_TOL);
    assert!(d.max > 100.0 * GPU_CPU_EXACT_TOL.max, "{}: seeds 7 and 8 render alike: {d:?}", kind.name());
    let mut iso = base.clone();
    iso.mode = Mode::Iso;
    iso.iso = vec![volcast::scene::IsoSurface { value: 0.55, color: [0.9, 0.8, 0.6], opacity: 1.0 }];
    let iso = jittered(iso, 3);
    check(kind, &render(kind, &iso), &cpu(&iso), &ISO_GPU_CPU_EXACT_TOL, "jittered iso");
}

/// Jittered, every skip mode renders the `none` image, single and multi-pass.
fn jitter_skip_modes_render_the_none_image(kind: BackendKind) {
    assert_skip_modes_render_the_none_image(kind, &jittered(small(sparse_scene()), 11));
}

// --------------------------------------------------------------------------------- precision

/// Each stored precision of a float volume against the CPU rendering the same stored values;
/// u8 storage differs from native by more than the bound (the conversion reached the GPU).
fn precision_matches_the_cpu_reference(kind: BackendKind) {
    let base = sphere(sharp_tf(), 32);
    let native = render(kind, &base);
    for p in [Precision::U8, Precision::U16, Precision::F16, Precision::F32] {
        let sc = base.clone().with_precision(p).unwrap();
        let got = render(kind, &sc);
        check(kind, &got, &cpu(&sc), &GPU_CPU_EXACT_TOL, p.name());
        if p == Precision::U8 {
            let d = diff(&got, &native, &GPU_CPU_EXACT_TOL);
            assert!(d.max > 10.0 * GPU_CPU_EXACT_TOL.max, "{}: u8 storage renders as native: {d:?}", kind.name());
        }
    }
}

// --------------------------------------------------------------------------- iso refinement

/// `iso_refine = n` takes n bisection steps on every backend: at 2 the hit depths move from the
/// refined ones by a visible fraction of the step, and the GPUs still agree with the CPU.
fn iso_refine_steps_reach_every_backend(kind: BackendKind) {
    let mut sc = sphere(sharp_tf(), 32);
    sc.mode = Mode::Iso;
    sc.step = 2.0;
    sc.iso = vec![volcast::scene::IsoSurface { value: 0.5, color: [0.9, 0.8, 0.6], opacity: 1.0 }];
    let refined = cpu(&sc);
    sc.iso_refine = Some(2);
    let coarse = render(kind, &sc);
    check(kind, &coarse, &cpu(&sc), &ISO_GPU_CPU_EXACT_TOL, "iso_refine = 2");
    let (a, b) = (coarse.depth.as_ref().unwrap(), refined.depth.as_ref().unwrap());
    let moved = a.iter().zip(b).filter(|(x, y)| x.is_finite() && y.is_finite() && (**x - **y).abs() > 1e-4).count();
    assert!(moved > 10, "{}: 2 bisection steps put {moved} hits off the refined ones", kind.name());
}

for_each_gpu_backend! {
    preintegration_matches_the_cpu_reference => preintegration_matches_the_cpu_reference;
    preintegrated_skip_modes_render_the_none_image => preintegrated_skip_modes_render_the_none_image;
    jitter_matches_the_cpu_reference => jitter_matches_the_cpu_reference;
    jitter_skip_modes_render_the_none_image => jitter_skip_modes_render_the_none_image;
    precision_matches_the_cpu_reference => precision_matches_the_cpu_reference;
    iso_refine_steps_reach_every_backend => iso_refine_steps_reach_every_backend;
}

// ------------------------------------------------------------------------------ CPU and file

/// The brute-force audit of skips asked at segment boundaries, against the pre-integration
/// table's grid: nothing a lookup could see is skipped.
#[test]
fn no_skip_structure_skips_a_visible_preintegrated_segment() {
    for skip in [SkipMode::Block, SkipMode::NnOmni, SkipMode::NnOctant] {
        let mut sc = preintegrated(sparse_scene(), 1.0);
        sc.transfer = sharp_tf();
        sc.skip = skip;
        sc.width = 24;
        sc.height = 24;
        let a = audit_skips(&sc);
        assert!(a.skipped > 0, "{}: nothing skipped, so nothing was audited", skip.name());
        assert_eq!(a.visible_skipped, 0, "{}: {a:?}", skip.name());
    }
}

/// u8 and u16 storage hold round(s * 255) and round(s * 65535) of the windowed value, f16 the
/// half nearest s, unclamped; native changes nothing.
#[test]
fn stored_precision_holds_the_quantised_normalised_values() {
    let vol = procedural::from_fn("ramp", [8, 4, 4], |p| 10.0 + 20.0 * p[0]).unwrap();
    let mut sc = Scene::new(vol);
    sc.window = volcast::volume::Window { lo: 0.0, hi: 25.0 };
    let s_of = |v: f64| (v / 25.0).clamp(0.0, 1.0);
    let source = sc.volume.clone();
    let u8s = sc.clone().with_precision(Precision::U8).unwrap();
    let u16s = sc.clone().with_precision(Precision::U16).unwrap();
    let f16s = sc.clone().with_precision(Precision::F16).unwrap();
    for i in 0..source.data.len() {
        let v = source.data.get(i);
        assert_eq!(u8s.volume.data.get(i), (s_of(v) * 255.0).round());
        assert_eq!(u16s.volume.data.get(i), (s_of(v) * 65535.0).round());
        let h = half::f16::from_f64(v / 25.0).to_f64();
        assert_eq!(f16s.volume.data.get(i), h, "f16 keeps s unclamped");
    }
    let native = sc.clone().with_precision(Precision::Native).unwrap();
    assert!(std::sync::Arc::ptr_eq(&native.volume, &sc.volume));
}

/// The options' errors name the key and say why.
#[test]
fn accuracy_keys_outside_their_rules_are_errors_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let head = "[volume]\nphantom = \"sphere\"\nsize = 8\n[render]\n";
    for (body, want) in [
        ("mode = \"mip\"\nintegration = \"preintegrated\"\n", "integration = \"preintegrated\""),
        ("integration = \"preintegrated\"\njitter = true\n", "jitter"),
        ("jitter_seed = 3\n", "jitter_seed needs jitter = true"),
        ("iso_refine = 4\n", "iso_refine needs mode = \"iso\""),
        ("precision = \"f8\"\n", "precision"),
        ("integration = \"simpson\"\n", "integration"),
    ] {
        let path = dir.path().join("s.toml");
        std::fs::write(&path, format!("{head}{body}")).unwrap();
        let msg = volcast::error::chain(&Scene::from_file(&path).expect_err(body));
        assert!(msg.contains(want), "{body}: {msg}");
        assert!(msg.contains("s.toml"), "{msg} should name the file");
    }
    let path = dir.path().join("ok.toml");
    std::fs::write(&path, format!("{head}integration = \"preintegrated\"\nprecision = \"u8\"\nstep = 2\n")).unwrap();
    let sc = Scene::from_file(&path).unwrap();
    assert_eq!((sc.integration, sc.precision), (Integration::Preintegrated, Precision::U8));
}
