//! Embedded geometry on the GPU backends (docs/GEOMETRY.md, "wgpu" and "OpenCL"), one body per
//! claim, run on wgpu compute and OpenCL (`for_each_geometry_gpu_backend!`): each device's own
//! peel (wgsl/peel.wgsl, opencl/peel.cl) against the CPU's exact layers (`LayerImage::to_gpu`)
//! on an icosphere, intersecting meshes, a camera inside a mesh, rays tangent to a cube, an
//! icosphere's silhouette and the teapot; images through layers and clips against the CPU
//! reference; scenes without geometry rendering bit-identically through the path they always
//! had; a transparent layer's known answer; the too-many-clips refusal. Then wgpu against
//! OpenCL, peels and images (one test each, not per backend).
//!
//! What only one backend has: tests/wgpu_geometry.rs (naga, PeelParams, the raster peel, the
//! fragment refusal), tests/opencl_geometry.rs (program build options, multi-pass naive vs
//! compacted). Skip modes and per-section counts: tests/geometry_passes.rs.
//!
//! Runs on lavapipe (XDG_RUNTIME_DIR set) and PoCL here. Images are small (<= 64x64; the
//! teapot's timing runs are 96x96 and 128x128) so the suite stays fast on a 2-core CPU device.

use crate::common;
use common::geometry::*;
use common::tolerance::{GPU_PAIR_GEOMETRY_TOL, OPENCL_CPU_HARDWARE_TOL, PEEL_DEPTH_TOL, WGPU_GEOMETRY_HARDWARE_TOL};
use common::*;
use glam::DVec3;
use volcast::backend::opencl::OpenClBackend;
use volcast::backend::{BackendKind, Frame};
use volcast::compare::{compare, layer_diff};
use volcast::geometry::{self, shapes, Clip, GpuLayers, Keep, Transform};
use volcast::scene::{Filter, Mode, Passes, SkipMode};
use volcast::transfer::TransferFunction;
use volcast::Scene;

/// The clip scenes, 40x40, with the least number of layers their peel must compare: a plane
/// kept inside or outside in every mode, an icosphere clip kept inside or outside, and both
/// clips with a transparent mesh (flips and layers in the same arrays).
fn clip_scenes() -> Vec<(String, Scene, usize)> {
    let plane = [0.3, 0.2, 1.0, -0.1];
    let mut out = Vec::new();
    for keep in [Keep::Inside, Keep::Outside] {
        for mode in [Mode::Composite, Mode::Xray, Mode::Mip] {
            let mut sc = volume_scene(40);
            sc.mode = mode;
            sc.clips = vec![Clip::plane(plane, keep).unwrap()];
            out.push((format!("plane clip {keep:?} {}", mode.name()), sc, 0));
        }
    }
    let sphere = shapes::icosphere(3, [1.0; 4])
        .unwrap()
        .transformed(&Transform { scale: DVec3::splat(0.45), translate: v3([0.1, 0.0, 0.05]), ..Transform::IDENTITY })
        .unwrap();
    for keep in [Keep::Inside, Keep::Outside] {
        let mut sc = volume_scene(40);
        sc.clips = vec![Clip::mesh(sphere.clone(), keep).unwrap()];
        out.push((format!("sphere clip {keep:?}"), sc, 0));
    }
    // Both clips, and a transparent mesh: flips and layers in the same arrays.
    let mut sc = volume_scene(40);
    sc.clips = vec![Clip::mesh(sphere, Keep::Inside).unwrap(), Clip::plane(plane, Keep::Outside).unwrap()];
    sc.meshes = vec![shapes::icosphere(2, [0.3, 0.9, 0.4, 0.2])
        .unwrap()
        .transformed(&Transform { scale: DVec3::splat(0.3), ..Transform::IDENTITY })
        .unwrap()];
    out.push(("sphere and plane clip with a mesh".to_string(), sc, 1000));
    out
}

// ---------------------------------------------------------------- the peel

fn peel_depths_equal_cpu_on_a_transparent_icosphere_around_the_volume(kind: BackendKind) {
    let d = check_peel(kind, "icosphere around the volume", &around_scene(), gpu_layer_count_bound(48 * 48));
    // Front and back face over most of the image.
    assert!(d.compared > 2 * 1000, "{d:?}");
}

fn peel_interleaves_two_intersecting_meshes_as_the_cpu(kind: BackendKind) {
    let sc = intersecting_scene();
    let d = check_peel(kind, "two intersecting boxes and a sphere", &sc, gpu_layer_count_bound(48 * 48));
    // Equal colours slice by slice (checked above) is the interleaving order A, B, A, B.
    let want = cpu_layers(&sc);
    let plane = 48 * 48;
    let interleaved = (0..plane).filter(|&i| (0..4).map(|k| want.rgba[k * plane + i][0]).eq([1.0, 0.0, 1.0, 0.0])).count();
    assert!(interleaved > 50, "pixels that see A, B, A, B: {interleaved} ({d:?})");
}

fn peel_from_inside_a_closed_mesh_sees_one_layer_per_pixel_as_the_cpu(kind: BackendKind) {
    let sc = inside_scene();
    let (_, got) = gpu_frame(kind, &sc);
    let plane = 32 * 32;
    let one = (0..plane).filter(|&i| got.depth[i].is_finite() && got.depth[plane + i] == f32::INFINITY).count();
    assert_eq!(one, plane, "every pixel sees exactly the crossing ahead");
    check_peel(kind, "camera inside the icosphere", &sc, 0);
}

fn peel_counts_rays_tangent_to_a_cube_as_the_cpu(kind: BackendKind) {
    // Orthographic along +x, 16x16, half height 2: ray origins are odd multiples of 1/8 (exact
    // in f32 and f64), so the rows and columns at +-5/8 run exactly along the cube's faces and
    // edges: in a face's plane (never crossed) and along its edges (both sides or neither).
    let cube = shapes::cuboid(DVec3::splat(-0.625), DVec3::splat(0.625), [1.0, 1.0, 1.0, 0.5]).unwrap();
    let mut sc = scene(uniform_u8([16; 3], 0), ortho_from([-2.0, 0.0, 0.0], 2.0), 16);
    sc.meshes = vec![cube];
    let (_, got) = gpu_frame(kind, &sc);
    let want = cpu_layers(&sc);
    let d = layer_diff(&got, &want);
    assert_eq!(d.count_mismatch, 0, "the same rules give the same counts: {d:?}");
    assert!(d.within(&PEEL_DEPTH_TOL, 0), "{d:?}");
    // The tangent rows do occur: pixels at y or z = +-5/8.
    let tangent =
        (0..16u32).filter(|&p| (15.0 - 2.0 * p as f64) / 8.0 == 0.625 || (15.0 - 2.0 * p as f64) / 8.0 == -0.625).count();
    assert_eq!(tangent, 2);
}

/// The tangent claim on a generic perspective view of an icosphere, whose silhouette rays run
/// within rounding of edges and vertices: counts may differ only there.
fn peel_counts_differ_from_the_cpu_only_within_rounding_of_a_silhouette(kind: BackendKind) {
    let mut sc = volume_scene(64);
    sc.meshes = vec![shapes::icosphere(2, [1.0, 1.0, 1.0, 0.5]).unwrap()];
    check_peel(kind, "icosphere silhouette", &sc, gpu_layer_count_bound(64 * 64));
}

/// Renders on a fresh backend of `kind` and says where the time went: OpenCL times its peel
/// apart (`last_peel_ms`, not in the `Backend` trait); wgpu's gpu time is peel + ray casting.
fn timed_frame(kind: BackendKind, sc: &Scene) -> (Frame, GpuLayers, String) {
    if kind == BackendKind::Opencl {
        let mut cl = OpenClBackend::new(None).unwrap_or_else(|e| panic!("these tests need an OpenCL device: {e}"));
        let (f, got) = frame_on(&mut cl, sc);
        let note = format!(
            "on {}: peel {:.1} ms, frame gpu {:.1} ms",
            volcast::Backend::device_name(&cl),
            cl.last_peel_ms.unwrap_or(f64::NAN),
            f.gpu_time_ms.unwrap_or(f64::NAN)
        );
        (f, got, note)
    } else {
        let mut b = backend(kind);
        let (f, got) = frame_on(&mut *b, sc);
        let note = format!("on {}: peel + ray casting gpu {:.1} ms", b.device_name(), f.gpu_time_ms.unwrap_or(f64::NAN));
        (f, got, note)
    }
}

fn peel_depths_equal_cpu_on_the_teapot_and_report_the_time(kind: BackendKind) {
    let Some(dir) = shared_meshes() else { return };
    let place = Transform { scale: DVec3::splat(0.15), translate: v3([-0.03, -0.24, 0.0]), ..Transform::IDENTITY };
    let teapot =
        geometry::load_obj(&dir.join("teapot.obj"), Some([0.8, 0.7, 0.2, 0.4]), None).unwrap().transformed(&place).unwrap();
    assert_eq!(teapot.triangles.len(), 6320);
    // 96x96 was wgpu's size and 128x128 OpenCL's: both run both.
    for size in [96u32, 128] {
        let mut sc = volume_scene(size);
        sc.meshes = vec![teapot.clone()];
        // Times are reported, never asserted (speed lives in docs/BENCHMARKS.md).
        let (_, got, note) = timed_frame(kind, &sc);
        eprintln!("teapot (6320 triangles) {size}x{size}, {} {note}", kind.name());
        let d = layer_diff(&got, &cpu_layers(&sc));
        let pixels = (size * size) as usize;
        eprintln!("teapot {size}: {d:?}");
        assert!(d.within(&PEEL_DEPTH_TOL, gpu_layer_count_bound(pixels)), "{size}x{size}: {d:?}");
        assert_eq!(d.color_mismatch, 0, "{size}x{size}");
        assert!(d.compared > pixels / 10, "{size}x{size}: {d:?}");
    }
}

// ---------------------------------------------------------------- images

fn images_through_layers_match_cpu(kind: BackendKind) {
    check_image(kind, "icosphere around the volume", &around_scene());
    check_image(kind, "intersecting meshes", &intersecting_scene());
    check_image(kind, "inside a closed mesh", &inside_scene());
    // An opaque quad in the volume ends the rays, with a transparent one in front of it.
    check_image(kind, "opaque and transparent quads", &quads_scene());
}

fn images_through_layers_with_the_hardware_filter_match_cpu(kind: BackendKind) {
    // Per-backend bounds: the devices' filtering differs, not the layers. PoCL interpolates in
    // f32, so OpenCL's bound is close to the exact filter's; lavapipe filters with 8-bit
    // weights, which OpenCL's stricter bound cannot hold (measured on lavapipe: mean 2.6e-4,
    // p99 1.3e-3, against its mean 1e-4 and p99 1e-3), so wgpu keeps the bound it always had.
    let tol = match kind {
        BackendKind::Opencl => OPENCL_CPU_HARDWARE_TOL,
        BackendKind::Wgpu => WGPU_GEOMETRY_HARDWARE_TOL,
        other => panic!("no hardware-filter bound for {}", other.name()),
    };
    let mut sc = intersecting_scene();
    sc.filter = Filter::Hardware;
    let want = cpu(&sc);
    let (got, _) = gpu_frame(kind, &sc);
    assert_finite(&got, "hardware filter");
    let c = compare(&got, &want, tol, (kind.name(), "cpu"));
    eprintln!("hardware filter: {}-cpu {:?}", kind.name(), c.stats);
    if let Err(m) = c.check(&format!("{}-geometry-hardware", kind.name())) {
        panic!("{m}");
    }
}

fn clip_plane_and_clip_mesh_match_cpu(kind: BackendKind) {
    for (what, sc, min_compared) in clip_scenes() {
        let d = check_peel(kind, &what, &sc, gpu_layer_count_bound(40 * 40));
        assert!(d.compared > min_compared, "{what}: {d:?}");
        check_image(kind, &what, &sc);
    }
}

// ---------------------------------------------------------------- what stays as it was

/// A scene without geometry peels nothing and renders through the kernel (OpenCL `raycast`) or
/// pipeline (wgpu raycast.wgsl) it always had: a geometry frame in between changes nothing
/// about the next plain one, and a clip that keeps the whole volume sends the rays through the
/// layers path (OpenCL's geometry kernel, wgpu's layers_tex.wgsl composition) with no layer or flip: the same
/// samples, the same image, bit for bit. (What the plain program or pipeline holds:
/// tests/opencl_geometry.rs, tests/wgpu_geometry.rs.)
fn scene_without_geometry_renders_bit_identically_through_the_path_it_always_had(kind: BackendKind) {
    let mut b = backend(kind);
    let mut sc = volume_scene(48);
    sc.filter = Filter::Exact;
    sc.skip = SkipMode::Ert;
    let before = b.render(&sc).unwrap();
    assert!(b.last_layers().unwrap().is_none(), "no geometry, no peel");
    // A geometry frame in between changes nothing about the next plain one.
    let mut with = sc.clone();
    with.meshes = vec![shapes::icosphere(2, [0.2, 0.6, 0.9, 0.3]).unwrap()];
    b.render(&with).unwrap();
    assert!(b.last_layers().unwrap().is_some(), "a geometry frame peels");
    let after = b.render(&sc).unwrap();
    assert!(b.last_layers().unwrap().is_none(), "no geometry, no peel, after a geometry frame");
    assert!(before.rgb == after.rgb, "bit for bit");
    assert_eq!(before.counters, after.counters);
    let mut all_kept = sc.clone();
    all_kept.clips = vec![Clip::plane([0.0, 0.0, 1.0, -10.0], Keep::Inside).unwrap()];
    let through_layers = b.render(&all_kept).unwrap();
    assert!(b.last_layers().unwrap().is_some());
    assert!(through_layers.rgb == before.rgb, "the layers path samples where the plain one does");
    assert_eq!(through_layers.counters, before.counters);
}

fn a_transparent_layer_over_an_empty_volume_is_bg_times_one_minus_a_plus_a_rgb(kind: BackendKind) {
    let mut sc = scene(uniform_u8([8; 3], 0), look_from([1.0, 0.7, 1.2], 40.0), 24);
    sc.transfer = TransferFunction::constant([1.0, 1.0, 1.0, 0.0]);
    let c = [0.7, 0.2, 0.4, 0.35];
    sc.meshes = vec![shapes::rectangle(v3([-10.0, -10.0, 0.0]), v3([20.0, 0.0, 0.0]), v3([0.0, 20.0, 0.0]), c).unwrap()];
    let (f, _) = gpu_frame(kind, &sc);
    for p in &f.rgb {
        for k in 0..3 {
            let want = (1.0 - c[3]) * sc.background[k] + c[3] * c[k];
            assert!((p[k] as f64 - want).abs() < 1e-6, "{p:?} vs channel {k} = {want}");
        }
    }
}

/// Geometry the peel cannot hold is an error naming the limit and the backend, not a panic,
/// in either schedule.
fn too_many_clips_are_refused_with_a_message(kind: BackendKind) {
    for passes in [Passes::Single, Passes::Multi] {
        let mut sc = volume_scene(8);
        sc.passes = passes;
        sc.clips = (0..17).map(|i| Clip::plane([0.0, 0.0, 1.0, 10.0 + i as f64], Keep::Outside).unwrap()).collect();
        let e = volcast::error::chain(&backend(kind).render(&sc).expect_err("17 clips"));
        assert!(e.contains("17 clips") && e.contains("16") && e.contains(kind.name()), "{passes:?}: {e}");
    }
}

for_each_geometry_gpu_backend! {
    peel_depths_equal_cpu_on_a_transparent_icosphere_around_the_volume => peel_depths_equal_cpu_on_a_transparent_icosphere_around_the_volume;
    peel_interleaves_two_intersecting_meshes_as_the_cpu => peel_interleaves_two_intersecting_meshes_as_the_cpu;
    peel_from_inside_a_closed_mesh_sees_one_layer_per_pixel_as_the_cpu => peel_from_inside_a_closed_mesh_sees_one_layer_per_pixel_as_the_cpu;
    peel_counts_rays_tangent_to_a_cube_as_the_cpu => peel_counts_rays_tangent_to_a_cube_as_the_cpu;
    peel_counts_differ_from_the_cpu_only_within_rounding_of_a_silhouette => peel_counts_differ_from_the_cpu_only_within_rounding_of_a_silhouette;
    peel_depths_equal_cpu_on_the_teapot_and_report_the_time => peel_depths_equal_cpu_on_the_teapot_and_report_the_time;
    images_through_layers_match_cpu => images_through_layers_match_cpu;
    images_through_layers_with_the_hardware_filter_match_cpu => images_through_layers_with_the_hardware_filter_match_cpu;
    clip_plane_and_clip_mesh_match_cpu => clip_plane_and_clip_mesh_match_cpu;
    scene_without_geometry_renders_bit_identically_through_the_path_it_always_had => scene_without_geometry_renders_bit_identically_through_the_path_it_always_had;
    a_transparent_layer_over_an_empty_volume_is_bg_times_one_minus_a_plus_a_rgb => a_transparent_layer_over_an_empty_volume_is_bg_times_one_minus_a_plus_a_rgb;
    too_many_clips_are_refused_with_a_message => too_many_clips_are_refused_with_a_message;
}

// ---------------------------------------------------------------- wgpu against OpenCL

/// The scenes whose peels wgpu and OpenCL must agree on, with the count bound: those of the
/// peel and clip claims above.
fn peel_scenes() -> Vec<(String, Scene, usize)> {
    let mut out = vec![
        ("icosphere around the volume".to_string(), around_scene(), gpu_layer_count_bound(48 * 48)),
        ("two intersecting boxes and a sphere".to_string(), intersecting_scene(), gpu_layer_count_bound(48 * 48)),
        ("camera inside the icosphere".to_string(), inside_scene(), 0),
    ];
    out.extend(clip_scenes().into_iter().map(|(what, sc, _)| (what, sc, gpu_layer_count_bound(40 * 40))));
    out
}

/// The OpenCL peel is the same f32 program as wgpu's: the bound each meets against the CPU
/// (PEEL_DEPTH_TOL, the same count bound) holds between them, with equal colours.
#[test]
fn wgpu_and_opencl_peels_agree_through_geometry() {
    for (what, sc, max_mismatch) in peel_scenes() {
        let (_, ours) = gpu_frame(BackendKind::Wgpu, &sc);
        let (_, theirs) = gpu_frame(BackendKind::Opencl, &sc);
        let e = layer_diff(&ours, &theirs);
        eprintln!("{what}: wgpu-opencl {e:?}");
        assert!(e.within(&PEEL_DEPTH_TOL, max_mismatch) && e.color_mismatch == 0, "{what}: wgpu against opencl: {e:?}");
    }
}

/// Images through layers and clips (exact filter), wgpu against OpenCL within GPU_PAIR_GEOMETRY_TOL.
#[test]
fn wgpu_and_opencl_images_agree_through_geometry() {
    let mut scenes = vec![
        ("icosphere around the volume".to_string(), around_scene()),
        ("intersecting meshes".to_string(), intersecting_scene()),
        ("inside a closed mesh".to_string(), inside_scene()),
        ("opaque and transparent quads".to_string(), quads_scene()),
    ];
    scenes.extend(clip_scenes().into_iter().map(|(what, sc, _)| (what, sc)));
    for (what, mut sc) in scenes {
        sc.filter = Filter::Exact;
        let ours = render(BackendKind::Wgpu, &sc);
        let theirs = render(BackendKind::Opencl, &sc);
        assert_finite(&ours, &what);
        let c = compare(&ours, &theirs, GPU_PAIR_GEOMETRY_TOL, ("wgpu", "opencl"));
        eprintln!("{what}: wgpu-opencl {:?}", c.stats);
        if let Err(m) = c.check(&format!("wgpu-opencl-geometry-{what}")) {
            panic!("{m}");
        }
    }
}
