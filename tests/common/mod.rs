//! Shared test support: backend construction, the shared-data rule, scene builders, and the
//! macros that run one test body over every GPU backend (or every one that renders geometry;
//! its scenes, tolerances and checks: `geometry`).
#![allow(dead_code)]

use glam::DVec3;
use std::path::PathBuf;
use volcast::backend::{self, BackendKind, BackendOptions, Frame};
use volcast::camera::{Camera, Projection};
use volcast::transfer::TransferFunction;
use volcast::volume::{Volume, VoxelData};
use volcast::Scene;

pub mod geometry;
pub mod hostile;
pub mod tolerance;

/// Runs each listed test body (a `fn(BackendKind)`) once per GPU backend, as
/// `<backend>::<test name>`, so every claim is checked on wgpu compute, wgpu fragment (the
/// raster path) and OpenCL alike.
#[macro_export]
macro_rules! for_each_gpu_backend {
    ($($name:ident => $body:ident;)*) => {
        mod wgpu {
            $( #[test] fn $name() { super::$body(volcast::backend::BackendKind::Wgpu) } )*
        }
        mod fragment {
            $( #[test] fn $name() { super::$body(volcast::backend::BackendKind::Fragment) } )*
        }
        mod opencl {
            $( #[test] fn $name() { super::$body(volcast::backend::BackendKind::Opencl) } )*
        }
    };
}

/// As `for_each_gpu_backend!`, over the GPU backends that render embedded geometry: wgpu compute
/// and OpenCL (the fragment path refuses meshes and clips: tests/wgpu_geometry.rs). One body per
/// claim of tests/gpu_geometry.rs, run as `wgpu::<test name>` and `opencl::<test name>`.
#[macro_export]
macro_rules! for_each_geometry_gpu_backend {
    ($($name:ident => $body:ident;)*) => {
        mod wgpu {
            $( #[test] fn $name() { super::$body(volcast::backend::BackendKind::Wgpu) } )*
        }
        mod opencl {
            $( #[test] fn $name() { super::$body(volcast::backend::BackendKind::Opencl) } )*
        }
    };
}

/// As `for_each_gpu_backend!`, plus the CPU reference: for known-answer tests, where the CPU
/// is checked against the analytic value too.
#[macro_export]
macro_rules! for_each_backend {
    ($($name:ident => $body:ident;)*) => {
        mod cpu {
            $( #[test] fn $name() { super::$body(volcast::backend::BackendKind::Cpu) } )*
        }
        $crate::for_each_gpu_backend! { $($name => $body;)* }
    };
}

pub fn backend(kind: BackendKind) -> Box<dyn volcast::Backend> {
    match backend::create(kind, &BackendOptions::default()) {
        Ok(b) => b,
        Err(e) => panic!("cannot create the {} backend: {e}", kind.name()),
    }
}

pub fn render(kind: BackendKind, scene: &Scene) -> Frame {
    backend(kind).render(scene).unwrap_or_else(|e| panic!("{} render failed: {e}", kind.name()))
}

pub fn cpu(scene: &Scene) -> Frame {
    render(BackendKind::Cpu, scene)
}

/// `../shared/data/volumes`, or None (with a skip message) when it is missing outside CI.
/// Under CI a missing data directory is a failure, never a silent skip.
pub fn shared_volumes() -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/volumes");
    if dir.join("MANIFEST.json").exists() {
        return Some(dir);
    }
    if std::env::var_os("CI").is_some() {
        panic!("CI is set but the shared data is missing: {} (needed by this test)", dir.display());
    }
    eprintln!("skipping: ../shared/data/volumes not found ({})", dir.display());
    None
}

/// `../shared/data/formats` (NIfTI and DICOM files of other tools), under the same rule as
/// `shared_volumes`.
pub fn shared_formats() -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/formats");
    if dir.join("MANIFEST.json").exists() {
        return Some(dir);
    }
    if std::env::var_os("CI").is_some() {
        panic!("CI is set but the shared data is missing: {} (needed by this test)", dir.display());
    }
    eprintln!("skipping: ../shared/data/formats not found ({})", dir.display());
    None
}

/// `../shared/data/meshes`, under the same rule as `shared_volumes`.
pub fn shared_meshes() -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/meshes");
    if dir.join("MANIFEST.json").exists() {
        return Some(dir);
    }
    if std::env::var_os("CI").is_some() {
        panic!("CI is set but the shared data is missing: {} (needed by this test)", dir.display());
    }
    eprintln!("skipping: ../shared/data/meshes not found ({})", dir.display());
    None
}

/// Looking at the origin from `eye`, with y up.
pub fn look_from(eye: [f64; 3], fov_deg: f64) -> Camera {
    Camera {
        eye: DVec3::from_array(eye),
        target: DVec3::ZERO,
        up: if eye[0] == 0.0 && eye[2] == 0.0 { DVec3::Z } else { DVec3::Y },
        projection: Projection::Perspective { fov_deg },
    }
}

pub fn ortho_from(eye: [f64; 3], half_height: f64) -> Camera {
    Camera { projection: Projection::Orthographic { half_height }, ..look_from(eye, 30.0) }
}

/// A u8 volume holding `value` everywhere.
pub fn uniform_u8(dims: [u32; 3], value: u8) -> Volume {
    let n = dims.iter().map(|&d| d as usize).product();
    Volume::new(std::path::Path::new("uniform"), dims, [1.0; 3], VoxelData::U8(vec![value; n])).unwrap()
}

/// A u8 volume of deterministic pseudo-random values (so interpolation matters everywhere).
pub fn hashed_u8(dims: [u32; 3]) -> Volume {
    let n: usize = dims.iter().map(|&d| d as usize).product();
    let data = (0..n as u32)
        .map(|i| {
            let mut x = i.wrapping_mul(0x9E37_79B9) ^ 0x5bd1_e995;
            x ^= x >> 15;
            x = x.wrapping_mul(0x2c1b_3c6d);
            (x >> 24) as u8
        })
        .collect();
    Volume::new(std::path::Path::new("hashed"), dims, [1.0; 3], VoxelData::U8(data)).unwrap()
}

/// A TF with a colour ramp and moderate opacity: every sample matters, few rays terminate.
pub fn soft_tf() -> TransferFunction {
    TransferFunction::new(vec![
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [0.2, 0.1, 0.2, 0.9, 0.02],
        [0.5, 0.9, 0.5, 0.1, 0.1],
        [1.0, 1.0, 1.0, 1.0, 0.3],
    ])
    .unwrap()
}

/// Marschner-Lobb with its low half transparent, exact filter: lots of empty space between
/// ridges (the skip tests' scene; lighting.rs lights it).
pub fn sparse_scene() -> Scene {
    let vol = volcast::volume::procedural::phantom("marschner-lobb", [33, 33, 33]).unwrap();
    let mut sc = scene(vol, look_from([1.1, 0.7, 1.4], 40.0), 48);
    sc.transfer = TransferFunction::new(vec![
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [0.55, 0.0, 0.0, 0.0, 0.0],
        [0.7, 0.9, 0.6, 0.3, 0.3],
        [1.0, 1.0, 1.0, 1.0, 0.9],
    ])
    .unwrap();
    sc.filter = volcast::scene::Filter::Exact;
    sc
}

/// Every skip mode, single and multi-pass, renders `sc` with skip `none` (within
/// `SKIP_VS_NONE_TOL`) on `kind`.
pub fn assert_skip_modes_render_the_none_image(kind: BackendKind, sc: &Scene) {
    use tolerance::SKIP_VS_NONE_TOL;
    let mut none = sc.clone();
    none.skip = volcast::scene::SkipMode::None;
    let reference = render(kind, &none);
    for skip in volcast::scene::SkipMode::ALL {
        for passes in [volcast::scene::Passes::Single, volcast::scene::Passes::Multi] {
            let mut s = sc.clone();
            s.skip = skip;
            s.passes = passes;
            let d = volcast::compare::diff(&render(kind, &s), &reference, &SKIP_VS_NONE_TOL);
            assert!(d.within(&SKIP_VS_NONE_TOL), "{} {} {passes:?}: {d:?}", kind.name(), skip.name());
        }
    }
}

pub fn scene(volume: Volume, camera: Camera, size: u32) -> Scene {
    let mut sc = Scene::new(volume);
    sc.camera = camera;
    sc.width = size;
    sc.height = size;
    sc.transfer = soft_tf();
    sc.background = [0.1, 0.2, 0.3];
    sc
}

pub fn assert_finite(f: &Frame, what: &str) {
    let bad = f.rgb.iter().filter(|p| p.iter().any(|c| !c.is_finite())).count();
    assert_eq!(bad, 0, "{what}: {bad} pixels are NaN or infinite");
}
