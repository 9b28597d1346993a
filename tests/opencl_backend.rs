//! The OpenCL backend against the float64 CPU reference and the wgpu backend: integer volumes'
//! image formats, cached uploads, counters, skip modes and multi-pass (images against mode none,
//! per-pass counts against wgpu, the skip-structure cache, GPU time), the struct layout the
//! OpenCL compiler sees, device selection and its errors. The claims every GPU backend shares
//! (each mode and filter against the CPU: agreement.rs; skip modes: skip_safety.rs; lighting,
//! iso) run on OpenCL through the backend macros (tests/common), not here.
//!
//! Needs an OpenCL platform (PoCL is enough); the wgpu comparisons pass with a note where no wgpu
//! adapter exists. Scenes are small (<= 64x64 pixels, volumes <= 48^3) so the suite stays fast
//! on a 2-core CPU device. Images that fail a comparison are written under
//! target/volcast-failures.
//!
//! Over 700 lines: what only OpenCL has (device choice, program builds and their errors,
//! layouts against the compiler, limits), each test short; one binary keeps CI's link count down.

use crate::common;
use common::tolerance::{OPENCL_CPU_EXACT_TOL, OPENCL_CPU_HARDWARE_TOL};
use glam::DVec3;
use std::sync::Arc;
use volcast::backend::cpu::{setup_span, CpuBackend};
use volcast::backend::opencl::{build_options, list_devices, program_source, OpenClBackend};
use volcast::backend::{Backend, Frame, PassCounts};
use volcast::camera::{Camera, Projection};
use volcast::compare::{compare, Tolerance};
use volcast::error::Error;
use volcast::layout::FeatureKey;
use volcast::scene::{Filter, Gradient, IsoSurface, Light, LightKind, Mode, Passes, Shading, SkipMode};
use volcast::transfer::TransferFunction;
use volcast::volume::{procedural, Volume, VoxelData};
use volcast::Scene;

// ---------------------------------------------------------------- tolerances

/// OpenCL against the CPU reference (and wgpu), per filter: tests/common/tolerance.rs gives
/// each bound's reasons and the values measured on PoCL and an H100.
fn tol(filter: Filter) -> Tolerance {
    match filter {
        Filter::Exact => OPENCL_CPU_EXACT_TOL,
        Filter::Hardware => OPENCL_CPU_HARDWARE_TOL,
    }
}

// ---------------------------------------------------------------- scenes

fn camera() -> Camera {
    // Off-axis, so rays cross voxel planes at generic angles and no pixel centre runs along a
    // box face (those rays "graze" the box and may hit in one precision and miss in the other).
    Camera {
        eye: DVec3::new(0.9, 0.7, 1.8),
        target: DVec3::ZERO,
        up: DVec3::Y,
        projection: Projection::Perspective { fov_deg: 40.0 },
    }
}

fn tf() -> TransferFunction {
    TransferFunction::new(vec![
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [0.3, 0.9, 0.4, 0.1, 0.02],
        [0.7, 0.2, 0.8, 0.3, 0.2],
        [1.0, 1.0, 1.0, 1.0, 0.6],
    ])
    .unwrap()
}

fn scene_of(volume: Volume, mode: Mode, filter: Filter) -> Scene {
    let mut sc = Scene::new(volume);
    sc.width = 64;
    sc.height = 64;
    sc.camera = camera();
    sc.transfer = tf();
    sc.background = [0.1, 0.2, 0.3];
    sc.mode = mode;
    sc.filter = filter;
    sc
}

fn sphere(mode: Mode, filter: Filter) -> Scene {
    scene_of(procedural::phantom("sphere", [32; 3]).unwrap(), mode, filter)
}

fn opencl() -> OpenClBackend {
    OpenClBackend::new(None).unwrap_or_else(|e| panic!("these tests need an OpenCL device: {e}"))
}

fn render(b: &mut dyn Backend, sc: &Scene) -> Frame {
    b.render(sc).unwrap_or_else(|e| panic!("{} render: {e}", b.name()))
}

/// OpenCL vs CPU for one scene, with both filters; returns nothing, panics with the stats.
fn check_against_cpu(name: &str, sc: &Scene) {
    let cpu = render(&mut CpuBackend::new(), sc);
    let mut cl = opencl();
    for filter in [Filter::Exact, Filter::Hardware] {
        let mut sc = sc.clone();
        sc.filter = filter;
        let f = render(&mut cl, &sc);
        let ran = cl.last_key.expect("a frame ran");
        assert_eq!(ran.filter, filter, "{name}: {filter:?} filter fell back on {}", cl.device_name());
        let label = format!("{name}_{filter:?}").to_lowercase();
        let c = compare(&f, &cpu, tol(filter), ("opencl", "cpu"));
        eprintln!("{label}: mean {:.2e} max {:.2e} p99 {:.2e}", c.stats.mean, c.stats.max, c.stats.p99);
        c.check(&label).unwrap_or_else(|e| panic!("{e}"));
    }
}

// ---------------------------------------------------------------- images

/// u8 and u16 volumes take the unorm image formats and their texel affine; a mistake there
/// (e.g. normalising twice) shows as a factor-of-255 error, far outside the tolerance.
#[test]
fn opencl_matches_cpu_on_integer_volumes_with_both_filters() {
    let n = 24u32;
    let field = |i: u32, j: u32, k: u32| {
        let c = |x: u32| (x as f64 + 0.5) / n as f64 * 2.0 - 1.0;
        let r = (c(i).powi(2) + c(j).powi(2) + c(k).powi(2)).sqrt();
        (1.0 - r / 0.9).clamp(0.0, 1.0)
    };
    let mut u8s = Vec::new();
    let mut u16s = Vec::new();
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                u8s.push((field(i, j, k) * 255.0).round() as u8);
                u16s.push((field(i, j, k) * 65535.0).round() as u16);
            }
        }
    }
    let dims = [n; 3];
    let spacing = [1.0, 1.0, 1.25];
    let v8 = Volume::new(std::path::Path::new("u8-sphere"), dims, spacing, VoxelData::U8(u8s)).unwrap();
    let v16 = Volume::new(std::path::Path::new("u16-sphere"), dims, spacing, VoxelData::U16(u16s)).unwrap();
    check_against_cpu("u8_sphere_composite", &scene_of(v8, Mode::Composite, Filter::Exact));
    check_against_cpu("u16_sphere_composite", &scene_of(v16, Mode::Composite, Filter::Exact));
}

/// A cached upload keyed wrongly would render the previous volume or TF: each frame of the
/// sequence must match the CPU image of its own scene.
#[test]
fn opencl_follows_scene_changes_of_volume_and_tf() {
    let mut cl = opencl();
    let mut cpu = CpuBackend::new();
    let a = sphere(Mode::Composite, Filter::Exact);
    let mut b = a.clone();
    b.transfer = TransferFunction::linear_ramp(0.3);
    let mut c = b.clone();
    c.volume = Arc::new(procedural::phantom("marschner-lobb", [40; 3]).unwrap());
    c.window = c.volume.natural_window;
    let mut d = c.clone();
    d.filter = Filter::Hardware;
    for (i, sc) in [&a, &b, &c, &d, &a].into_iter().enumerate() {
        let f = render(&mut cl, sc);
        let r = render(&mut cpu, sc);
        compare(&f, &r, tol(sc.filter), ("opencl", "cpu")).check(&format!("scene_change_{i}")).unwrap_or_else(|e| panic!("{e}"));
    }
    // Five frames, two feature keys (composite+exact, composite+hardware): programs are cached.
    assert_eq!(cl.program_count(), 2);
}

// ---------------------------------------------------------------- counters

// Rays are one per pixel on both sides. Hits agree except for rays that graze the box (their
// f64 and f32 spans can differ in sign): the test counts those in f64 by growing and shrinking
// the box by GRAZE_EPS and allows exactly that many. Samples per ray are ceil(span / dt) in f32
// against f64; the spans differ by ~1e-6 world units (~1e-4 of a step), so a ray's count
// changes, by one, only when span / dt lies within ~1e-4 of an integer: ~2e-4 of the hits in
// expectation. SAMPLE_SLACK allows 1% of the hits (plus one), which no systematic error (a
// sample lost or added on every ray) can pass.

/// World-units margin for "grazing" rays: ~100x the f32 error of the span endpoints.
const GRAZE_EPS: f64 = 1e-5;
/// Allowed |samples(opencl) - samples(cpu)| as a fraction of the hits.
const SAMPLE_SLACK: f64 = 0.01;

fn grazing_rays(sc: &Scene) -> u64 {
    let (lo, hi) = sc.volume.world_box();
    let (lo, hi) = (DVec3::from_array(lo), DVec3::from_array(hi));
    let g = DVec3::splat(GRAZE_EPS);
    let mut n = 0;
    for py in 0..sc.height {
        for px in 0..sc.width {
            let (o, d) = sc.camera.ray(px, py, sc.width, sc.height);
            let outer = setup_span(o, d, lo - g, hi + g).is_some();
            let inner = setup_span(o, d, lo + g, hi - g).is_some();
            n += (outer != inner) as u64;
        }
    }
    n
}

#[test]
fn opencl_counts_equal_cpu_within_bound() {
    let mut cl = opencl();
    for mode in [Mode::Mip, Mode::Composite] {
        for filter in [Filter::Exact, Filter::Hardware] {
            let mut sc = sphere(mode, filter);
            // Closer than the image tests, so the box's silhouette (where rays graze) is long.
            sc.camera.eye = DVec3::new(1.2, 0.9, 1.5);
            let cpu = render(&mut CpuBackend::new(), &sc).counters;
            let got = render(&mut cl, &sc).counters;
            let label = format!("{mode:?}+{filter:?}");
            eprintln!("{label}: opencl {got:?}\n{:width$}  cpu    {cpu:?}", "", width = label.len());
            assert_eq!(got.rays, cpu.rays, "{label}: rays");
            assert_eq!(cpu.rays, (sc.width * sc.height) as u64);
            let graze = grazing_rays(&sc);
            assert!(got.hits.abs_diff(cpu.hits) <= graze, "{label}: hits {} vs {} ({graze} grazing)", got.hits, cpu.hits);
            let slack = (SAMPLE_SLACK * cpu.hits as f64) as u64 + 1;
            assert!(
                got.samples.abs_diff(cpu.samples) <= slack,
                "{label}: samples {} vs {} (allowed {slack})",
                got.samples,
                cpu.samples
            );
            if mode == Mode::Mip {
                // MIP never terminates early: every hit ray takes all its samples.
                assert_eq!(got.terminated, 0, "{label}: terminated");
            } else {
                // A ray whose 1 - T reaches the threshold within f32 rounding stops one sample
                // apart (or, at its last sample, stops in one precision only): same slack.
                assert!(got.terminated.abs_diff(cpu.terminated) <= slack, "{label}: terminated");
            }
        }
    }
}

// ---------------------------------------------------------------- layout

#[test]
fn opencl_layout_matches_rust() {
    // Every struct of volcast::abi: its size and each OpenCL member's offset (a vec3 and the
    // scalar packed after it are one float4), as the compiler lays out opencl/abi.h.
    let expected: Vec<usize> = volcast::abi::emit::probe().into_iter().map(|(_, o)| o).collect();
    let got = opencl().layout_probe().unwrap();
    assert_eq!(got.len(), expected.len());
    let mismatches: Vec<String> = got
        .iter()
        .zip(expected)
        .filter(|((_, cl), rust)| *cl != *rust)
        .map(|((name, cl), rust)| format!("{name}: OpenCL {cl}, Rust {rust}"))
        .collect();
    assert!(mismatches.is_empty(), "layout differs: {}", mismatches.join("; "));
}

// ---------------------------------------------------------------- programs

#[test]
fn opencl_build_failure_returns_the_build_log() {
    let cl = opencl();
    let err = cl
        .build_source("__kernel void k(__global float* o) { o[0] = not_declared_anywhere; }", "", "broken")
        .err()
        .unwrap_or_else(|| panic!("a kernel with an undeclared name built"));
    let msg = err.to_string();
    eprintln!("{msg}");
    assert!(matches!(err, Error::Device(_)), "{err:?}");
    assert!(msg.contains("broken") && msg.contains("build log") && msg.contains("not_declared_anywhere"), "{msg}");
    // The real program without its -D options stops at common.h's #error, which says what to pass.
    let err =
        cl.build_source(&program_source(), "", "raycast.no-options").err().unwrap_or_else(|| panic!("built without -D MODE"));
    let msg = err.to_string();
    eprintln!("{msg}");
    // (program_source's #line marks make clang-based compilers such as PoCL name the file,
    // "opencl/common.h:15"; NVIDIA's ignores them and counts lines of the whole string.)
    assert!(msg.contains("MODE must be given"), "{msg}");
    // Every feature key builds.
    for key in FeatureKey::all() {
        cl.build_source(&program_source(), &build_options(&key), &key.label()).unwrap_or_else(|e| panic!("{e}"));
    }
}

// ---------------------------------------------------------------- limits

/// 65536 voxels along x: over every known device's 3-D image width (PoCL 2048, GPUs <= 16384),
/// yet only 256 KiB, so the exact filter's buffer takes it.
#[test]
fn volume_over_image_limit_is_a_device_limit_error_naming_both() {
    let vol = procedural::from_fn("long", [65536, 1, 1], |p| 0.5 + 0.5 * p[0]).unwrap();
    let mut sc = scene_of(vol, Mode::Mip, Filter::Hardware);
    sc.width = 8;
    sc.height = 8;
    let mut cl = opencl();
    let err = cl.render(&sc).err().unwrap_or_else(|| panic!("a 65536-wide 3-D image was accepted"));
    let msg = err.to_string();
    assert!(matches!(err, Error::DeviceLimit(_)), "{err:?}");
    assert!(msg.contains("65536x1x1") && msg.contains("CL_DEVICE_IMAGE3D_MAX_WIDTH"), "{msg}");
    sc.filter = Filter::Exact;
    cl.render(&sc).unwrap_or_else(|e| panic!("exact filter, buffer of 256 KiB: {e}"));
}

// ---------------------------------------------------------------- devices

#[test]
fn unknown_cl_device_lists_available_devices() {
    let devices = list_devices().unwrap();
    assert!(!devices.is_empty(), "an OpenCL platform with no device");
    let err = match OpenClBackend::new(Some("no-such-device-xyz")) {
        Ok(_) => panic!("a device matched \"no-such-device-xyz\""),
        Err(e) => e,
    };
    assert!(matches!(err, Error::Device(_)), "{err:?}");
    let msg = err.to_string();
    assert!(msg.contains("no-such-device-xyz") && msg.contains("available devices"), "{msg}");
    for d in &devices {
        assert!(msg.contains(d.as_str()), "message lacks device {d:?}: {msg}");
    }
    // Indices out of range are "no match" too, not a panic.
    assert!(OpenClBackend::new(Some("99:99")).is_err());
}

#[test]
fn cl_device_selects_by_index_and_by_name() {
    let devices = list_devices().unwrap();
    let first = &devices[0];
    let by_index = OpenClBackend::new(Some("0:0")).unwrap();
    // The listing line is "P:D name [kind] (platform)": the device name is its second field.
    let name = first.split_once(' ').unwrap().1.split(" [").next().unwrap();
    assert!(by_index.device_name().starts_with(name), "{} vs {first}", by_index.device_name());
    let by_name = OpenClBackend::new(Some(&name[..name.len().min(6)].to_uppercase())).unwrap();
    assert!(by_name.device_name().to_lowercase().contains(&name[..name.len().min(6)].to_lowercase()));
}

/// Runs this test binary again with no OpenCL vendors visible to the ICD loader (a second
/// process, since the loader reads its vendor list once per process).
#[test]
fn no_opencl_platform_error_names_the_packages() {
    let empty = tempfile::tempdir().unwrap();
    // The child's name as libtest knows it: this module's path within the test crate.
    let module = module_path!().split_once("::").map_or("", |(_, m)| m);
    let child = format!("{module}::no_platform_child");
    let out = std::process::Command::new(std::env::current_exe().unwrap())
        .args(["--exact", &child, "--ignored", "--nocapture"])
        .env("OCL_ICD_VENDORS", empty.path())
        .env("OCL_ICD_FILENAMES", "")
        .env("VOLCAST_NO_PLATFORM_CHILD", "1")
        .output()
        .unwrap();
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success() && text.contains("1 passed"), "child failed:\n{text}");
}

#[test]
#[ignore = "run by no_opencl_platform_error_names_the_packages in a process without vendors"]
fn no_platform_child() {
    assert_eq!(std::env::var("VOLCAST_NO_PLATFORM_CHILD").as_deref(), Ok("1"), "run through its parent test");
    let err = match OpenClBackend::new(None) {
        Ok(b) => panic!("found a device with no vendors: {}", b.device_name()),
        Err(e) => e,
    };
    let msg = err.to_string();
    assert!(matches!(err, Error::Device(_)), "{err:?}");
    assert!(msg.contains("no OpenCL platform") && msg.contains("pocl-opencl-icd") && msg.contains("ocl-icd-libopencl1"), "{msg}");
    assert!(list_devices().is_err());
}

// ---------------------------------------------------------------- wgpu, where it runs

/// OpenCL and wgpu run the same phases in f32: they agree with each other at least as well as
/// each agrees with the CPU. Skipped (passes) where no wgpu adapter exists.
#[test]
fn opencl_matches_wgpu_where_wgpu_runs() {
    let mut gpu = match volcast::backend::wgpu::WgpuBackend::new() {
        Ok(g) => g,
        Err(e) => {
            eprintln!("skipped: no wgpu adapter ({e})");
            return;
        }
    };
    let mut cl = opencl();
    let mut cpu = CpuBackend::new();
    for mode in [Mode::Composite, Mode::Mip, Mode::Xray] {
        for filter in [Filter::Exact, Filter::Hardware] {
            let sc = sphere(mode, filter);
            let (a, b, r) = (render(&mut cl, &sc), render(&mut gpu, &sc), render(&mut cpu, &sc));
            let label = format!("wgpu_{mode:?}_{filter:?}").to_lowercase();
            let s = |x: &Frame, y: &Frame| compare(x, y, tol(filter), ("", "")).stats;
            let (cw, cc, wc) = (s(&a, &b), s(&a, &r), s(&b, &r));
            eprintln!(
                "{label} on {}: opencl-wgpu mean {:.2e} max {:.2e} | opencl-cpu mean {:.2e} max {:.2e} | wgpu-cpu mean {:.2e} max {:.2e}",
                gpu.device_name(),
                cw.mean,
                cw.max,
                cc.mean,
                cc.max,
                wc.mean,
                wc.max
            );
            compare(&a, &b, tol(filter), ("opencl", "wgpu")).check(&label).unwrap_or_else(|e| panic!("{e}"));
        }
    }
}

// ---------------------------------------------------------------- skip modes and multi-pass

/// The scene of tests/skip_safety.rs: Marschner-Lobb with everything below s = 0.55
/// transparent, so there is empty space between the ridges for every skip structure to find.
fn sparse_scene() -> Scene {
    let mut sc = Scene::new(procedural::phantom("marschner-lobb", [33; 3]).unwrap());
    sc.width = 48;
    sc.height = 48;
    sc.camera = Camera {
        eye: DVec3::new(1.1, 0.7, 1.4),
        target: DVec3::ZERO,
        up: DVec3::Y,
        projection: Projection::Perspective { fov_deg: 40.0 },
    };
    sc.transfer = TransferFunction::new(vec![
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [0.55, 0.0, 0.0, 0.0, 0.0],
        [0.7, 0.9, 0.6, 0.3, 0.3],
        [1.0, 1.0, 1.0, 1.0, 0.9],
    ])
    .unwrap();
    sc.background = [0.1, 0.2, 0.3];
    sc.filter = Filter::Exact;
    sc
}

/// The three ways a frame can run: single pass, multi-pass compacted, multi-pass naive.
const SCHEDULES: [(Passes, bool); 3] = [(Passes::Single, true), (Passes::Multi, true), (Passes::Multi, false)];

fn with(sc: &Scene, mode: Mode, skip: SkipMode, (passes, compaction): (Passes, bool)) -> Scene {
    let mut s = sc.clone();
    s.mode = mode;
    s.skip = skip;
    s.passes = passes;
    s.compaction = Some(compaction);
    s
}

fn wgpu_or_skip() -> Option<volcast::backend::wgpu::WgpuBackend> {
    match volcast::backend::wgpu::WgpuBackend::new() {
        Ok(g) => Some(g),
        Err(e) => {
            eprintln!("skipped: no wgpu adapter ({e})");
            None
        }
    }
}

// Skipped samples have opacity exactly 0, so colour and transparency are unchanged by them, and
// the samples that are taken sit at the same positions in the same order: a skip mode's image is
// the mode-none image. Measured on PoCL 3.1: bit-identical (max 0) for all 6 modes x 3
// schedules x 3 render modes. The bound allows a device compiler that schedules the float
// operations of two different kernels (raycast vs march_pass) differently: a few f32 ulps.

/// Largest |diff| between a skip mode's image and the mode-none image, at any pixel.
const SKIP_IMAGE_MAX: f64 = 1e-6;

#[test]
fn opencl_skip_modes_match_none_image() {
    let mut cl = opencl();
    let sc = sparse_scene();
    for mode in [Mode::Composite, Mode::Xray, Mode::Mip] {
        let none = render(&mut cl, &with(&sc, mode, SkipMode::None, SCHEDULES[0]));
        for skip in SkipMode::ALL {
            for sched in SCHEDULES {
                let f = render(&mut cl, &with(&sc, mode, skip, sched));
                let st = compare(&f, &none, tol(Filter::Exact), ("", "")).stats;
                let label = format!("{mode:?} {} {:?} compaction={}", skip.name(), sched.0, sched.1);
                eprintln!("{label}: max {:.1e}, samples {} (none {})", st.max, f.counters.samples, none.counters.samples);
                assert!(st.max <= SKIP_IMAGE_MAX && st.non_finite == 0, "{label}: image differs from none: {st:?}");
                assert_eq!((f.counters.rays, f.counters.hits), (none.counters.rays, none.counters.hits), "{label}: rays, hits");
                // The structures must actually skip (MIP never skips; ERT only cuts saturated rays).
                let structure = !matches!(skip, SkipMode::None | SkipMode::Ert);
                if structure && mode != Mode::Mip {
                    assert!(f.counters.samples < none.counters.samples * 3 / 4, "{label}: skipped too little");
                }
                if mode == Mode::Mip {
                    assert_eq!(f.counters.samples, none.counters.samples, "{label}: MIP must take every sample");
                }
            }
        }
    }
}

// Counts against wgpu. Both backends run the same f32 operations per ray, so every count is the
// same unless a float decision flips between the two devices' arithmetic: a sample count
// ceil(L / dt), the termination test 1 - T >= threshold, a skip length floor(D / step) or
// floor(t_exit / dt), an opacity-zero test at the TF's edge (s = 0.55). Such a flip moves one
// ray's work by at most one pass: one ray in a pass's intermediate or main count and at most M
// samples in that pass (single pass: at most the ray's whole sample count, when a probe flips).
// FLIP_FRACTION bounds the share of hit rays with a flip: none is expected between IEEE f32
// devices with the exact filter (only exp2 / log2 / sqrt may differ by an ulp, and a decision
// sits within an ulp of its threshold for ~1e-6 of the rays); a systematic error (one sample or
// one pass off on every ray) is 100x the bound. Measured PoCL 3.1 vs wgpu on llvmpipe (Mesa),
// composite and xray, all 6 modes x 3 schedules: every count equal, per pass too.

/// Share of the hit rays whose float decisions may differ between two devices.
const FLIP_FRACTION: f64 = 0.005;

fn flips(hits: u64) -> u64 {
    (FLIP_FRACTION * hits as f64).ceil() as u64 + 1
}

/// `a` and `b` per pass within `flips` rays (and `flips * m` samples) per pass.
fn check_passes(label: &str, a: &[PassCounts], b: &[PassCounts], flips: u64, m: u64) {
    assert!(a.len().abs_diff(b.len()) <= 1, "{label}: {} passes vs {}", a.len(), b.len());
    let zero = PassCounts::default();
    for p in 0..a.len().max(b.len()) {
        let (x, y) = (a.get(p).unwrap_or(&zero), b.get(p).unwrap_or(&zero));
        assert!(x.intermediate.abs_diff(y.intermediate) <= flips, "{label} pass {p}: intermediate {x:?} vs {y:?}");
        assert!(x.main.abs_diff(y.main) <= flips, "{label} pass {p}: main {x:?} vs {y:?}");
        assert!(x.samples.abs_diff(y.samples) <= flips * m, "{label} pass {p}: samples {x:?} vs {y:?}");
    }
}

/// Sum over passes of |a - b| per field, for the log.
fn pass_diff(a: &[PassCounts], b: &[PassCounts]) -> [u64; 3] {
    let zero = PassCounts::default();
    let mut d = [0u64; 3];
    for p in 0..a.len().max(b.len()) {
        let (x, y) = (a.get(p).unwrap_or(&zero), b.get(p).unwrap_or(&zero));
        d[0] += x.intermediate.abs_diff(y.intermediate);
        d[1] += x.main.abs_diff(y.main);
        d[2] += x.samples.abs_diff(y.samples);
    }
    d
}

#[test]
fn opencl_single_pass_skip_counts_equal_wgpu_within_bound() {
    let Some(mut gpu) = wgpu_or_skip() else { return };
    let mut cl = opencl();
    let sc = sparse_scene();
    for mode in [Mode::Composite, Mode::Xray] {
        for skip in SkipMode::ALL {
            let s = with(&sc, mode, skip, SCHEDULES[0]);
            let (a, b) = (render(&mut cl, &s).counters, render(&mut gpu, &s).counters);
            let label = format!("{mode:?} {} single", skip.name());
            eprintln!("{label}: opencl {a:?}\n{:w$}  wgpu   {b:?}", "", w = label.len());
            assert_eq!((a.rays, a.hits), (b.rays, b.hits), "{label}: rays, hits");
            let f = flips(a.hits);
            let per_ray = (s.pass_count() * s.samples_per_pass) as u64;
            assert!(a.samples.abs_diff(b.samples) <= f * per_ray, "{label}: samples {} vs {}", a.samples, b.samples);
            assert!(a.terminated.abs_diff(b.terminated) <= f, "{label}: terminated {} vs {}", a.terminated, b.terminated);
        }
    }
}

#[test]
fn opencl_multipass_counts_equal_wgpu_within_bound() {
    let Some(mut gpu) = wgpu_or_skip() else { return };
    let mut cl = opencl();
    let sc = sparse_scene();
    for mode in [Mode::Composite, Mode::Xray] {
        for skip in SkipMode::ALL {
            for sched in [SCHEDULES[1], SCHEDULES[2]] {
                let s = with(&sc, mode, skip, sched);
                let (a, b) = (render(&mut cl, &s), render(&mut gpu, &s));
                let label = format!("{mode:?} {} multi compaction={}", skip.name(), sched.1);
                let d = pass_diff(&a.passes, &b.passes);
                eprintln!(
                    "{label}: {} passes (wgpu {}), sum |diff| intermediate {} main {} samples {}; opencl {:?} wgpu {:?}",
                    a.passes.len(),
                    b.passes.len(),
                    d[0],
                    d[1],
                    d[2],
                    a.counters,
                    b.counters
                );
                assert_eq!((a.counters.rays, a.counters.hits), (b.counters.rays, b.counters.hits), "{label}: rays, hits");
                let f = flips(a.counters.hits);
                check_passes(&label, &a.passes, &b.passes, f, s.samples_per_pass as u64);
                let per_ray = (s.pass_count() * s.samples_per_pass) as u64;
                assert!(a.counters.samples.abs_diff(b.counters.samples) <= f * per_ray, "{label}: samples");
                assert!(a.counters.terminated.abs_diff(b.counters.terminated) <= f, "{label}: terminated");
                let st = compare(&a, &b, tol(Filter::Exact), ("opencl", "wgpu"));
                st.check(&format!("multipass_wgpu_{mode:?}_{}_{}", skip.name(), sched.1).to_lowercase())
                    .unwrap_or_else(|e| panic!("{e}"));
            }
        }
    }
}

/// Compaction changes which work-items run, never what a ray decides: on one device the per-pass
/// counts, totals and image are identical with and without it (no float decision is involved).
#[test]
fn opencl_naive_and_compacted_multipass_counts_are_identical() {
    let mut cl = opencl();
    let sc = sparse_scene();
    for skip in SkipMode::ALL {
        let a = render(&mut cl, &with(&sc, Mode::Composite, skip, SCHEDULES[1]));
        let b = render(&mut cl, &with(&sc, Mode::Composite, skip, SCHEDULES[2]));
        assert_eq!(a.passes, b.passes, "{}: per-pass counts", skip.name());
        assert_eq!(a.counters, b.counters, "{}: counters", skip.name());
        assert!(a.rgb == b.rgb, "{}: images differ", skip.name());
    }
}

/// The schedule's invariants, exact on one device: a pass's main rays are among its
/// intermediate rays; every hit ray is a candidate of pass 0; the frame's samples are the sum of
/// the passes'; and without a skip structure (none, ert) multi-pass takes exactly the samples
/// and terminations of single pass (same positions, same compositing, same order).
#[test]
fn opencl_multipass_counts_follow_the_schedule() {
    let mut cl = opencl();
    let sc = sparse_scene();
    for skip in SkipMode::ALL {
        let single = render(&mut cl, &with(&sc, Mode::Composite, skip, SCHEDULES[0]));
        let multi = render(&mut cl, &with(&sc, Mode::Composite, skip, SCHEDULES[1]));
        let name = skip.name();
        assert!(
            !multi.passes.is_empty() && multi.passes.len() <= sc.pass_count() as usize,
            "{name}: {} passes",
            multi.passes.len()
        );
        assert_eq!(multi.passes[0].intermediate, multi.counters.hits, "{name}: pass 0 candidates");
        for (p, c) in multi.passes.iter().enumerate() {
            assert!(c.main <= c.intermediate, "{name} pass {p}: {c:?}");
            assert!(c.samples <= c.main * sc.samples_per_pass as u64, "{name} pass {p}: {c:?}");
        }
        assert_eq!(multi.counters.samples, multi.passes.iter().map(|p| p.samples).sum::<u64>(), "{name}: samples");
        if matches!(skip, SkipMode::None | SkipMode::Ert) {
            assert_eq!(multi.counters.samples, single.counters.samples, "{name}: multi vs single samples");
            assert_eq!(multi.counters.terminated, single.counters.terminated, "{name}: multi vs single terminated");
        }
        assert!(single.passes.is_empty(), "{name}: single pass reports passes");
    }
}

/// The skip structures are rebuilt exactly when the wgpu cache would rebuild them (here: TF,
/// mode, and for nn-view only, the camera), and a frame after a change renders that change's
/// structure: it matches a fresh backend bit for bit.
#[test]
fn opencl_skip_structures_are_cached_until_the_scene_changes_them() {
    let mut cl = opencl();
    let base = with(&sparse_scene(), Mode::Composite, SkipMode::NnOctant, SCHEDULES[0]);
    let mut tf = base.clone();
    tf.transfer =
        TransferFunction::new(vec![[0.0, 0.0, 0.0, 0.0, 0.0], [0.4, 0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 0.8, 0.6, 0.5]]).unwrap();
    let view = with(&tf, Mode::Composite, SkipMode::NnView, SCHEDULES[1]);
    let mut view_moved = view.clone();
    view_moved.camera.eye = DVec3::new(-1.3, -0.4, -0.9);
    let omni = with(&view_moved, Mode::Composite, SkipMode::NnOmni, SCHEDULES[0]);
    // A camera move changes nothing for a view-independent structure.
    let mut omni_moved = omni.clone();
    omni_moved.camera.eye = DVec3::new(0.2, 1.6, 0.9);
    let steps: [(&str, &Scene, bool); 7] = [
        ("first frame", &base, true),
        ("same scene", &base, false),
        ("new TF", &tf, true),
        ("nn-view", &view, true),
        ("nn-view, camera moved", &view_moved, true),
        ("nn-omni", &omni, true),
        ("nn-omni, camera moved", &omni_moved, false),
    ];
    for (what, sc, rebuilt) in steps {
        let f = render(&mut cl, sc);
        assert_eq!(f.skip_build_ms.is_some(), rebuilt, "{what}: skip_build_ms {:?}", f.skip_build_ms);
        let fresh = render(&mut opencl(), sc);
        assert!(
            f.rgb == fresh.rgb && f.counters == fresh.counters && f.passes == fresh.passes,
            "{what}: differs from a fresh backend"
        );
    }
}

/// `gpu_time_ms` sums the profiled run time of every kernel of the frame: present, positive,
/// and (kernels of an in-order queue never overlap) no longer than the frame's wall time.
#[test]
fn opencl_gpu_time_sums_the_frame_kernels() {
    let mut cl = opencl();
    let sc = sparse_scene();
    for sched in SCHEDULES {
        let s = with(&sc, Mode::Composite, SkipMode::NnOmni, sched);
        render(&mut cl, &s); // program build and uploads
        let f = render(&mut cl, &s);
        let gpu = f.gpu_time_ms.unwrap_or_else(|| panic!("{sched:?}: no kernel profiling time"));
        eprintln!("{sched:?}: gpu {gpu:.3} ms, wall {:.3} ms", f.wall_time_ms);
        assert!(gpu > 0.0 && gpu <= f.wall_time_ms, "{sched:?}: gpu {gpu} ms vs wall {} ms", f.wall_time_ms);
    }
}

// ---------------------------------------------------------------- lighting and iso-surfaces

/// The sparse scene lit (composite) or as two iso-surfaces (iso: a transparent one at 0.6 in
/// front of an opaque one at 0.75), with a directional and a point light.
fn lit_scene(mode: Mode, gradient: Gradient) -> Scene {
    let mut sc = sparse_scene();
    sc.mode = mode;
    sc.shading = Some(Shading { gradient, ..Shading::default() });
    sc.lights = vec![
        Light { kind: LightKind::Directional(DVec3::new(-1.0, 1.0, 1.0).normalize()), ..Light::headlight() },
        Light { kind: LightKind::Point(DVec3::new(0.2, 0.3, 0.4)), color: [0.5, 0.4, 0.3], specular: 0.5, ..Light::headlight() },
    ];
    if mode == Mode::Iso {
        sc.iso = vec![
            IsoSurface { value: 0.6, color: [0.9, 0.6, 0.4], opacity: 0.4 },
            IsoSurface { value: 0.75, color: [0.8, 0.8, 1.0], opacity: 1.0 },
        ];
    }
    sc
}

/// The hardware filter's precomputed gradient is a CL_HALF_FLOAT image where the device has
/// one (PoCL does): halves move a normal where the field is nearly flat (|g| near the normal's
/// view bias), so a few pixels differ by more than the filter does. Measured on PoCL 3.1:
/// mean 1.8e-5, p99 9.9e-5, max 1.2e-2 (one pixel of 2304); with floats max 5.8e-5.
fn lit_tol(filter: Filter, gradient: Gradient) -> Tolerance {
    match (filter, gradient) {
        (Filter::Hardware, Gradient::Precomputed) => Tolerance { max: 3e-2, ..tol(filter) },
        _ => tol(filter),
    }
}

#[test]
fn opencl_lit_frames_match_cpu_with_both_gradients_and_filters() {
    let mut cl = opencl();
    eprintln!(
        "precomputed gradient stored as {} (exact), {} (hardware)",
        cl.gradient_format(Filter::Exact),
        cl.gradient_format(Filter::Hardware)
    );
    for mode in [Mode::Composite, Mode::Iso] {
        for gradient in [Gradient::Central, Gradient::Precomputed] {
            // One bisection on both sides in iso mode (Scene::with_pinned_iso_refine).
            let sc = lit_scene(mode, gradient).with_pinned_iso_refine();
            let cpu = render(&mut CpuBackend::new(), &sc);
            for filter in [Filter::Exact, Filter::Hardware] {
                let sc = Scene { filter, ..sc.clone() };
                let f = render(&mut cl, &sc);
                let label = format!("lit_{mode:?}_{gradient:?}_{filter:?}").to_lowercase();
                let c = compare(&f, &cpu, lit_tol(filter, gradient), ("opencl", "cpu"));
                eprintln!("{label}: mean {:.2e} max {:.2e} p99 {:.2e}", c.stats.mean, c.stats.max, c.stats.p99);
                c.check(&label).unwrap_or_else(|e| panic!("{e}"));
                assert_eq!(f.iso, cpu.iso, "{label}: iso counts");
            }
        }
    }
}

// Iso mode: only sides decide a refinement, so every skip mode and schedule renders the `none`
// image (docs/LIGHTING.md section 3); measured bit-identical on PoCL 3.1.
#[test]
fn opencl_iso_skip_modes_match_none_image_and_cpu_counts() {
    let mut cl = opencl();
    let sc = lit_scene(Mode::Iso, Gradient::Central);
    let cpu = render(&mut CpuBackend::new(), &sc);
    let none = render(&mut cl, &with(&sc, Mode::Iso, SkipMode::None, SCHEDULES[0]));
    let iso = none.iso.expect("an iso frame has iso counts");
    assert!(iso.shaded > 0 && iso.surfaces > iso.shaded, "both surfaces are met: {iso:?}");
    assert_eq!(none.iso, cpu.iso, "iso counts against the CPU");
    for skip in SkipMode::ALL {
        for sched in SCHEDULES {
            let f = render(&mut cl, &with(&sc, Mode::Iso, skip, sched));
            let label = format!("iso {} {:?} compaction={}", skip.name(), sched.0, sched.1);
            let st = compare(&f, &none, tol(Filter::Exact), ("", "")).stats;
            eprintln!("{label}: max {:.1e}, samples {} (none {})", st.max, f.counters.samples, none.counters.samples);
            assert!(st.max <= SKIP_IMAGE_MAX && st.non_finite == 0, "{label}: image differs from none: {st:?}");
            assert_eq!(f.iso, none.iso, "{label}: iso counts");
            if !matches!(skip, SkipMode::None | SkipMode::Ert) {
                assert!(f.counters.samples < none.counters.samples, "{label}: skipped nothing");
            }
        }
    }
}

#[test]
fn opencl_precomputed_gradient_is_rebuilt_when_the_window_changes() {
    let mut cl = opencl();
    let sc = lit_scene(Mode::Composite, Gradient::Precomputed);
    render(&mut cl, &sc);
    let mut moved = sc.clone();
    let (lo, hi) = (sc.window.lo, sc.window.hi);
    moved.window = volcast::volume::Window { lo, hi: lo + 0.8 * (hi - lo) };
    let again = render(&mut cl, &moved);
    let fresh = render(&mut opencl(), &moved);
    assert_eq!(again.rgb, fresh.rgb, "a cached gradient of the old window was used");
}
