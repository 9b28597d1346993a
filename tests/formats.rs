//! The NIfTI, DICOM, MetaImage and TIFF readers (docs/FORMATS.md): every readable file of
//! ../shared/data/formats against its MANIFEST.json entry (shape, type, spacing) and against
//! voxel values read by the tool that wrote it; every unreadable one refused with a message
//! naming the file and the problem; the committed MetaImage and TIFF fixtures (written by
//! SimpleITK and tifffile, tests/fixtures/*/make.py); the scene keys `frame` and `series`; and
//! one tiny render of each readable volume on every GPU backend against the CPU reference.
//!
//! How the voxel constants were obtained: NIfTI with nibabel 5.5.0 (`np.asanyarray(img.dataobj)
//! [x, y, z(, t)]`, scaling applied); DICOM with pydicom 3.0.2 (`ds.pixel_array[row, col]` or
//! `[frame, row, col]`, raw stored values; the expected value here applies the file's Rescale
//! Slope/Intercept or Dose Grid Scaling, as pydicom's `apply_modality_lut` would). Fixtures:
//! the formula `value(x, y, z)` of their make.py.

use crate::common;
use common::tolerance::{GPU_CPU_EXACT_TOL, HARD_CASES_EXACT_TOL};
use common::*;
use std::path::{Path, PathBuf};
use volcast::backend::BackendKind;
use volcast::compare::compare;
use volcast::scene::Filter;
use volcast::volume::{self, LoadOptions, ScalarType, Volume};

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

/// MANIFEST.json's entry for `file` (relative to the formats directory).
fn manifest_entry(dir: &Path, file: &str) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("MANIFEST.json")).unwrap();
    let m: serde_json::Value = serde_json::from_str(&text).unwrap();
    let files = m["files"].as_array().unwrap();
    files.iter().find(|e| e["file"] == file).unwrap_or_else(|| panic!("{file} not in MANIFEST.json")).clone()
}

fn open(path: &Path, opts: &LoadOptions) -> Volume {
    volume::open(path, opts).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn open_err(path: &Path, opts: &LoadOptions) -> String {
    match volume::open(path, opts) {
        Ok(v) => panic!("{} opened ({:?}) but should have been refused", path.display(), v.dims),
        Err(e) => volcast::error::chain(&e),
    }
}

fn fact<'a>(v: &'a Volume, key: &str) -> &'a str {
    v.facts.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str()).unwrap_or_else(|| panic!("no fact {key:?} in {:?}", v.facts))
}

/// `v(x, y, z) == want` within f32 rounding of `want` (exact for integer types).
fn assert_voxels(v: &Volume, what: &str, voxels: &[([u32; 3], f64)]) {
    for &([x, y, z], want) in voxels {
        let got = v.at(x, y, z);
        assert!((got - want).abs() <= want.abs() * 1e-6, "{what} ({x}, {y}, {z}): {got}, expected {want}");
    }
}

fn assert_spacing(v: &Volume, what: &str, want: [f64; 3]) {
    for a in 0..3 {
        assert!((v.spacing[a] - want[a]).abs() <= 1e-6 * want[a], "{what}: spacing {:?}, expected {want:?}", v.spacing);
    }
}

// ------------------------------------------------------------------------------------ NIfTI

/// (file, frame, stored type from the MANIFEST's dtype, type after scl_slope/scl_inter, voxels).
type NiftiCase = (&'static str, Option<u64>, ScalarType, ScalarType, &'static [([u32; 3], f64)]);

const NIFTI: &[NiftiCase] = &[
    (
        "anatomical.nii",
        None,
        ScalarType::I16,
        ScalarType::I16,
        &[([0, 0, 0], 10712.0), ([16, 20, 12], 11881.0), ([32, 40, 24], 2971.0)],
    ),
    ("example4d.nii.gz", None, ScalarType::I16, ScalarType::I16, &[([64, 48, 12], 265.0), ([42, 24, 23], 679.0)]),
    ("example4d.nii.gz", Some(1), ScalarType::I16, ScalarType::I16, &[([64, 48, 12], 266.0), ([42, 24, 23], 661.0)]),
    (
        "example_nifti2.nii.gz",
        None,
        ScalarType::I16,
        ScalarType::I16,
        &[([0, 0, 0], 424.0), ([31, 19, 11], 484.0), ([10, 5, 11], 565.0)],
    ),
    ("example_nifti2.nii.gz", Some(1), ScalarType::I16, ScalarType::I16, &[([0, 0, 0], 439.0), ([31, 19, 11], 457.0)]),
    // scl_slope 0.0754..., scl_inter 3100.76: stored as f32.
    (
        "functional.nii",
        None,
        ScalarType::I16,
        ScalarType::F32,
        &[([0, 0, 0], 4004.137202501297), ([16, 20, 2], 3142.8388072252274)],
    ),
    ("functional.nii", Some(19), ScalarType::I16, ScalarType::F32, &[([0, 0, 0], 3971.1089502573013)]),
    ("reoriented_anat_moved.nii", None, ScalarType::F32, ScalarType::F32, &[([10, 13, 11], 8117.22021484375), ([0, 0, 0], 0.0)]),
    ("standard.nii.gz", None, ScalarType::U8, ScalarType::U8, &[([3, 4, 6], 255.0), ([2, 2, 3], 0.0)]),
];

fn dtype(name: &str) -> ScalarType {
    match name.trim_start_matches(['<', '>', '=', '|']) {
        "i2" | "int16" => ScalarType::I16,
        "f4" | "float32" => ScalarType::F32,
        "u1" | "uint8" => ScalarType::U8,
        other => panic!("MANIFEST dtype {other} not mapped"),
    }
}

#[test]
fn nifti_files_match_the_manifest_and_nibabel() {
    let Some(dir) = shared_formats() else { return };
    for &(file, frame, stored, ty, voxels) in NIFTI {
        let what = format!("{file} frame {frame:?}");
        let e = manifest_entry(&dir, &format!("nifti/{file}"));
        let v = open(&dir.join("nifti").join(file), &LoadOptions { frame, ..Default::default() });
        let shape: Vec<u64> = e["shape"].as_array().unwrap().iter().map(|d| d.as_u64().unwrap()).collect();
        assert_eq!(v.dims.map(u64::from), [shape[0], shape[1], shape[2]], "{what}");
        let zooms: Vec<f64> = e["zooms"].as_array().unwrap().iter().map(|z| z.as_f64().unwrap()).collect();
        assert_spacing(&v, &what, [zooms[0], zooms[1], zooms[2]]);
        assert_eq!(dtype(e["dtype"].as_str().unwrap()), stored, "{what}: the table's stored type");
        assert_eq!(v.data.scalar_type(), ty, "{what}");
        assert_voxels(&v, &what, voxels);
        let frames = shape.get(3).copied().unwrap_or(1);
        assert!(fact(&v, "frames").starts_with(&format!("{frames} ")), "{what}: {:?}", v.facts);
    }
}

#[test]
fn nifti_facts_report_version_orientation_and_rescale() {
    let Some(dir) = shared_formats() else { return };
    let nii = |f: &str| open(&dir.join("nifti").join(f), &LoadOptions::default());
    let v = nii("example_nifti2.nii.gz");
    assert_eq!(fact(&v, "format"), "NIfTI-2 (gzip)");
    // Axis codes as nibabel's aff2axcodes gives them (of get_qform() / get_sform()): LAS for
    // anatomical and example_nifti2, RAS for reoriented_anat_moved and standard's sform.
    assert!(fact(&v, "sform").ends_with("axes LAS"), "{:?}", v.facts);
    assert!(fact(&v, "qform").ends_with("axes LAS"), "{:?}", v.facts);
    let v = nii("anatomical.nii");
    assert_eq!(fact(&v, "format"), "NIfTI-1");
    assert!(fact(&v, "qform").contains("code 2") && fact(&v, "qform").ends_with("axes LAS"), "{:?}", v.facts);
    let v = nii("reoriented_anat_moved.nii");
    assert!(fact(&v, "sform").ends_with("axes RAS"), "{:?}", v.facts);
    let v = nii("standard.nii.gz");
    assert!(fact(&v, "qform").starts_with("code 0") && fact(&v, "sform").ends_with("axes RAS"), "{:?}", v.facts);
    let v = nii("functional.nii");
    assert!(
        fact(&v, "rescale").contains("v * 0.0754069685935974") && fact(&v, "rescale").contains("stored as f32"),
        "{:?}",
        v.facts
    );
    assert_eq!(fact(&nii("anatomical.nii"), "rescale"), "none");
}

#[test]
fn nifti_frame_out_of_range_lists_the_frame_count() {
    let Some(dir) = shared_formats() else { return };
    let p = dir.join("nifti/example4d.nii.gz");
    let e = open_err(&p, &LoadOptions { frame: Some(2), ..Default::default() });
    assert!(e.contains("example4d.nii.gz") && e.contains("frame = 2 is out of range") && e.contains("2 frame(s)"), "{e}");
    let e = open_err(&dir.join("nifti/anatomical.nii"), &LoadOptions { frame: Some(1), ..Default::default() });
    assert!(e.contains("anatomical.nii") && e.contains("1 frame(s)"), "{e}");
}

#[test]
fn nifti_truncated_and_foreign_files_are_refused() {
    let Some(dir) = shared_formats() else { return };
    let t = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(dir.join("nifti/anatomical.nii")).unwrap();
    let cut = t.path().join("cut.nii");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let e = open_err(&cut, &LoadOptions::default());
    assert!(e.contains("cut.nii") && e.contains("truncated"), "{e}");
    let hdr = t.path().join("header_only.nii");
    std::fs::write(&hdr, &bytes[..200]).unwrap();
    let e = open_err(&hdr, &LoadOptions::default());
    assert!(e.contains("header_only.nii") && e.contains("inside the 348-byte NIfTI header"), "{e}");
    let junk = t.path().join("junk.nii");
    std::fs::write(&junk, [7u8; 600]).unwrap();
    let e = open_err(&junk, &LoadOptions::default());
    assert!(e.contains("junk.nii") && e.contains("not a NIfTI file"), "{e}");
    // A gzip stream cut short.
    let gz = std::fs::read(dir.join("nifti/example4d.nii.gz")).unwrap();
    let cutgz = t.path().join("cut.nii.gz");
    std::fs::write(&cutgz, &gz[..gz.len() / 3]).unwrap();
    let e = open_err(&cutgz, &LoadOptions::default());
    assert!(e.contains("cut.nii.gz") && (e.contains("gzip stream is truncated") || e.contains("truncated")), "{e}");
}

// ------------------------------------------------------------------------------------ DICOM

/// (file, dims, type, spacing, voxels: pydicom's raw value, rescaled).
type DicomCase = (&'static str, [u32; 3], ScalarType, [f64; 3], &'static [([u32; 3], f64)]);

// pydicom `pixel_array[row, col]` is volcast (x = col, y = row); [frame, row, col] is (col,
// row, frame). MR_small has no rescale; CT_small and the series Rescale Intercept -1024; the
// RT doses Dose Grid Scaling 1e-6 (u32 -> f64).
const MR: &[([u32; 3], f64)] = &[([0, 0, 0], 905.0), ([20, 32, 0], 213.0), ([63, 63, 0], 862.0)];
const DOSE: &[([u32; 3], f64)] = &[([0, 0, 0], 1.249), ([3, 5, 7], 0.978), ([9, 9, 14], 0.799)];
const DICOM: &[DicomCase] = &[
    (
        "CT_small.dcm",
        [128, 128, 1],
        ScalarType::F32,
        [0.661468, 0.661468, 5.0],
        &[([0, 0, 0], 175.0 - 1024.0), ([20, 32, 0], 199.0 - 1024.0), ([63, 63, 0], 1843.0 - 1024.0)],
    ),
    ("MR_small.dcm", [64, 64, 1], ScalarType::I16, [0.3125, 0.3125, 0.8], MR),
    ("MR_small_RLE.dcm", [64, 64, 1], ScalarType::I16, [0.3125, 0.3125, 0.8], MR),
    ("MR_small_bigendian.dcm", [64, 64, 1], ScalarType::I16, [0.3125, 0.3125, 0.8], MR),
    ("MR_small_implicit.dcm", [64, 64, 1], ScalarType::I16, [0.3125, 0.3125, 0.8], MR),
    ("rtdose.dcm", [10, 10, 15], ScalarType::F64, [10.0, 10.0, 5.0], DOSE),
    ("rtdose_expb.dcm", [10, 10, 15], ScalarType::F64, [10.0, 10.0, 5.0], DOSE),
    ("rtdose_rle.dcm", [10, 10, 15], ScalarType::F64, [10.0, 10.0, 5.0], DOSE),
];

#[test]
fn dicom_files_match_the_manifest_and_pydicom() {
    let Some(dir) = shared_formats() else { return };
    for &(file, dims, ty, spacing, voxels) in DICOM {
        let e = manifest_entry(&dir, &format!("dicom/{file}"));
        let frames: u32 = e["frames"].as_str().unwrap().parse().unwrap();
        assert_eq!(
            [e["columns"].as_u64().unwrap() as u32, e["rows"].as_u64().unwrap() as u32, frames],
            dims,
            "{file}: table vs MANIFEST"
        );
        let v = open(&dir.join("dicom").join(file), &LoadOptions::default());
        assert_eq!(v.dims, dims, "{file}");
        assert_eq!(v.data.scalar_type(), ty, "{file}");
        assert_spacing(&v, file, spacing);
        assert_voxels(&v, file, voxels);
        let ts = e["transfer_syntax"].as_str().unwrap();
        assert!(fact(&v, "format").contains(ts), "{file}: {:?} should name {ts}", v.facts);
    }
}

#[test]
fn dicom_series_is_sorted_by_position_not_by_name() {
    let Some(dir) = shared_formats() else { return };
    let p = dir.join("dicom/series_CT5N");
    let v = open(&p, &LoadOptions::default());
    assert_eq!(v.dims, [16, 16, 5]);
    assert_eq!(v.data.scalar_type(), ScalarType::F32, "Rescale Intercept -1024");
    assert_spacing(&v, "series_CT5N", [0.488281, 0.488281, 2.5]);
    // By position (z = -1.2375 .. 8.7625) the files are 3353, 3023, 2693, 2392, 2062: the
    // reverse of their names. pydicom pixel_array[row 8, col 4] and [0, 0] of each, - 1024.
    let raw = [(0u32, 991.0, 894.0), (1, 1034.0, 1004.0), (2, 975.0, 1041.0), (3, 998.0, 1103.0), (4, 974.0, 1046.0)];
    for (k, a, b) in raw {
        assert_voxels(&v, "series_CT5N", &[([0, 0, k], a - 1024.0), ([4, 8, k], b - 1024.0)]);
    }
    assert_eq!(fact(&v, "series UID"), "1.3.6.1.4.1.5962.1.1.0.0.0.1194734704.16302.0.6");
    assert!(fact(&v, "slices").starts_with("5 files, sorted by Image Position (Patient)"), "{:?}", v.facts);
}

#[test]
fn unreadable_dicom_files_are_refused_by_name() {
    let Some(dir) = shared_formats() else { return };
    let d = dir.join("dicom");
    let cases = [
        ("MR_truncated.dcm", "truncated"),
        ("MR_small_jpeg_ls_lossless.dcm", "JPEG-LS Lossless"),
        // Positions -99.48, 103.02, 104.27, 105.52: one gap of 202.5 mm among 1.25 mm gaps.
        ("series_CT2", "unevenly spaced: the gap between slices 0 and 1 (at -99.48"),
        // Seven slices, each at its own orientation (a radial localizer).
        ("series_MR700", "not parallel"),
    ];
    for (file, problem) in cases {
        let e = open_err(&d.join(file), &LoadOptions::default());
        assert!(e.contains(file) && e.contains(problem), "{file}: {e}");
    }
}

#[test]
fn a_directory_of_several_series_needs_the_series_key() {
    let Some(dir) = shared_formats() else { return };
    let t = tempfile::tempdir().unwrap();
    for f in std::fs::read_dir(dir.join("dicom/series_CT5N")).unwrap() {
        let f = f.unwrap().path();
        std::fs::copy(&f, t.path().join(f.file_name().unwrap())).unwrap();
    }
    std::fs::copy(dir.join("dicom/CT_small.dcm"), t.path().join("ct_small")).unwrap();
    let ct5n = "1.3.6.1.4.1.5962.1.1.0.0.0.1194734704.16302.0.6";
    let small = "1.3.6.1.4.1.5962.1.3.1.1.20040119072730.12322";
    let e = open_err(t.path(), &LoadOptions::default());
    assert!(e.contains("2 series") && e.contains("series = \"UID\"") && e.contains(ct5n) && e.contains(small), "{e}");
    let v = open(t.path(), &LoadOptions { series: Some(ct5n.into()), ..Default::default() });
    assert_eq!(v.dims, [16, 16, 5]);
    let v = open(t.path(), &LoadOptions { series: Some(small.into()), ..Default::default() });
    assert_eq!(v.dims, [128, 128, 1]);
    let e = open_err(t.path(), &LoadOptions { series: Some("1.2.3".into()), ..Default::default() });
    assert!(e.contains("\"1.2.3\" is not in the directory") && e.contains(ct5n), "{e}");
    let list = volume::dicom::list_series(t.path()).unwrap();
    assert_eq!(list.iter().map(|s| (s.uid.as_str(), s.files)).collect::<Vec<_>>(), [(ct5n, 5), (small, 1)]);
}

/// Every shared DICOM and NIfTI file cut at 24 points and with 16 bytes overwritten at 6: each
/// opens or is refused with a message naming it, and none panics (the DICOM crates are not
/// trusted to check lengths; volcast checks them before indexing; dicom/lengths.rs refuses a
/// declared length past the file's end, which dicom-object would allocate: 3.8 GB once here).
#[test]
fn damaged_copies_of_every_shared_file_never_panic() {
    let Some(dir) = shared_formats() else { return };
    let t = tempfile::tempdir().unwrap();
    let mut files: Vec<PathBuf> = Vec::new();
    for sub in ["dicom", "nifti"] {
        for e in std::fs::read_dir(dir.join(sub)).unwrap() {
            let p = e.unwrap().path();
            if p.is_file() && !p.to_string_lossy().ends_with(".txt") {
                files.push(p);
            }
        }
    }
    assert!(files.len() >= 16, "{files:?}");
    for f in files {
        let bytes = std::fs::read(&f).unwrap();
        // Keep the name's extension: it picks the loader (gzip is found by content).
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        let copy = t.path().join(format!("damaged_{name}"));
        for k in 1..=24 {
            let cut = bytes.len() * k / 25;
            let mut variants = vec![bytes[..cut].to_vec()];
            if k % 4 == 0 {
                let mut flipped = bytes.clone();
                for b in flipped.iter_mut().skip(cut).take(16) {
                    *b ^= 0xA5;
                }
                variants.push(flipped);
            }
            for v in variants {
                std::fs::write(&copy, &v).unwrap();
                let r = std::panic::catch_unwind(|| volume::open(&copy, &LoadOptions::default()));
                match r {
                    Err(_) => panic!("{name} damaged at byte {cut}: the loader panicked"),
                    Ok(Err(e)) => assert!(e.to_string().contains("damaged_"), "{name} at {cut}: {e}"),
                    Ok(Ok(_)) => {}
                }
            }
        }
    }
}

// --------------------------------------------------------------------- MetaImage and TIFF

/// make.py's voxel formula.
fn value(x: u32, y: u32, z: u32) -> f64 {
    ((x * 7 + y * 13 + z * 29) % 1000) as f64
}

fn check_formula(v: &Volume, what: &str, f: impl Fn(f64) -> f64) {
    let [nx, ny, nz] = v.dims;
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                let want = f(value(x, y, z));
                assert_eq!(v.at(x, y, z), want, "{what} ({x}, {y}, {z})");
            }
        }
    }
}

#[test]
fn metaimage_files_written_by_simpleitk_read_back() {
    let d = fixtures().join("metaimage");
    let v = open(&d.join("u16.mhd"), &LoadOptions::default());
    assert_eq!((v.dims, v.data.scalar_type()), ([6, 5, 4], ScalarType::U16));
    assert_spacing(&v, "u16.mhd", [0.5, 0.75, 1.25]);
    check_formula(&v, "u16.mhd", |x| x);
    let v = open(&d.join("f32_zlib.mha"), &LoadOptions::default());
    assert_eq!((v.dims, v.data.scalar_type()), ([7, 6, 5], ScalarType::F32));
    assert_spacing(&v, "f32_zlib.mha", [1.0, 2.0, 3.0]);
    assert_eq!(fact(&v, "format"), "MetaImage (zlib)");
    check_formula(&v, "f32_zlib.mha", |x| x * 0.25 - 3.0);
    let v = open(&d.join("i16_rotated.mha"), &LoadOptions::default());
    assert_eq!((v.dims, v.data.scalar_type()), ([4, 3, 2], ScalarType::I16));
    check_formula(&v, "i16_rotated.mha", |x| x - 500.0);
    assert!(fact(&v, "orientation").starts_with("PRI; not applied"), "{:?}", v.facts);
    assert_eq!(fact(&v, "transform"), "0 -1 0 1 0 0 0 0 1");
    let e = open_err(&d.join("truncated.mhd"), &LoadOptions::default());
    assert!(e.contains("truncated.raw") && e.contains("data ends after 120 of the 240 bytes"), "{e}");
}

#[test]
fn tiff_stacks_written_by_tifffile_read_back() {
    let d = fixtures().join("tiff");
    let spacing = Some([0.5, 0.5, 2.0]);
    for (file, ty) in [("u8.tif", ScalarType::U8), ("u16.tif", ScalarType::U16), ("f32.tif", ScalarType::F32)] {
        let v = open(&d.join(file), &LoadOptions { spacing, ..Default::default() });
        assert_eq!((v.dims, v.data.scalar_type()), ([5, 4, 3], ty), "{file}");
        assert_eq!(v.spacing, [0.5, 0.5, 2.0], "{file}");
        match ty {
            ScalarType::U8 => check_formula(&v, file, |x| x % 256.0),
            ScalarType::F32 => check_formula(&v, file, |x| x * 0.5 - 1.0),
            _ => check_formula(&v, file, |x| x),
        }
    }
    // s1, s2, s10: natural order, not the byte order (s1, s10, s2) that would swap z 1 and 2.
    let v = open(&d.join("slices"), &LoadOptions::default());
    assert_eq!((v.dims, v.spacing), ([5, 4, 3], [1.0; 3]));
    check_formula(&v, "slices", |x| x);
    assert!(fact(&v, "format").starts_with("TIFF stack (3 files, 3 pages"), "{:?}", v.facts);
    let e = open_err(&d.join("rgb.tif"), &LoadOptions::default());
    assert!(e.contains("rgb.tif") && e.contains("RGB(8)") && e.contains("grey-scale"), "{e}");
}

// --------------------------------------------------------------------------- scene keys

fn scene_in(dir: &Path, volume: &str) -> Result<volcast::Scene, String> {
    let p = dir.join("scene.toml");
    std::fs::write(&p, format!("[volume]\n{volume}\n")).unwrap();
    volcast::Scene::from_file(&p).map_err(|e| volcast::error::chain(&e))
}

#[test]
fn scene_keys_frame_and_series_are_refused_where_they_mean_nothing() {
    let t = tempfile::tempdir().unwrap();
    let fx = fixtures();
    let mha = fx.join("metaimage/u16.mhd");
    let e = scene_in(t.path(), &format!("path = {:?}\nframe = 1", mha)).unwrap_err();
    assert!(e.contains("frame is for 4-D NIfTI") && e.contains("u16.mhd"), "{e}");
    let e = scene_in(t.path(), &format!("path = {:?}\nseries = \"1.2\"", fx.join("tiff/u8.tif"))).unwrap_err();
    assert!(e.contains("series is for DICOM directories") && e.contains("u8.tif"), "{e}");
    let e = scene_in(t.path(), &format!("path = {:?}", fx.join("metaimage"))).unwrap_err();
    assert!(e.contains("metaimage") && e.contains("holds neither"), "{e}");
    let e = scene_in(t.path(), "phantom = \"sphere\"\nframe = 0").unwrap_err();
    assert!(e.contains("frame/series are for NIfTI and DICOM"), "{e}");
    // A TIFF takes its spacing from the scene.
    let sc = scene_in(t.path(), &format!("path = {:?}\nspacing = [0.5, 0.5, 3.0]", fx.join("tiff/u16.tif"))).unwrap();
    assert_eq!(sc.volume.spacing, [0.5, 0.5, 3.0]);
}

#[test]
fn scene_frame_and_series_pick_them() {
    let Some(dir) = shared_formats() else { return };
    let t = tempfile::tempdir().unwrap();
    let sc = scene_in(t.path(), &format!("path = {:?}\nframe = 1", dir.join("nifti/example4d.nii.gz"))).unwrap();
    assert_eq!(sc.volume.at(64, 48, 12), 266.0);
    let e = scene_in(t.path(), &format!("path = {:?}\nframe = 5", dir.join("nifti/example4d.nii.gz"))).unwrap_err();
    assert!(e.contains("example4d.nii.gz") && e.contains("2 frame(s)"), "{e}");
    let e = scene_in(t.path(), &format!("path = {:?}\nseries = \"1.2\"", dir.join("dicom/series_CT5N"))).unwrap_err();
    assert!(e.contains("series_CT5N") && e.contains("\"1.2\" is not in the directory"), "{e}");
}

// ------------------------------------------------------------------------- the binary

fn volcast(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_volcast")).args(args).output().expect("run volcast")
}

fn out(o: &std::process::Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn info_prints_each_formats_facts() {
    let fx = fixtures();
    let s = out(&volcast(&["info", fx.join("metaimage/f32_zlib.mha").to_str().unwrap()]));
    assert!(s.contains("7 x 6 x 5") && s.contains("f32") && s.contains("1 x 2 x 3") && s.contains("MetaImage (zlib)"), "{s}");
    let o = volcast(&["info", fx.join("tiff/u16.tif").to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("TIFF has no voxel spacing"), "the missing-spacing warning");
    assert!(out(&o).contains("TIFF stack (1 file, 3 pages, grey 16-bit)"));
    let help = out(&volcast(&["info", "--help"]));
    for f in ["NIfTI", "DICOM", "MetaImage", "TIFF", "--frame", "--series"] {
        assert!(help.contains(f), "info --help must mention {f}: {help}");
    }
    let Some(dir) = shared_formats() else { return };
    let s = out(&volcast(&["info", dir.join("nifti/functional.nii").to_str().unwrap(), "--frame", "3"]));
    for want in ["17 x 21 x 3", "4 x 4 x 8", "NIfTI-1", "20 (showing frame 3", "scl_slope", "qform:", "sform:", "not applied"] {
        assert!(s.contains(want), "{want}: {s}");
    }
    let s = out(&volcast(&["info", dir.join("dicom/rtdose_rle.dcm").to_str().unwrap()]));
    for want in ["10 x 10 x 15", "RLE Lossless", "RTDOSE", "Dose Grid Scaling", "Grid Frame Offset Vector", "series UID:"] {
        assert!(s.contains(want), "{want}: {s}");
    }
}

#[test]
fn info_lists_the_series_of_a_dicom_directory() {
    let Some(dir) = shared_formats() else { return };
    let t = tempfile::tempdir().unwrap();
    // Three neighbours (8.76, 6.26, 3.76 mm) of the five: a regular series.
    for f in ["2062", "2392", "2693"] {
        std::fs::copy(dir.join("dicom/series_CT5N").join(f), t.path().join(f)).unwrap();
    }
    std::fs::copy(dir.join("dicom/MR_small.dcm"), t.path().join("mr.dcm")).unwrap();
    let ct = "1.3.6.1.4.1.5962.1.1.0.0.0.1194734704.16302.0.6";
    let s = out(&volcast(&["info", t.path().to_str().unwrap()]));
    assert!(s.contains(&format!("{ct} (3 files, CT")) && s.contains("1 files, MR") && s.contains("--series UID"), "{s}");
    let s = out(&volcast(&["info", t.path().to_str().unwrap(), "--series", ct]));
    assert!(
        s.contains("16 x 16 x 3")
            && s.contains("DICOM series")
            && s.lines().any(|l| l.starts_with("series UID:") && l.ends_with(ct)),
        "{s}"
    );
}

#[test]
fn a_scene_of_each_format_renders_from_the_command_line() {
    let t = tempfile::tempdir().unwrap();
    let mut paths = vec![fixtures().join("metaimage/u16.mhd"), fixtures().join("tiff/slices")];
    if let Some(dir) = shared_formats() {
        paths.extend([dir.join("nifti/example_nifti2.nii.gz"), dir.join("dicom/series_CT5N"), dir.join("dicom/rtdose_expb.dcm")]);
    }
    for (i, p) in paths.iter().enumerate() {
        let scene = t.path().join(format!("s{i}.toml"));
        std::fs::write(&scene, format!("[volume]\npath = {p:?}\nspacing = [1.0, 1.0, 2.0]\n[image]\nsize = [16, 16]\n")).unwrap();
        let png = t.path().join(format!("s{i}.png"));
        let o = volcast(&["render", scene.to_str().unwrap(), "-o", png.to_str().unwrap(), "--backend", "cpu"]);
        assert!(o.status.success() && png.exists(), "{}: {}", p.display(), String::from_utf8_lossy(&o.stderr));
    }
}

// ---------------------------------------------------------------------- render smoke test

/// Every readable volume of these tests (the shared ones when present).
fn readable_volumes() -> Vec<(String, Volume)> {
    let mut out = Vec::new();
    let fx = fixtures();
    let spacing = LoadOptions { spacing: Some([1.0, 1.0, 1.5]), ..Default::default() };
    for p in [
        "metaimage/u16.mhd",
        "metaimage/f32_zlib.mha",
        "metaimage/i16_rotated.mha",
        "tiff/u8.tif",
        "tiff/u16.tif",
        "tiff/f32.tif",
        "tiff/slices",
    ] {
        out.push((p.to_string(), open(&fx.join(p), &spacing)));
    }
    if let Some(dir) = shared_formats() {
        for &(file, frame, ..) in NIFTI {
            out.push((
                format!("{file}@{frame:?}"),
                open(&dir.join("nifti").join(file), &LoadOptions { frame, ..Default::default() }),
            ));
        }
        for &(file, ..) in DICOM {
            out.push((file.to_string(), open(&dir.join("dicom").join(file), &LoadOptions::default())));
        }
        out.push(("series_CT5N".into(), open(&dir.join("dicom/series_CT5N"), &LoadOptions::default())));
    }
    out
}

fn every_format_renders_like_the_cpu(kind: BackendKind) {
    let mut gpu = backend(kind);
    for (name, vol) in readable_volumes() {
        // A single slice is the 1-voxel-thin case of hard_cases.rs: its bound.
        let tol = if vol.dims.contains(&1) { HARD_CASES_EXACT_TOL } else { GPU_CPU_EXACT_TOL };
        // The data range as window: u8/u16's natural 0..max would hide the fixtures' small values.
        let window = volcast::volume::Window { lo: vol.range[0], hi: vol.range[1] };
        let mut sc = scene(vol, look_from([1.3, -0.9, 1.5], 40.0), 32);
        sc.filter = Filter::Exact;
        sc.window = window;
        let reference = cpu(&sc);
        let got = gpu.render(&sc).unwrap_or_else(|e| panic!("{name} on {}: {e}", kind.name()));
        assert_finite(&got, &name);
        let c = compare(&got, &reference, tol, (kind.name(), "cpu"));
        if let Err(msg) = c.check(&format!("{}-{name}", kind.name())) {
            panic!("{msg}");
        }
        // Not a blank frame: the volume is visible.
        let lit = reference.rgb.iter().filter(|p| (p[0] - 0.1).abs() + (p[1] - 0.2).abs() + (p[2] - 0.3).abs() > 1e-3).count();
        assert!(lit > 0, "{name}: the CPU frame shows only the background");
    }
}

for_each_gpu_backend! {
    every_format_renders_like_the_cpu => every_format_renders_like_the_cpu;
}
