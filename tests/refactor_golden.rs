//! Refactors change no image: every scene in `scenes/` and a set of test scenes (phantoms in
//! every mode, filter, skip mode and pass structure; geometry through layers and clips), on
//! every backend, against images and counts recorded before a refactor, bit for bit.
//!
//! The baseline (`tests/golden/baseline.json`) holds, per case and backend, the SHA-256 of the
//! frame's f32 pixels and of its counts (counters, per-pass, per-layer-section and fragment
//! counts), and the counters in plain text. It is tied to the devices it was recorded on (the
//! lavapipe and PoCL of CI's machine): a backend whose device name differs from the recorded
//! one is reported and not compared, since another rasteriser or compiler may round
//! differently. The CPU reference (f64, no FMA contraction) is compared everywhere.
//!
//! Re-record only at a commit whose images are trusted:
//! `VOLCAST_GOLDEN_RECORD=1 cargo test --test refactor_golden`. While working on one backend,
//! `VOLCAST_GOLDEN_BACKENDS=cpu,opencl` checks only those (CI checks all four).

use crate::common;
use common::*;
use glam::DVec3;
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use volcast::backend::{BackendKind, Frame};
use volcast::camera::{Camera, Projection};
use volcast::geometry::{shapes, Clip, Keep, Transform};
use volcast::scene::{Filter, Mode, Passes, SkipMode};
use volcast::transfer::TransferFunction;
use volcast::Scene;

/// Odd sizes, so readback row padding and partial workgroups are exercised.
const WIDTH: u32 = 37;
const HEIGHT: u32 = 29;

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
struct Entry {
    image_sha256: String,
    counts_sha256: String,
    /// rays, hits, samples, terminated: readable in a failing diff.
    counters: [u64; 4],
}

#[derive(Debug, Default, serde::Serialize, serde::Deserialize)]
struct Baseline {
    /// The commit the baseline was recorded at (informational).
    commit: String,
    /// Backend name -> device name the entries were recorded on.
    devices: BTreeMap<String, String>,
    /// "case/backend" -> entry.
    entries: BTreeMap<String, Entry>,
}

/// What decides a device's rounding, from its name. PoCL names its CPU device
/// "pthread-<LLVM target>-<the host's CPU model>": the LLVM target decides the code it compiles,
/// while the model string varies between hosts of one kind ("Intel(R) Xeon(R) Processor" with
/// or without "@ 2.00GHz"; both rendered every frame alike), so it is left out.
fn device_class(name: &str) -> String {
    if let Some(rest) = name.strip_prefix("pthread-") {
        let platform = name.rfind(" (").map(|i| &name[i..]).unwrap_or("");
        if let Some(i) = ["-Intel", "-AMD", "-Genuine", "-Authentic"].iter().filter_map(|v| rest.find(v)).min() {
            return format!("pthread-{}{platform}", &rest[..i]);
        }
    }
    name.to_string()
}

#[test]
fn device_class_keeps_the_pocl_target_and_drops_the_cpu_model() {
    let a = device_class("pthread-skylake-avx512-Intel(R) Xeon(R) Processor (Portable Computing Language)");
    let b = device_class("pthread-skylake-avx512-Intel(R) Xeon(R) Processor @ 2.00GHz (Portable Computing Language)");
    assert_eq!(a, "pthread-skylake-avx512 (Portable Computing Language)");
    assert_eq!(a, b);
    assert_ne!(a, device_class("pthread-znver3-AMD EPYC 7B13 (Portable Computing Language)"));
    assert_eq!(device_class("llvmpipe (LLVM 15.0.6, 256 bits)"), "llvmpipe (LLVM 15.0.6, 256 bits)");
}

fn baseline_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/baseline.json")
}

fn hex(d: impl AsRef<[u8]>) -> String {
    d.as_ref().iter().map(|b| format!("{b:02x}")).collect()
}

fn entry_of(f: &Frame) -> Entry {
    let mut h = Sha256::new();
    h.update(f.width.to_le_bytes());
    h.update(f.height.to_le_bytes());
    for p in &f.rgb {
        for c in p {
            h.update(c.to_bits().to_le_bytes());
        }
    }
    let image_sha256 = hex(h.finalize());
    // The counts, in a fixed textual form (timings and build times left out).
    let counts = format!(
        "{:?}|{:?}|{:?}|{:?}",
        f.counters,
        f.passes,
        f.layers,
        f.fragment.as_ref().map(|s| (
            s.passes_run,
            &s.intermediate_invocations,
            &s.main_invocations,
            &s.main_occlusion,
            s.single_invocations
        ))
    );
    let c = f.counters;
    Entry {
        image_sha256,
        counts_sha256: hex(Sha256::digest(counts.as_bytes())),
        counters: [c.rays, c.hits, c.samples, c.terminated],
    }
}

fn with(sc: &Scene, f: impl FnOnce(&mut Scene)) -> Scene {
    let mut s = sc.clone();
    f(&mut s);
    s
}

/// A TF whose low half is transparent: empty space for every skip mode to skip.
fn sparse_tf() -> TransferFunction {
    TransferFunction::new(vec![
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [0.45, 0.0, 0.0, 0.0, 0.0],
        [0.55, 0.9, 0.6, 0.2, 0.25],
        [1.0, 1.0, 1.0, 1.0, 0.9],
    ])
    .unwrap()
}

fn phantom(name: &str, n: u32) -> volcast::volume::Volume {
    volcast::volume::procedural::phantom(name, [n, n, n]).unwrap()
}

/// The test scenes: (name, scene). Every mode x filter; every skip mode single and multi,
/// with and without compaction; camera inside; orthographic; geometry in every skip mode.
fn test_scenes() -> Vec<(String, Scene)> {
    let mut out = Vec::new();
    let head = scene(phantom("shepp-logan", 32), look_from([1.1, 0.8, 1.3], 40.0), WIDTH);
    for mode in [Mode::Composite, Mode::Mip, Mode::Xray] {
        for filter in [Filter::Hardware, Filter::Exact] {
            out.push((format!("shepp-{}-{filter:?}", mode.name()), with(&head, |s| (s.mode, s.filter) = (mode, filter))));
        }
    }
    let mut ml = scene(phantom("marschner-lobb", 33), look_from([1.2, 0.6, 1.1], 40.0), WIDTH);
    ml.transfer = sparse_tf();
    ml.samples_per_pass = 4;
    for skip in SkipMode::ALL {
        for passes in [Passes::Single, Passes::Multi] {
            out.push((format!("ml-{}-{passes:?}", skip.name()), with(&ml, |s| (s.skip, s.passes) = (skip, passes))));
        }
    }
    for skip in [SkipMode::Ert, SkipMode::NnOctant] {
        out.push((
            format!("ml-{}-multi-naive", skip.name()),
            with(&ml, |s| (s.skip, s.passes, s.compaction) = (skip, Passes::Multi, Some(false))),
        ));
    }
    let sphere = scene(phantom("sphere", 24), look_from([0.9, 1.0, 1.2], 45.0), WIDTH);
    for mode in [Mode::Mip, Mode::Xray] {
        out.push((format!("sphere-{}-multi", mode.name()), with(&sphere, |s| (s.mode, s.passes) = (mode, Passes::Multi))));
    }
    let inside = Camera {
        eye: DVec3::new(0.05, -0.1, 0.02),
        target: DVec3::new(0.3, 0.4, -0.2),
        up: DVec3::Z,
        projection: Projection::Perspective { fov_deg: 90.0 },
    };
    for passes in [Passes::Single, Passes::Multi] {
        out.push((
            format!("inside-{passes:?}"),
            with(&ml, |s| (s.camera, s.passes, s.skip) = (inside, passes, SkipMode::NnOmni)),
        ));
    }
    out.push(("ortho".into(), with(&head, |s| s.camera = ortho_from([0.3, 1.5, 0.4], 0.6))));
    // Geometry: a transparent sphere and cuboid through Marschner-Lobb, a clip plane.
    let mut geo = with(&ml, |s| s.filter = Filter::Exact);
    let place = Transform { scale: DVec3::splat(0.35), translate: DVec3::new(0.05, 0.0, 0.05), ..Transform::IDENTITY };
    let ico = shapes::icosphere(3, [0.2, 0.6, 0.9, 0.3]).unwrap().transformed(&place).unwrap();
    let cube = shapes::cuboid(DVec3::new(-0.3, -0.25, -0.2), DVec3::new(0.1, 0.2, 0.25), [0.9, 0.4, 0.1, 0.25]).unwrap();
    geo.meshes = vec![ico, cube];
    geo.clips = vec![Clip::plane([1.0, 1.0, 0.0, -0.3], Keep::Inside).unwrap()];
    geo.layers = 6;
    for skip in SkipMode::ALL {
        for passes in [Passes::Single, Passes::Multi] {
            out.push((format!("geo-{}-{passes:?}", skip.name()), with(&geo, |s| (s.skip, s.passes) = (skip, passes))));
        }
    }
    // An opaque quad ends the rays behind a transparent one (hardware filter).
    let quad = |z: f64, c: [f64; 4]| {
        shapes::rectangle(DVec3::new(-0.7, -0.7, z), DVec3::new(1.4, 0.0, 0.0), DVec3::new(0.0, 1.4, 0.0), c).unwrap()
    };
    let quads = with(&head, |s| s.meshes = vec![quad(0.05, [0.1, 0.9, 0.3, 1.0]), quad(0.3, [0.9, 0.5, 0.1, 0.25])]);
    out.push(("quads-single".into(), quads.clone()));
    out.push(("quads-multi-block".into(), with(&quads, |s| (s.passes, s.skip) = (Passes::Multi, SkipMode::Block))));
    out
}

/// Every scene file of `scenes/` and `scenes/counts/` as written, and with `block` multi-pass.
fn file_scenes() -> Vec<(String, Scene)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut files: Vec<PathBuf> = ["", "counts"]
        .iter()
        .flat_map(|d| std::fs::read_dir(root.join(d)).unwrap().map(|e| e.unwrap().path()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    let mut out = Vec::new();
    for f in files {
        let name = f.strip_prefix(&root).unwrap().display().to_string().replace('/', "-");
        let mut sc = Scene::from_file(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        sc.width = WIDTH;
        sc.height = HEIGHT;
        out.push((format!("{name}-multi-block"), with(&sc, |s| (s.passes, s.skip) = (Passes::Multi, SkipMode::Block))));
        out.push((name, sc));
    }
    out
}

#[test]
fn every_scene_renders_its_recorded_image_and_counts_on_every_backend() {
    let record = std::env::var_os("VOLCAST_GOLDEN_RECORD").is_some();
    let mut cases = test_scenes();
    if shared_volumes().is_some() && shared_meshes().is_some() {
        cases.extend(file_scenes());
    }
    let old: Baseline = if record {
        Baseline::default()
    } else {
        let text = std::fs::read_to_string(baseline_path()).expect("tests/golden/baseline.json is missing");
        serde_json::from_str(&text).expect("tests/golden/baseline.json is not a baseline")
    };
    let mut new = Baseline { commit: old.commit.clone(), ..Default::default() };
    let mut failures = Vec::new();
    let mut compared = 0usize;
    let only = std::env::var("VOLCAST_GOLDEN_BACKENDS").ok().filter(|_| !record);
    for kind in [BackendKind::Cpu, BackendKind::Wgpu, BackendKind::Fragment, BackendKind::Opencl] {
        if only.as_ref().is_some_and(|o| !o.split(',').any(|n| n == kind.name())) {
            continue;
        }
        let mut b = backend(kind);
        let device = b.device_name();
        new.devices.insert(kind.name().into(), device.clone());
        let recorded_device = old.devices.get(kind.name());
        let comparable =
            record || kind == BackendKind::Cpu || recorded_device.map(|d| device_class(d)) == Some(device_class(&device));
        if !comparable {
            eprintln!(
                "refactor_golden: {} baseline was recorded on {:?}, this is {device:?}: not compared (re-record at a trusted commit)",
                kind.name(),
                recorded_device
            );
        }
        for (name, sc) in &cases {
            if kind == BackendKind::Fragment && sc.has_geometry() {
                continue;
            }
            let key = format!("{name}/{}", kind.name());
            let f = b.render(sc).unwrap_or_else(|e| panic!("{key}: {e}"));
            let e = entry_of(&f);
            if comparable && !record {
                match old.entries.get(&key) {
                    None => failures.push(format!("{key}: not in the baseline")),
                    Some(want) if *want != e => {
                        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/volcast-failures/golden");
                        let _ = std::fs::create_dir_all(&dir);
                        let _ = f.save_png(&dir.join(format!("{}.png", key.replace('/', "."))));
                        failures.push(format!("{key}: recorded {want:?}, now {e:?}"));
                    }
                    Some(_) => compared += 1,
                }
            }
            new.entries.insert(key, e);
        }
    }
    if record {
        let commit = std::process::Command::new("git")
            .args(["rev-parse", "--short", "HEAD"])
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
            .unwrap_or_default();
        new.commit = commit;
        std::fs::create_dir_all(baseline_path().parent().unwrap()).unwrap();
        std::fs::write(baseline_path(), serde_json::to_string_pretty(&new).unwrap() + "\n").unwrap();
        eprintln!("refactor_golden: recorded {} entries at {}", new.entries.len(), new.commit);
        return;
    }
    eprintln!("refactor_golden: {compared} frames bit-identical to the baseline of {}", old.commit);
    assert!(failures.is_empty(), "{} frames differ from the baseline:\n{}", failures.len(), failures.join("\n"));
    assert!(compared > 0, "nothing was compared");
}
