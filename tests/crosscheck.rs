//! `volcast crosscheck` on the scenes in scenes/ (engine, headsq int16, hydrogen orbital
//! float32, bucky MIP, Marschner-Lobb float32 X-ray): all three backends within tolerance; the
//! geometry scene (engine with meshes and a clip) on cpu, wgpu and opencl, layer depths of both
//! GPU peels included.

use crate::common;
use std::process::Command;

#[test]
fn crosscheck_passes_on_shared_volume_scenes() {
    if common::shared_volumes().is_none() {
        return;
    }
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let scenes = ["engine", "headsq", "hydrogen_orbital", "bucky", "marschner_lobb_xray"];
    let save = tempfile::tempdir().unwrap();
    let mut args = vec!["crosscheck".to_string(), "--size".into(), "64x64".into(), "--save".into()];
    args.push(save.path().display().to_string());
    args.extend(scenes.iter().map(|s| root.join("scenes").join(format!("{s}.toml")).display().to_string()));
    let o = Command::new(env!("CARGO_BIN_EXE_volcast")).args(&args).output().unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "crosscheck failed:\n{out}\n{}", String::from_utf8_lossy(&o.stderr));
    // Three pairs per scene, each judged ok.
    assert_eq!(out.matches(" ok\n").count(), 3 * scenes.len(), "{out}");
    for s in scenes {
        for b in ["cpu", "wgpu", "opencl"] {
            assert!(save.path().join(format!("{s}.{b}.png")).exists(), "{s}.{b}.png missing");
        }
        assert!(save.path().join(format!("{s}.opencl-wgpu.diff.png")).exists());
    }
}

#[test]
fn crosscheck_passes_on_the_geometry_scene_with_layer_depths() {
    if common::shared_volumes().is_none() || common::shared_meshes().is_none() {
        return;
    }
    let scene = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/geometry_engine.toml");
    let o = Command::new(env!("CARGO_BIN_EXE_volcast"))
        .args(["crosscheck", "--backends", "cpu,wgpu,opencl", "--size", "96x96"])
        .arg(&scene)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "crosscheck failed:\n{out}\n{}", String::from_utf8_lossy(&o.stderr));
    // The three image pairs and the two layer-depth rows (wgpu-cpu, opencl-cpu), each ok.
    assert!(out.contains("layers (world)") && out.contains("wgpu-cpu") && out.contains("opencl-cpu"), "{out}");
    assert_eq!(out.matches(" ok\n").count(), 5, "{out}");
}

#[test]
fn crosscheck_rejects_unknown_backend_names() {
    let o =
        Command::new(env!("CARGO_BIN_EXE_volcast")).args(["crosscheck", "x.toml", "--backends", "cpu,vulkan"]).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("vulkan"));
}
