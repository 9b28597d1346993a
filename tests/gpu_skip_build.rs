//! Skip structures built on the GPU (`nn_build = "gpu"`: backend/wgpu/skip_build.rs in WGSL,
//! backend/opencl/skip_build.rs in OpenCL C) against the CPU's reference build (`nn_build =
//! "fast"`): the visibility, the block grid and the omni and octant maps equal value for value
//! on phantoms, synthetic volumes of every key type and the shared volumes under several TFs;
//! every skip mode renders the `none` image with them; the brute-force audit finds no visible
//! sample skipped over them; nn-view's f32 map mostly equals the CPU's f64 map for the same
//! cone, is one short where its rounding margin says, further below or above it at very few
//! cells, skips no visible sample (also for a view turned inside the cone it was built for),
//! and is kept for a small camera turn and rebuilt for a large one; a long-lived backend after
//! a TF, volume or view change renders what a fresh one renders (no stale structure);
//! `--stats` says where they were built. Every test is written once and runs per GPU builder
//! (`for_each_gpu_builder!`: wgpu, opencl), so the two builds are cross-checked against the
//! CPU, and so against each other.
//!
//! Limits: the fragment path shares wgpu's builder, so it is not run again here. Volumes are
//! small (at most 41^3) to keep lavapipe, PoCL and the CPU reference quick.

use crate::common;
use common::tolerance::{
    SKIP_VS_NONE_TOL, VIEW_MAP_GPU_ABOVE_CPU_FRACTION, VIEW_MAP_GPU_CPU_EQUAL_FRACTION, VIEW_MAP_GPU_FAR_BELOW_CPU_FRACTION,
};
use common::*;
use std::path::Path;
use volcast::backend::{BackendKind, SkipBuiltOn};
use volcast::scene::{Mode, NnBuild, SkipMode};
use volcast::skip::block::BlockGrid;
use volcast::skip::classify::{classify_with, VisibleRule};
use volcast::skip::distance::DistanceMap;
use volcast::skip::gpu_build::GpuMaps;
use volcast::skip::{cone_holds, view_cone, SkipData, VIEW_CONE_MARGIN};
use volcast::transfer::TransferFunction;
use volcast::volume::{Volume, VoxelData, Window};
use volcast::Scene;

/// Runs each test body once per backend with a GPU skip-structure builder, as
/// `gpu_skip_build::wgpu::NAME` and `gpu_skip_build::opencl::NAME`.
macro_rules! for_each_gpu_builder {
    ($($name:ident => $body:ident;)*) => {
        mod wgpu {
            $( #[test] fn $name() { super::$body(volcast::backend::BackendKind::Wgpu) } )*
        }
        mod opencl {
            $( #[test] fn $name() { super::$body(volcast::backend::BackendKind::Opencl) } )*
        }
    };
}

for_each_gpu_builder! {
    gpu_maps_equal_cpu_maps_on_every_key_type_and_tf => maps_equal_on_every_key_type_and_tf;
    gpu_maps_equal_cpu_maps_under_a_narrow_window_and_in_iso_mode => maps_equal_under_a_narrow_window_and_in_iso_mode;
    gpu_maps_equal_cpu_maps_on_32_bit_volumes_classified_on_the_gpu => maps_equal_on_32_bit_volumes;
    gpu_maps_equal_cpu_maps_on_f32_phantoms_and_f64_classified_on_the_cpu => maps_equal_on_phantoms_and_f64;
    gpu_maps_equal_cpu_maps_on_the_shared_volumes => maps_equal_on_the_shared_volumes;
    every_skip_mode_renders_none_with_gpu_built_maps => every_skip_mode_renders_none;
    no_sample_skipped_over_gpu_maps_is_visible_brute_force => no_visible_sample_skipped;
    long_lived_backend_renders_what_a_fresh_backend_renders => long_lived_renders_fresh;
    stats_say_where_the_structures_were_built => stats_say_where_built;
    gpu_view_maps_almost_all_equal_the_cpu_maps_and_skip_no_visible_sample => view_maps_agree_with_cpu;
    no_sample_skipped_over_gpu_view_maps_is_visible_brute_force => no_visible_sample_skipped_over_view_maps;
    nn_view_map_is_kept_for_a_small_turn_and_rebuilt_for_a_large_one => view_map_kept_for_a_small_turn;
}

/// The GPU build of `sc` on `kind`'s builder (one per process), read back.
fn gpu_skip_maps(kind: BackendKind, sc: &Scene) -> volcast::Result<GpuMaps> {
    gpu_skip_maps_with(kind, sc, 0.0)
}

/// [`gpu_skip_maps`] with nn-view's cone widened by `view_margin` radians, as a backend builds it.
fn gpu_skip_maps_with(kind: BackendKind, sc: &Scene, view_margin: f64) -> volcast::Result<GpuMaps> {
    match kind {
        BackendKind::Wgpu => volcast::backend::wgpu::skip_build::gpu_skip_maps_with(sc, view_margin),
        BackendKind::Opencl => volcast::backend::opencl::skip_build::gpu_skip_maps_with(sc, view_margin),
        other => panic!("{} has no GPU skip build", other.name()),
    }
}

const GPU_MODES: [SkipMode; 3] = [SkipMode::Block, SkipMode::NnOmni, SkipMode::NnOctant];

/// TFs that exercise the classification: a threshold ramp, a narrow band, a spike narrower than
/// a table bin (the exact-TF branch of `OpacityBound`), and one that makes nothing visible.
fn tfs() -> Vec<(&'static str, TransferFunction)> {
    let tf = |p: Vec<[f64; 5]>| TransferFunction::new(p).unwrap();
    let c = 0.4 + 0.3 / 4095.0;
    let w = 0.05 / 4095.0;
    vec![
        ("ramp 0.55", tf(vec![[0.0, 0.0, 0.0, 0.0, 0.0], [0.55, 0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0, 0.9]])),
        (
            "band 0.3..0.5",
            tf(vec![
                [0.0, 0.0, 0.0, 0.0, 0.0],
                [0.3, 0.0, 0.0, 0.0, 0.0],
                [0.4, 1.0, 0.5, 0.2, 0.6],
                [0.5, 0.0, 0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0, 0.0, 0.0],
            ]),
        ),
        (
            "sub-bin spike",
            tf(vec![
                [0.0, 0.0, 0.0, 0.0, 0.0],
                [c - w, 0.0, 0.0, 0.0, 0.0],
                [c, 1.0, 1.0, 1.0, 1.0],
                [c + w, 0.0, 0.0, 0.0, 0.0],
            ]),
        ),
        ("transparent", tf(vec![[0.0, 0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0, 0.0]])),
    ]
}

/// The CPU's structures of `sc` (its skip mode, `fast` build) and the visibility they came from.
fn cpu_structures(sc: &Scene) -> (Vec<bool>, Option<BlockGrid>, Vec<DistanceMap>) {
    let vis = classify_with(&sc.volume, sc.window, &VisibleRule::of(sc));
    let (block, maps) = match sc.skip {
        SkipMode::Block => (Some(BlockGrid::build(&vis)), Vec::new()),
        SkipMode::NnOmni => (None, vec![DistanceMap::omni(&vis)]),
        _ => (None, DistanceMap::octants_exact(&vis).to_vec()),
    };
    (vis.visible, block, maps)
}

/// Asserts that the GPU build of `sc` equals the CPU's in every mode; returns whether the GPU
/// classified (8- and 16-bit volumes) and how many cells were visible.
fn assert_gpu_equals_cpu(kind: BackendKind, what: &str, sc: &Scene) -> (bool, usize) {
    let what = format!("{} {what}", kind.name());
    let mut on_gpu = false;
    let mut visible = 0;
    for skip in GPU_MODES {
        let mut s = sc.clone();
        s.skip = skip;
        let gpu = gpu_skip_maps(kind, &s).unwrap_or_else(|e| panic!("{what} {}: {e}", skip.name()));
        let (vis, block, maps) = cpu_structures(&s);
        let first = vis.iter().zip(&gpu.visible).position(|(a, b)| a != b);
        assert_eq!(first, None, "{what} {}: visibility differs first at cell {first:?}", skip.name());
        if let Some(b) = block {
            let want: Vec<u8> = b.empty.iter().map(|&e| e as u8).collect();
            assert_eq!(gpu.block.as_deref(), Some(&want[..]), "{what}: block grid");
        }
        assert_eq!(gpu.maps.len(), maps.len(), "{what} {}: map count", skip.name());
        for (o, (g, c)) in gpu.maps.iter().zip(&maps).enumerate() {
            let bad = g.iter().zip(&c.dist).position(|(a, b)| a != b);
            assert_eq!(
                bad,
                None,
                "{what} {} map {o}: first difference at cell {bad:?} (gpu {:?}, cpu {:?})",
                skip.name(),
                bad.map(|i| g[i]),
                bad.map(|i| c.dist[i])
            );
        }
        on_gpu = gpu.classified_on_gpu;
        visible = vis.iter().filter(|&&v| v).count();
    }
    (on_gpu, visible)
}

fn with_tf(vol: Volume, window: Option<Window>, tf: &TransferFunction) -> Scene {
    let mut sc = Scene::new(vol);
    if let Some(w) = window {
        sc.window = w;
    }
    sc.transfer = tf.clone();
    sc
}

fn mix(i: u32, seed: u32) -> u32 {
    let mut x = i.wrapping_mul(0x9E37_79B9) ^ seed.wrapping_mul(0x85eb_ca6b) ^ 0x5bd1_e995;
    x ^= x >> 15;
    x = x.wrapping_mul(0x2c1b_3c6d);
    x ^ (x >> 13)
}

/// Smooth blobs plus noise, as u8 / i8 / u16 / i16 / u32 / i32 / f32 (every key type the GPU
/// classifies; the signed and float ones reach below zero) or f64 (classified on the CPU).
fn blobs_of_type(dims: [u32; 3], ty: &str) -> Volume {
    let f = |n: u32| -> Vec<f64> {
        (0..n)
            .map(|i| {
                let (x, y, z) = (i % dims[0], (i / dims[0]) % dims[1], i / (dims[0] * dims[1]));
                let p = [x as f64 / dims[0] as f64, y as f64 / dims[1] as f64, z as f64 / dims[2] as f64];
                let blob = |c: [f64; 3], r: f64| (-(0..3).map(|a| (p[a] - c[a]).powi(2)).sum::<f64>() / (r * r)).exp();
                let v = blob([0.3, 0.4, 0.5], 0.15).max(blob([0.7, 0.6, 0.3], 0.1));
                (v + 0.04 * (mix(i, 7) >> 24) as f64 / 255.0).min(1.0)
            })
            .collect()
    };
    let v = f(dims.iter().product());
    let data = match ty {
        "u8" => VoxelData::U8(v.iter().map(|&x| (x * 255.0) as u8).collect()),
        "i8" => VoxelData::I8(v.iter().map(|&x| (x * 255.0 - 128.0) as i8).collect()),
        "u16" => VoxelData::U16(v.iter().map(|&x| (x * 4000.0) as u16).collect()),
        "i16" => VoxelData::I16(v.iter().map(|&x| (x * 60000.0 - 30000.0) as i16).collect()),
        "u32" => VoxelData::U32(v.iter().map(|&x| (x * 4.0e9) as u32).collect()),
        // Consecutive integers (as u8's): cells whose max is exactly the threshold are common,
        // so an off-by-one in the steps shows.
        "i32" => VoxelData::I32(v.iter().map(|&x| (x * 255.0 - 128.0) as i32).collect()),
        "f32" => VoxelData::F32(v.iter().map(|&x| (x * 3.0 - 1.2) as f32).collect()),
        "f64" => VoxelData::F64(v.iter().map(|&x| x * 3.0 - 1.2).collect()),
        other => panic!("no blobs of type {other}"),
    };
    Volume::new(Path::new(ty), dims, [1.0; 3], data).unwrap()
}

fn maps_equal_on_every_key_type_and_tf(kind: BackendKind) {
    for ty in ["u8", "i8", "u16", "i16"] {
        for (name, tf) in tfs() {
            let vol = blobs_of_type([21, 17, 14], ty);
            let sc = with_tf(vol, None, &tf);
            let (on_gpu, _) = assert_gpu_equals_cpu(kind, &format!("{ty} blobs, {name}"), &sc);
            assert!(on_gpu, "{ty}: classified on the CPU");
        }
    }
}

fn maps_equal_under_a_narrow_window_and_in_iso_mode(kind: BackendKind) {
    let vol = blobs_of_type([19, 23, 16], "u16");
    let tf = &tfs()[0].1;
    // A window much narrower than the data: many keys clamp to s = 0 or 1.
    let sc = with_tf(vol.clone(), Some(Window { lo: 1500.0, hi: 1700.0 }), tf);
    assert_gpu_equals_cpu(kind, "u16 narrow window", &sc);
    let mut iso = with_tf(vol, None, tf);
    iso.mode = Mode::Iso;
    iso.iso = vec![volcast::scene::IsoSurface { value: 0.03, color: [1.0, 0.8, 0.6], opacity: 1.0 }];
    let (_, visible) = assert_gpu_equals_cpu(kind, "u16 iso 0.03", &iso);
    assert!(visible > 0);
}

/// 32-bit volumes (u32 blobs over 4e9, i32 over -128..127, f32 reaching below zero): classified on the GPU by the
/// steps of `H` (`skip::gpu_build::threshold_steps`), equal to the CPU value for value under
/// every TF, a spike three table bins wide, a narrow window and iso mode. A spike inside one
/// table bin makes a value visible through the exact TF, which the steps do not take: the CPU
/// classifies then (its reason in `skip_built_on`), and the maps still equal.
fn maps_equal_on_32_bit_volumes(kind: BackendKind) {
    let tf = |p: Vec<[f64; 5]>| TransferFunction::new(p).unwrap();
    let (c, w) = (0.45, 1.5 / 4095.0);
    let spike =
        tf(vec![[0.0, 0.0, 0.0, 0.0, 0.0], [c - w, 0.0, 0.0, 0.0, 0.0], [c, 1.0, 1.0, 1.0, 1.0], [c + w, 0.0, 0.0, 0.0, 0.0]]);
    let mut all = tfs();
    all.push(("3-bin spike", spike));
    for ty in ["u32", "i32", "f32"] {
        let vol = blobs_of_type([21, 17, 14], ty);
        for (name, tf) in &all {
            let sc = with_tf(vol.clone(), None, tf);
            let (on_gpu, _) = assert_gpu_equals_cpu(kind, &format!("{ty} blobs, {name}"), &sc);
            assert!(on_gpu || *name == "sub-bin spike", "{ty} {name}: classified on the CPU");
        }
        // A window much narrower than the data (most keys clamp to s = 0 or 1), then iso mode.
        let (lo, hi) = (vol.natural_window.lo, vol.natural_window.hi);
        let narrow = Window { lo: lo + 0.3 * (hi - lo), hi: lo + 0.32 * (hi - lo) };
        let sc = with_tf(vol.clone(), Some(narrow), &all[0].1);
        let (on_gpu, visible) = assert_gpu_equals_cpu(kind, &format!("{ty} narrow window"), &sc);
        assert!(on_gpu && visible > 0, "{ty} narrow window: on_gpu {on_gpu}, {visible} visible");
        let mut iso = with_tf(vol, None, &all[0].1);
        iso.mode = Mode::Iso;
        iso.iso = [0.03, 0.5].map(|value| volcast::scene::IsoSurface { value, color: [1.0, 0.8, 0.6], opacity: 1.0 }).to_vec();
        let (on_gpu, visible) = assert_gpu_equals_cpu(kind, &format!("{ty} iso"), &iso);
        assert!(on_gpu && visible > 0, "{ty} iso: on_gpu {on_gpu}, {visible} visible");
    }
}

fn maps_equal_on_phantoms_and_f64(kind: BackendKind) {
    // f32 phantoms: 32-bit keys, classified on the GPU.
    for name in ["marschner-lobb", "sphere"] {
        let vol = volcast::volume::procedural::phantom(name, [29, 26, 31]).unwrap();
        let sc = with_tf(vol, None, &tfs()[0].1);
        let (on_gpu, visible) = assert_gpu_equals_cpu(kind, name, &sc);
        assert!(on_gpu && visible > 0, "{name}: on_gpu {on_gpu}, {visible} visible");
    }
    // f64: no 32-bit order-preserving key; the CPU classifies, the GPU builds the rest.
    let sc = with_tf(blobs_of_type([19, 15, 13], "f64"), None, &tfs()[1].1);
    let (on_gpu, visible) = assert_gpu_equals_cpu(kind, "f64 blobs", &sc);
    assert!(!on_gpu && visible > 0, "f64: on_gpu {on_gpu}, {visible} visible");
}

fn maps_equal_on_the_shared_volumes(kind: BackendKind) {
    let Some(dir) = shared_volumes() else { return };
    // The two smallest (lavapipe runs the transforms' long lines slowly).
    for file in ["bucky_32x32x32_uint8.nhdr", "nucleon_41x41x41_uint8.nhdr"] {
        let vol = volcast::volume::open(&dir.join(file), &Default::default()).unwrap();
        for (name, tf) in tfs().into_iter().take(2) {
            let sc = with_tf(vol.clone(), None, &tf);
            let (on_gpu, _) = assert_gpu_equals_cpu(kind, &format!("{file}, {name}"), &sc);
            assert!(on_gpu);
        }
    }
    // The float32 orbital (32-bit keys, negative lobes).
    let file = "hydrogen_orbital_3d_64x64x64_float32.nhdr";
    let vol = volcast::volume::open(&dir.join(file), &Default::default()).unwrap();
    for (name, tf) in tfs().into_iter().take(2) {
        let sc = with_tf(vol.clone(), None, &tf);
        let (on_gpu, visible) = assert_gpu_equals_cpu(kind, &format!("{file}, {name}"), &sc);
        assert!(on_gpu && visible > 0, "{file} {name}: on_gpu {on_gpu}, {visible} visible");
    }
}

fn every_skip_mode_renders_none(kind: BackendKind) {
    // u8 so the GPU classifies too; sparse_scene's f32 phantom covers the CPU classification
    // (tests/skip_safety.rs runs it with the default build, which is gpu).
    let vol = blobs_of_type([33, 33, 33], "u8");
    let mut sc = scene(vol, look_from([1.1, 0.7, 1.4], 40.0), 40);
    sc.transfer = tfs()[1].1.clone();
    sc.nn_build = NnBuild::Gpu;
    assert_skip_modes_render_the_none_image(kind, &sc);
    assert_skip_modes_render_the_none_image(kind, &sparse_scene());
}

fn no_visible_sample_skipped(kind: BackendKind) {
    let mut sc = scene(blobs_of_type([30, 28, 26], "u8"), look_from([1.1, 0.7, 1.4], 45.0), 32);
    sc.transfer = tfs()[1].1.clone();
    for skip in GPU_MODES {
        sc.skip = skip;
        let gpu = gpu_skip_maps(kind, &sc).unwrap();
        let cells = volcast::skip::cell_dims(sc.volume.dims);
        let data = SkipData {
            mode: skip,
            cells,
            mip_max: None,
            block: gpu.block.map(|b| BlockGrid {
                blocks: cells.map(|c| c.div_ceil(volcast::skip::BLOCK_SIZE)),
                empty: b.iter().map(|&x| x != 0).collect(),
                build_ms: 0.0,
            }),
            maps: gpu.maps.into_iter().map(|dist| DistanceMap { cells, dist, build_ms: 0.0 }).collect(),
            build_ms: 0.0,
        };
        for eye in [[1.1, 0.7, 1.4], [-1.3, -0.4, -0.9]] {
            sc.camera = look_from(eye, 45.0);
            let a = volcast::backend::cpu::audit_skips_with(&sc, Some(data.clone()));
            assert!(a.skipped > 500, "{}: the structure must skip something ({a:?})", skip.name());
            assert_eq!(a.visible_skipped, 0, "{}: skipped visible samples ({a:?})", skip.name());
        }
    }
}

/// A TF change, a volume change and a view change on one backend: each frame equals a fresh
/// backend's frame of the same scene bit for bit (the same maps, the same samples).
fn long_lived_renders_fresh(kind: BackendKind) {
    let a = blobs_of_type([27, 25, 23], "u8");
    let b = blobs_of_type([25, 27, 21], "u16");
    let mut sc = scene(a, look_from([1.1, 0.7, 1.4], 40.0), 32);
    let tfs = tfs();
    let mut long = backend(kind);
    // nn-omni shares nn-octant's build path; nn-view's map also depends on the view.
    for skip in [SkipMode::Block, SkipMode::NnOctant, SkipMode::NnView] {
        sc.skip = skip;
        let mut steps: Vec<(&str, Scene)> = Vec::new();
        sc.transfer = tfs[0].1.clone();
        long.render(&sc).unwrap();
        sc.transfer = tfs[1].1.clone();
        steps.push(("TF change", sc.clone()));
        let mut other = sc.clone();
        other.volume = std::sync::Arc::new(b.clone());
        other.window = other.volume.natural_window;
        steps.push(("volume change", other.clone()));
        other.camera = look_from([-1.2, 0.5, -1.0], 40.0);
        steps.push(("view change", other));
        for (what, s) in steps {
            let f = long.render(&s).unwrap();
            let fresh = backend(kind).render(&s).unwrap();
            assert!(f.rgb == fresh.rgb, "{} after a {what}: the long-lived backend's image differs", skip.name());
            assert_eq!(f.counters, fresh.counters, "{} after a {what}", skip.name());
            let d = volcast::compare::diff(&f, &fresh, &SKIP_VS_NONE_TOL);
            assert!(d.within(&SKIP_VS_NONE_TOL));
        }
    }
}

/// `skip_built_on` (`--stats`): "gpu" for the modes the device builds (an 8-bit volume: the
/// classification too; an f32 one too), "gpu (CPU classification: why)" for an f64 one, and
/// "gpu" for nn-view too
/// (both builders march its cone); `skip_build_ms` is reported with each rebuild.
fn stats_say_where_built(kind: BackendKind) {
    let u8vol = std::sync::Arc::new(blobs_of_type([12, 11, 10], "u8"));
    let mut sc = scene((*u8vol).clone(), look_from([1.1, 0.7, 1.4], 40.0), 16);
    sc.volume = u8vol;
    sc.transfer = tfs()[1].1.clone();
    let mut b = backend(kind);
    for skip in GPU_MODES {
        sc.skip = skip;
        let f = b.render(&sc).unwrap();
        assert_eq!(b.skip_built_on(), Some(SkipBuiltOn::Gpu), "{} {}", kind.name(), skip.name());
        assert!(f.skip_build_ms.is_some_and(|ms| ms >= 0.0), "{} {}: {:?}", kind.name(), skip.name(), f.skip_build_ms);
    }
    let mut phantom = sparse_scene();
    phantom.width = 16;
    phantom.height = 16;
    phantom.skip = SkipMode::NnOmni;
    b.render(&phantom).unwrap();
    assert_eq!(b.skip_built_on(), Some(SkipBuiltOn::Gpu), "{} f32", kind.name());
    let mut f64_scene = phantom.clone();
    f64_scene.volume = std::sync::Arc::new(blobs_of_type([12, 11, 10], "f64"));
    f64_scene.window = f64_scene.volume.natural_window;
    b.render(&f64_scene).unwrap();
    let on = b.skip_built_on();
    assert!(matches!(&on, Some(SkipBuiltOn::GpuCpuClassified { why }) if why.starts_with("f64")), "{} f64: {on:?}", kind.name());
    // --stats writes it as before the enum.
    assert!(on.unwrap().to_string().starts_with("gpu (CPU classification: f64"), "{} f64", kind.name());
    sc.skip = SkipMode::NnView;
    let f = b.render(&sc).unwrap();
    assert_eq!(b.skip_built_on(), Some(SkipBuiltOn::Gpu), "{} nn-view", kind.name());
    assert!(f.skip_build_ms.is_some_and(|ms| ms >= 0.0), "{} nn-view: {:?}", kind.name(), f.skip_build_ms);
}

/// `eye` turned by `deg` degrees about the y axis through the target (the origin).
fn turned(eye: [f64; 3], deg: f64) -> [f64; 3] {
    let (s, c) = deg.to_radians().sin_cos();
    [c * eye[0] + s * eye[2], eye[1], -s * eye[0] + c * eye[2]]
}

/// The GPU's nn-view map of `sc` against the CPU's for the same cone (the view's own): equal at
/// `VIEW_MAP_GPU_CPU_EQUAL_FRACTION` of the cells, more than one below it at no more than
/// `VIEW_MAP_GPU_FAR_BELOW_CPU_FRACTION`, above it at no more than
/// `VIEW_MAP_GPU_ABOVE_CPU_FRACTION`, the CPU's tighter than omni somewhere (so the march is
/// compared, not only the omni floor), and safe where it differs: the brute-force audit of the
/// view over the GPU's map finds no visible sample skipped. Returns (equal, above, cells).
fn assert_view_map_agrees_with_cpu(kind: BackendKind, what: &str, sc: &Scene) -> (usize, usize, usize) {
    let what = format!("{} {what}", kind.name());
    let mut s = sc.clone();
    s.skip = SkipMode::NnView;
    let gpu = gpu_skip_maps(kind, &s).unwrap_or_else(|e| panic!("{what}: {e}"));
    let vis = classify_with(&s.volume, s.window, &VisibleRule::of(&s));
    let (axis, half) = view_cone(&s);
    assert_eq!(gpu.cone, Some((axis, half)), "{what}: built for another cone");
    let cpu = DistanceMap::view(&vis, axis, half);
    let omni = DistanceMap::omni(&vis);
    let g = &gpu.maps[0];
    assert_eq!(g.len(), cpu.dist.len(), "{what}");
    let equal = g.iter().zip(&cpu.dist).filter(|(a, b)| a == b).count();
    let frac = equal as f64 / g.len() as f64;
    assert!(frac >= VIEW_MAP_GPU_CPU_EQUAL_FRACTION, "{what}: only {frac:.5} of cells equal the CPU's");
    // How many cells `differs` (GPU value, CPU value) holds at: at most the fraction `bound`.
    let at_most = |bound: f64, how: &str, differs: fn(u16, u16) -> bool| {
        let cells: Vec<usize> = (0..g.len()).filter(|&i| differs(g[i].into(), cpu.dist[i].into())).collect();
        let f = cells.len() as f64 / g.len() as f64;
        let first = cells.first().map(|&i| (i, g[i], cpu.dist[i]));
        assert!(f <= bound, "{what}: {} cells {how} the CPU's ({f:.5}), first {first:?}", cells.len());
        cells.len()
    };
    let far_below = at_most(VIEW_MAP_GPU_FAR_BELOW_CPU_FRACTION, "more than one below", |g, c| g + 1 < c);
    let above = at_most(VIEW_MAP_GPU_ABOVE_CPU_FRACTION, "above", |g, c| g > c);
    let tighter = cpu.dist.iter().zip(&omni.dist).filter(|(v, o)| v > o).count();
    assert!(tighter > 0, "{what}: the view map is the omni map everywhere (nothing compared)");
    let cells = volcast::skip::cell_dims(s.volume.dims);
    let data = SkipData {
        mode: SkipMode::NnView,
        cells,
        block: None,
        mip_max: None,
        maps: vec![DistanceMap { cells, dist: g.clone(), build_ms: 0.0 }],
        build_ms: 0.0,
    };
    let a = volcast::backend::cpu::audit_skips_with(&s, Some(data));
    assert!(a.skipped > 0, "{what}: the audit must see the map skip something ({a:?})");
    assert_eq!(a.visible_skipped, 0, "{what}: the GPU's map skipped visible samples ({a:?})");
    eprintln!(
        "{what}: {equal} of {} cells equal ({frac:.5}), {far_below} more than one below the CPU's, {above} above it, \
         {tighter} above omni; audit {a:?}",
        g.len(),
    );
    (equal, above, g.len())
}

fn view_maps_agree_with_cpu(kind: BackendKind) {
    // A cone inside one octant (the octant raise), one across two zero planes, an orthographic
    // line; a u8 volume (GPU classification), a phantom (CPU classification), a shared volume.
    let cams = [
        ("octant cone", look_from([1.1, 0.7, 1.4], 15.0)),
        ("cone across planes", look_from([1.6, 0.0, 0.0], 40.0)),
        ("orthographic", ortho_from([-0.9, -1.2, 0.8], 0.7)),
    ];
    let mut vols = vec![
        ("u8 blobs", blobs_of_type([33, 31, 29], "u8")),
        ("marschner-lobb", volcast::volume::procedural::phantom("marschner-lobb", [29, 26, 31]).unwrap()),
    ];
    if let Some(dir) = shared_volumes() {
        vols.push(("bucky", volcast::volume::open(&dir.join("bucky_32x32x32_uint8.nhdr"), &Default::default()).unwrap()));
    }
    let (mut equal, mut above, mut cells) = (0, 0, 0);
    for (vname, vol) in vols {
        for (cname, cam) in &cams {
            let mut sc = scene(vol.clone(), *cam, 32);
            sc.transfer = tfs()[0].1.clone();
            let (e, a, n) = assert_view_map_agrees_with_cpu(kind, &format!("{vname}, {cname}"), &sc);
            equal += e;
            above += a;
            cells += n;
        }
    }
    let frac = equal as f64 / cells as f64;
    eprintln!("{} all: {equal} of {cells} cells equal ({frac:.5}), {above} above the CPU's", kind.name());
}

fn no_visible_sample_skipped_over_view_maps(kind: BackendKind) {
    // Each map is built for its view's cone widened by the backend's margin, and audited on that
    // view and on one turned by 2 degrees, inside the built cone (a view the map is kept for).
    let mut sc = scene(blobs_of_type([30, 28, 26], "u8"), look_from([1.1, 0.7, 1.4], 45.0), 32);
    sc.transfer = tfs()[1].1.clone();
    sc.skip = SkipMode::NnView;
    let cells = volcast::skip::cell_dims(sc.volume.dims);
    for eye in [[1.1, 0.7, 1.4], [-1.3, -0.4, -0.9]] {
        sc.camera = look_from(eye, 45.0);
        let gpu = gpu_skip_maps_with(kind, &sc, VIEW_CONE_MARGIN).unwrap();
        let built = gpu.cone.expect("nn-view has a cone");
        let data = SkipData {
            mode: SkipMode::NnView,
            cells,
            block: None,
            mip_max: None,
            maps: gpu.maps.into_iter().map(|dist| DistanceMap { cells, dist, build_ms: 0.0 }).collect(),
            build_ms: 0.0,
        };
        for turn in [0.0, 2.0] {
            let mut s = sc.clone();
            s.camera = look_from(turned(eye, turn), 45.0);
            assert!(cone_holds(built, view_cone(&s)), "a {turn} degree turn leaves the built cone");
            let a = volcast::backend::cpu::audit_skips_with(&s, Some(data.clone()));
            assert!(a.skipped > 500, "{} turn {turn}: the map must skip something ({a:?})", kind.name());
            assert_eq!(a.visible_skipped, 0, "{} turn {turn}: skipped visible samples ({a:?})", kind.name());
        }
    }
}

fn view_map_kept_for_a_small_turn(kind: BackendKind) {
    let eye = [1.1, 0.7, 1.4];
    let mut sc = scene(blobs_of_type([33, 33, 33], "u8"), look_from(eye, 40.0), 40);
    sc.transfer = tfs()[1].1.clone();
    sc.skip = SkipMode::NnView;
    let mut b = backend(kind);
    let mut none_backend = backend(kind);
    let k = kind.name();
    assert!(b.render(&sc).unwrap().skip_build_ms.is_some(), "{k}: the first frame builds");
    assert_eq!(b.skip_built_on(), Some(SkipBuiltOn::Gpu), "{k}");
    // 1 degree stays inside the 3-degree margin; 30 leaves it (both from the built view).
    for (turn, rebuilt) in [(1.0, false), (30.0, true)] {
        let mut s = sc.clone();
        s.camera = look_from(turned(eye, turn), 40.0);
        let f = b.render(&s).unwrap();
        assert_eq!(f.skip_build_ms.is_some(), rebuilt, "{k}: a {turn} degree turn: rebuilt {:?}", f.skip_build_ms);
        let mut none = s.clone();
        none.skip = SkipMode::None;
        let reference = none_backend.render(&none).unwrap();
        let d = volcast::compare::diff(&f, &reference, &SKIP_VS_NONE_TOL);
        assert!(d.within(&SKIP_VS_NONE_TOL), "{k}: a {turn} degree turn: {d:?}");
        assert!(f.counters.samples < reference.counters.samples, "{k}: a {turn} degree turn: nothing skipped");
    }
}

/// The 32-bit keys preserve the order of the raw values and `KeyKind::raw` inverts them,
/// across zero and the extremes.
#[test]
fn wide_keys_preserve_order_and_invert() {
    use volcast::skip::gpu_build::{wide_keys_of, KeyKind};
    let f = vec![-f32::MAX, -1e30, -1.5, -f32::MIN_POSITIVE, -1e-45, -0.0, 0.0, 1e-45, f32::MIN_POSITIVE, 0.25, 3.0, f32::MAX];
    let i = vec![i32::MIN, -70000, -1, 0, 1, 123456, i32::MAX];
    let u = vec![0u32, 1, 65536, 0x8000_0000, u32::MAX - 1, u32::MAX];
    let cases: [(VoxelData, KeyKind, Vec<f64>); 3] = [
        (VoxelData::F32(f.clone()), KeyKind::F32, f.iter().map(|&x| x as f64).collect()),
        (VoxelData::I32(i.clone()), KeyKind::I32, i.iter().map(|&x| x as f64).collect()),
        (VoxelData::U32(u.clone()), KeyKind::U32, u.iter().map(|&x| x as f64).collect()),
    ];
    for (data, kind, raw) in cases {
        let keys = wide_keys_of(&data, 0..raw.len());
        assert!(keys.windows(2).all(|w| w[0] < w[1]), "{kind:?}: keys not increasing: {keys:x?}");
        for (k, r) in keys.iter().zip(&raw) {
            assert_eq!(kind.raw(*k), *r, "{kind:?} key {k:#x}");
        }
    }
}

/// The steps of `H` answer every (min, max) key pair of a small u32 key range as the CPU's rule
/// does, for every test TF and iso mode: the lookup the kernels do, checked on the host.
#[test]
fn threshold_steps_answer_every_key_pair_as_the_cpu_rule() {
    use volcast::skip::classify::OpacityBound;
    use volcast::skip::gpu_build::{step_visible, threshold_steps, KeyKind};
    let window = Window { lo: 0.0, hi: 600.0 };
    let mut rules: Vec<(String, VisibleRule)> =
        tfs().into_iter().map(|(n, tf)| (n.to_string(), VisibleRule::Opacity(OpacityBound::new(&tf)))).collect();
    rules.push(("iso".into(), VisibleRule::Iso(vec![0.2, 0.21, 0.7])));
    let (kmin, kmax) = (40u32, 640u32);
    let mut most = 0;
    for (name, rule) in &rules {
        let steps = match threshold_steps(rule, window, KeyKind::U32, kmin, kmax) {
            Ok(s) => s,
            // A visible value through a spike inside one bin: the CPU classifies.
            Err(why) => {
                assert_eq!(name, "sub-bin spike", "{name}: {why}");
                continue;
            }
        };
        most = most.max(steps.len());
        assert_eq!(steps[0][0], kmin, "{name}: the first step starts at the min key");
        for a in kmin..=kmax {
            for b in a..=kmax {
                let s = |k: u32| window.normalize(k as f64);
                let want = rule.can_be_visible(s(a), s(b));
                assert_eq!(step_visible(&steps, a, b), want, "{name}: keys ({a}, {b}); steps {steps:?}");
            }
        }
    }
    assert!(most >= 2, "the TFs make steps ({most})");
}
