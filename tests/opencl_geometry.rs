//! The OpenCL half of embedded geometry (docs/GEOMETRY.md, "OpenCL"): the device's own peel
//! (opencl/peel.cl) against the CPU's exact layers (`LayerImage::to_gpu`), images through
//! layers and clips against the CPU reference, multi-pass geometry (naive and compacted) against
//! single pass, and scenes without geometry rendering through the kernel they always had.
//! Skip modes and per-section counts against the CPU: tests/geometry_passes.rs.
//!
//! Needs an OpenCL platform (PoCL is enough). Images are small (<= 64x64; the teapot's timing
//! run is 128x128) so the suite stays fast on a 2-core CPU device.

mod common;
use common::*;
use glam::DVec3;
use volcast::backend::opencl::{build_options, geometry_build_options, program_source, OpenClBackend};
use volcast::backend::{Backend, Frame};
use volcast::camera::{Camera, Projection};
use volcast::compare::{compare, counters_within_bound, layer_count_bound, layer_diff, LayerDiff, Tolerance};
use volcast::geometry::{self, shapes, Clip, Geometry, GpuLayers, Keep, Transform};
use volcast::layout::FeatureKey;
use volcast::compare::diff;
use volcast::scene::{Filter, Mode, Passes, SkipMode};
use volcast::transfer::TransferFunction;
use volcast::Scene;

/// OpenCL peel depths against the CPU's `to_gpu` depths, in world units (the scenes are ~1
/// across): f32 ray setup, f32 vertices and f32 edge functions against f64, i.e. ~1e-6 of the
/// O(1) distance from the GPU ray's origin; more at grazing incidence, where a crossing's depth
/// is ill-conditioned. A missed or mis-ordered surface is off by >= 1e-2.
const DEPTH_TOL: Tolerance = Tolerance { mean: 1e-6, max: 1e-4, p99: 1e-5 };
/// Images through geometry against the CPU reference, exact filter, in linear 0..1 units: the
/// bound tests/agreement.rs uses for OpenCL vs CPU with the exact filter (f32 ray setup and the
/// 4096-entry TF table); piece boundaries move with the f32 depths (~1e-6), which changes a
/// pixel far less.
const EXACT_TOL: Tolerance = Tolerance { mean: 2e-6, max: 1e-4, p99: 2e-5 };

fn opencl() -> OpenClBackend {
    OpenClBackend::new(None).unwrap_or_else(|e| panic!("these tests need an OpenCL device: {e}"))
}

fn v3(a: [f64; 3]) -> DVec3 {
    DVec3::from_array(a)
}

/// The CPU's exact layers of a scene, as a GPU uploads them.
fn cpu_layers(sc: &Scene) -> GpuLayers {
    Geometry::from_scene(sc).layer_image(&sc.camera, sc.width, sc.height, sc.layers).to_gpu(&sc.camera)
}

/// Renders on OpenCL and returns the frame and the peel it made.
fn cl_frame(cl: &mut OpenClBackend, sc: &Scene) -> (Frame, GpuLayers) {
    let f = cl.render(sc).unwrap_or_else(|e| panic!("opencl render: {e}"));
    let layers = cl.last_layers().unwrap_or_else(|e| panic!("peel readback: {e}")).expect("a geometry frame has a peel");
    (f, layers)
}

/// The OpenCL peel against the CPU's: depths within DEPTH_TOL, at most `max_mismatch` pixels
/// with other counts, colours equal where the counts are. Returns the comparison.
fn check_peel(what: &str, sc: &Scene, max_mismatch: usize) -> LayerDiff {
    let (_, got) = cl_frame(&mut opencl(), sc);
    let want = cpu_layers(sc);
    let d = layer_diff(&got, &want);
    eprintln!("{what}: {d:?}");
    assert!(d.compared > 0, "{what}: no layers to compare");
    assert!(
        d.within(&DEPTH_TOL, max_mismatch),
        "{what}: depth mean {:.3e} max {:.3e} p99 {:.3e} (tolerance {DEPTH_TOL:?}), {} pixels with other counts (at most {max_mismatch})",
        d.mean,
        d.max,
        d.p99,
        d.count_mismatch
    );
    assert_eq!(d.color_mismatch, 0, "{what}: pixels whose layers have other colours");
    d
}

/// The OpenCL image against the CPU reference (exact filter) and counters within bound.
fn check_image(what: &str, sc: &Scene) {
    let mut sc = sc.clone();
    sc.filter = Filter::Exact;
    let want = cpu(&sc);
    let (got, _) = cl_frame(&mut opencl(), &sc);
    assert_finite(&got, what);
    let c = compare(&got, &want, EXACT_TOL, ("opencl", "cpu"));
    eprintln!("{what}: {:?}", c.stats);
    if let Err(m) = c.check(&format!("opencl-geometry-{what}")) {
        panic!("{m}");
    }
    if let Err(m) = counters_within_bound(&want.counters, &got.counters) {
        panic!("{what}: counters {:?} vs cpu {:?}: {m}", got.counters, want.counters);
    }
}

fn volume_scene(size: u32) -> Scene {
    let mut sc = scene(hashed_u8([16, 14, 12]), look_from([1.1, 0.8, 1.3], 45.0), size);
    sc.termination = 0.99;
    sc
}

fn around_scene() -> Scene {
    let mut sc = volume_scene(48);
    sc.meshes = vec![shapes::icosphere(3, [0.2, 0.6, 0.9, 0.3]).unwrap()];
    sc
}

/// Two closed boxes that interleave along the view (A, B, A, B), plus a sphere through the
/// volume.
fn intersecting_scene() -> Scene {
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

fn inside_scene() -> Scene {
    let cam = Camera { eye: v3([0.1, -0.2, 0.05]), target: v3([0.3, 0.4, -0.2]), up: DVec3::Z, projection: Projection::Perspective { fov_deg: 100.0 } };
    let mut sc = scene(hashed_u8([8; 3]), cam, 32);
    sc.meshes = vec![shapes::icosphere(2, [0.9, 0.3, 0.1, 0.4]).unwrap()];
    sc
}

// ---------------------------------------------------------------- the peel

#[test]
fn peel_depths_equal_cpu_on_a_transparent_icosphere_around_the_volume() {
    let sc = around_scene();
    let d = check_peel("icosphere around the volume", &sc, layer_count_bound(48 * 48));
    // Front and back face over most of the image.
    assert!(d.compared > 2 * 1000, "{d:?}");
}

#[test]
fn peel_interleaves_two_intersecting_meshes_as_the_cpu() {
    let sc = intersecting_scene();
    let d = check_peel("two intersecting boxes and a sphere", &sc, layer_count_bound(48 * 48));
    // Equal colours slice by slice (checked above) is the interleaving order A, B, A, B.
    let want = cpu_layers(&sc);
    let plane = 48 * 48;
    let interleaved = (0..plane).filter(|&i| (0..4).map(|k| want.rgba[k * plane + i][0]).eq([1.0, 0.0, 1.0, 0.0])).count();
    assert!(interleaved > 50, "pixels that see A, B, A, B: {interleaved} ({d:?})");
}

#[test]
fn peel_from_inside_a_closed_mesh_sees_one_layer_per_pixel_as_the_cpu() {
    let sc = inside_scene();
    let (_, got) = cl_frame(&mut opencl(), &sc);
    let plane = 32 * 32;
    let one = (0..plane).filter(|&i| got.depth[i].is_finite() && got.depth[plane + i] == f32::INFINITY).count();
    assert_eq!(one, plane, "every pixel sees exactly the crossing ahead");
    check_peel("camera inside the icosphere", &sc, 0);
}

#[test]
fn peel_counts_rays_tangent_to_a_mesh_as_the_cpu() {
    // Orthographic along +x, 16x16, half height 2: ray origins are odd multiples of 1/8 (exact
    // in f32 and f64), so the rows and columns at +-5/8 run exactly along the cube's faces and
    // edges: in a face's plane (never crossed) and along its edges (both sides or neither).
    let cube = shapes::cuboid(DVec3::splat(-0.625), DVec3::splat(0.625), [1.0, 1.0, 1.0, 0.5]).unwrap();
    let mut sc = scene(uniform_u8([16; 3], 0), ortho_from([-2.0, 0.0, 0.0], 2.0), 16);
    sc.meshes = vec![cube];
    let (_, got) = cl_frame(&mut opencl(), &sc);
    let want = cpu_layers(&sc);
    let d = layer_diff(&got, &want);
    assert_eq!(d.count_mismatch, 0, "the same rules give the same counts: {d:?}");
    assert!(d.within(&DEPTH_TOL, 0), "{d:?}");
    // The tangent rows do occur: pixels at y or z = +-5/8.
    let tangent = (0..16u32).filter(|&p| (15.0 - 2.0 * p as f64) / 8.0 == 0.625 || (15.0 - 2.0 * p as f64) / 8.0 == -0.625).count();
    assert_eq!(tangent, 2);
    // And the same claim on a generic perspective view of an icosphere, whose silhouette rays
    // run within rounding of edges and vertices: counts may differ only there.
    let mut sc = volume_scene(64);
    sc.meshes = vec![shapes::icosphere(2, [1.0, 1.0, 1.0, 0.5]).unwrap()];
    check_peel("icosphere silhouette", &sc, layer_count_bound(64 * 64));
}

#[test]
fn peel_depths_equal_cpu_on_the_teapot_and_report_the_time() {
    let Some(dir) = shared_meshes() else { return };
    let place = Transform { scale: DVec3::splat(0.15), translate: v3([-0.03, -0.24, 0.0]), ..Transform::IDENTITY };
    let teapot = geometry::load_obj(&dir.join("teapot.obj"), Some([0.8, 0.7, 0.2, 0.4]), None).unwrap().transformed(&place).unwrap();
    assert_eq!(teapot.triangles.len(), 6320);
    let mut sc = volume_scene(128);
    sc.meshes = vec![teapot];
    let mut cl = opencl();
    // Times are reported, never asserted (speed lives in docs/BENCHMARKS.md).
    let (f, got) = cl_frame(&mut cl, &sc);
    eprintln!(
        "teapot (6320 triangles) 128x128 on {}: peel {:.1} ms, frame gpu {:.1} ms",
        cl.device_name(),
        cl.last_peel_ms.unwrap_or(f64::NAN),
        f.gpu_time_ms.unwrap_or(f64::NAN)
    );
    let want = cpu_layers(&sc);
    let d = layer_diff(&got, &want);
    eprintln!("teapot: {d:?}");
    assert!(d.within(&DEPTH_TOL, layer_count_bound(128 * 128)), "{d:?}");
    assert_eq!(d.color_mismatch, 0);
    assert!(d.compared > 128 * 128 / 10, "{d:?}");
}

// ---------------------------------------------------------------- images

#[test]
fn opencl_images_through_layers_match_cpu() {
    check_image("icosphere around the volume", &around_scene());
    check_image("intersecting meshes", &intersecting_scene());
    check_image("inside a closed mesh", &inside_scene());
    // An opaque quad in the volume ends the rays, with a transparent one in front of it.
    let mut sc = volume_scene(48);
    let quad = |z: f64, c: [f64; 4]| shapes::rectangle(v3([-0.7, -0.7, z]), v3([1.4, 0.0, 0.0]), v3([0.0, 1.4, 0.0]), c).unwrap();
    sc.meshes = vec![quad(0.05, [0.1, 0.9, 0.3, 1.0]), quad(0.3, [0.9, 0.5, 0.1, 0.25])];
    check_image("opaque and transparent quads", &sc);
    // With the hardware filter too (PoCL interpolates in f32: the same bound holds there).
    let mut sc = intersecting_scene();
    sc.filter = Filter::Hardware;
    let want = cpu(&sc);
    let mut cl = opencl();
    let (got, _) = cl_frame(&mut cl, &sc);
    let c = compare(&got, &want, Tolerance { mean: 1e-4, max: 5e-3, p99: 1e-3 }, ("opencl", "cpu"));
    if let Err(m) = c.check("opencl-geometry-hardware") {
        panic!("{m}");
    }
}

#[test]
fn clip_plane_and_clip_mesh_match_cpu() {
    let plane = [0.3, 0.2, 1.0, -0.1];
    for keep in [Keep::Inside, Keep::Outside] {
        for mode in [Mode::Composite, Mode::Xray, Mode::Mip] {
            let mut sc = volume_scene(40);
            sc.mode = mode;
            sc.clips = vec![Clip::plane(plane, keep).unwrap()];
            check_peel(&format!("plane clip {keep:?} {}", mode.name()), &sc, layer_count_bound(40 * 40));
            check_image(&format!("plane clip {keep:?} {}", mode.name()), &sc);
        }
    }
    let sphere = shapes::icosphere(3, [1.0; 4])
        .unwrap()
        .transformed(&Transform { scale: DVec3::splat(0.45), translate: v3([0.1, 0.0, 0.05]), ..Transform::IDENTITY })
        .unwrap();
    for keep in [Keep::Inside, Keep::Outside] {
        let mut sc = volume_scene(40);
        sc.clips = vec![Clip::mesh(sphere.clone(), keep).unwrap()];
        check_peel(&format!("sphere clip {keep:?}"), &sc, layer_count_bound(40 * 40));
        check_image(&format!("sphere clip {keep:?}"), &sc);
    }
    // Both clips, and a transparent mesh: flips and layers in the same arrays.
    let mut sc = volume_scene(40);
    sc.clips = vec![Clip::mesh(sphere, Keep::Inside).unwrap(), Clip::plane(plane, Keep::Outside).unwrap()];
    sc.meshes = vec![shapes::icosphere(2, [0.3, 0.9, 0.4, 0.2]).unwrap().transformed(&Transform { scale: DVec3::splat(0.3), ..Transform::IDENTITY }).unwrap()];
    let d = check_peel("sphere and plane clip with a mesh", &sc, layer_count_bound(40 * 40));
    assert!(d.compared > 1000, "{d:?}");
    check_image("sphere and plane clip with a mesh", &sc);
}

// ---------------------------------------------------------------- what stays as it was

#[test]
fn scene_without_geometry_renders_bit_identically_through_the_kernel_it_always_had() {
    let mut cl = opencl();
    let mut sc = volume_scene(48);
    sc.filter = Filter::Exact;
    sc.skip = volcast::scene::SkipMode::Ert;
    let before = cl.render(&sc).unwrap();
    assert!(cl.last_layers().unwrap().is_none(), "no geometry, no peel");
    // Its program is built from options without GEOMETRY and holds no geometry kernel.
    let key = FeatureKey::of(&sc).untiled();
    assert!(!build_options(&key).contains("GEOMETRY"));
    let plain = cl.build_source(&program_source(), &build_options(&key), "plain").unwrap();
    let names = |p: &ocl::Program| match p.info(ocl::enums::ProgramInfo::KernelNames) {
        Ok(ocl::enums::ProgramInfoResult::KernelNames(n)) => n,
        other => panic!("kernel names: {other:?}"),
    };
    let plain_names = names(&plain);
    assert!(plain_names.contains("raycast") && !plain_names.contains("peel") && !plain_names.contains("raycast_layers"), "{plain_names}");
    let geo = cl.build_source(&program_source(), &geometry_build_options(&key), "geometry").unwrap();
    assert!(names(&geo).contains("peel") && names(&geo).contains("raycast_layers"));
    // A geometry frame in between changes nothing about the next plain one.
    let mut with = sc.clone();
    with.meshes = vec![shapes::icosphere(2, [0.2, 0.6, 0.9, 0.3]).unwrap()];
    cl.render(&with).unwrap();
    let after = cl.render(&sc).unwrap();
    assert_eq!(before.rgb, after.rgb, "bit for bit");
    assert_eq!(before.counters, after.counters);
    // A clip that keeps the whole volume sends the rays through raycast_layers with no layer or
    // flip: the same samples, the same image, bit for bit.
    let mut all_kept = sc.clone();
    all_kept.clips = vec![Clip::plane([0.0, 0.0, 1.0, -10.0], Keep::Inside).unwrap()];
    let through_layers = cl.render(&all_kept).unwrap();
    assert!(cl.last_layers().unwrap().is_some());
    assert_eq!(through_layers.rgb, before.rgb, "raycast_layers samples where raycast does");
    assert_eq!(through_layers.counters, before.counters);
}

/// Multi-pass through geometry runs the single-pass rays' decisions, spread over passes: the
/// same image (skipped samples are invisible, so only float rounding could differ), the same
/// rays, hits and terminations, and without skipping the same samples. An opaque quad inside
/// the volume ends most rays (finished through their surface in a main or an intermediate
/// stage), a transparent one in front of it and a clip plane cut segments mid-pass. Naive
/// dispatch (every ray checks itself) and compaction (work lists) differ only in launches:
/// images and every count agree bit for bit.
#[test]
fn multi_pass_geometry_renders_the_single_pass_image_naive_or_compacted() {
    let mut sc = volume_scene(40);
    sc.filter = Filter::Exact;
    sc.samples_per_pass = 6;
    let quad = |z: f64, c: [f64; 4]| shapes::rectangle(v3([-0.7, -0.7, z]), v3([1.4, 0.0, 0.0]), v3([0.0, 1.4, 0.0]), c).unwrap();
    sc.meshes = vec![quad(-0.1, [0.1, 0.9, 0.3, 1.0]), quad(0.2, [0.9, 0.5, 0.1, 0.25])];
    sc.clips = vec![Clip::plane([1.0, 0.4, 0.0, -0.2], Keep::Inside).unwrap()];
    sc.layers = 4;
    let tol = Tolerance { mean: 1e-7, max: 1e-6, p99: 1e-6 };
    let mut cl = opencl();
    for skip in [SkipMode::None, SkipMode::Ert, SkipMode::NnOmni] {
        sc.skip = skip;
        sc.passes = Passes::Single;
        let single = cl.render(&sc).unwrap();
        assert!(single.layers.is_empty(), "{}: a single-pass frame has no section counts", skip.name());
        sc.passes = Passes::Multi;
        sc.compaction = true;
        let compacted = cl.render(&sc).unwrap();
        sc.compaction = false;
        let naive = cl.render(&sc).unwrap();
        let what = format!("multi-pass {}", skip.name());
        assert_finite(&compacted, &what);
        let d = diff(&compacted, &single, &tol);
        assert!(d.within(&tol), "{what} vs single pass: {d:?}");
        let (m, s) = (&compacted.counters, &single.counters);
        assert_eq!((m.rays, m.hits, m.terminated), (s.rays, s.hits, s.terminated), "{what}: rays, hits, terminated");
        assert!(s.terminated > 0, "{what}: the opaque quad terminates rays");
        if skip != SkipMode::NnOmni {
            assert_eq!(m.samples, s.samples, "{what}: without a skip structure the same pieces are sampled");
        }
        assert_eq!(compacted.layers.len(), sc.layers as usize + 1, "{what}: one entry per section");
        assert!(compacted.layers[1].main > 0, "{what}: rays are marched behind the transparent quad");
        assert_eq!(naive.rgb, compacted.rgb, "{what}: naive vs compacted image");
        assert_eq!(naive.counters, compacted.counters, "{what}: naive vs compacted counters");
        assert_eq!(naive.passes, compacted.passes, "{what}: naive vs compacted passes");
        assert_eq!(naive.layers, compacted.layers, "{what}: naive vs compacted sections");
    }
}

/// Geometry the OpenCL peel cannot hold is an error naming the limit, not a panic, in either
/// schedule.
#[test]
fn too_many_clips_are_refused_with_a_message() {
    for passes in [Passes::Single, Passes::Multi] {
        let mut sc = volume_scene(8);
        sc.passes = passes;
        sc.clips = (0..17).map(|i| Clip::plane([0.0, 0.0, 1.0, 10.0 + i as f64], Keep::Outside).unwrap()).collect();
        let e = opencl().render(&sc).expect_err("17 clips").to_string();
        assert!(e.contains("17 clips") && e.contains("16"), "{passes:?}: {e}");
    }
}

#[test]
fn a_transparent_layer_over_an_empty_volume_is_bg_times_one_minus_a_plus_a_rgb() {
    let mut sc = scene(uniform_u8([8; 3], 0), look_from([1.0, 0.7, 1.2], 40.0), 24);
    sc.transfer = TransferFunction::constant([1.0, 1.0, 1.0, 0.0]);
    let c = [0.7, 0.2, 0.4, 0.35];
    sc.meshes = vec![shapes::rectangle(v3([-10.0, -10.0, 0.0]), v3([20.0, 0.0, 0.0]), v3([0.0, 20.0, 0.0]), c).unwrap()];
    let (f, _) = cl_frame(&mut opencl(), &sc);
    for p in &f.rgb {
        for k in 0..3 {
            let want = (1.0 - c[3]) * sc.background[k] + c[3] * c[k];
            assert!((p[k] as f64 - want).abs() < 1e-6, "{p:?} vs channel {k} = {want}");
        }
    }
}
