//! Iso mode (model section 9, docs/LIGHTING.md): known answers on the sphere phantom (hit depth
//! against the analytic chord, the headlight's diffuse term against the cosine of the normal's
//! angle, nested transparent shells composited in order), the hard cases of the issue on every
//! backend, every skip mode rendering the `none` image, agreement with the CPU (colours and hit
//! depths per pixel, counts) on shared volumes, and the brute-force audit of iso skipping.

use crate::common;
use common::tolerance::{
    ISO_DEPTH_ANALYTIC, ISO_GPU_CPU_EXACT_TOL, ISO_GPU_CPU_HARDWARE_TOL, ISO_SHADING_ANALYTIC, SKIP_VS_NONE_TOL,
};
use common::*;
use glam::DVec3;
use volcast::backend::{BackendKind, Frame};
use volcast::compare::{depth_diff, diff, hit_mismatch_bound, iso_counts_within_bound};
use volcast::compare::{CROSSCHECK_ISO_DEPTH_HARDWARE_TOL, CROSSCHECK_ISO_DEPTH_TOL};
use volcast::scene::{Filter, Gradient, IsoSurface, Mode, Passes, Shading, SkipMode};
use volcast::volume::procedural;
use volcast::Scene;

/// An iso scene over `vol` with surfaces `(value, rgb, opacity)`, lit by the headlight.
fn iso_scene(
    vol: volcast::volume::Volume,
    camera: volcast::camera::Camera,
    size: u32,
    surfaces: &[(f64, [f64; 3], f64)],
) -> Scene {
    let mut sc = scene(vol, camera, size);
    sc.mode = Mode::Iso;
    sc.shading = Some(Shading::default());
    sc.iso = surfaces.iter().map(|&(value, color, opacity)| IsoSurface { value, color, opacity }).collect();
    sc.filter = Filter::Exact;
    sc
}

/// The sphere phantom's iso-surface of value v has world radius 0.45 (1 - v) (its field is
/// 1 - r / 0.9 over the cube [-1, 1]^3, which the box halves).
fn sphere_radius(v: f64) -> f64 {
    0.45 * (1.0 - v)
}

fn sphere(n: u32) -> volcast::volume::Volume {
    procedural::phantom("sphere", [n; 3]).unwrap()
}

/// Orthographic rays along -z from z = 2: a ray at lateral offset rho meets the sphere of
/// radius R at t = 2 - sqrt(R^2 - rho^2), where the radial normal (tilted towards the view by
/// the model's eps) makes a known cosine with the view; lit by the headlight alone with ka = 0,
/// kd = 1, ks = 0 and white, the pixel is that cosine. Checked at every pixel that hits within
/// 0.8 R of the centre (nearer the silhouette the depth is ill-conditioned).
fn sphere_depth_and_diffuse_are_the_closed_forms(kind: BackendKind) {
    let v = 0.5;
    let r = sphere_radius(v);
    let size = 41;
    let half = 0.3;
    let mut sc = iso_scene(sphere(64), ortho_from([0.0, 0.0, 2.0], half), size, &[(v, [1.0; 3], 1.0)]);
    sc.shading = Some(Shading { ambient: 0.0, diffuse: 1.0, specular: 0.0, shininess: 1.0, gradient: Gradient::Central });
    sc.background = [0.0; 3];
    let f = render(kind, &sc);
    let depth = f.depth.as_ref().expect("iso frames report depths");
    let (mut worst_t, mut worst_c, mut checked) = (0.0f64, 0.0f64, 0);
    for py in 0..size {
        for px in 0..size {
            let x = (2.0 * (px as f64 + 0.5) / size as f64 - 1.0) * half;
            let y = (1.0 - 2.0 * (py as f64 + 0.5) / size as f64) * half;
            let rho2 = x * x + y * y;
            let i = (py * size + px) as usize;
            if rho2 > (0.8 * r) * (0.8 * r) {
                continue;
            }
            checked += 1;
            let t = 2.0 - (r * r - rho2).sqrt();
            worst_t = worst_t.max((depth[i] as f64 - t).abs());
            // n = normalize(m + eps v) with m = -g = |g| r_hat (the field falls by 1 / 0.9 per
            // cube unit, 2 / 0.9 per world unit): the model's view bias tilts n towards v.
            let r_hat = DVec3::new(x, y, (r * r - rho2).sqrt()) / r;
            let eps = 1e-3 / sc.volume.reference_length();
            let cos = (r_hat * (2.0 / 0.9) + DVec3::Z * eps).normalize().z;
            worst_c = worst_c.max((f.rgb[i][0] as f64 - cos).abs());
        }
    }
    eprintln!("{}: {checked} pixels, worst |t - chord| {worst_t:.2e}, worst |pixel - cos| {worst_c:.2e}", kind.name());
    assert!(checked > 400);
    assert!(worst_t <= ISO_DEPTH_ANALYTIC, "{}: depth off by {worst_t:e}", kind.name());
    assert!(worst_c <= ISO_SHADING_ANALYTIC, "{}: diffuse off by {worst_c:e}", kind.name());
}

/// Two nested transparent shells seen along the axis of an odd image: the centre ray meets the
/// outer front, inner front, inner back and outer back surfaces, each with normal = view
/// vector (the field is radial), so each adds `T a rgb_k'` with `rgb' = rgb (ka + kd) + ks`.
fn nested_transparent_shells_composite_in_order(kind: BackendKind) {
    let outer = (0.3, [0.2, 0.4, 1.0], 0.5);
    let inner = (0.6, [1.0, 0.5, 0.2], 0.4);
    let sc = iso_scene(sphere(48), ortho_from([0.0, 0.0, 2.0], 0.4), 33, &[outer, inner]);
    let f = render(kind, &sc);
    let sh = Shading::default();
    let lit = |c: [f64; 3]| DVec3::from_array(c) * (sh.ambient + sh.diffuse) + DVec3::splat(sh.specular);
    let (mut c, mut t) = (DVec3::ZERO, 1.0);
    for (_, rgb, a) in [outer, inner, inner, outer] {
        c += t * a * lit(rgb);
        t *= 1.0 - a;
    }
    let expect = c + t * DVec3::from_array(sc.background);
    let p = f.pixel(16, 16);
    let worst = (0..3).map(|k| (p[k] as f64 - expect[k]).abs()).fold(0.0, f64::max);
    eprintln!("{}: centre {p:?}, expected {expect:?}", kind.name());
    assert!(worst <= ISO_SHADING_ANALYTIC, "{}: {p:?} vs {expect:?}", kind.name());
    let counts = f.iso.expect("iso counts");
    assert_eq!(counts.shaded, 0, "{}: no ray ends on a transparent shell here", kind.name());
}

/// An iso value no voxel reaches: no bracket anywhere, so every pixel is the background, bit
/// for bit, and no pixel is shaded.
fn iso_value_outside_the_data_gives_the_background(kind: BackendKind) {
    let mut sc = iso_scene(uniform_u8([12, 12, 12], 100), look_from([1.0, 0.8, 1.6], 40.0), 32, &[(0.9, [1.0; 3], 1.0)]);
    sc.window = volcast::volume::Window { lo: 0.0, hi: 255.0 };
    let f = render(kind, &sc);
    let bg = sc.background.map(|c| c as f32);
    assert!(f.rgb.iter().all(|p| *p == bg), "{}: a pixel is not the background", kind.name());
    assert_eq!(f.iso.unwrap().shaded, 0);
}

for_each_backend! {
    sphere_depth_and_diffuse_are_the_closed_forms => sphere_depth_and_diffuse_are_the_closed_forms;
    nested_transparent_shells_composite_in_order => nested_transparent_shells_composite_in_order;
    iso_value_outside_the_data_gives_the_background => iso_value_outside_the_data_gives_the_background;
}

/// A GPU iso frame against the CPU's: colours, hit depths per pixel, counts, with the same
/// bisection steps on both (Scene::with_pinned_iso_refine, as `volcast crosscheck`).
fn check_against_cpu(kind: BackendKind, sc: &Scene, what: &str) -> Frame {
    let sc = &sc.with_pinned_iso_refine();
    let a = cpu(sc);
    let b = render(kind, sc);
    assert_finite(&b, what);
    let (tol, depth_tol) = if sc.filter == Filter::Exact {
        (ISO_GPU_CPU_EXACT_TOL, CROSSCHECK_ISO_DEPTH_TOL)
    } else {
        (ISO_GPU_CPU_HARDWARE_TOL, CROSSCHECK_ISO_DEPTH_HARDWARE_TOL)
    };
    let d = diff(&b, &a, &tol);
    let dd = depth_diff(&b, &a).expect("both frames report depths");
    eprintln!("{} {what}: image {d:?}\n  depth {dd:?}\n  counts cpu {:?} gpu {:?}", kind.name(), a.iso, b.iso);
    assert!(d.within(&tol), "{} {what}: image {d:?}", kind.name());
    assert!(dd.within(&depth_tol, hit_mismatch_bound(dd.pixels)), "{} {what}: depths {dd:?}", kind.name());
    iso_counts_within_bound(&a.iso.unwrap(), &b.iso.unwrap(), a.counters.rays, sc.iso.len())
        .unwrap_or_else(|e| panic!("{} {what}: {e}", kind.name()));
    b
}

/// The hard cases, each against the CPU: the camera inside the surface, rays tangent
/// to it, a plateau of u8 voxels exactly at the iso value, a feature thinner than the step
/// (missed, not a NaN), an axis-aligned orthographic view, a far camera, nested shells.
fn hard_cases_agree_with_cpu(kind: BackendKind) {
    let s = |v| (v, [0.9, 0.8, 0.7], 1.0);
    // Camera inside the v = 0.5 sphere: the first crossing is the way out.
    check_against_cpu(kind, &iso_scene(sphere(48), look_from([0.02, 0.01, 0.03], 70.0), 40, &[s(0.5)]), "camera inside");
    // Tangent rays: the silhouette of a sphere seen from afar fills the image's edge pixels.
    check_against_cpu(kind, &iso_scene(sphere(48), look_from([0.0, 0.0, 2.0], 6.3), 40, &[s(0.5)]), "tangent rays");
    // A plateau of u8 voxels at exactly the iso value (s >= v is the inside).
    let mut plateau = vec![0u8; 16 * 16 * 16];
    for k in 4..12 {
        for j in 4..12 {
            for i in 4..12 {
                plateau[i + 16 * (j + 16 * k)] = 128;
            }
        }
    }
    let pv =
        volcast::volume::Volume::new(std::path::Path::new("plateau"), [16; 3], [1.0; 3], volcast::volume::VoxelData::U8(plateau))
            .unwrap();
    check_against_cpu(kind, &iso_scene(pv, look_from([1.1, 0.9, 1.3], 40.0), 40, &[s(128.0 / 255.0)]), "plateau");
    // A one-voxel sheet marched at 3 voxels a step: missed where the samples straddle it.
    let mut sheet = vec![0u8; 24 * 24 * 24];
    for k in 0..24 {
        for j in 0..24 {
            sheet[12 + 24 * (j + 24 * k)] = 255;
        }
    }
    let sv =
        volcast::volume::Volume::new(std::path::Path::new("sheet"), [24; 3], [1.0; 3], volcast::volume::VoxelData::U8(sheet))
            .unwrap();
    let mut thin = iso_scene(sv, look_from([1.6, 0.3, 0.9], 40.0), 40, &[s(0.9)]);
    thin.step = 3.0;
    check_against_cpu(kind, &thin, "thinner than the step");
    // Axis-aligned orthographic view (rays along voxel rows).
    check_against_cpu(kind, &iso_scene(sphere(32), ortho_from([0.0, 0.0, 2.0], 0.5), 32, &[s(0.4)]), "axis-aligned ortho");
    // The far camera of the limits: 1e4 away with a narrow field of view.
    check_against_cpu(kind, &iso_scene(sphere(32), look_from([0.0, 3e3, 1e4], 0.0055), 32, &[s(0.4)]), "far camera");
    // Nested transparent shells, generic view.
    let nested = [(0.3, [0.2, 0.4, 1.0], 0.5), (0.6, [1.0, 0.5, 0.2], 0.4)];
    check_against_cpu(kind, &iso_scene(sphere(48), look_from([1.2, 0.7, 1.5], 40.0), 40, &nested), "nested shells");
}

/// Every skip mode, single and multi-pass, compacted or naive, renders the unskipped iso image
/// (skips are asked at the last sample taken, and refinement reads only sides:
/// docs/LIGHTING.md section 3; the naive shading pass shades the same pixels).
fn iso_skip_modes_render_the_none_image(kind: BackendKind) {
    let vol = procedural::phantom("marschner-lobb", [33, 33, 33]).unwrap();
    let nested = [(0.75, [0.9, 0.7, 0.3], 0.6), (0.85, [0.3, 0.6, 0.9], 1.0)];
    let sc = iso_scene(vol, look_from([1.1, 0.7, 1.4], 40.0), 48, &nested);
    let mut none = sc.clone();
    none.skip = SkipMode::None;
    let reference = render(kind, &none);
    for skip in SkipMode::ALL {
        // compaction = false: multi-pass over every ray, the deferred shading over every pixel.
        for (passes, compaction) in
            [(Passes::Single, true), (Passes::Single, false), (Passes::Multi, true), (Passes::Multi, false)]
        {
            let mut s = sc.clone();
            s.skip = skip;
            s.passes = passes;
            s.compaction = Some(compaction);
            let f = render(kind, &s);
            let d = diff(&f, &reference, &SKIP_VS_NONE_TOL);
            assert!(d.within(&SKIP_VS_NONE_TOL), "{} {} {passes:?} compaction {compaction}: {d:?}", kind.name(), skip.name());
            assert_eq!(f.iso.unwrap().shaded, reference.iso.unwrap().shaded, "{} {}", kind.name(), skip.name());
        }
    }
}

/// Iso-surfaces of shared volumes of every stored type against the CPU, both gradient
/// variants, single and multi-pass, exact and hardware filter.
fn iso_shared_volumes_agree_with_cpu(kind: BackendKind) {
    let Some(dir) = shared_volumes() else { return };
    for (file, v) in [
        ("engine_256x256x128_uint8.nhdr", 0.4),
        ("headsq_quarter_64x64x93_int16.nhdr", 0.3),
        ("hydrogen_orbital_3d_64x64x64_float32.nhdr", 0.25),
        ("bucky_32x32x32_uint8.nhdr", 0.5),
    ] {
        let vol = volcast::volume::load(&dir.join(file)).unwrap();
        let mut sc = iso_scene(vol, look_from([1.2, 0.8, 1.5], 40.0), 40, &[(v, [0.9, 0.8, 0.7], 1.0)]);
        sc.window = sc.volume.natural_window;
        for (gradient, filter, passes) in [
            (Gradient::Central, Filter::Exact, Passes::Single),
            (Gradient::Precomputed, Filter::Exact, Passes::Multi),
            (Gradient::Central, Filter::Hardware, Passes::Single),
        ] {
            let mut s = sc.clone();
            s.shading.as_mut().unwrap().gradient = gradient;
            s.filter = filter;
            s.passes = passes;
            s.skip = SkipMode::Block;
            check_against_cpu(kind, &s, &format!("{file} {gradient:?} {filter:?} {passes:?}"));
        }
    }
}

/// Against the CPU: one module, so the macro's backend modules do not clash with the known
/// answers' (`for_each_backend!`).
mod versus_cpu {
    use super::*;
    for_each_gpu_backend! {
        hard_cases_agree_with_cpu => hard_cases_agree_with_cpu;
        iso_skip_modes_render_the_none_image => iso_skip_modes_render_the_none_image;
        iso_shared_volumes_agree_with_cpu => iso_shared_volumes_agree_with_cpu;
    }
}

/// The CPU renders the same iso image with every skip mode (the reference's own proof).
#[test]
fn cpu_iso_skip_modes_render_the_none_image() {
    iso_skip_modes_render_the_none_image(BackendKind::Cpu);
}

/// Brute force: at every sample of every ray, no sample (or point halfway between two) that
/// the skip structure would let the ray jump over lies on another side of an iso value than
/// the sample the skip was asked at.
#[test]
fn no_skipped_iso_bracket_holds_a_sign_change() {
    let vol = procedural::phantom("marschner-lobb", [33, 33, 33]).unwrap();
    let mut sc = iso_scene(vol, look_from([1.1, 0.7, 1.4], 45.0), 40, &[(0.75, [1.0; 3], 1.0), (0.9, [1.0; 3], 0.5)]);
    for skip in [SkipMode::Block, SkipMode::NnOmni, SkipMode::NnOctant, SkipMode::NnView] {
        sc.skip = skip;
        for eye in [[1.1, 0.7, 1.4], [0.0, 0.05, 2.0], [-1.3, -0.4, -0.9]] {
            sc.camera = look_from(eye, 45.0);
            let a = volcast::backend::cpu::audit_skips(&sc);
            assert!(a.skipped > 1000, "{}: the structure must skip something ({a:?})", skip.name());
            assert_eq!(a.visible_skipped, 0, "{}: a skipped bracket holds a crossing ({a:?})", skip.name());
        }
    }
}
