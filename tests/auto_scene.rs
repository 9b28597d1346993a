//! A volume file in, a picture out (docs/AUTO_SCENE.md): every readable fixture of
//! ../shared/data/formats renders visibly through its automatic scene on every backend; the
//! scene `--save-scene` writes (and `info --scene` prints) renders the same image bit for bit;
//! the window comes from DICOM Window Center/Width when present and from known percentiles
//! otherwise; the camera looks from anterior for oriented files and frames the whole box; the
//! presets render; and a file that is neither a scene nor a volume is refused naming both.

use crate::common;
use common::hostile::{bytes_of, nrrd_attached};
use common::tolerance::{AUTO_SCENE_COVERAGE_MIN, AUTO_SCENE_MEAN_MIN};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use volcast::backend::BackendKind;
use volcast::scene::auto::{self, Preset};
use volcast::scene::input::{self, InputOptions};
use volcast::scene::Scene;
use volcast::volume::{Endian, ScalarType, Window};
use volcast::Frame;

fn volcast(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_volcast")).args(args).output().expect("run volcast")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The fixtures of ../shared/data/formats that volcast reads (docs/FORMATS.md; the JPEG-LS and
/// truncated files, the unevenly spaced CT2 series and the non-parallel MR700 series are refused, tests/formats.rs).
const READABLE: &[&str] = &[
    "nifti/anatomical.nii",
    "nifti/example4d.nii.gz",
    "nifti/example_nifti2.nii.gz",
    "nifti/functional.nii",
    "nifti/reoriented_anat_moved.nii",
    "nifti/standard.nii.gz",
    "dicom/CT_small.dcm",
    "dicom/MR_small.dcm",
    "dicom/MR_small_RLE.dcm",
    "dicom/MR_small_bigendian.dcm",
    "dicom/MR_small_implicit.dcm",
    "dicom/rtdose.dcm",
    "dicom/rtdose_expb.dcm",
    "dicom/rtdose_rle.dcm",
    "dicom/series_CT5N",
];

fn load(path: &Path, preset: Option<Preset>, size: u32) -> Scene {
    let opts = InputOptions { preset, size: Some([size, size]) };
    input::load(path, &opts).unwrap_or_else(|e| panic!("{}: {e}", path.display())).scene
}

/// The fraction of pixels an 8-bit PNG shows apart from the background (some channel more than
/// one level away), and the mean over pixels of the largest channel.
fn visibility(f: &Frame, background: [f64; 3]) -> (f64, f64) {
    let n = f.rgb.len() as f64;
    let shown = f.rgb.iter().filter(|p| (0..3).any(|c| (p[c] as f64 - background[c]).abs() > 1.0 / 255.0)).count() as f64;
    let mean = f.rgb.iter().map(|p| p[0].max(p[1]).max(p[2]) as f64).sum::<f64>() / n;
    (shown / n, mean)
}

fn assert_visible(what: &str, f: &Frame, sc: &Scene) {
    let (coverage, mean) = visibility(f, sc.background);
    assert!(
        coverage >= AUTO_SCENE_COVERAGE_MIN && mean >= AUTO_SCENE_MEAN_MIN,
        "{what}: coverage {coverage:.4} (at least {AUTO_SCENE_COVERAGE_MIN}), mean {mean:.4} (at least {AUTO_SCENE_MEAN_MIN})"
    );
}

fn every_readable_fixture_renders_visibly_through_its_automatic_scene(kind: BackendKind) {
    let Some(dir) = common::shared_formats() else { return };
    let mut b = common::backend(kind);
    for file in READABLE {
        let sc = load(&dir.join(file), None, 48);
        let f = b.render(&sc).unwrap_or_else(|e| panic!("{file} on {}: {e}", kind.name()));
        assert_visible(&format!("{file} on {}", kind.name()), &f, &sc);
    }
}

/// A u16 volume of 12-bit values (0..4095, as CT series are stored): a ball of a radial ramp in
/// a background of 0, as an attached NRRD in `dir`.
fn twelve_bit_nrrd(dir: &Path) -> PathBuf {
    let values = radial(|r| if r < 0.4 { (4095.0 * (1.0 - r / 0.4)).round() } else { 0.0 });
    let n = RADIAL_N;
    let path = dir.join("ct12.nrrd");
    let fields = format!("type: ushort\ndimension: 3\nsizes: {n} {n} {n}\nendian: little\nencoding: raw");
    std::fs::write(&path, nrrd_attached(&fields, &bytes_of(ScalarType::U16, Endian::Little, &values))).unwrap();
    path
}

/// Edge of the radial test volumes.
const RADIAL_N: u32 = 24;

/// A `RADIAL_N`^3 volume whose voxel values are `f(r)`, r the voxel centre's distance from the
/// centre of the unit box, x fastest.
fn radial(f: impl Fn(f64) -> f64) -> Vec<f64> {
    let n = RADIAL_N;
    let mut values = Vec::new();
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let d = [i, j, k].map(|a| (a as f64 + 0.5) / n as f64 - 0.5);
                values.push(f((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()));
            }
        }
    }
    values
}

fn twelve_bit_volume_renders_visibly_with_the_default_scene(kind: BackendKind) {
    let d = tempfile::tempdir().unwrap();
    let sc = load(&twelve_bit_nrrd(d.path()), None, 48);
    // The type's range (0..65535) is never the default: the window ends within the data.
    assert!(sc.window.hi <= 4095.0 && sc.window.lo >= 0.0, "window {:?}", sc.window);
    let f = common::render(kind, &sc);
    assert_visible(&format!("12-bit u16 on {}", kind.name()), &f, &sc);
}

for_each_backend! {
    every_readable_format_fixture_renders_visibly_through_its_automatic_scene => every_readable_fixture_renders_visibly_through_its_automatic_scene;
    a_u16_volume_of_12_bit_values_renders_visibly_with_the_default_scene => twelve_bit_volume_renders_visibly_with_the_default_scene;
}

#[test]
fn the_saved_scene_renders_the_automatic_scenes_image_bit_for_bit() {
    let Some(dir) = common::shared_formats() else { return };
    let d = tempfile::tempdir().unwrap();
    let vol = dir.join("dicom/series_CT5N");
    for preset in [None, Some("mip"), Some("iso"), Some("mr-default"), Some("ct-soft-tissue")] {
        let tag = preset.unwrap_or("auto");
        let (a, b, saved) =
            (d.path().join(format!("{tag}-a.png")), d.path().join(format!("{tag}-b.png")), d.path().join(format!("{tag}.toml")));
        let mut args = vec!["render", vol.to_str().unwrap(), "-o", a.to_str().unwrap(), "--size", "40x32"];
        args.extend(["--save-scene", saved.to_str().unwrap()]);
        if let Some(p) = preset {
            args.extend(["--preset", p]);
        }
        let o = volcast(&args);
        assert!(o.status.success(), "render {tag}: {}", stderr(&o));
        let o = volcast(&["render", saved.to_str().unwrap(), "-o", b.to_str().unwrap()]);
        assert!(o.status.success(), "render of the saved {tag} scene: {}", stderr(&o));
        assert!(std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap(), "{tag}: the saved scene's PNG differs");
    }
    // `info --scene` prints the same file (its header names the command).
    let o = volcast(&["info", vol.to_str().unwrap(), "--scene", "--size", "40x32"]);
    assert!(o.status.success(), "info --scene: {}", stderr(&o));
    let printed = String::from_utf8(o.stdout).unwrap();
    let file = |t: &str| t.lines().filter(|l| !l.starts_with('#')).collect::<Vec<_>>().join("\n");
    let printed: volcast::scene::SceneFile = toml::from_str(&file(&printed)).unwrap();
    let here = std::env::current_dir().unwrap();
    let mine = printed.resolve(&here).unwrap();
    let saved = Scene::from_file(&d.path().join("auto.toml")).unwrap();
    let (fa, fb) = (common::cpu(&mine), common::cpu(&saved));
    assert!(fa.rgb == fb.rgb, "info --scene and --save-scene resolve to different images");
}

#[test]
fn dicom_window_center_and_width_set_the_window_when_present() {
    let Some(dir) = common::shared_formats() else { return };
    // MR_small: Window Center 600, Width 1600; DICOM's linear function puts the window at
    // [c - 0.5 - (w - 1) / 2, c - 0.5 + (w - 1) / 2].
    let sc = load(&dir.join("dicom/MR_small.dcm"), None, 16);
    assert_eq!((sc.window.lo, sc.window.hi), (-200.0, 1399.0));
    // CT_small has none: the percentile window of its data, never the type's range.
    let sc = load(&dir.join("dicom/CT_small.dcm"), None, 16);
    let want = auto::percentile_window(&sc.volume);
    assert_eq!((sc.window.lo, sc.window.hi), (want.lo, want.hi));
    assert!(sc.volume.display_window.is_none());
    assert!(sc.window.lo > sc.volume.range[0] || sc.window.hi < sc.volume.range[1], "{:?} is the data range", sc.window);
}

#[test]
fn the_percentile_window_of_a_known_histogram() {
    // 1000 voxels holding 0..999 once each: 5 lie below the 0.5th percentile and 5 above the
    // 99.5th. The rule keeps the percentile range to within one bin: lo is the lower edge of the
    // bin of value 5, hi the upper edge of the bin of value 994.
    let values: Vec<f32> = (0..1000).map(|v| v as f32).collect();
    let vol =
        volcast::volume::Volume::new(Path::new("ramp"), [10, 10, 10], [1.0; 3], volcast::volume::VoxelData::F32(values)).unwrap();
    let w = auto::percentile_window(&vol);
    let bin = 999.0 / auto::WINDOW_BINS as f64;
    assert!(w.lo <= 5.0 && w.lo > 5.0 - bin, "lo {} (bin {bin})", w.lo);
    assert!(w.hi >= 994.0 && w.hi < 994.0 + bin, "hi {} (bin {bin})", w.hi);
    // A constant volume: every voxel at s = 1.
    let flat =
        volcast::volume::Volume::new(Path::new("flat"), [2, 2, 2], [1.0; 3], volcast::volume::VoxelData::F32(vec![7.0; 8]))
            .unwrap();
    let w = auto::percentile_window(&flat);
    assert_eq!((w.lo, w.hi), (6.0, 7.0));
    assert_eq!(Window { lo: w.lo, hi: w.hi }.normalize(7.0), 1.0);
}

#[test]
fn the_camera_looks_from_anterior_for_oriented_files_and_from_xyz_otherwise() {
    let Some(formats) = common::shared_formats() else { return };
    let eye_dir = |sc: &Scene| (sc.camera.eye - sc.camera.target).normalize();
    // series_CT5N: Image Orientation (Patient) 1 0 0 / 0 1 0, so i = L, j = P, k = S; anterior
    // is -j, superior +k.
    let sc = load(&formats.join("dicom/series_CT5N"), None, 16);
    assert!((eye_dir(&sc) - glam::DVec3::new(0.0, -1.0, 0.0)).length() < 1e-12, "eye direction {}", eye_dir(&sc));
    assert!((sc.camera.up - glam::DVec3::Z).length() < 1e-12, "up {}", sc.camera.up);
    // CT_small: one axial slice of the same orientation, a slab: from inferior (-k), anterior
    // (-j) up.
    let sc = load(&formats.join("dicom/CT_small.dcm"), None, 16);
    assert!((eye_dir(&sc) - glam::DVec3::new(0.0, 0.0, -1.0)).length() < 1e-12, "eye direction {}", eye_dir(&sc));
    assert!((sc.camera.up - glam::DVec3::new(0.0, -1.0, 0.0)).length() < 1e-12, "up {}", sc.camera.up);
    // A NRRD with no orientation: from +x+y+z with +z up.
    let d = tempfile::tempdir().unwrap();
    let sc = load(&twelve_bit_nrrd(d.path()), None, 16);
    assert!((eye_dir(&sc) - glam::DVec3::ONE.normalize()).length() < 1e-12, "eye direction {}", eye_dir(&sc));
    assert_eq!(sc.camera.up, glam::DVec3::Z);
}

#[test]
fn the_automatic_camera_frames_the_whole_box() {
    let Some(formats) = common::shared_formats() else { return };
    for (file, w, h) in [
        ("nifti/standard.nii.gz", 64, 64),
        ("nifti/functional.nii", 96, 48),
        ("dicom/rtdose.dcm", 40, 90),
        ("dicom/CT_small.dcm", 64, 64),
    ] {
        let opts = InputOptions { preset: None, size: Some([w, h]) };
        let sc = input::load(&formats.join(file), &opts).unwrap().scene;
        let b = sc.camera.basis();
        let tan = (auto::CAMERA_FOV_DEG.to_radians() / 2.0).tan();
        let (lo, hi) = sc.volume.world_box();
        let mut widest: f64 = 0.0;
        for c in 0..8 {
            let p = glam::DVec3::from_array(std::array::from_fn(|a| if c >> a & 1 == 1 { hi[a] } else { lo[a] }));
            let v = p - sc.camera.eye;
            let depth = v.dot(b.f);
            let (x, y) = (v.dot(b.r) / depth / (tan * w as f64 / h as f64), v.dot(b.u) / depth / tan);
            assert!(depth > 0.0 && x.abs() <= 1.0 && y.abs() <= 1.0, "{file} {w}x{h}: corner {c} at ({x:.3}, {y:.3})");
            widest = widest.max(x.abs()).max(y.abs());
        }
        // Framed as near as the margin allows: the farthest corner reaches FRAME_FILL of a side.
        assert!(
            (widest - auto::FRAME_FILL).abs() < 1e-9,
            "{file} {w}x{h}: the box reaches {widest:.6} of the image, not {}",
            auto::FRAME_FILL
        );
    }
}

/// A CT-like i16 volume in Hounsfield units: air (-1000), a shell of soft tissue (40) around a
/// ball of bone (`bone`).
fn ct_nrrd(dir: &Path, bone: f64) -> PathBuf {
    let values = radial(|r| {
        if r < 0.3 {
            bone
        } else if r < 0.42 {
            40.0
        } else {
            -1000.0
        }
    });
    let n = RADIAL_N;
    let path = dir.join(format!("ct{bone}.nrrd"));
    let fields = format!("type: short\ndimension: 3\nsizes: {n} {n} {n}\nendian: little\nencoding: raw");
    std::fs::write(&path, nrrd_attached(&fields, &bytes_of(ScalarType::I16, Endian::Little, &values))).unwrap();
    path
}

#[test]
fn every_preset_renders_a_ct_volume_visibly() {
    let d = tempfile::tempdir().unwrap();
    let path = ct_nrrd(d.path(), 1200.0);
    for p in [Preset::CtBone, Preset::CtSoftTissue, Preset::MrDefault, Preset::Mip, Preset::Iso] {
        let sc = load(&path, Some(p), 40);
        assert_visible(p.name(), &common::cpu(&sc), &sc);
    }
    // The iso preset's surface lies between air and tissue: s of -1000 < v < s of 40.
    let sc = load(&path, Some(Preset::Iso), 16);
    let v = sc.iso[0].value;
    assert!(v > sc.window.normalize(-1000.0) && v < sc.window.normalize(40.0), "iso {v} under window {:?}", sc.window);
}

#[test]
fn a_ct_preset_on_values_that_are_not_hounsfield_units_names_the_range() {
    let d = tempfile::tempdir().unwrap();
    // Every value at most 100 "HU": ct-bone (from 150 HU) would show nothing.
    let path = ct_nrrd(d.path(), 100.0);
    let e = volcast::error::chain(&input::load(&path, &InputOptions { preset: Some(Preset::CtBone), size: None }).unwrap_err());
    assert!(e.contains("ct-bone") && e.contains("150") && e.contains("-1000 .. 100"), "{e}");
}

#[test]
fn a_file_that_is_neither_a_scene_nor_a_volume_is_refused_naming_both() {
    let d = tempfile::tempdir().unwrap();
    let binary = d.path().join("scan.bin");
    std::fs::write(&binary, [0x89u8, 0xff, 0x00, 0x12, 0xfe, 0x80, 0x00, 0x00]).unwrap();
    let text = d.path().join("notes.txt");
    std::fs::write(&text, "patient scanned on Tuesday\n").unwrap();
    for f in [&binary, &text] {
        let out = d.path().join("out.png");
        let o = volcast(&["render", f.to_str().unwrap(), "-o", out.to_str().unwrap()]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{e}");
        assert!(
            e.contains(f.to_str().unwrap())
                && e.contains("is not a TOML scene (")
                && e.contains("and not a volume volcast reads"),
            "{e}"
        );
        assert!(!out.exists(), "an output was left behind");
    }
    // A preset is for volumes: a scene file given one is refused.
    let scene = d.path().join("s.toml");
    std::fs::write(&scene, "[volume]\nphantom = \"sphere\"\nsize = 8\n").unwrap();
    let o = volcast(&["render", scene.to_str().unwrap(), "-o", d.path().join("x.png").to_str().unwrap(), "--preset", "mip"]);
    assert!(o.status.code() == Some(1) && stderr(&o).contains("--preset is for volume files"), "{}", stderr(&o));
}

#[test]
fn view_bench_crosscheck_and_study_take_a_volume() {
    let d = tempfile::tempdir().unwrap();
    let vol = twelve_bit_nrrd(d.path());
    let v = vol.to_str().unwrap();
    // The viewer's screenshot of a volume is `render`'s image of it, and Ctrl+S saves that scene.
    let (shot, saved, script) = (d.path().join("shot.png"), d.path().join("saved.toml"), d.path().join("s.script"));
    std::fs::write(&script, format!("render\nscreenshot {}\nsave {}\n", shot.display(), saved.display())).unwrap();
    let o = volcast(&["view", v, "--size", "32x32", "--script", script.to_str().unwrap()]);
    assert!(o.status.success(), "view: {}", stderr(&o));
    let (a, b) = (d.path().join("a.png"), d.path().join("b.png"));
    for (input, out) in [(v, &a), (saved.to_str().unwrap(), &b)] {
        let o = volcast(&["render", input, "-o", out.to_str().unwrap(), "--size", "32x32"]);
        assert!(o.status.success(), "render {input}: {}", stderr(&o));
    }
    let shot_px = std::fs::read(&shot).unwrap();
    assert!(shot_px == std::fs::read(&a).unwrap() && shot_px == std::fs::read(&b).unwrap(), "the viewer's image differs");
    let o = volcast(&["crosscheck", v, "--backends", "cpu,wgpu", "--size", "24x24"]);
    assert!(o.status.success(), "crosscheck: {}", stderr(&o));
    let o = volcast(&["bench", v, "--frames", "1", "--warmup", "0", "--size", "24x24", "--skip", "ert"]);
    assert!(o.status.success(), "bench: {}", stderr(&o));
    let cache = d.path().join("cache");
    let o =
        volcast(&["study", v, "--axes", "filter", "--frames", "1", "--size", "16x16", "--cache-dir", cache.to_str().unwrap()]);
    assert!(o.status.success(), "study: {}", stderr(&o));
}
