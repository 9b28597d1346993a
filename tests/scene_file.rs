//! The TOML scene format: every section resolves, paths are relative to the scene file, and
//! every mistake is an error that names the file and the problem.

use crate::common;
use std::path::Path;
use volcast::scene::{Filter, Mode};
use volcast::volume::ScalarType;
use volcast::Scene;

fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn err(dir: &Path, text: &str) -> String {
    let p = write(dir, "bad.toml", text);
    let e = volcast::error::chain(&Scene::from_file(&p).expect_err("scene must be refused"));
    assert!(e.contains("bad.toml"), "error must name the file: {e}");
    e
}

#[test]
fn full_scene_resolves_every_section() {
    let d = tempfile::tempdir().unwrap();
    let p = write(
        d.path(),
        "s.toml",
        r#"
[volume]
phantom = "marschner-lobb"
size = [20, 21, 22]
spacing = [1.0, 1.0, 2.0]
window = [0.1, 0.9]
[transfer]
points = [[0.0, 0, 0, 0, 0], [1.0, 1, 0.5, 0.25, 0.8]]
[camera]
projection = "orthographic"
half_height = 0.7
eye = [0, 0, 3]
target = [0, 0, 0]
up = [0, 1, 0]
[image]
size = [40, 30]
background = [0.1, 0.2, 0.3]
[render]
mode = "mip"
step = 0.25
termination = 0.95
filter = "exact"
"#,
    );
    let s = Scene::from_file(&p).unwrap();
    assert_eq!(s.volume.dims, [20, 21, 22]);
    assert_eq!(s.volume.spacing, [1.0, 1.0, 2.0]);
    assert_eq!((s.window.lo, s.window.hi), (0.1, 0.9));
    assert_eq!((s.width, s.height), (40, 30));
    assert_eq!(s.mode, Mode::Mip);
    assert_eq!(s.filter, Filter::Exact);
    assert_eq!((s.step, s.termination), (0.25, 0.95));
    assert_eq!(s.transfer.eval(1.0), [1.0, 0.5, 0.25, 0.8]);
    assert!(matches!(s.camera.projection, volcast::camera::Projection::Orthographic { half_height } if half_height == 0.7));
}

/// `[render] compaction` unset is None, which the backends resolve by device: compacted on a
/// CPU device, every ray launched on a GPU (Scene::compaction_on; README "multi-pass"); a set
/// value holds on both.
#[test]
fn unset_compaction_follows_the_device_and_a_set_one_holds() {
    let d = tempfile::tempdir().unwrap();
    let base = "[volume]\nphantom = \"sphere\"\nsize = [8, 8, 8]\n[transfer]\npoints = [[0.0, 0, 0, 0, 0], [1.0, 1, 1, 1, 1]]\n";
    let unset = Scene::from_file(&write(d.path(), "a.toml", base)).unwrap();
    assert_eq!(unset.compaction, None);
    assert_eq!((unset.compaction_on(true), unset.compaction_on(false)), (true, false));
    let off = Scene::from_file(&write(d.path(), "b.toml", &format!("{base}[render]\ncompaction = false\n"))).unwrap();
    assert_eq!((off.compaction_on(true), off.compaction_on(false)), (false, false));
    let on = Scene::from_file(&write(d.path(), "c.toml", &format!("{base}[render]\ncompaction = true\n"))).unwrap();
    assert_eq!((on.compaction_on(true), on.compaction_on(false)), (true, true));
}

#[test]
fn raw_volume_path_is_relative_to_the_scene_file() {
    let d = tempfile::tempdir().unwrap();
    std::fs::create_dir(d.path().join("data")).unwrap();
    let voxels: Vec<u8> = (0..2 * 3 * 4u16).flat_map(|v| (v * 1000).to_be_bytes()).collect();
    std::fs::write(d.path().join("data/v.raw"), voxels).unwrap();
    let p = write(
        d.path(),
        "s.toml",
        "[volume]\npath = \"data/v.raw\"\ndims = [2, 3, 4]\ntype = \"u16\"\nendian = \"big\"\nspacing = [0.5, 0.5, 1.0]\n",
    );
    let s = Scene::from_file(&p).unwrap();
    assert_eq!(s.volume.data.scalar_type(), ScalarType::U16);
    assert_eq!(s.volume.at(1, 2, 3), 23000.0);
    assert_eq!(s.volume.spacing, [0.5, 0.5, 1.0]);
}

#[test]
fn nan_voxels_are_refused_unless_the_scene_replaces_them() {
    let d = tempfile::tempdir().unwrap();
    let vals = [1.0f32, f32::NAN, 3.0, 4.0];
    std::fs::write(d.path().join("f.raw"), vals.iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>()).unwrap();
    let e = err(d.path(), "[volume]\npath = \"f.raw\"\ndims = [2, 2, 1]\ntype = \"f32\"\n");
    assert!(e.contains("NaN") && e.contains("(1, 0, 0)"), "{e}");
    let p = write(d.path(), "ok.toml", "[volume]\npath = \"f.raw\"\ndims = [2, 2, 1]\ntype = \"f32\"\nnan = 0.0\n");
    let s = Scene::from_file(&p).unwrap();
    assert_eq!(s.volume.at(1, 0, 0), 0.0);
}

#[test]
fn mistakes_are_errors_naming_the_problem() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    let cases: &[(&str, &str)] = &[
        ("[volume]\nphantom = \"sphere\"\ncolour = 1\n", "colour"),
        ("[volume]\nphantom = \"sphere\"\n[render]\nmode = \"glow\"\n", "glow"),
        ("[volume]\nphantom = \"sphere\"\n[render]\nstep = 0\n", "step"),
        ("[volume]\nphantom = \"sphere\"\n[render]\ntermination = 1.5\n", "termination"),
        ("[volume]\nphantom = \"sphere\"\nwindow = [5, 1]\n", "window"),
        ("[volume]\nphantom = \"sphere\"\n[transfer]\npoints = [[0, 2, 0, 0, 0]]\n", "[0, 1]"),
        ("[volume]\nphantom = \"sphere\"\n[camera]\neye = [0, 0, 2]\nprojection = \"orthographic\"\n", "half_height"),
        ("[volume]\nphantom = \"sphere\"\n[camera]\neye = [0, 2, 0]\n", "parallel"),
        ("[volume]\nphantom = \"sphere\"\n[image]\nsize = [0, 10]\n", "zero"),
        ("[volume]\nphantom = \"teapot\"\n", "teapot"),
        ("[volume]\npath = \"missing.nhdr\"\n", "missing.nhdr"),
        ("[volume]\npath = \"x.raw\"\n", "dims"),
        ("[volume]\n", "path"),
        ("[volume]\nphantom = \"sphere\"\nspacing = [1, -1, 1]\n", "spacing"),
        ("not toml at all [", "scene file"),
    ];
    std::fs::write(p.join("x.raw"), [0u8; 8]).unwrap();
    for (text, needle) in cases {
        let e = err(p, text);
        assert!(e.contains(needle), "error for {text:?} should mention {needle:?}: {e}");
    }
}

#[test]
fn shared_engine_scene_loads() {
    let Some(dir) = common::shared_volumes() else { return };
    let d = tempfile::tempdir().unwrap();
    let text = format!("[volume]\npath = \"{}\"\n", dir.join("engine_256x256x128_uint8.nhdr").display());
    let s = Scene::from_file(&write(d.path(), "e.toml", &text)).unwrap();
    assert_eq!(s.volume.dims, [256, 256, 128]);
    assert_eq!((s.window.lo, s.window.hi), (0.0, 255.0));
}
