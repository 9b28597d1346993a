//! The wgpu half of embedded geometry (docs/GEOMETRY.md, "wgpu"): the device's own peel
//! (wgsl/peel.wgsl) against the CPU's exact layers (`LayerImage::to_gpu`) and against OpenCL's
//! peel, images through layers and clips against the CPU reference and against OpenCL, the
//! geometry stages under naga, the refusals that remain, and scenes without geometry rendering
//! bit-identically through the pipeline they always had.
//!
//! Runs on lavapipe here (XDG_RUNTIME_DIR set); needs an OpenCL platform for the OpenCL
//! comparisons. Images are small (<= 48x48) so the suite stays fast on a 2-core CPU device.

mod common;
use common::*;
use glam::DVec3;
use volcast::backend::opencl::OpenClBackend;
use volcast::backend::wgpu::shaders::Stage;
use volcast::backend::wgpu::{Readback, WgpuBackend};
use volcast::backend::{Backend, Frame};
use volcast::camera::{Camera, Projection};
use volcast::compare::{compare, counters_within_bound, layer_count_bound, layer_diff, LayerDiff, Tolerance};
use volcast::geometry::{shapes, Clip, Geometry, GpuLayers, Keep, Transform};
use volcast::layout::FeatureKey;
use volcast::scene::{Filter, Mode};
use volcast::Scene;

/// wgpu peel depths against the CPU's `to_gpu` depths, in world units (the scenes are ~1
/// across): the peel is the f32 twin of opencl/peel.cl (f32 ray setup, vertices and edge
/// functions against f64), so the OpenCL bound holds: ~1e-6 of the O(1) distance from the GPU
/// ray's origin, more at grazing incidence. A missed or mis-ordered surface is off by >= 1e-2.
const DEPTH_TOL: Tolerance = Tolerance { mean: 1e-6, max: 1e-4, p99: 1e-5 };
/// Images through geometry against the CPU reference, exact filter, in linear 0..1 units: the
/// bound tests/opencl_geometry.rs uses (f32 ray setup and the 4096-entry TF table); piece
/// boundaries move with the f32 depths (~1e-6), which changes a pixel far less.
const EXACT_TOL: Tolerance = Tolerance { mean: 2e-6, max: 1e-4, p99: 2e-5 };
/// wgpu against OpenCL through geometry (both f32, exact filter): each is within EXACT_TOL of
/// the CPU, and both run the same f32 program, so they agree at least as closely.
const GPU_PAIR_TOL: Tolerance = EXACT_TOL;

/// Pixels whose layer counts may differ from the f64 reference: the wgpu peel has no exact
/// fallback for an edge function within f32 rounding of zero (as OpenCL's), so a ray within
/// rounding of a silhouette edge may cross both sides where f64 crosses neither, or the
/// reverse; that is 0.1 % of the image plus two (`layer_count_bound`, crosscheck's bound).
fn wgpu_layer_count_bound(pixels: usize) -> usize {
    layer_count_bound(pixels)
}

fn wgpu() -> WgpuBackend {
    WgpuBackend::new().unwrap_or_else(|e| panic!("these tests need a wgpu adapter: {e}"))
}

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

/// Renders on wgpu and returns the frame and the peel it made.
fn wg_frame(b: &mut WgpuBackend, sc: &Scene) -> (Frame, GpuLayers) {
    let f = b.render_with(sc, Readback::Full).unwrap_or_else(|e| panic!("wgpu render: {e}"));
    let layers = b.last_layers().unwrap_or_else(|e| panic!("peel readback: {e}")).expect("a geometry frame has a peel");
    (f, layers)
}

/// The wgpu peel against the CPU's (and OpenCL's): depths within DEPTH_TOL, at most
/// `max_mismatch` pixels with other counts, colours equal where the counts are.
fn check_peel(what: &str, sc: &Scene, max_mismatch: usize) -> LayerDiff {
    let (_, got) = wg_frame(&mut wgpu(), sc);
    let want = cpu_layers(sc);
    let d = layer_diff(&got, &want);
    eprintln!("{what}: wgpu-cpu {d:?}");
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
    // The OpenCL peel is the same f32 program: the same bound against it.
    let mut cl = opencl();
    cl.render(sc).unwrap_or_else(|e| panic!("opencl render: {e}"));
    let theirs = cl.last_layers().unwrap().expect("opencl peeled");
    let e = layer_diff(&got, &theirs);
    eprintln!("{what}: wgpu-opencl {e:?}");
    assert!(e.within(&DEPTH_TOL, max_mismatch) && e.color_mismatch == 0, "{what}: wgpu against opencl: {e:?}");
    d
}

/// The wgpu image against the CPU reference and OpenCL (exact filter), counters within bound.
fn check_image(what: &str, sc: &Scene) {
    let mut sc = sc.clone();
    sc.filter = Filter::Exact;
    let want = cpu(&sc);
    let (got, _) = wg_frame(&mut wgpu(), &sc);
    assert_finite(&got, what);
    let c = compare(&got, &want, EXACT_TOL, ("wgpu", "cpu"));
    eprintln!("{what}: wgpu-cpu {:?}", c.stats);
    if let Err(m) = c.check(&format!("wgpu-geometry-{what}")) {
        panic!("{m}");
    }
    if let Err(m) = counters_within_bound(&want.counters, &got.counters) {
        panic!("{what}: counters {:?} vs cpu {:?}: {m}", got.counters, want.counters);
    }
    let theirs = opencl().render(&sc).unwrap_or_else(|e| panic!("opencl render: {e}"));
    let c = compare(&got, &theirs, GPU_PAIR_TOL, ("wgpu", "opencl"));
    eprintln!("{what}: wgpu-opencl {:?}", c.stats);
    if let Err(m) = c.check(&format!("wgpu-opencl-geometry-{what}")) {
        panic!("{m}");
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

// ---------------------------------------------------------------- the shaders

#[test]
fn geometry_stages_validate_with_naga_for_every_geometry_key() {
    for stage in Stage::GEOMETRY {
        let src = stage.source();
        let module = naga::front::wgsl::parse_str(&src).unwrap_or_else(|e| panic!("{}: {}", stage.file(), e.emit_to_string(&src)));
        let info = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
            .validate(&module)
            .unwrap_or_else(|e| panic!("{}: {}", stage.file(), e.emit_to_string(&src)));
        for key in FeatureKey::all_geometry() {
            let mut constants = naga::back::PipelineConstants::default();
            for (name, value) in stage.constants(&key) {
                constants.insert(name.to_string(), value);
            }
            let (m, i) = naga::back::pipeline_constants::process_overrides(&module, &info, Some((naga::ShaderStage::Compute, stage.entry_point())), &constants)
                .unwrap_or_else(|e| panic!("{} {}: overrides: {e}", stage.file(), key.label()));
            let words = naga::back::spv::write_vec(&m, &i, &naga::back::spv::Options::default(), None)
                .unwrap_or_else(|e| panic!("{} {}: SPIR-V: {e}", stage.file(), key.label()));
            assert!(words.len() > 100);
        }
    }
    // The plain stages never declare the geometry constant: their pipelines are unchanged.
    assert!(!Stage::Raycast.source().contains("override CLIPS"));
}

#[test]
fn peel_params_layout_matches_wgsl() {
    use std::mem::{offset_of, size_of};
    use volcast::backend::wgpu::peel::PeelParams;
    let module = naga::front::wgsl::parse_str(&Stage::Peel.source()).unwrap();
    let ty = module.types.iter().find(|(_, t)| t.name.as_deref() == Some("PeelParams")).expect("PeelParams in peel.wgsl").1;
    let naga::TypeInner::Struct { members, span } = &ty.inner else { panic!("PeelParams is a struct") };
    let got: Vec<(String, u32)> = members.iter().map(|m| (m.name.clone().unwrap(), m.offset)).collect();
    let want = [
        ("n_layers", offset_of!(PeelParams, n_layers)),
        ("any_opaque", offset_of!(PeelParams, any_opaque)),
        ("surface_root", offset_of!(PeelParams, surface_root)),
        ("n_clips", offset_of!(PeelParams, n_clips)),
        ("inf", offset_of!(PeelParams, inf)),
    ];
    assert_eq!(got, want.iter().map(|(n, o)| (n.to_string(), *o as u32)).collect::<Vec<_>>());
    assert_eq!(*span as usize, size_of::<PeelParams>());
}

// ---------------------------------------------------------------- the peel

#[test]
fn peel_depths_equal_cpu_on_a_transparent_icosphere_around_the_volume() {
    let d = check_peel("icosphere around the volume", &around_scene(), wgpu_layer_count_bound(48 * 48));
    assert!(d.compared > 2 * 1000, "{d:?}");
}

#[test]
fn peel_interleaves_two_intersecting_meshes_as_the_cpu() {
    let sc = intersecting_scene();
    let d = check_peel("two intersecting boxes and a sphere", &sc, wgpu_layer_count_bound(48 * 48));
    let want = cpu_layers(&sc);
    let plane = 48 * 48;
    let interleaved = (0..plane).filter(|&i| (0..4).map(|k| want.rgba[k * plane + i][0]).eq([1.0, 0.0, 1.0, 0.0])).count();
    assert!(interleaved > 50, "pixels that see A, B, A, B: {interleaved} ({d:?})");
}

#[test]
fn peel_from_inside_a_closed_mesh_sees_one_layer_per_pixel_as_the_cpu() {
    let sc = inside_scene();
    let (_, got) = wg_frame(&mut wgpu(), &sc);
    let plane = 32 * 32;
    let one = (0..plane).filter(|&i| got.depth[i].is_finite() && got.depth[plane + i] == f32::INFINITY).count();
    assert_eq!(one, plane, "every pixel sees exactly the crossing ahead");
    check_peel("camera inside the icosphere", &sc, 0);
}

#[test]
fn peel_counts_rays_tangent_to_a_cube_as_the_cpu() {
    // Orthographic along +x, 16x16, half height 2: rays run exactly along the cube's faces and
    // edges at +-5/8 (tests/opencl_geometry.rs explains the set-up).
    let cube = shapes::cuboid(DVec3::splat(-0.625), DVec3::splat(0.625), [1.0, 1.0, 1.0, 0.5]).unwrap();
    let mut sc = scene(uniform_u8([16; 3], 0), ortho_from([-2.0, 0.0, 0.0], 2.0), 16);
    sc.meshes = vec![cube];
    let (_, got) = wg_frame(&mut wgpu(), &sc);
    let d = layer_diff(&got, &cpu_layers(&sc));
    assert_eq!(d.count_mismatch, 0, "the same rules give the same counts: {d:?}");
    assert!(d.within(&DEPTH_TOL, 0), "{d:?}");
}

#[test]
fn peel_depths_equal_cpu_on_the_teapot_and_report_the_time() {
    let Some(dir) = shared_meshes() else { return };
    let place = Transform { scale: DVec3::splat(0.15), translate: v3([-0.03, -0.24, 0.0]), ..Transform::IDENTITY };
    let teapot = volcast::geometry::load_obj(&dir.join("teapot.obj"), Some([0.8, 0.7, 0.2, 0.4]), None).unwrap().transformed(&place).unwrap();
    assert_eq!(teapot.triangles.len(), 6320);
    let mut sc = volume_scene(96);
    sc.meshes = vec![teapot];
    let mut b = wgpu();
    // Times are reported, never asserted (speed lives in docs/BENCHMARKS.md).
    let (f, got) = wg_frame(&mut b, &sc);
    eprintln!("teapot (6320 triangles) 96x96 on {}: peel + ray casting gpu {:.1} ms", b.device_name(), f.gpu_time_ms.unwrap_or(f64::NAN));
    let d = layer_diff(&got, &cpu_layers(&sc));
    eprintln!("teapot: {d:?}");
    assert!(d.within(&DEPTH_TOL, wgpu_layer_count_bound(96 * 96)), "{d:?}");
    assert_eq!(d.color_mismatch, 0);
    assert!(d.compared > 96 * 96 / 10, "{d:?}");
}

// ---------------------------------------------------------------- images

#[test]
fn wgpu_images_through_layers_match_cpu_and_opencl() {
    check_image("icosphere around the volume", &around_scene());
    check_image("intersecting meshes", &intersecting_scene());
    check_image("inside a closed mesh", &inside_scene());
    // An opaque quad in the volume ends the rays, with a transparent one in front of it.
    let mut sc = volume_scene(48);
    let quad = |z: f64, c: [f64; 4]| shapes::rectangle(v3([-0.7, -0.7, z]), v3([1.4, 0.0, 0.0]), v3([0.0, 1.4, 0.0]), c).unwrap();
    sc.meshes = vec![quad(0.05, [0.1, 0.9, 0.3, 1.0]), quad(0.3, [0.9, 0.5, 0.1, 0.25])];
    check_image("opaque and transparent quads", &sc);
    // The hardware filter (lavapipe filters with 8-bit weights: tests/opencl_geometry.rs's
    // hardware bound).
    let mut sc = intersecting_scene();
    sc.filter = Filter::Hardware;
    let want = cpu(&sc);
    let (got, _) = wg_frame(&mut wgpu(), &sc);
    let c = compare(&got, &want, Tolerance { mean: 2e-3, max: 5e-2, p99: 1e-2 }, ("wgpu", "cpu"));
    if let Err(m) = c.check("wgpu-geometry-hardware") {
        panic!("{m}");
    }
}

#[test]
fn clip_plane_and_clip_mesh_match_cpu_and_opencl() {
    let plane = [0.3, 0.2, 1.0, -0.1];
    for keep in [Keep::Inside, Keep::Outside] {
        for mode in [Mode::Composite, Mode::Xray, Mode::Mip] {
            let mut sc = volume_scene(40);
            sc.mode = mode;
            sc.clips = vec![Clip::plane(plane, keep).unwrap()];
            check_peel(&format!("plane clip {keep:?} {}", mode.name()), &sc, wgpu_layer_count_bound(40 * 40));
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
        check_peel(&format!("sphere clip {keep:?}"), &sc, wgpu_layer_count_bound(40 * 40));
        check_image(&format!("sphere clip {keep:?}"), &sc);
    }
    // Both clips and a transparent mesh: flips and layers in the same arrays.
    let mut sc = volume_scene(40);
    sc.clips = vec![Clip::mesh(sphere, Keep::Inside).unwrap(), Clip::plane(plane, Keep::Outside).unwrap()];
    sc.meshes = vec![shapes::icosphere(2, [0.3, 0.9, 0.4, 0.2]).unwrap().transformed(&Transform { scale: DVec3::splat(0.3), ..Transform::IDENTITY }).unwrap()];
    let d = check_peel("sphere and plane clip with a mesh", &sc, wgpu_layer_count_bound(40 * 40));
    assert!(d.compared > 1000, "{d:?}");
    check_image("sphere and plane clip with a mesh", &sc);
}

// ---------------------------------------------------------------- what stays as it was

#[test]
fn scene_without_geometry_renders_bit_identically_through_the_pipeline_it_always_had() {
    let mut b = wgpu();
    let mut sc = volume_scene(48);
    sc.filter = Filter::Exact;
    sc.skip = volcast::scene::SkipMode::Ert;
    let before = b.render_with(&sc, Readback::Full).unwrap();
    assert!(b.last_layers().unwrap().is_none(), "no geometry, no peel");
    assert!(!b.last_key.unwrap().geometry);
    // A geometry frame in between changes nothing about the next plain one.
    let mut with = sc.clone();
    with.meshes = vec![shapes::icosphere(2, [0.2, 0.6, 0.9, 0.3]).unwrap()];
    b.render_with(&with, Readback::Full).unwrap();
    assert!(b.last_key.unwrap().geometry);
    let after = b.render_with(&sc, Readback::Full).unwrap();
    assert!(b.last_layers().unwrap().is_none());
    assert!(before.rgb == after.rgb, "bit for bit");
    assert_eq!(before.counters, after.counters);
    // A clip that keeps the whole volume sends the rays through layers.wgsl with no layer or
    // flip: the same samples, the same image, bit for bit.
    let mut all_kept = sc.clone();
    all_kept.clips = vec![Clip::plane([0.0, 0.0, 1.0, -10.0], Keep::Inside).unwrap()];
    let through_layers = b.render_with(&all_kept, Readback::Full).unwrap();
    assert!(b.last_layers().unwrap().is_some());
    assert!(through_layers.rgb == before.rgb, "layers.wgsl samples where raycast.wgsl does");
    assert_eq!(through_layers.counters, before.counters);
}

#[test]
fn fragment_geometry_and_too_many_clips_are_refused_with_a_message() {
    // (Multi-pass geometry renders: tests/geometry_passes.rs.)
    let sc = around_scene();
    let e = wgpu().render_fragment(&sc, Readback::Full).expect_err("the fragment path has no layers yet").to_string();
    assert!(e.contains("fragment") && e.contains("geometry"), "{e}");
    // Geometry the peel cannot hold is an error naming the limit, not a panic.
    let mut sc = volume_scene(8);
    sc.clips = (0..17).map(|i| Clip::plane([0.0, 0.0, 1.0, 10.0 + i as f64], Keep::Outside).unwrap()).collect();
    let e = wgpu().render(&sc).expect_err("17 clips").to_string();
    assert!(e.contains("17 clips") && e.contains("16") && e.contains("wgpu"), "{e}");
}

// ---------------------------------------------------------------- raster depth peeling

/// Pixels whose layer counts (or layer colours) may differ between the raster peel and the
/// f64 reference: the rasteriser decides coverage in fixed point (vertices snapped to its
/// sub-pixel grid, 1/256 pixel on lavapipe) with the top-left rule, the reference by the
/// watertight test with its step rule. Shared edges stay watertight in both (each pixel centre
/// covered by exactly one of the two triangles), so only pixel centres within the snapping of
/// a silhouette edge (or of a triangle edge between two colours) may differ: a few per
/// hundred silhouette pixels. Bound: 1 % of the image plus two.
fn raster_layer_count_bound(pixels: usize) -> usize {
    pixels / 100 + 2
}

/// Raster peel depths against the CPU's: the exact t of each fragment's own triangle plane in
/// f32 (not the interpolated depth), so the compute peel's bound holds.
const RASTER_DEPTH_TOL: Tolerance = DEPTH_TOL;

fn raster_wgpu() -> WgpuBackend {
    let mut b = wgpu();
    b.raster_peel = true;
    b
}

#[test]
fn raster_peel_depths_equal_cpu_within_the_coverage_bound() {
    for (what, sc) in [("icosphere around the volume", around_scene()), ("intersecting meshes", intersecting_scene()), ("inside a closed mesh", inside_scene())] {
        let mut b = raster_wgpu();
        let (_, got) = wg_frame(&mut b, &sc);
        let d = layer_diff(&got, &cpu_layers(&sc));
        let pixels = (sc.width * sc.height) as usize;
        eprintln!("raster {what}: {d:?}, {:?} layers peeled", b.last_raster_layers());
        assert!(d.compared > pixels / 4, "{what}: {d:?}");
        assert!(d.within(&RASTER_DEPTH_TOL, raster_layer_count_bound(pixels)), "{what}: {d:?}");
        assert!(d.color_mismatch <= raster_layer_count_bound(pixels), "{what}: {d:?}");
    }
    // A closed sphere has two layers: the third pass peels nothing and stops the peel.
    let mut b = raster_wgpu();
    wg_frame(&mut b, &around_scene());
    assert_eq!(b.last_raster_layers(), Some(2));
}

#[test]
fn raster_peel_images_match_cpu_but_for_the_coverage_bound() {
    for (what, mut sc) in [("icosphere around the volume", around_scene()), ("sphere and plane clip with a mesh", {
        let mut sc = volume_scene(40);
        sc.clips = vec![Clip::plane([0.3, 0.2, 1.0, -0.1], Keep::Outside).unwrap()];
        sc.meshes = vec![shapes::icosphere(2, [0.3, 0.9, 0.4, 0.2]).unwrap().transformed(&Transform { scale: DVec3::splat(0.3), ..Transform::IDENTITY }).unwrap()];
        sc
    })] {
        sc.filter = Filter::Exact;
        let want = cpu(&sc);
        let (got, _) = wg_frame(&mut raster_wgpu(), &sc);
        let pixels = (sc.width * sc.height) as usize;
        let over = volcast::compare::pixel_diffs(&got, &want).iter().filter(|&&e| e > EXACT_TOL.max).count();
        eprintln!("raster image {what}: {over} pixels over {}", EXACT_TOL.max);
        assert!(over <= raster_layer_count_bound(pixels), "{what}: {over} pixels differ");
    }
}

#[test]
fn raster_peel_shader_validates_with_naga() {
    let src = volcast::backend::wgpu::peel::raster_source();
    let module = naga::front::wgsl::parse_str(&src).unwrap_or_else(|e| panic!("peel_raster.wgsl: {}", e.emit_to_string(&src)));
    let info = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
        .validate(&module)
        .unwrap_or_else(|e| panic!("peel_raster.wgsl: {}", e.emit_to_string(&src)));
    for (stage, entry) in [(naga::ShaderStage::Vertex, "vs_peel"), (naga::ShaderStage::Fragment, "fs_peel"), (naga::ShaderStage::Compute, "resolve")] {
        let (m, i) = naga::back::pipeline_constants::process_overrides(&module, &info, Some((stage, entry)), &Default::default())
            .unwrap_or_else(|e| panic!("{entry}: overrides: {e}"));
        let words = naga::back::spv::write_vec(&m, &i, &naga::back::spv::Options::default(), None).unwrap_or_else(|e| panic!("{entry}: SPIR-V: {e}"));
        assert!(words.len() > 100);
    }
}

#[test]
fn raster_peel_of_rays_tangent_to_a_cube_stays_within_the_coverage_bound() {
    // The compute peel's tangent test (rows and columns exactly along the cube's faces and
    // edges): the rasteriser's top-left rule decides those pixel centres, not the step rule,
    // so whole tangent rows may differ; each such row is a silhouette edge, and a face seen
    // edge-on yields no fragment in either.
    let cube = shapes::cuboid(DVec3::splat(-0.625), DVec3::splat(0.625), [1.0, 1.0, 1.0, 0.5]).unwrap();
    let mut sc = scene(uniform_u8([16; 3], 0), ortho_from([-2.0, 0.0, 0.0], 2.0), 16);
    sc.meshes = vec![cube];
    let (_, got) = wg_frame(&mut raster_wgpu(), &sc);
    let d = layer_diff(&got, &cpu_layers(&sc));
    eprintln!("raster tangent cube: {d:?}");
    // Rows at y = +-5/8 and columns at z = +-5/8 inside the face: at most 4 * 10 pixels.
    assert!(d.count_mismatch <= 40, "{d:?}");
    assert!(d.within(&RASTER_DEPTH_TOL, 40), "{d:?}");
}

#[test]
fn scene_file_peel_raster_selects_the_raster_peel_on_wgpu() {
    let d = tempfile::tempdir().unwrap();
    // A transparent quad through the middle of the box.
    std::fs::write(d.path().join("quad.obj"), "v -0.7 -0.7 0.1\nv 0.7 -0.7 0.1\nv 0.7 0.7 0.1\nv -0.7 0.7 0.1\nf 1 2 3 4\n").unwrap();
    let text = |peel: &str| {
        format!(
            "[volume]\nphantom = \"marschner-lobb\"\nsize = [12, 12, 12]\n[camera]\neye = [1.1, 0.8, 1.3]\n[image]\nsize = [24, 24]\n\
             [render]\npeel = \"{peel}\"\n[[mesh]]\npath = \"quad.obj\"\ncolor = [0.9, 0.4, 0.1, 0.3]\n"
        )
    };
    let p = d.path().join("s.toml");
    std::fs::write(&p, text("raster")).unwrap();
    let sc = Scene::from_file(&p).unwrap();
    assert_eq!(sc.peel, volcast::scene::Peel::Raster);
    let mut b = wgpu();
    let (f, got) = wg_frame(&mut b, &sc);
    assert_eq!(b.last_raster_layers(), Some(1), "one quad: one layer, then a pass that peels nothing");
    let dl = layer_diff(&got, &cpu_layers(&sc));
    assert!(dl.within(&RASTER_DEPTH_TOL, raster_layer_count_bound(24 * 24)), "{dl:?}");
    assert_finite(&f, "raster scene file");
    // The default is the compute peel.
    std::fs::write(&p, text("compute")).unwrap();
    let sc = Scene::from_file(&p).unwrap();
    wg_frame(&mut b, &sc);
    assert_eq!(b.last_raster_layers(), None);
    std::fs::write(&p, text("scanline")).unwrap();
    let e = Scene::from_file(&p).expect_err("unknown peel").to_string();
    assert!(e.contains("s.toml") && e.contains("scanline"), "{e}");
}
