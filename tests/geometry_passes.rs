//! Geometry with every skip mode and with multi-pass (docs/GEOMETRY.md section 7): skips never
//! cross a layer and change no image, the multi-pass schedule runs through the layers, and the
//! per-layer-section counts (the thesis's chapter 6 tables) obey their invariants and known
//! answers. One body per claim, run on the CPU reference, wgpu compute and OpenCL (the fragment
//! path refuses geometry: tests/wgpu_geometry.rs).

use crate::common;
use common::tolerance::{GPU_CPU_EXACT_TOL, SKIP_VS_NONE_TOL};
use common::*;
use glam::DVec3;
use volcast::backend::{BackendKind, Frame, LayerCounts};
use volcast::compare::{diff, sections_within_bound};
use volcast::geometry::{shapes, Clip, Geometry, Keep, Transform};
use volcast::scene::{Filter, Passes, SkipMode};
use volcast::transfer::TransferFunction;
use volcast::Scene;

macro_rules! for_each_geometry_backend {
    ($($name:ident => $body:ident;)*) => {
        mod cpu {
            $( #[test] fn $name() { super::$body(volcast::backend::BackendKind::Cpu) } )*
        }
        mod wgpu {
            $( #[test] fn $name() { super::$body(volcast::backend::BackendKind::Wgpu) } )*
        }
        mod opencl {
            $( #[test] fn $name() { super::$body(volcast::backend::BackendKind::Opencl) } )*
        }
    };
}

fn v3(a: [f64; 3]) -> DVec3 {
    DVec3::from_array(a)
}

/// Marschner-Lobb with its low half transparent (empty space between ridges, so every skip
/// mode skips), a transparent icosphere through it, a cuboid interleaving with the sphere, and
/// a clip plane: layers cross segments mid-pass.
fn sparse_geometry_scene() -> Scene {
    let vol = volcast::volume::procedural::phantom("marschner-lobb", [33, 33, 33]).unwrap();
    let mut sc = scene(vol, look_from([1.1, 0.7, 1.4], 40.0), 40);
    sc.transfer = sparse_tf();
    sc.filter = Filter::Exact;
    sc.samples_per_pass = 4;
    let place = Transform { scale: DVec3::splat(0.35), translate: v3([0.05, 0.0, 0.05]), ..Transform::IDENTITY };
    let sphere = shapes::icosphere(3, [0.2, 0.6, 0.9, 0.3]).unwrap().transformed(&place).unwrap();
    let cube = shapes::cuboid(v3([-0.3, -0.25, -0.2]), v3([0.1, 0.2, 0.25]), [0.9, 0.4, 0.1, 0.25]).unwrap();
    sc.meshes = vec![sphere, cube];
    sc.clips = vec![Clip::plane([1.0, 1.0, 0.0, -0.3], Keep::Inside).unwrap()];
    sc.layers = 6;
    sc
}

/// Transparent below s = 0.55: the empty space every skip structure can skip.
fn sparse_tf() -> TransferFunction {
    TransferFunction::new(vec![
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [0.55, 0.0, 0.0, 0.0, 0.0],
        [0.7, 0.9, 0.6, 0.3, 0.3],
        [1.0, 1.0, 1.0, 1.0, 0.9],
    ])
    .unwrap()
}

fn frame_of(kind: BackendKind, sc: &Scene, skip: SkipMode, passes: Passes) -> Frame {
    let mut s = sc.clone();
    s.skip = skip;
    s.passes = passes;
    render(kind, &s)
}

/// Every skip mode, single and multi-pass, renders `none`'s single-pass image through the
/// layers and clips, and hits the same rays.
fn skip_modes_match_none_through_geometry(kind: BackendKind) {
    let sc = sparse_geometry_scene();
    let reference = frame_of(kind, &sc, SkipMode::None, Passes::Single);
    assert_finite(&reference, "none");
    let none_samples = reference.counters.samples;
    for skip in SkipMode::ALL {
        for passes in [Passes::Single, Passes::Multi] {
            let f = frame_of(kind, &sc, skip, passes);
            let d = diff(&f, &reference, &SKIP_VS_NONE_TOL);
            eprintln!("{} {} {passes:?}: {d:?} samples {} (none {none_samples})", kind.name(), skip.name(), f.counters.samples);
            assert!(d.within(&SKIP_VS_NONE_TOL), "{} {} {passes:?}: {d:?}", kind.name(), skip.name());
            assert_eq!(f.counters.hits, reference.counters.hits, "{} {} {passes:?}: hits", kind.name(), skip.name());
            if !matches!(skip, SkipMode::None | SkipMode::Ert) {
                assert!(f.counters.samples < none_samples, "{} {passes:?}: skipping took no fewer samples", skip.name());
            }
        }
    }
}

/// Each GPU backend's frames through geometry against the CPU reference, in every skip mode and
/// both schedules: images within GPU_CPU_EXACT_TOL, counts within the float flip bound of
/// tests/skip_safety.rs and per-section counts within `sections_within_bound` (a skip length or
/// a segment index can flip between f32 and f64, moving one ray's work by at most a pass).
fn geometry_frames_match_cpu(kind: BackendKind) {
    let sc = sparse_geometry_scene();
    for skip in SkipMode::ALL {
        for passes in [Passes::Single, Passes::Multi] {
            let want = frame_of(BackendKind::Cpu, &sc, skip, passes);
            let got = frame_of(kind, &sc, skip, passes);
            let what = format!("{} {} {passes:?}", kind.name(), skip.name());
            let d = diff(&got, &want, &GPU_CPU_EXACT_TOL);
            assert!(d.within(&GPU_CPU_EXACT_TOL), "{what}: image vs cpu {d:?}");
            assert_eq!(got.counters.rays, want.counters.rays, "{what}: rays");
            let bound = |x: u64| x / 50 + 4;
            assert!(
                got.counters.samples.abs_diff(want.counters.samples) <= bound(want.counters.samples) * 2,
                "{what}: samples {} vs {}",
                got.counters.samples,
                want.counters.samples
            );
            assert!(
                got.counters.terminated.abs_diff(want.counters.terminated) <= bound(want.counters.terminated),
                "{what}: terminated"
            );
            if let Err(m) = sections_within_bound(&got.layers, &want.layers) {
                panic!("{what}: sections {:?} vs cpu {:?}: {m}", got.layers, want.layers);
            }
            assert!(got.passes.len().abs_diff(want.passes.len()) <= 1, "{what}: pass count");
        }
    }
}

/// The per-section counts of a multi-pass frame add up: every intermediate visit is in exactly
/// one section, and a main visit is counted once per section the march touches, so per
/// section it is at least the per-pass total's share and at most one extra per crossed layer.
fn section_counts_add_up_to_the_pass_counts(kind: BackendKind) {
    let sc = sparse_geometry_scene();
    for skip in SkipMode::ALL {
        let f = frame_of(kind, &sc, skip, Passes::Multi);
        assert_eq!(f.layers.len(), sc.layers as usize + 1, "{}: one entry per section", skip.name());
        let sum: LayerCounts = f.layers.iter().sum();
        let inter: u64 = f.passes.iter().map(|p| p.intermediate).sum();
        let main: u64 = f.passes.iter().map(|p| p.main).sum();
        let samples: u64 = f.passes.iter().map(|p| p.samples).sum();
        eprintln!("{} {}: sections {:?} passes inter {inter} main {main}", kind.name(), skip.name(), f.layers);
        assert_eq!(sum.intermediate, inter, "{}: intermediate visits", skip.name());
        assert!(sum.main >= main, "{}: section main {} < pass main {main}", skip.name(), sum.main);
        let crossings = f.counters.rays * sc.layers as u64;
        assert!(sum.main <= main + crossings, "{}: section main {} > {main} + {crossings}", skip.name(), sum.main);
        assert_eq!(samples, f.counters.samples, "{}: samples", skip.name());
        assert!(f.layers[1].main > 0 && f.layers[2].main > 0, "{}: the layers split the work", skip.name());
    }
}

/// Known answer: a transparent sphere around the whole volume puts its front layer in front of
/// every ray's span, so section 0 does no work at all, and section 1 (inside the sphere) does
/// exactly the volume-alone frame's work, pass by pass: the layer is composited before the
/// first sample, and with a zero-opacity layer nothing else changes.
fn sphere_around_the_volume_moves_all_work_to_section_1(kind: BackendKind) {
    let vol = volcast::volume::procedural::phantom("marschner-lobb", [17, 17, 17]).unwrap();
    let mut sc = scene(vol, look_from([1.2, 0.8, 1.5], 40.0), 24);
    sc.filter = Filter::Exact;
    sc.passes = Passes::Multi;
    sc.samples_per_pass = 4;
    for skip in [SkipMode::Ert, SkipMode::Block, SkipMode::NnOmni] {
        sc.skip = skip;
        sc.meshes.clear();
        let alone = render(kind, &sc);
        // Radius 1.2 encloses the [-0.5, 0.5]^3 box's corners (0.87) and stays inside every ray
        // from the eye (distance 2.1); alpha 0 so termination is unchanged.
        let place = Transform { scale: DVec3::splat(1.2), ..Transform::IDENTITY };
        sc.meshes = vec![shapes::icosphere(3, [0.5, 0.5, 0.5, 0.0]).unwrap().transformed(&place).unwrap()];
        let with = render(kind, &sc);
        let what = format!("{} {}", kind.name(), skip.name());
        assert_eq!(with.layers[0], LayerCounts::default(), "{what}: section 0 (eye to sphere) did work");
        let inter: u64 = alone.passes.iter().map(|p| p.intermediate).sum();
        let main: u64 = alone.passes.iter().map(|p| p.main).sum();
        assert_eq!(with.layers[1], LayerCounts { intermediate: inter, main }, "{what}: section 1 against the volume alone");
        assert!(with.layers[2..].iter().all(|l| *l == LayerCounts::default()), "{what}: nothing behind the back layer");
        assert_eq!(with.passes, alone.passes, "{what}: per-pass counts");
        let d = diff(&with, &alone, &SKIP_VS_NONE_TOL);
        assert!(d.within(&SKIP_VS_NONE_TOL), "{what}: a zero-alpha layer changed the image: {d:?}");
    }
}

/// Known answer for the skip counter's restart at a layer (thesis 6.2.3): an empty volume with
/// a transparent quad across the box. Without geometry every ray skips out of the box at its
/// first intermediate visit and no main stage runs. With the quad, the skip stops at the
/// quad's segment: each ray crossing the quad inside its span is marched once in section 0 (up
/// to the quad) and once in section 1 (from it), and no other ray is (nn modes).
fn skip_restarts_at_a_layer_in_empty_space(kind: BackendKind) {
    let mut sc = scene(uniform_u8([12, 12, 12], 0), look_from([0.3, 0.2, 2.0], 40.0), 24);
    // Value 0 maps to s = 0, where the TF is transparent (and stays so within the
    // classification's margin).
    sc.window = volcast::volume::Window { lo: 0.0, hi: 255.0 };
    sc.transfer = sparse_tf();
    sc.passes = Passes::Multi;
    sc.samples_per_pass = 4;
    let quad = shapes::rectangle(v3([-0.8, -0.8, 0.07]), v3([1.6, 0.0, 0.0]), v3([0.0, 1.6, 0.0]), [0.2, 0.8, 0.3, 0.4]).unwrap();
    sc.meshes = vec![quad.clone()];
    sc.layers = 2;
    let layers = Geometry::from_scene(&sc).layer_image(&sc.camera, sc.width, sc.height, sc.layers);
    let (lo, hi) = sc.volume.world_box();
    let (lo, hi) = (DVec3::from_array(lo), DVec3::from_array(hi));
    let mut crossing = 0u64;
    for py in 0..sc.height {
        for px in 0..sc.width {
            let (o, d) = sc.camera.ray(px, py, sc.width, sc.height);
            let Some((t0, t1)) = volcast::backend::cpu::setup_span(o, d, lo, hi) else { continue };
            if layers.pixel(px, py).layers.first().is_some_and(|l| l.t > t0 && l.t < t1) {
                crossing += 1;
            }
        }
    }
    assert!(crossing > 100, "the quad crosses the box for most rays ({crossing})");
    // The distance maps of an empty volume let a ray leave the box in one read (the 8^3 block
    // grid would stop it at every block face, so `block` has no such closed form).
    for skip in [SkipMode::NnOmni, SkipMode::NnOctant, SkipMode::NnView] {
        sc.skip = skip;
        sc.meshes.clear();
        let alone = render(kind, &sc);
        assert!(alone.passes.iter().all(|p| p.main == 0), "{} {}: the empty volume alone was marched", kind.name(), skip.name());
        sc.meshes = vec![quad.clone()];
        let f = render(kind, &sc);
        let what = format!("{} {}", kind.name(), skip.name());
        eprintln!("{what}: sections {:?}, {crossing} crossing rays", f.layers);
        // A layer within f32 rounding of a segment boundary may start its ray in section 1
        // on a GPU (the f32 depth against the f32 boundary): a few rays either way.
        let bound = crossing / 100 + 2;
        assert!(f.layers[0].main.abs_diff(crossing) <= bound, "{what}: section 0 main {} vs {crossing}", f.layers[0].main);
        assert!(f.layers[1].main.abs_diff(crossing) <= bound, "{what}: section 1 main {} vs {crossing}", f.layers[1].main);
        assert_eq!(f.layers[2], LayerCounts::default(), "{what}: one layer, two sections");
    }
}

/// A backend keeps its flattened geometry between frames (by fingerprint): a camera move must
/// reuse it and still be the fresh backend's frame, and a moved mesh, a recoloured one, a new
/// clip or one clip fewer must never render the stale geometry. Each frame of one long-lived
/// backend equals a fresh backend's frame bit for bit.
fn geometry_changes_between_frames_are_never_stale(kind: BackendKind) {
    let base = sparse_geometry_scene();
    let mut moved_cam = base.clone();
    moved_cam.camera = look_from([1.0, 0.9, 1.3], 40.0);
    let mut moved_mesh = base.clone();
    let shift = Transform { translate: v3([0.0, 0.05, 0.0]), ..Transform::IDENTITY };
    moved_mesh.meshes[0] = moved_mesh.meshes[0].clone().transformed(&shift).unwrap();
    let mut recoloured = base.clone();
    recoloured.meshes[1].colors.iter_mut().for_each(|c| c[3] = 0.5);
    let mut more_clips = base.clone();
    more_clips.clips.push(Clip::plane([0.0, 0.0, 1.0, 0.2], Keep::Inside).unwrap());
    let mut no_clips = base.clone();
    no_clips.clips.clear();
    let mut long_lived = backend(kind);
    for (what, sc) in [
        ("base", &base),
        ("camera", &moved_cam),
        ("mesh moved", &moved_mesh),
        ("recoloured", &recoloured),
        ("clip added", &more_clips),
        ("no clips", &no_clips),
        ("base again", &base),
    ] {
        let got = long_lived.render(sc).unwrap_or_else(|e| panic!("{what}: {e}"));
        let want = render(kind, sc);
        let differ = got.rgb.iter().zip(&want.rgb).filter(|(a, b)| a != b).count();
        assert_eq!(differ, 0, "{} {what}: a reused backend differs from a fresh one in {differ} pixels", kind.name());
        assert_eq!(got.counters, want.counters, "{} {what}: counters", kind.name());
    }
}

for_each_geometry_backend! {
    geometry_changes_between_frames_are_never_stale => geometry_changes_between_frames_are_never_stale;
    skip_modes_match_none_through_geometry => skip_modes_match_none_through_geometry;
    section_counts_add_up_to_the_pass_counts => section_counts_add_up_to_the_pass_counts;
    sphere_around_the_volume_moves_all_work_to_section_1 => sphere_around_the_volume_moves_all_work_to_section_1;
    skip_restarts_at_a_layer_in_empty_space => skip_restarts_at_a_layer_in_empty_space;
}

mod gpu_against_cpu {
    #[test]
    fn wgpu_geometry_frames_match_cpu() {
        super::geometry_frames_match_cpu(volcast::backend::BackendKind::Wgpu)
    }
    #[test]
    fn opencl_geometry_frames_match_cpu() {
        super::geometry_frames_match_cpu(volcast::backend::BackendKind::Opencl)
    }
}
