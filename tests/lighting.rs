//! Lit composite (model section 8, docs/LIGHTING.md): known answers on every backend (a linear
//! ramp, whose central differences are exact, and a flat field, whose normal is the view
//! vector), the gradient variants against the Marschner-Lobb phantom's analytic derivative,
//! every skip mode rendering the `none` image, agreement with the CPU on shared volumes, and
//! the scene file's errors.

use crate::common;
use common::tolerance::{CPU_ANALYTIC_TOL, LIT_GPU_CPU_EXACT_TOL, LIT_GPU_CPU_HARDWARE_TOL};
use common::*;
use glam::DVec3;
use volcast::backend::BackendKind;
use volcast::compare::diff;
use volcast::scene::{Filter, Gradient, Light, LightFrame, LightKind, Passes, Shading};
use volcast::transfer::TransferFunction;
use volcast::volume::procedural;
use volcast::Scene;

/// A lit scene: `scene()`'s defaults, lit by `lights` (none: the headlight).
fn lit(mut sc: Scene, shading: Shading, lights: Vec<Light>) -> Scene {
    sc.shading = Some(shading);
    sc.lights = lights;
    sc
}

fn world_light(d: [f64; 3], color: [f64; 3], specular: f64) -> Light {
    Light { kind: LightKind::Directional(DVec3::from_array(d).normalize()), frame: LightFrame::World, color, specular }
}

/// The linear ramp s = x + 1/2 (world x), an f32 phantom with window [0, 1]: g = (1, 0, 0).
fn ramp(n: u32) -> volcast::volume::Volume {
    procedural::from_fn("ramp", [n; 3], |p| (p[0] + 1.0) / 2.0).unwrap()
}

/// Orthographic rays along -z through a constant-colour, constant-opacity medium lit by one
/// world light: every sample has the same lit colour `rgb'`, so a pixel is
/// `(1 - T_end) rgb' + T_end bg` with `T_end = (1 - a)^(L / dref)`. The ramp's gradient is
/// exact for both variants away from the x faces, so this is a closed form of the normal.
fn ramp_known_answer(kind: BackendKind) {
    let n = 32;
    let mut sc = scene(ramp(n), ortho_from([0.0, 0.0, 2.0], 0.3), 33);
    sc.filter = Filter::Exact;
    let (rgb, a) = ([0.8, 0.6, 0.4], 0.05);
    sc.transfer = TransferFunction::constant([rgb[0], rgb[1], rgb[2], a]);
    sc.termination = 1.0;
    let light = world_light([-1.0, 0.5, 1.0], [1.0, 0.9, 0.8], 0.7);
    for gradient in [Gradient::Central, Gradient::Precomputed] {
        let sh = Shading { ambient: 0.15, diffuse: 0.7, specular: 0.4, shininess: 8.0, gradient };
        let s = lit(sc.clone(), sh, vec![light]);
        let f = render(kind, &s);
        // Closed form: v = +z, g = (1, 0, 0) so m = -g (m . v = 0: no flip), n = normalize(m + eps v).
        let dref = s.volume.reference_length();
        let v = DVec3::Z;
        let nrm = volcast::backend::cpu::shade_normal(DVec3::X, v, 1e-3 / dref);
        let wl = s.world_lights();
        let lit_rgb = volcast::backend::cpu::blinn_phong(&sh, &wl, DVec3::from_array(rgb), DVec3::ZERO, nrm, v);
        let t_end = (1.0f64 - a).powf(1.0 / dref);
        let expect = (1.0 - t_end) * lit_rgb + t_end * DVec3::from_array(s.background);
        // Pixels whose central differences stay inside the ramp (1.5 voxels from the x faces).
        let mut worst: f64 = 0.0;
        for py in 4..29 {
            for px in 4..29 {
                let p = f.pixel(px, py);
                for c in 0..3 {
                    worst = worst.max((p[c] as f64 - expect[c]).abs());
                }
            }
        }
        eprintln!("{} {gradient:?}: expect {expect:?}, worst |diff| {worst:.2e}", kind.name());
        let bound = if kind == BackendKind::Cpu { CPU_ANALYTIC_TOL.max } else { LIT_GPU_CPU_EXACT_TOL.max };
        assert!(worst <= bound, "{} {gradient:?}: worst {worst:e} > {bound:e}", kind.name());
    }
}

/// A flat field has no gradient: the normal is the view vector (no NaN anywhere), so with the
/// headlight along an orthographic view `n . l = 1` and `h = v`: `rgb' = rgb (ka + kd) + ks`.
fn flat_field_normal_is_view_vector(kind: BackendKind) {
    let mut sc = scene(uniform_u8([9, 9, 9], 120), ortho_from([0.3, 0.2, 2.0], 0.25), 17);
    sc.camera.target = DVec3::new(0.3, 0.2, 0.0);
    sc.filter = Filter::Exact;
    let (rgb, a) = ([0.5, 0.7, 0.9], 0.1);
    sc.transfer = TransferFunction::constant([rgb[0], rgb[1], rgb[2], a]);
    sc.termination = 1.0;
    let sh = Shading { ambient: 0.1, diffuse: 0.6, specular: 0.25, shininess: 20.0, gradient: Gradient::Central };
    let s = lit(sc, sh, vec![]);
    let f = render(kind, &s);
    assert_finite(&f, kind.name());
    let dref = s.volume.reference_length();
    let t_end = (1.0f64 - a).powf(1.0 / dref);
    let lit_rgb = DVec3::from_array(rgb) * (sh.ambient + sh.diffuse) + DVec3::splat(sh.specular);
    let expect = (1.0 - t_end) * lit_rgb + t_end * DVec3::from_array(s.background);
    let p = f.pixel(8, 8);
    let worst = (0..3).map(|c| (p[c] as f64 - expect[c]).abs()).fold(0.0, f64::max);
    let bound = if kind == BackendKind::Cpu { CPU_ANALYTIC_TOL.max } else { LIT_GPU_CPU_EXACT_TOL.max };
    assert!(worst <= bound, "{}: {p:?} vs {expect:?}", kind.name());
}

for_each_backend! {
    ramp_lit_by_one_light_matches_its_closed_form => ramp_known_answer;
    flat_field_normal_is_the_view_vector => flat_field_normal_is_view_vector;
}

/// Marschner and Lobb's signal (1994), the standard test of gradient reconstruction: f over the
/// cube [-1, 1]^3 (world = cube / 2) and its analytic gradient in world units.
fn marschner_lobb_gradient(p: DVec3) -> DVec3 {
    use std::f64::consts::PI;
    let (fm, alpha) = (6.0, 0.25);
    let r = (p.x * p.x + p.y * p.y).sqrt();
    let inner = 2.0 * PI * fm * (PI * r / 2.0).cos();
    let drho_dr = -inner.sin() * 2.0 * PI * fm * -(PI * r / 2.0).sin() * PI / 2.0;
    let k = 1.0 / (2.0 * (1.0 + alpha));
    let gz = -(PI * p.z / 2.0).cos() * PI / 2.0 * k;
    let gr = alpha * drho_dr * k;
    let (gx, gy) = if r > 0.0 { (gr * p.x / r, gr * p.y / r) } else { (0.0, 0.0) };
    // d/d(world) = 2 d/d(cube).
    DVec3::new(gx, gy, gz) * 2.0
}

/// Deterministic points inside the cube (xorshift), away from the faces.
fn interior_points(count: usize) -> Vec<DVec3> {
    let mut rng = 0x1234_5678u64;
    let mut next = || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..count).map(|_| DVec3::new(next(), next(), next()) * 1.6 - DVec3::splat(0.8)).collect()
}

/// The model's gradient on Marschner-Lobb against the analytic derivative: the mean angle of
/// the normal at 41^3 (the signal sits near the grid's Nyquist rate by design) and at 81^3,
/// where it must have fallen as the square of the voxel size (about 4x per halving) does.
/// And the precomputed variant equals the model away from the faces, to rounding: central
/// differences one voxel wide of a trilinear interpolant are exactly the trilinear
/// interpolation of the voxel-centre central differences (docs/LIGHTING.md section 5).
#[test]
fn marschner_lobb_gradients_converge_and_the_variants_agree_inside() {
    let mut mean = Vec::new();
    for n in [41, 81] {
        let sc = Scene::new(procedural::phantom("marschner-lobb", [n; 3]).unwrap());
        let (mut err, mut count, mut variant_gap) = (0.0, 0, 0.0f64);
        for p in interior_points(3000) {
            let g = marschner_lobb_gradient(p);
            if g.length() < 0.5 {
                continue;
            }
            count += 1;
            let c = volcast::backend::cpu::gradient_at(&sc, p * 0.5, Gradient::Central);
            let q = volcast::backend::cpu::gradient_at(&sc, p * 0.5, Gradient::Precomputed);
            err += c.normalize().angle_between(g.normalize()).to_degrees();
            variant_gap = variant_gap.max((c - q).length() / c.length());
        }
        let m = err / count as f64;
        eprintln!(
            "Marschner-Lobb {n}^3: mean normal error {m:.2} deg over {count} points; central vs precomputed {variant_gap:.1e}"
        );
        assert!(variant_gap < 1e-9, "{n}^3: the variants differ by {variant_gap:e} inside the volume");
        mean.push(m);
    }
    assert!(mean[0] < ML_41_MEAN_DEG && mean[1] < ML_81_MEAN_DEG, "mean errors {mean:?} deg");
    assert!(mean[1] < mean[0] / 4.0, "the error must fall with the voxel size: {mean:?}");
}

/// Mean normal error of the model's gradient on Marschner-Lobb at 41^3; measured 26 degrees
/// (trilinear reconstruction aliases its rings: the classic result).
const ML_41_MEAN_DEG: f64 = 32.0;
/// The same at 81^3; measured 4.8 degrees.
const ML_81_MEAN_DEG: f64 = 5.5;

/// What storing the precomputed gradients costs: the angle between each voxel's f64 gradient
/// and its rgba16float copy (what the GPUs store) or an rgba8snorm one (half the bytes), on the
/// Marschner-Lobb phantom and, when the shared data is there, the engine.
#[test]
fn gradient_storage_error_of_f16_and_snorm8() {
    let q16 = |x: f64| half::f16::from_f64(x).to_f64();
    let q8 = |x: f64| (x.clamp(-1.0, 1.0) * 127.0).round() / 127.0;
    let mut scenes = vec![("marschner-lobb 41^3", Scene::new(procedural::phantom("marschner-lobb", [41; 3]).unwrap()))];
    if let Some(dir) = shared_volumes() {
        scenes.push(("engine", Scene::new(volcast::volume::load(&dir.join("engine_256x256x128_uint8.nhdr")).unwrap())));
    }
    for (name, sc) in scenes {
        let d = sc.volume.dims;
        let (mut e16, mut e8, mut n) = (0.0f64, 0.0f64, 0);
        let (mut m16, mut m8) = (0.0f64, 0.0f64);
        for k in (1..d[2] - 1).step_by(3) {
            for j in (1..d[1] - 1).step_by(3) {
                for i in (1..d[0] - 1).step_by(3) {
                    let g = volcast::backend::cpu::voxel_gradient(&sc, [i, j, k]);
                    // Where the field is flat the normal is the view vector whatever is stored.
                    if g.length() < 1e-2 {
                        continue;
                    }
                    let a16 = g.map(q16).normalize_or_zero().angle_between(g.normalize()).to_degrees();
                    let a8 = g.map(q8).normalize_or_zero().angle_between(g.normalize()).to_degrees();
                    e16 += a16;
                    e8 += a8;
                    m16 = m16.max(a16);
                    m8 = m8.max(a8);
                    n += 1;
                }
            }
        }
        let (e16, e8) = (e16 / n as f64, e8 / n as f64);
        eprintln!("{name}: {n} voxels; rgba16float mean {e16:.3} max {m16:.3} deg; rgba8snorm mean {e8:.3} max {m8:.3} deg");
        assert!(e16 < F16_GRADIENT_MEAN_DEG, "{name}: f16 storage costs {e16} deg");
        assert!(e8 > e16, "{name}: snorm8 cannot be finer than f16");
    }
}

/// Mean angle that rgba16float storage (11 significant bits) adds to a voxel's normal where the
/// gradient is not flat (|g| >= 0.01 per voxel): ~2^-11 rad ~ 0.03 degrees at most.
const F16_GRADIENT_MEAN_DEG: f64 = 0.05;

/// A sparse lit scene on the Marschner-Lobb phantom (the skip tests' scene, lit by two lights).
fn sparse_lit() -> Scene {
    let sc = sparse_scene();
    let red = Light {
        kind: LightKind::Directional(DVec3::new(-1.0, 1.0, 1.0)),
        frame: LightFrame::Camera,
        color: [1.0, 0.3, 0.3],
        specular: 1.0,
    };
    let blue = Light {
        kind: LightKind::Directional(DVec3::new(1.0, -1.0, 1.0)),
        frame: LightFrame::Camera,
        color: [0.3, 0.3, 1.0],
        specular: 0.3,
    };
    lit(sc, Shading::default(), vec![red, blue])
}

/// Lighting changes no opacity, so no skip decision: every skip mode, single and multi-pass,
/// renders the unskipped lit image.
fn lit_skip_modes_render_the_none_image(kind: BackendKind) {
    assert_skip_modes_render_the_none_image(kind, &sparse_lit());
}

/// Lit composite against the CPU on the sparse scene, both gradient variants, exact and
/// hardware filter, single and multi-pass, and with a point light.
fn lit_composite_agrees_with_cpu(kind: BackendKind) {
    let base = sparse_lit();
    for gradient in [Gradient::Central, Gradient::Precomputed] {
        for (filter, tol) in [(Filter::Exact, LIT_GPU_CPU_EXACT_TOL), (Filter::Hardware, LIT_GPU_CPU_HARDWARE_TOL)] {
            for passes in [Passes::Single, Passes::Multi] {
                let mut s = base.clone();
                s.shading.as_mut().unwrap().gradient = gradient;
                s.filter = filter;
                s.passes = passes;
                if passes == Passes::Multi {
                    s.lights.push(Light {
                        kind: LightKind::Point(DVec3::new(0.2, 0.6, 0.9)),
                        frame: LightFrame::World,
                        color: [0.6, 0.6, 0.5],
                        specular: 1.0,
                    });
                }
                let a = cpu(&s);
                let b = render(kind, &s);
                let d = diff(&b, &a, &tol);
                eprintln!("{} {gradient:?} {filter:?} {passes:?}: {d:?}", kind.name());
                assert!(d.within(&tol), "{} {gradient:?} {filter:?} {passes:?}: {d:?}", kind.name());
            }
        }
    }
}

/// Lit composite on shared volumes of every stored type (u8, int16, float32) against the CPU.
fn lit_shared_volumes_agree_with_cpu(kind: BackendKind) {
    let Some(dir) = shared_volumes() else { return };
    for (file, tf) in [
        (
            "engine_256x256x128_uint8.nhdr",
            [[0.0, 0.0, 0.0, 0.0, 0.0], [0.35, 0.0, 0.0, 0.0, 0.0], [0.5, 0.9, 0.7, 0.5, 0.4], [1.0, 1.0, 1.0, 1.0, 0.9]],
        ),
        (
            "headsq_quarter_64x64x93_int16.nhdr",
            [[0.0, 0.0, 0.0, 0.0, 0.0], [0.2, 0.0, 0.0, 0.0, 0.0], [0.4, 0.9, 0.6, 0.4, 0.3], [1.0, 1.0, 1.0, 1.0, 0.8]],
        ),
        (
            "hydrogen_orbital_3d_64x64x64_float32.nhdr",
            [[0.0, 0.0, 0.0, 0.0, 0.0], [0.1, 0.0, 0.0, 0.0, 0.0], [0.3, 0.3, 0.6, 1.0, 0.2], [1.0, 1.0, 0.9, 0.6, 0.7]],
        ),
        (
            "bucky_32x32x32_uint8.nhdr",
            [[0.0, 0.0, 0.0, 0.0, 0.0], [0.3, 0.0, 0.0, 0.0, 0.0], [0.6, 0.8, 0.8, 0.3, 0.5], [1.0, 1.0, 1.0, 1.0, 1.0]],
        ),
    ] {
        let vol = volcast::volume::load(&dir.join(file)).unwrap();
        let mut s = scene(vol, look_from([1.2, 0.8, 1.5], 40.0), 48);
        s.transfer = TransferFunction::new(tf.to_vec()).unwrap();
        s.filter = Filter::Exact;
        s.window = s.volume.natural_window;
        let s = lit(s, Shading::default(), vec![]);
        let a = cpu(&s);
        let b = render(kind, &s);
        let d = diff(&b, &a, &LIT_GPU_CPU_EXACT_TOL);
        eprintln!("{} {file}: {d:?}", kind.name());
        assert!(d.within(&LIT_GPU_CPU_EXACT_TOL), "{} {file}: {d:?}", kind.name());
    }
}

/// Against the CPU: one module, so the macro's backend modules do not clash with the known
/// answers' (`for_each_backend!`).
mod versus_cpu {
    use super::*;
    for_each_gpu_backend! {
        lit_skip_modes_render_the_none_image => lit_skip_modes_render_the_none_image;
        lit_composite_agrees_with_cpu => lit_composite_agrees_with_cpu;
        lit_shared_volumes_agree_with_cpu => lit_shared_volumes_agree_with_cpu;
    }
}

/// Every misuse of `[shading]`, `[[light]]` and `[[iso]]` is an error that names the key (and
/// the file), never a silent default or a panic.
#[test]
fn lighting_and_iso_errors_name_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let head = "[volume]\nphantom = \"sphere\"\nsize = 8\n";
    let cases: &[(&str, &str)] = &[
        ("[render]\nmode = \"mip\"\n[shading]\n", "[shading] with [render] mode = \"mip\""),
        ("[render]\nmode = \"xray\"\n[[light]]\ndirection = [0, 0, 1]\n", "[[light]] with [render] mode = \"xray\""),
        ("[[light]]\ndirection = [0, 0, 1]\n", "needs a [shading] section"),
        ("[[iso]]\nvalue = 0.5\n", "[[iso]] needs [render] mode = \"iso\""),
        ("[render]\nmode = \"iso\"\n", "needs at least one [[iso]]"),
        ("[render]\nmode = \"iso\"\n[[iso]]\nvalue = 1.5\n", "[[iso]] 1 value = 1.5"),
        ("[render]\nmode = \"iso\"\n[[iso]]\nvalue = nan\n", "[[iso]] 1 value = NaN"),
        ("[render]\nmode = \"iso\"\n[[iso]]\ncolor = [1, 1, 1]\n", "[[iso]] 1 needs value"),
        ("[render]\nmode = \"iso\"\n[[iso]]\nvalue = 0.5\nopacity = 0\n", "[[iso]] 1 opacity = 0"),
        ("[shading]\nshininess = 0\n", "[shading] shininess = 0"),
        ("[shading]\nambient = -1\n", "[shading] ambient = -1"),
        ("[shading]\ngradient = \"sobel\"\n", "gradient"),
        ("[shading]\n[[light]]\ndirection = [0, 0, 0]\n", "[[light]] 1 direction must not be zero"),
        ("[shading]\n[[light]]\ndirection = [0, 0, 1]\nposition = [0, 0, 1]\n", "[[light]] 1 needs direction"),
        ("[shading]\n[[light]]\n", "[[light]] 1 needs direction"),
        ("[shading]\n[[light]]\nposition = [0, inf, 1]\n", "[[light]] 1 position"),
        ("[shading]\n[[light]]\ndirection = [0, 0, 1]\ncolor = [1, -1, 1]\n", "[[light]] 1 color component = -1"),
        ("[shading]\n[[light]]\ndirection = [0, 0, 1]\nfrmae = \"world\"\n", "unknown field `frmae`"),
        (
            "[render]\nmode = \"iso\"\n[[iso]]\nvalue = 0.5\n[[clip]]\nplane = [0, 0, 1, 0]\nkeep = \"inside\"\n",
            "[[clip]] with [render] mode = \"iso\"",
        ),
    ];
    for (i, (body, expect)) in cases.iter().enumerate() {
        let path = dir.path().join(format!("case{i}.toml"));
        std::fs::write(&path, format!("{head}{body}")).unwrap();
        let msg = match volcast::Scene::from_file(&path) {
            Ok(_) => panic!("case {i} ({body:?}) was accepted"),
            Err(e) => volcast::error::chain(&e),
        };
        assert!(msg.contains(expect), "case {i}: {msg:?} should contain {expect:?}");
        assert!(msg.contains(&format!("case{i}.toml")), "case {i}: {msg:?} should name the file");
    }
    let lights: String = (0..9).map(|_| "[[light]]\ndirection = [0, 0, 1]\n").collect();
    let path = dir.path().join("nine.toml");
    std::fs::write(&path, format!("{head}[shading]\n{lights}")).unwrap();
    let msg = volcast::error::chain(&volcast::Scene::from_file(&path).unwrap_err());
    assert!(msg.contains("at most 8"), "{msg}");
}
