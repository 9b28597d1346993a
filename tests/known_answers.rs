//! Known-answer scenes: each states its analytic value and tolerance, and runs on every
//! backend (CPU reference included).

use crate::common;
use common::*;
use volcast::backend::BackendKind;
use volcast::scene::{Filter, Mode};
use volcast::transfer::TransferFunction;
use volcast::volume::{Volume, VoxelData};

/// Largest |pixel - analytic| for the uniform-slab answers: f32 ray setup and exp2/log2 in
/// the shaders (~1e-6), far below one 8-bit PNG level (3.9e-3).
const ANALYTIC_MAX_ERR: f64 = 2e-5;
/// MIP of a known maximum sampled exactly at voxel centres: only f32 coordinates differ.
const MIP_MAX_ERR: f64 = 1e-4;

/// An empty TF leaves every pixel at the background exactly, in every mode.
fn empty_tf_gives_background_exactly(kind: BackendKind) {
    let mut sc = scene(hashed_u8([17, 13, 11]), look_from([1.1, 0.7, 1.4], 45.0), 48);
    sc.transfer = TransferFunction::constant([0.7, 0.2, 0.9, 0.0]);
    for mode in [Mode::Composite, Mode::Mip, Mode::Xray] {
        sc.mode = mode;
        let f = render(kind, &sc);
        for p in &f.rgb {
            assert_eq!(*p, [0.1, 0.2, 0.3], "{}: {} pixel {p:?} is not the background", kind.name(), mode.name());
        }
        assert!(f.counters.hits > 0, "the view must hit the volume");
    }
}

/// Opacity of a uniform slab of length `len` (world) with TF opacity `a` per `dref`.
fn slab_opacity(a: f64, len: f64, dref: f64) -> f64 {
    1.0 - (1.0 - a).powf(len / dref)
}

/// A uniform cube seen orthographically along the xz diagonal: a ray at lateral offset x
/// crosses a chord of length sqrt(2) - 2|x|, so pixel = c A + (1 - A) bg with
/// A = 1 - exp(-sigma L), sigma = -ln(1 - a) / dref (the model's section 4 in closed form).
fn uniform_volume_matches_analytic_chord_lengths(kind: BackendKind) {
    const N: u32 = 16;
    const A: f64 = 0.05;
    let color = [0.9, 0.6, 0.3];
    for mode in [Mode::Composite, Mode::Xray] {
        let d = std::f64::consts::FRAC_1_SQRT_2;
        let mut sc = scene(uniform_u8([N; 3], 200), ortho_from([2.0 * d, 0.0, 2.0 * d], 0.76), 33);
        sc.transfer = TransferFunction::constant([color[0], color[1], color[2], A]);
        sc.mode = mode;
        sc.termination = 1.0;
        // No pixel row lies exactly on a face (that ray may hit or miss by f32 rounding).
        sc.step = 0.37; // not a divisor of any chord: the last segment is partial
        let f = render(kind, &sc);
        let dref = 1.0 / N as f64;
        let (tx, ty) = sc.camera.half_extents(sc.width, sc.height);
        let mut worst = 0f64;
        for py in 0..sc.height {
            let y = (1.0 - 2.0 * (py as f64 + 0.5) / sc.height as f64) * ty;
            for px in 0..sc.width {
                let x = (2.0 * (px as f64 + 0.5) / sc.width as f64 - 1.0) * tx;
                let chord = if y.abs() < 0.5 { (2f64.sqrt() - 2.0 * x.abs()).max(0.0) } else { 0.0 };
                let op = slab_opacity(A, chord, dref);
                let p = f.pixel(px, py);
                for c in 0..3 {
                    let want = color[c] * op + (1.0 - op) * sc.background[c];
                    worst = worst.max((p[c] as f64 - want).abs());
                }
            }
        }
        assert!(worst <= ANALYTIC_MAX_ERR, "{} {}: worst |pixel - analytic| = {worst:e}", kind.name(), mode.name());
    }
}

/// The camera inside a uniform volume sees a slab from the eye to the exit face: along +z from
/// the centre of a 2:1:1 box, every pixel's ray crosses to z = +box_max.
fn camera_inside_uniform_volume_sees_distance_to_exit(kind: BackendKind) {
    let vol = uniform_u8([32, 16, 16], 255);
    let mut sc = scene(vol, look_from([0.0, 0.0, 0.0], 60.0), 21);
    sc.camera.target = glam::DVec3::new(0.0, 0.0, 1.0);
    sc.camera.up = glam::DVec3::Y;
    sc.transfer = TransferFunction::constant([1.0, 1.0, 1.0, 0.02]);
    sc.termination = 1.0;
    let f = render(kind, &sc);
    let dref = 1.0 / 32.0;
    let (hx, hy, hz) = (0.5, 0.25, 0.25);
    let mut worst = 0f64;
    for py in 0..sc.height {
        for px in 0..sc.width {
            let (_, d) = sc.camera.ray(px, py, sc.width, sc.height);
            // Exit distance of a ray from the centre: the nearest face along d.
            let t = [hx / d.x.abs(), hy / d.y.abs(), hz / d.z.abs()].into_iter().fold(f64::INFINITY, f64::min);
            let op = slab_opacity(0.02, t, dref);
            let want = op + (1.0 - op) * sc.background[0];
            worst = worst.max((f.pixel(px, py)[0] as f64 - want).abs());
        }
    }
    assert!(worst <= ANALYTIC_MAX_ERR, "{}: worst |pixel - analytic| = {worst:e}", kind.name());
    assert_eq!(f.counters.hits, f.counters.rays, "every ray starts inside");
}

/// MIP of a volume whose only non-zero voxel is known: orthographic rays through voxel
/// centres with step 1 voxel sample the voxel exactly, so its pixel is TF(1) and its
/// neighbours, whose rays pass one voxel away, see only zeros.
fn mip_finds_the_single_known_maximum(kind: BackendKind) {
    const N: u32 = 9;
    let (i, j, k) = (6u32, 2u32, 4u32);
    let mut data = vec![0u8; (N * N * N) as usize];
    data[(i + N * (j + N * k)) as usize] = 255;
    let vol = Volume::new(std::path::Path::new("one-max"), [N; 3], [1.0; 3], VoxelData::U8(data)).unwrap();
    let mut sc = scene(vol, ortho_from([0.0, 0.0, 3.0], 0.5), N);
    sc.camera.up = glam::DVec3::Y;
    sc.mode = Mode::Mip;
    sc.step = 1.0;
    sc.filter = Filter::Exact;
    sc.transfer = TransferFunction::linear_ramp(1.0);
    let f = render(kind, &sc);
    let (px, py) = (i, N - 1 - j);
    for y in 0..N {
        for x in 0..N {
            let want = if (x, y) == (px, py) { [1.0; 3] } else { [0.1, 0.2, 0.3] };
            let got = f.pixel(x, y);
            for c in 0..3 {
                assert!(
                    (got[c] as f64 - want[c]).abs() <= MIP_MAX_ERR,
                    "{}: pixel ({x}, {y}) = {got:?}, want {want:?}",
                    kind.name()
                );
            }
        }
    }
}

/// An opaque TF ends every ray at its first sample: pixel = TF colour, one sample per hit,
/// every hit terminated. Counters are exact here: no decision is near a float boundary.
fn opaque_tf_stops_every_ray_at_its_first_sample(kind: BackendKind) {
    let mut sc = scene(hashed_u8([12, 12, 12]), look_from([0.0, 0.0, 3.0], 30.0), 32);
    sc.camera.up = glam::DVec3::Y;
    sc.transfer = TransferFunction::constant([0.25, 0.5, 0.75, 1.0]);
    let f = render(kind, &sc);
    assert!(f.counters.hits > 0 && f.counters.hits < f.counters.rays);
    assert_eq!(f.counters.samples, f.counters.hits);
    assert_eq!(f.counters.terminated, f.counters.hits);
    let hits = f.rgb.iter().filter(|p| **p == [0.25, 0.5, 0.75]).count() as u64;
    assert_eq!(hits, f.counters.hits, "hit pixels must show the TF colour exactly");
}

for_each_backend! {
    empty_tf_gives_background_exactly => empty_tf_gives_background_exactly;
    uniform_volume_matches_analytic_chord_lengths => uniform_volume_matches_analytic_chord_lengths;
    camera_inside_uniform_volume_sees_distance_to_exit => camera_inside_uniform_volume_sees_distance_to_exit;
    mip_finds_the_single_known_maximum => mip_finds_the_single_known_maximum;
    opaque_tf_stops_every_ray_at_its_first_sample => opaque_tf_stops_every_ray_at_its_first_sample;
}
