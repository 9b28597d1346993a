//! Shared support for the geometry tests of the GPU backends (tests/gpu_geometry.rs,
//! tests/wgpu_geometry.rs, tests/opencl_geometry.rs): the CPU's exact layers as a GPU uploads
//! them, the peel and image checks run on any backend through the `Backend` trait (their bounds:
//! `PEEL_DEPTH_TOL` and `GPU_CPU_EXACT_TOL` of tolerance.rs), and the scenes.

use super::tolerance::{GPU_CPU_EXACT_TOL, PEEL_DEPTH_TOL};
use super::{assert_finite, backend, cpu, hashed_u8, look_from, scene};
use glam::DVec3;
use volcast::backend::{BackendKind, Frame};
use volcast::camera::{Camera, Projection};
use volcast::compare::{compare, counters_within_bound, layer_count_bound, layer_diff, LayerDiff};
use volcast::geometry::{shapes, Geometry, GpuLayers, Transform};
use volcast::scene::Filter;
use volcast::Scene;

/// Pixels whose layer counts may differ from the f64 reference: neither GPU peel (wgsl/peel.wgsl,
/// opencl/peel.cl) has an exact fallback for an edge function within f32 rounding of zero (as
/// bvh.rs has), so a ray within rounding of a silhouette edge may cross both sides where f64
/// crosses neither, or the reverse; that is 0.1 % of the image plus two (`layer_count_bound`,
/// crosscheck's bound).
pub fn gpu_layer_count_bound(pixels: usize) -> usize {
    layer_count_bound(pixels)
}

pub fn v3(a: [f64; 3]) -> DVec3 {
    DVec3::from_array(a)
}

/// The CPU's exact layers of a scene, as a GPU uploads them.
pub fn cpu_layers(sc: &Scene) -> GpuLayers {
    Geometry::from_scene(sc).layer_image(&sc.camera, sc.width, sc.height, sc.layers).to_gpu(&sc.camera)
}

/// Renders on a fresh backend of `kind` and returns the frame and the peel it made (read back
/// through `Backend::last_layers`).
pub fn gpu_frame(kind: BackendKind, sc: &Scene) -> (Frame, GpuLayers) {
    frame_on(&mut *backend(kind), sc)
}

/// As `gpu_frame`, on a backend the caller keeps.
pub fn frame_on(b: &mut dyn volcast::Backend, sc: &Scene) -> (Frame, GpuLayers) {
    let name = b.name();
    let f = b.render(sc).unwrap_or_else(|e| panic!("{name} render: {e}"));
    let layers = b.last_layers().unwrap_or_else(|e| panic!("{name} peel readback: {e}")).expect("a geometry frame has a peel");
    (f, layers)
}

/// The peel of `kind` against the CPU's: depths within PEEL_DEPTH_TOL, at most `max_mismatch`
/// pixels with other counts, colours equal where the counts are. Returns the comparison.
pub fn check_peel(kind: BackendKind, what: &str, sc: &Scene, max_mismatch: usize) -> LayerDiff {
    let (_, got) = gpu_frame(kind, sc);
    let want = cpu_layers(sc);
    let d = layer_diff(&got, &want);
    eprintln!("{what}: {}-cpu {d:?}", kind.name());
    assert!(d.compared > 0, "{what}: no layers to compare");
    assert!(
        d.within(&PEEL_DEPTH_TOL, max_mismatch),
        "{what}: {} depth mean {:.3e} max {:.3e} p99 {:.3e} (tolerance {PEEL_DEPTH_TOL:?}), {} pixels with other counts (at most {max_mismatch})",
        kind.name(),
        d.mean,
        d.max,
        d.p99,
        d.count_mismatch
    );
    assert_eq!(d.color_mismatch, 0, "{what}: {} pixels whose layers have other colours", kind.name());
    d
}

/// The image of `kind` against the CPU reference (exact filter), counters within bound.
pub fn check_image(kind: BackendKind, what: &str, sc: &Scene) {
    let mut sc = sc.clone();
    sc.filter = Filter::Exact;
    let want = cpu(&sc);
    let (got, _) = gpu_frame(kind, &sc);
    assert_finite(&got, what);
    let c = compare(&got, &want, GPU_CPU_EXACT_TOL, (kind.name(), "cpu"));
    eprintln!("{what}: {}-cpu {:?}", kind.name(), c.stats);
    if let Err(m) = c.check(&format!("{}-geometry-{what}", kind.name())) {
        panic!("{m}");
    }
    if let Err(m) = counters_within_bound(&want.counters, &got.counters) {
        panic!("{what}: {} counters {:?} vs cpu {:?}: {m}", kind.name(), got.counters, want.counters);
    }
}

pub fn volume_scene(size: u32) -> Scene {
    let mut sc = scene(hashed_u8([16, 14, 12]), look_from([1.1, 0.8, 1.3], 45.0), size);
    sc.termination = 0.99;
    sc
}

pub fn around_scene() -> Scene {
    let mut sc = volume_scene(48);
    sc.meshes = vec![shapes::icosphere(3, [0.2, 0.6, 0.9, 0.3]).unwrap()];
    sc
}

/// Two closed boxes that interleave along the view (A, B, A, B), plus a sphere through the
/// volume.
pub fn intersecting_scene() -> Scene {
    let mut sc = volume_scene(48);
    // From above, nearly along -z, so rays through both boxes meet their faces interleaved.
    sc.camera = look_from([0.15, 0.1, 2.0], 40.0);
    let a = shapes::cuboid(v3([-0.3, -0.3, -0.2]), v3([0.3, 0.3, 0.4]), [1.0, 0.0, 0.0, 0.3]).unwrap();
    let b = shapes::cuboid(v3([-0.25, -0.25, -0.4]), v3([0.35, 0.35, 0.2]), [0.0, 0.0, 1.0, 0.3]).unwrap();
    let place = Transform { scale: DVec3::splat(0.4), translate: v3([0.3, 0.1, 0.0]), ..Transform::IDENTITY };
    let s = shapes::icosphere(3, [0.9, 0.2, 0.7, 0.35]).unwrap().transformed(&place).unwrap();
    sc.meshes = vec![a, b, s];
    sc.layers = 8;
    sc
}

pub fn inside_scene() -> Scene {
    let cam = Camera {
        eye: v3([0.1, -0.2, 0.05]),
        target: v3([0.3, 0.4, -0.2]),
        up: DVec3::Z,
        projection: Projection::Perspective { fov_deg: 100.0 },
    };
    let mut sc = scene(hashed_u8([8; 3]), cam, 32);
    sc.meshes = vec![shapes::icosphere(2, [0.9, 0.3, 0.1, 0.4]).unwrap()];
    sc
}

/// An opaque quad in the volume ends the rays, with a transparent one in front of it.
pub fn quads_scene() -> Scene {
    let mut sc = volume_scene(48);
    let quad = |z: f64, c: [f64; 4]| shapes::rectangle(v3([-0.7, -0.7, z]), v3([1.4, 0.0, 0.0]), v3([0.0, 1.4, 0.0]), c).unwrap();
    sc.meshes = vec![quad(0.05, [0.1, 0.9, 0.3, 1.0]), quad(0.3, [0.9, 0.5, 0.1, 0.25])];
    sc
}
