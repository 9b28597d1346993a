//! Numerically hard cases, on every GPU backend against the CPU reference: axis-parallel rays
//! (direction components exactly 0), rays through edges and corners, the camera inside the
//! volume and exactly on a face, 1-voxel-thin volumes, very thin slabs, extreme spacings, a far
//! camera, and continuity when the camera rotates through a degenerate angle. The same cases
//! run under every cheap accuracy option (docs/ACCURACY.md): f16 and u8 storage,
//! pre-integration at a 4-voxel step, jitter, the smallest TF table.
//! (All-zero and all-opaque TFs are in known_answers.rs.)

use crate::common;
use common::tolerance::{HARD_CASES_EXACT_TOL, PREINT_HARD_CASES_TOL, TF_TABLE_256_HARD_CASES_TOL};
use common::*;
use volcast::backend::{BackendKind, Frame};
use volcast::compare::Tolerance;
use volcast::compare::{compare, diff};
use volcast::scene::{Filter, Integration, Jitter, Precision};
use volcast::volume::procedural;
use volcast::Scene;

/// Largest per-pixel change between views 0.01 degrees apart (sphere phantom, 64^2): sample
/// positions move by < 2e-4 world units, so any jump above this is a discontinuity.
const CONTINUITY_MAX: f64 = 1e-2;
/// How far the image at the degenerate angle may sit from the mean of its two neighbours.
const MIDPOINT_MAX: f64 = 5e-3;

fn agree(kind: BackendKind, sc: &Scene, name: &str) -> Frame {
    let reference = cpu(sc);
    let got = render(kind, sc);
    assert_finite(&reference, name);
    assert_finite(&got, name);
    let c = compare(&got, &reference, HARD_CASES_EXACT_TOL, (kind.name(), "cpu"));
    if let Err(m) = c.check(&format!("{}-{name}", kind.name())) {
        panic!("{m}");
    }
    got
}

fn exact(mut sc: Scene) -> Scene {
    sc.filter = Filter::Exact;
    sc
}

fn axis_parallel_rays_agree_with_cpu(kind: BackendKind) {
    // Orthographic along -z: every direction is exactly (0, 0, -1). Half height 0.6 over 31
    // pixels puts no ray exactly on a face.
    let mut sc = exact(scene(hashed_u8([16, 16, 16]), ortho_from([0.0, 0.0, 2.0], 0.6), 31));
    sc.camera.up = glam::DVec3::Y;
    agree(kind, &sc, "ortho-axis");
    // Perspective on the axis, odd image: the centre ray has two zero components.
    let mut sc = exact(scene(hashed_u8([16, 16, 16]), look_from([0.0, 0.0, 2.0], 40.0), 31));
    sc.camera.up = glam::DVec3::Y;
    agree(kind, &sc, "persp-axis");
}

fn rays_through_edges_and_corners_hit_or_miss_cleanly(kind: BackendKind) {
    // 65 pixels over half height 0.625: pixel 6 and 58 lie exactly on x, y = +-0.5, so those
    // rays run along faces, edges and corners. Whether such a ray is inside the closed box
    // is decided by f32 rounding on the GPU, so there the pixel must be either the CPU's
    // value or the background; everywhere else the usual tolerance holds.
    let mut sc = exact(scene(hashed_u8([10, 10, 10]), ortho_from([0.0, 0.0, 2.0], 0.625), 65));
    sc.camera.up = glam::DVec3::Y;
    let reference = cpu(&sc);
    let got = render(kind, &sc);
    assert_finite(&got, "edges");
    let on_face = |p: u32| p == 6 || p == 58;
    for y in 0..65 {
        for x in 0..65 {
            let (g, r) = (got.pixel(x, y), reference.pixel(x, y));
            let d = (0..3).map(|c| (g[c] - r[c]).abs() as f64).fold(0.0, f64::max);
            if on_face(x) || on_face(y) {
                let is_bg = g == [0.1, 0.2, 0.3];
                assert!(d <= HARD_CASES_EXACT_TOL.max || is_bg, "{}: grazing pixel ({x},{y}) = {g:?}, cpu {r:?}", kind.name());
            } else {
                assert!(d <= HARD_CASES_EXACT_TOL.max, "{}: pixel ({x},{y}) = {g:?}, cpu {r:?}", kind.name());
            }
        }
    }
    // A perspective view down the main diagonal: rays through the near corner and along
    // its three edges.
    let sc = exact(scene(hashed_u8([10, 10, 10]), look_from([1.5, 1.5, 1.5], 50.0), 33));
    let f = render(kind, &sc);
    assert_finite(&f, "corner view");
}

fn camera_inside_and_on_a_face_agree_with_cpu(kind: BackendKind) {
    let mut inside = exact(scene(hashed_u8([16, 16, 16]), look_from([0.1, 0.05, 0.2], 90.0), 33));
    inside.camera.target = glam::DVec3::new(0.0, 0.0, -1.0);
    agree(kind, &inside, "inside");
    // Exactly on the +z face, looking in.
    let mut on_face = exact(scene(hashed_u8([16, 16, 16]), look_from([0.0, 0.0, 0.5], 70.0), 33));
    on_face.camera.up = glam::DVec3::Y;
    let f = agree(kind, &on_face, "on-face");
    assert_eq!(f.counters.hits, f.counters.rays, "from the face every ray enters the box");
    // On the face looking out: nothing but background.
    let mut out = on_face.clone();
    out.camera.target = glam::DVec3::new(0.0, 0.0, 2.0);
    let f = agree(kind, &out, "on-face-out");
    assert!(f.rgb.iter().all(|p| *p == [0.1, 0.2, 0.3]));
}

fn one_voxel_thin_volumes_agree_with_cpu(kind: BackendKind) {
    for dims in [[1, 1, 1], [1, 16, 16], [16, 1, 1], [16, 16, 1]] {
        let sc = exact(scene(hashed_u8(dims), look_from([1.1, 0.7, 1.4], 50.0), 33));
        let f = agree(kind, &sc, &format!("dims-{}x{}x{}", dims[0], dims[1], dims[2]));
        assert!(f.counters.hits > 0, "{dims:?}: the view must see the volume");
    }
}

fn very_thin_slab_agrees_with_cpu(kind: BackendKind) {
    let mut vol = hashed_u8([24, 24, 2]);
    vol.spacing = [1.0, 1.0, 0.01];
    let mut sc = exact(scene(vol, look_from([0.3, 0.9, 1.2], 45.0), 33));
    sc.transfer = volcast::transfer::TransferFunction::linear_ramp(0.9);
    let f = agree(kind, &sc, "thin-slab");
    assert!(f.counters.samples > f.counters.hits, "rays must take several samples in the slab");
}

fn extreme_spacings_render_as_unit_spacing(kind: BackendKind) {
    // Isotropic spacing scales the box away (model section 1): same world box, same image.
    let base = exact(scene(hashed_u8([12, 12, 12]), look_from([1.1, 0.7, 1.4], 45.0), 33));
    let unit = render(kind, &base);
    for s in [1e-3, 1e3] {
        let mut sc = base.clone();
        let mut v = (*sc.volume).clone();
        v.spacing = [s; 3];
        sc.volume = std::sync::Arc::new(v);
        let f = agree(kind, &sc, &format!("spacing-{s:e}"));
        let d = diff(&f, &unit, &HARD_CASES_EXACT_TOL);
        assert!(d.within(&HARD_CASES_EXACT_TOL), "{}: spacing {s} differs from spacing 1: {d:?}", kind.name());
    }
}

fn far_camera_agrees_with_cpu(kind: BackendKind) {
    // 1e4 away with a field of view that frames the box: an f32 eye-origin ray would be off by
    // ~1e-3 world units here; the backends' near-box origin keeps it at f32 rounding of O(1).
    let fov = 2.0 * (0.8f64 / 1e4).atan().to_degrees();
    let mut sc = exact(scene(hashed_u8([16, 16, 16]), look_from([6e3, 3e3, 7e3], fov), 33));
    sc.camera.eye = glam::DVec3::new(6e3, 3e3, 7e3).normalize() * 1e4;
    agree(kind, &sc, "far-camera");
}

fn rotation_through_axis_alignment_is_continuous(kind: BackendKind) {
    // Sphere phantom: zero on the boundary, so silhouettes never jump; at azimuth 0 the rays'
    // x components are exactly zero (orthographic) or zero at the centre column (perspective).
    for ortho in [true, false] {
        let cam = if ortho { ortho_from([0.0, 0.0, 2.0], 0.6) } else { look_from([0.0, 0.0, 2.0], 40.0) };
        let mut sc = exact(scene(procedural::phantom("sphere", [24, 24, 24]).unwrap(), cam, 64));
        sc.camera.up = glam::DVec3::Y;
        let at = |deg: f64| {
            let mut s = sc.clone();
            s.camera = sc.camera.orbit(deg, deg);
            render(kind, &s)
        };
        let (a, b, c) = (at(-0.01), at(0.0), at(0.01));
        for f in [&a, &b, &c] {
            assert_finite(f, "rotation");
        }
        let step = |x: &Frame, y: &Frame| {
            x.rgb.iter().zip(&y.rgb).flat_map(|(p, q)| (0..3).map(move |i| (p[i] - q[i]).abs() as f64)).fold(0.0, f64::max)
        };
        assert!(step(&a, &b) <= CONTINUITY_MAX, "{} ortho={ortho}: jump {}", kind.name(), step(&a, &b));
        assert!(step(&b, &c) <= CONTINUITY_MAX, "{} ortho={ortho}: jump {}", kind.name(), step(&b, &c));
        let mid = b
            .rgb
            .iter()
            .zip(a.rgb.iter().zip(&c.rgb))
            .flat_map(|(m, (p, q))| (0..3).map(move |i| (m[i] as f64 - 0.5 * (p[i] + q[i]) as f64).abs()))
            .fold(0.0, f64::max);
        assert!(mid <= MIDPOINT_MAX, "{} ortho={ortho}: the aligned view is off its neighbours by {mid}", kind.name());
        assert!(step(&a, &c) > 0.0, "the rotation must change the image");
    }
}

/// The cases above as scenes (exact filter).
fn hard_scenes() -> Vec<(&'static str, Scene)> {
    let mut v = Vec::new();
    let mut s = exact(scene(hashed_u8([16, 16, 16]), ortho_from([0.0, 0.0, 2.0], 0.6), 31));
    s.camera.up = glam::DVec3::Y;
    v.push(("ortho-axis", s));
    let mut s = exact(scene(hashed_u8([16, 16, 16]), look_from([0.0, 0.0, 2.0], 40.0), 31));
    s.camera.up = glam::DVec3::Y;
    v.push(("persp-axis", s));
    v.push(("corner-view", exact(scene(hashed_u8([10, 10, 10]), look_from([1.5, 1.5, 1.5], 50.0), 33))));
    let mut s = exact(scene(hashed_u8([16, 16, 16]), look_from([0.1, 0.05, 0.2], 90.0), 33));
    s.camera.target = glam::DVec3::new(0.0, 0.0, -1.0);
    v.push(("inside", s));
    let mut s = exact(scene(hashed_u8([16, 16, 16]), look_from([0.0, 0.0, 0.5], 70.0), 33));
    s.camera.up = glam::DVec3::Y;
    v.push(("on-face", s));
    v.push(("dims-1x1x1", exact(scene(hashed_u8([1, 1, 1]), look_from([1.1, 0.7, 1.4], 50.0), 33))));
    v.push(("dims-16x16x1", exact(scene(hashed_u8([16, 16, 1]), look_from([1.1, 0.7, 1.4], 50.0), 33))));
    let mut vol = hashed_u8([24, 24, 2]);
    vol.spacing = [1.0, 1.0, 0.01];
    let mut s = exact(scene(vol, look_from([0.3, 0.9, 1.2], 45.0), 33));
    s.transfer = volcast::transfer::TransferFunction::linear_ramp(0.9);
    v.push(("thin-slab", s));
    for sp in [1e-3, 1e3] {
        let mut vol = hashed_u8([12, 12, 12]);
        vol.spacing = [sp; 3];
        v.push((if sp < 1.0 { "spacing-1e-3" } else { "spacing-1e3" }, exact(scene(vol, look_from([1.1, 0.7, 1.4], 45.0), 33))));
    }
    let fov = 2.0 * (0.8f64 / 1e4).atan().to_degrees();
    let mut s = exact(scene(hashed_u8([16, 16, 16]), look_from([6e3, 3e3, 7e3], fov), 33));
    s.camera.eye = glam::DVec3::new(6e3, 3e3, 7e3).normalize() * 1e4;
    v.push(("far-camera", s));
    v
}

/// An option's name, how it changes a scene, and the bound of a GPU frame against the CPU's.
type CheapOption = (&'static str, fn(Scene) -> Scene, Tolerance);

/// The cheap accuracy options, each with the bound of a GPU frame against the CPU rendering
/// the same option: stored values and jittered positions are the same on both sides (the
/// hard-case bound); a 4-voxel pre-integrated step looks segments up in the 256^2 table the CPU
/// integrates in f64, and the 256-entry TF table cuts the TF's kinks (each its own bound).
fn cheap_options() -> Vec<CheapOption> {
    vec![
        ("f16", |s: Scene| s.with_precision(Precision::F16).unwrap(), HARD_CASES_EXACT_TOL),
        ("u8", |s: Scene| s.with_precision(Precision::U8).unwrap(), HARD_CASES_EXACT_TOL),
        (
            "preintegrated-step-4",
            |mut s: Scene| {
                s.integration = Integration::Preintegrated;
                s.step = 4.0;
                s
            },
            PREINT_HARD_CASES_TOL,
        ),
        (
            "jitter",
            |mut s: Scene| {
                s.jitter = Jitter { on: true, seed: 7 };
                s
            },
            HARD_CASES_EXACT_TOL,
        ),
        (
            "tf_table-256",
            |mut s: Scene| {
                s.transfer = s.transfer.clone().with_table_size(256).unwrap();
                s
            },
            TF_TABLE_256_HARD_CASES_TOL,
        ),
    ]
}

/// Every hard case under every cheap option: no NaN or infinity on either side, and the GPU
/// frame within the option's bound of the CPU's.
fn hard_cases_under_every_cheap_option_agree_with_cpu(kind: BackendKind) {
    for (case, base) in hard_scenes() {
        for (option, apply, tol) in cheap_options() {
            let sc = apply(base.clone());
            let what = format!("{}-{case}-{option}", kind.name());
            let reference = cpu(&sc);
            let got = render(kind, &sc);
            assert_finite(&reference, &what);
            assert_finite(&got, &what);
            if let Err(m) = compare(&got, &reference, tol, (kind.name(), "cpu")).check(&what) {
                panic!("{m}");
            }
        }
    }
}

/// The rotation through the axis-aligned view stays continuous under every cheap option.
fn rotation_is_continuous_under_every_cheap_option(kind: BackendKind) {
    for (option, apply, _) in cheap_options() {
        let mut sc = exact(scene(procedural::phantom("sphere", [24, 24, 24]).unwrap(), look_from([0.0, 0.0, 2.0], 40.0), 40));
        sc.camera.up = glam::DVec3::Y;
        let sc = apply(sc);
        let at = |deg: f64| {
            let mut s = sc.clone();
            s.camera = sc.camera.orbit(deg, deg);
            render(kind, &s)
        };
        let (a, b, c) = (at(-0.01), at(0.0), at(0.01));
        let step = |x: &Frame, y: &Frame| {
            x.rgb.iter().zip(&y.rgb).flat_map(|(p, q)| (0..3).map(move |i| (p[i] - q[i]).abs() as f64)).fold(0.0, f64::max)
        };
        for f in [&a, &b, &c] {
            assert_finite(f, option);
        }
        assert!(step(&a, &b) <= CONTINUITY_MAX, "{} {option}: jump {}", kind.name(), step(&a, &b));
        assert!(step(&b, &c) <= CONTINUITY_MAX, "{} {option}: jump {}", kind.name(), step(&b, &c));
    }
}

for_each_gpu_backend! {
    hard_cases_under_every_cheap_option_agree_with_cpu => hard_cases_under_every_cheap_option_agree_with_cpu;
    rotation_is_continuous_under_every_cheap_option => rotation_is_continuous_under_every_cheap_option;
    axis_parallel_rays_agree_with_cpu => axis_parallel_rays_agree_with_cpu;
    rays_through_edges_and_corners_hit_or_miss_cleanly => rays_through_edges_and_corners_hit_or_miss_cleanly;
    camera_inside_and_on_a_face_agree_with_cpu => camera_inside_and_on_a_face_agree_with_cpu;
    one_voxel_thin_volumes_agree_with_cpu => one_voxel_thin_volumes_agree_with_cpu;
    very_thin_slab_agrees_with_cpu => very_thin_slab_agrees_with_cpu;
    extreme_spacings_render_as_unit_spacing => extreme_spacings_render_as_unit_spacing;
    far_camera_agrees_with_cpu => far_camera_agrees_with_cpu;
    rotation_through_axis_alignment_is_continuous => rotation_through_axis_alignment_is_continuous;
}
