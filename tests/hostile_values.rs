//! Hostile and extreme input (issue 13): a corpus generated here from rules, not stored files.
//!
//! Classes: non-finite voxels (inf, -inf, NaN, text that overflows the type) in f32 / f64 raw,
//! gzipped raw and NRRD (raw, gzip, ascii), with and without `nan =`; replacement values outside
//! the type's range; +-1e308 data and windows; phantom sizes too large; headers claiming huge
//! dims over short or endless data; gzip bombs; two-member gzip. Every input goes through
//! `Scene::from_file` on a temp scene file (or the `Volume` API) on its own thread, with a time
//! limit and the panic caught: it must end in an `Err` naming the file and the problem, or, for
//! valid input, in the right volume. Then renders: a +-1e308 f64 volume against its rescaled
//! copy, a +-1e308 window, and replaced inf voxels with an explicit window, on the CPU reference
//! and wgpu (compute and fragment; lavapipe here). Images are 16 x 16, volumes tiny.
//!
//! Over 700 lines: the corpus rules of every value class and the render checks they lead to,
//! in one binary (one more link of wgpu per test file on CI's two cores otherwise).

use crate::common;
use crate::common::hostile;

use common::tolerance::{GPU_CPU_EXACT_TOL, RESCALE_CPU_TOL, RESCALE_GPU_TOL};
use common::*;
use hostile::*;
use std::path::{Path, PathBuf};
use std::time::Duration;
use volcast::backend::{BackendKind, Frame};
use volcast::compare::{compare, Tolerance};
use volcast::scene::Filter;
use volcast::volume::{Endian, ScalarType, Volume, VoxelData, Window};
use volcast::Scene;

/// No load here may take longer: the slowest reads a 16 MiB gzip bomb up to the cap.
const LOAD_LIMIT: Duration = Duration::from_secs(60);

/// A load that reads past the expected size counts at most this much further (the loaders'
/// `OVERRUN_COUNT_CAP` is 1 MiB): more means the reader kept inflating or reading a bomb.
const OVERRUN_BOUND: u64 = 2 << 20;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Class {
    NonFinite,
    Replacement,
    Extreme,
    Phantom,
    HugeHeader,
    GzipBomb,
    TwoMember,
    Extent,
}

type Check = Box<dyn Fn(&Scene) -> Result<(), String> + Send>;

enum Expect {
    /// An `Err` whose message holds every one of these.
    Err(Vec<String>),
    /// As `Err`, and the number after "found at least" is at most expected + OVERRUN_BOUND.
    ErrStopsEarly(Vec<String>, u64),
    Ok(Check),
}

struct Case {
    class: Class,
    name: String,
    /// Files written next to the scene file.
    files: Vec<(String, Vec<u8>)>,
    /// The scene file's text.
    scene: String,
    expect: Expect,
}

fn err(parts: &[&str]) -> Expect {
    Expect::Err(parts.iter().map(|s| s.to_string()).collect())
}

fn f64s_equal(got: &Volume, want: &[f64]) -> Result<(), String> {
    if got.voxel_count() != want.len() {
        return Err(format!("{} voxels, want {}", got.voxel_count(), want.len()));
    }
    for (i, &w) in want.iter().enumerate() {
        let g = got.data.get(i);
        if g != w {
            return Err(format!("voxel {i} is {g}, want {w}"));
        }
    }
    Ok(())
}

// ------------------------------------------------------------------ the corpus

/// 2 x 2 x 2 voxels; the bad one is index 5, voxel (1, 0, 1).
const BAD_INDEX: usize = 5;
const BAD_AT: &str = "voxel (1, 0, 1)";

fn base_values() -> Vec<f64> {
    (0..8).map(|i| 0.125 * (i + 1) as f64).collect()
}

/// The ways one 2x2x2 volume reaches the loader: raw, gzipped raw, NRRD raw / gzip / ascii.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Container {
    Raw,
    RawGz,
    NrrdRaw,
    NrrdGzip,
    NrrdAscii,
}

const CONTAINERS: [Container; 5] =
    [Container::Raw, Container::RawGz, Container::NrrdRaw, Container::NrrdGzip, Container::NrrdAscii];

/// Files and the `[volume]` lines for `values` (ascii: `text` tokens, when given, instead).
fn volume_input(
    c: Container,
    ty: ScalarType,
    values: &[f64],
    text: Option<&[String]>,
    dims: [u32; 3],
) -> (Vec<(String, Vec<u8>)>, String, String) {
    let bytes = bytes_of(ty, Endian::Little, values);
    let tname = nrrd_type(ty);
    let sizes = format!("sizes: {} {} {}", dims[0], dims[1], dims[2]);
    let fields = |enc: &str| format!("type: {tname}\ndimension: 3\n{sizes}\nendian: little\nencoding: {enc}");
    let raw_lines =
        |file: &str| format!("path = \"{file}\"\ndims = [{}, {}, {}]\ntype = \"{}\"\n", dims[0], dims[1], dims[2], ty.name());
    match c {
        Container::Raw => (vec![("v.raw".into(), bytes)], raw_lines("v.raw"), "v.raw".into()),
        Container::RawGz => (vec![("v.raw.gz".into(), gz(&bytes))], raw_lines("v.raw.gz"), "v.raw.gz".into()),
        Container::NrrdRaw => {
            (vec![("v.nrrd".into(), nrrd_attached(&fields("raw"), &bytes))], "path = \"v.nrrd\"\n".into(), "v.nrrd".into())
        }
        Container::NrrdGzip => {
            (vec![("v.nrrd".into(), nrrd_attached(&fields("gzip"), &gz(&bytes)))], "path = \"v.nrrd\"\n".into(), "v.nrrd".into())
        }
        Container::NrrdAscii => {
            let tokens: Vec<String> = match text {
                Some(t) => t.to_vec(),
                None => values.iter().map(|v| format!("{v:?}")).collect(),
            };
            let body = tokens.join(" ") + "\n";
            (
                vec![("v.nrrd".into(), nrrd_attached(&fields("ascii"), body.as_bytes()))],
                "path = \"v.nrrd\"\n".into(),
                "v.nrrd".into(),
            )
        }
    }
}

fn non_finite_cases(out: &mut Vec<Case>) {
    // (type, container, stored value, ascii token, what the message calls it)
    let mut inputs: Vec<(ScalarType, Container, f64, String, &str)> = Vec::new();
    for ty in [ScalarType::F32, ScalarType::F64] {
        for c in CONTAINERS {
            for (v, tok, shown) in [(f64::INFINITY, "inf", "+inf"), (f64::NEG_INFINITY, "-inf", "-inf"), (f64::NAN, "nan", "NaN")]
            {
                inputs.push((ty, c, v, tok.to_string(), shown));
            }
        }
    }
    // Text that overflows the type reads as +-inf (as C's strtof does).
    for (ty, tok, v, shown) in [
        (ScalarType::F32, "1e39", f64::INFINITY, "+inf"),
        (ScalarType::F32, "-1e39", f64::NEG_INFINITY, "-inf"),
        (ScalarType::F64, "1e309", f64::INFINITY, "+inf"),
    ] {
        inputs.push((ty, Container::NrrdAscii, v, tok.to_string(), shown));
    }
    for (ty, c, v, tok, shown) in inputs {
        let mut values = base_values();
        values[BAD_INDEX] = v;
        let mut text: Vec<String> = base_values().iter().map(|v| format!("{v:?}")).collect();
        text[BAD_INDEX] = tok.clone();
        for nan in [None, Some(0.5)] {
            let (files, lines, file) = volume_input(c, ty, &values, Some(&text), [2, 2, 2]);
            let nan_line = nan.map_or(String::new(), |v: f64| format!("nan = {v:?}\n"));
            let name = format!("{}-{c:?}-{tok}-{}", ty.name(), if nan.is_some() { "replaced" } else { "refused" });
            let expect = match nan {
                None => err(&[&file, &format!("{BAD_AT} is {shown}"), "nan = <value>", "+-inf"]),
                Some(r) => {
                    let mut want = base_values();
                    want[BAD_INDEX] = r;
                    if ty == ScalarType::F32 {
                        want.iter_mut().for_each(|w| *w = *w as f32 as f64);
                    }
                    Expect::Ok(Box::new(move |s: &Scene| {
                        f64s_equal(&s.volume, &want)?;
                        if s.volume.range.iter().all(|r| r.is_finite()) {
                            Ok(())
                        } else {
                            Err(format!("range {:?}", s.volume.range))
                        }
                    }))
                }
            };
            out.push(Case { class: Class::NonFinite, name, files, scene: format!("[volume]\n{lines}{nan_line}"), expect });
        }
    }
}

fn replacement_cases(out: &mut Vec<Case>) {
    let mut values = base_values();
    values[BAD_INDEX] = f64::NAN;
    // (type, container, `nan =` as TOML, expected message part or None for a valid one)
    let cases: &[(ScalarType, Container, &str, Option<&str>)] = &[
        (ScalarType::F32, Container::Raw, "1e300", Some("outside the range of f32")),
        (ScalarType::F32, Container::NrrdRaw, "-1e39", Some("outside the range of f32")),
        (ScalarType::F32, Container::NrrdAscii, "3.5e38", Some("outside the range of f32")),
        (ScalarType::F32, Container::RawGz, "3.4e38", None),
        (ScalarType::F64, Container::Raw, "inf", Some("must be finite")),
        (ScalarType::F64, Container::NrrdGzip, "nan", Some("must be finite")),
        (ScalarType::F64, Container::Raw, "1e308", None),
        (ScalarType::U8, Container::Raw, "256", Some("outside the range of u8")),
        (ScalarType::I16, Container::NrrdRaw, "-40000", Some("outside the range of i16")),
        (ScalarType::U32, Container::Raw, "-1", Some("outside the range of u32")),
    ];
    for &(ty, c, nan, bad) in cases {
        let vals: Vec<f64> =
            if matches!(ty, ScalarType::F32 | ScalarType::F64) { values.clone() } else { (1..=8).map(|i| i as f64).collect() };
        let (files, lines, file) = volume_input(c, ty, &vals, None, [2, 2, 2]);
        let expect = match bad {
            Some(part) => err(&[&file, "nan replacement", part]),
            None => {
                let r: f64 = nan.parse().unwrap();
                let r = if ty == ScalarType::F32 { r as f32 as f64 } else { r };
                Expect::Ok(Box::new(move |s: &Scene| {
                    let got = s.volume.data.get(BAD_INDEX);
                    if got == r && s.volume.range[1] == r {
                        Ok(())
                    } else {
                        Err(format!("replaced voxel {got}, range {:?}, want {r}", s.volume.range))
                    }
                }))
            }
        };
        out.push(Case {
            class: Class::Replacement,
            name: format!("{}-{c:?}-nan={nan}", ty.name()),
            files,
            scene: format!("[volume]\n{lines}nan = {nan}\n"),
            expect,
        });
    }
}

/// `check` that `s` maps `points` (value, s) within 1e-9.
fn maps(points: Vec<(f64, f64)>) -> Check {
    Box::new(move |s: &Scene| {
        let (a, b) = s.window.affine();
        if !(a.is_finite() && b.is_finite()) {
            return Err(format!("window {:?} has affine ({a}, {b})", s.window));
        }
        for &(v, want) in &points {
            let got = s.window.normalize(v);
            if (got - want).abs() > 1e-9 {
                return Err(format!("window {:?} maps {v:e} to {got}, want {want}", s.window));
            }
        }
        Ok(())
    })
}

fn extreme_cases(out: &mut Vec<Case>) {
    let big: Vec<f64> = vec![-1e308, -5e307, 0.0, 2.5e307, 5e307, 7.5e307, 1e308, -1e308];
    for c in [Container::Raw, Container::NrrdRaw, Container::NrrdAscii, Container::NrrdGzip] {
        let (files, lines, _) = volume_input(c, ScalarType::F64, &big, None, [2, 2, 2]);
        out.push(Case {
            class: Class::Extreme,
            name: format!("f64-{c:?}-pm1e308-natural-window"),
            files,
            scene: format!("[volume]\n{lines}"),
            expect: Expect::Ok(maps(vec![(-1e308, 0.0), (0.0, 0.5), (5e307, 0.75), (1e308, 1.0)])),
        });
    }
    for (window, pts) in [
        ("[-1e308, 1e308]", vec![(-1e308, 0.0), (0.0, 0.5), (1e308, 1.0)]),
        ("[-1.7976931348623157e308, 1.7976931348623157e308]", vec![(f64::MIN, 0.0), (0.0, 0.5), (f64::MAX, 1.0)]),
        ("[-1e308, 0.0]", vec![(-1e308, 0.0), (-5e307, 0.5), (1e308, 1.0)]),
    ] {
        let (files, lines, _) = volume_input(Container::Raw, ScalarType::F64, &big, None, [2, 2, 2]);
        out.push(Case {
            class: Class::Extreme,
            name: format!("f64-window={window}"),
            files,
            scene: format!("[volume]\n{lines}window = {window}\n"),
            expect: Expect::Ok(maps(pts)),
        });
    }
    // A window of +-1e308 over ordinary data: every value sits at s = 1/2.
    for ty in [ScalarType::U8, ScalarType::F32, ScalarType::I32] {
        let vals: Vec<f64> = (0..8).map(|i| (i * 30) as f64).collect();
        let (files, lines, _) = volume_input(Container::Raw, ty, &vals, None, [2, 2, 2]);
        out.push(Case {
            class: Class::Extreme,
            name: format!("{}-window=pm1e308", ty.name()),
            files,
            scene: format!("[volume]\n{lines}window = [-1e308, 1e308]\n"),
            expect: Expect::Ok(maps(vec![(0.0, 0.5), (210.0, 0.5)])),
        });
    }
}

fn phantom_cases(out: &mut Vec<Case>) {
    for size in ["100000", "[4000000000, 4000000000, 4000000000]", "4294967295", "2048", "[1024, 1024, 1025]"] {
        out.push(Case {
            class: Class::Phantom,
            name: format!("phantom-size={size}"),
            files: vec![],
            scene: format!("[volume]\nphantom = \"sphere\"\nsize = {size}\n"),
            expect: err(&["scene.toml", "phantom", "too large", "1024^3"]),
        });
    }
    // One past u32 is a scene-file error, not a wrapped size.
    out.push(Case {
        class: Class::Phantom,
        name: "phantom-size=2^32".into(),
        files: vec![],
        scene: "[volume]\nphantom = \"sphere\"\nsize = 4294967296\n".into(),
        expect: err(&["scene.toml", "size"]),
    });
}

const U8_4: &str = "type: uchar\ndimension: 3\nsizes: 4 4 4\nencoding";

fn huge_header_cases(out: &mut Vec<Case>) {
    let limit = ["too large", "2^40"];
    out.push(Case {
        class: Class::HugeHeader,
        name: "nrrd-100000^3-short".into(),
        files: vec![(
            "v.nrrd".into(),
            nrrd_attached("type: uchar\ndimension: 3\nsizes: 100000 100000 100000\nencoding: raw", &[0; 8]),
        )],
        scene: "[volume]\npath = \"v.nrrd\"\n".into(),
        expect: err(&["v.nrrd", limit[0], limit[1], "1000000000000000 voxels"]),
    });
    out.push(Case {
        class: Class::HugeHeader,
        name: "nrrd-u32max^3-f64".into(),
        files: vec![(
            "v.nrrd".into(),
            nrrd_attached(
                "type: double\ndimension: 3\nsizes: 4294967295 4294967295 4294967295\nendian: little\nencoding: gzip",
                &gz(&[0; 8]),
            ),
        )],
        scene: "[volume]\npath = \"v.nrrd\"\n".into(),
        expect: err(&["v.nrrd", "too large", "over 2^64"]),
    });
    out.push(Case {
        class: Class::HugeHeader,
        name: "raw-dims-2^48".into(),
        files: vec![("v.raw".into(), vec![0; 8])],
        scene: "[volume]\npath = \"v.raw\"\ndims = [65536, 65536, 65536]\ntype = \"u8\"\n".into(),
        expect: err(&["v.raw", limit[0], limit[1], "281474976710656 voxels"]),
    });
    out.push(Case {
        class: Class::HugeHeader,
        name: "raw-dims-100000^3".into(),
        files: vec![("v.raw".into(), vec![0; 8])],
        scene: "[volume]\npath = \"v.raw\"\ndims = [100000, 100000, 100000]\ntype = \"f32\"\n".into(),
        expect: err(&["v.raw", limit[0], limit[1]]),
    });
    // Within the limit: read to the data's end, reported as a mismatch with both counts.
    out.push(Case {
        class: Class::HugeHeader,
        name: "nrrd-10000^3-gzip-short".into(),
        files: vec![(
            "v.nrrd".into(),
            nrrd_attached("type: uchar\ndimension: 3\nsizes: 10000 10000 10000\nencoding: gzip", &gz(&[0; 8])),
        )],
        scene: "[volume]\npath = \"v.nrrd\"\n".into(),
        expect: err(&["v.nrrd", "expected 1000000000000 bytes", "found 8 bytes (decompressed)"]),
    });
    out.push(Case {
        class: Class::HugeHeader,
        name: "raw-2048^3-short".into(),
        files: vec![("v.raw".into(), vec![0; 10])],
        scene: "[volume]\npath = \"v.raw\"\ndims = [2048, 2048, 2048]\ntype = \"u8\"\n".into(),
        expect: err(&["v.raw", "expected 8589934592 bytes", "found 10 bytes"]),
    });
    if !Path::new("/dev/zero").exists() {
        return;
    }
    // Endless sources: a detached header naming /dev/zero, and a raw scene reading it.
    let endless: &[(&str, String, Expect)] = &[
        (
            "nhdr-100000^3-endless",
            "type: uchar\ndimension: 3\nsizes: 100000 100000 100000\nencoding: raw".into(),
            err(&["v.nhdr", limit[0], limit[1]]),
        ),
        (
            "nhdr-4^3-endless",
            format!("{U8_4}: raw"),
            Expect::ErrStopsEarly(vec!["/dev/zero".into(), "expected 64 bytes".into(), "found at least".into()], 64),
        ),
        ("nhdr-line-skip-endless", format!("{U8_4}: raw\nline skip: 1"), err(&["/dev/zero", "line skip of 1"])),
        (
            "nhdr-byte-skip-2^40-endless",
            format!("{U8_4}: raw\nbyte skip: 1099511627776"),
            err(&["/dev/zero", "byte skip", "limit"]),
        ),
        ("nhdr-ascii-endless", format!("{U8_4}: ascii"), err(&["/dev/zero", "longer than"])),
        ("nhdr-gzip-endless", format!("{U8_4}: gzip"), err(&["/dev/zero", "gzip"])),
    ];
    for (name, fields, expect) in endless {
        let expect = match expect {
            Expect::Err(p) => Expect::Err(p.clone()),
            Expect::ErrStopsEarly(p, n) => Expect::ErrStopsEarly(p.clone(), *n),
            Expect::Ok(_) => unreachable!(),
        };
        out.push(Case {
            class: Class::HugeHeader,
            name: name.to_string(),
            files: vec![("v.nhdr".into(), nrrd_detached(fields, "/dev/zero"))],
            scene: "[volume]\npath = \"v.nhdr\"\n".into(),
            expect,
        });
    }
    out.push(Case {
        class: Class::HugeHeader,
        name: "raw-endless".into(),
        files: vec![],
        scene: "[volume]\npath = \"/dev/zero\"\ndims = [4, 4, 4]\ntype = \"u8\"\n".into(),
        expect: Expect::ErrStopsEarly(vec!["/dev/zero".into(), "expected 64 bytes".into()], 64),
    });
    out.push(Case {
        class: Class::HugeHeader,
        name: "raw-header-bytes-2^40-endless".into(),
        files: vec![],
        scene: "[volume]\npath = \"/dev/zero\"\ndims = [4, 4, 4]\ntype = \"u8\"\nheader_bytes = 1099511627776\n".into(),
        expect: err(&["/dev/zero", "to skip", "limit"]),
    });
}

fn gzip_bomb_cases(out: &mut Vec<Case>) {
    let bomb = gzip_bomb(16 << 20);
    let member_bomb = gzip_member_bomb(24);
    let stops = |file: &str| {
        Expect::ErrStopsEarly(
            vec![file.to_string(), "expected 64 bytes".into(), "found at least".into(), "(decompressed)".into()],
            64,
        )
    };
    out.push(Case {
        class: Class::GzipBomb,
        name: "nrrd-attached-bomb".into(),
        files: vec![("v.nrrd".into(), nrrd_attached(&format!("{U8_4}: gzip"), &bomb))],
        scene: "[volume]\npath = \"v.nrrd\"\n".into(),
        expect: stops("v.nrrd"),
    });
    out.push(Case {
        class: Class::GzipBomb,
        name: "nhdr-detached-bomb".into(),
        files: vec![("v.nhdr".into(), nrrd_detached(&format!("{U8_4}: gzip"), "v.raw.gz")), ("v.raw.gz".into(), bomb.clone())],
        scene: "[volume]\npath = \"v.nhdr\"\n".into(),
        expect: stops("v.raw.gz"),
    });
    out.push(Case {
        class: Class::GzipBomb,
        name: "raw-gz-bomb".into(),
        files: vec![("v.raw.gz".into(), bomb)],
        scene: "[volume]\npath = \"v.raw.gz\"\ndims = [4, 4, 4]\ntype = \"u8\"\n".into(),
        expect: stops("v.raw.gz"),
    });
    out.push(Case {
        class: Class::GzipBomb,
        name: "raw-gz-member-bomb".into(),
        files: vec![("v.raw.gz".into(), member_bomb)],
        scene: "[volume]\npath = \"v.raw.gz\"\ndims = [4, 4, 4]\ntype = \"u8\"\n".into(),
        expect: stops("v.raw.gz"),
    });
    // Too short: both counts named.
    out.push(Case {
        class: Class::GzipBomb,
        name: "raw-gz-short".into(),
        files: vec![("v.raw.gz".into(), gz(&[1; 60]))],
        scene: "[volume]\npath = \"v.raw.gz\"\ndims = [4, 4, 4]\ntype = \"u8\"\n".into(),
        expect: err(&["v.raw.gz", "expected 64 bytes", "found 60 bytes (decompressed)"]),
    });
    // Truncated inside the deflate stream: the error still gives both counts.
    let mut cut = gz(&(0..64u8).map(|i| i.wrapping_mul(97)).collect::<Vec<_>>());
    cut.truncate(cut.len() / 2);
    out.push(Case {
        class: Class::GzipBomb,
        name: "nrrd-gzip-truncated".into(),
        files: vec![("v.nrrd".into(), nrrd_attached(&format!("{U8_4}: gzip"), &cut))],
        scene: "[volume]\npath = \"v.nrrd\"\n".into(),
        expect: err(&["v.nrrd", "truncated or corrupt", "of the 64 expected bytes"]),
    });
    // A bomb behind a byte skip past the limit is refused before inflating anything.
    out.push(Case {
        class: Class::GzipBomb,
        name: "nrrd-gzip-byte-skip-over-limit".into(),
        files: vec![("v.nrrd".into(), nrrd_attached(&format!("{U8_4}: gzip\nbyte skip: 8589934592"), &gz(&[0; 64])))],
        scene: "[volume]\npath = \"v.nrrd\"\n".into(),
        expect: err(&["v.nrrd", "byte skip", "limit"]),
    });
}

fn two_member_cases(out: &mut Vec<Case>) {
    let cases: &[(&str, ScalarType, usize)] = &[
        ("raw-gz", ScalarType::F32, 13),
        ("raw-gz", ScalarType::U16, 1),
        ("nrrd-gzip", ScalarType::F64, 24),
        ("nhdr-gzip", ScalarType::I16, 0),
        ("nrrd-gzip-skip", ScalarType::U8, 3),
    ];
    for &(how, ty, at) in cases {
        let values: Vec<f64> = (0..8).map(|i| (i * 7 + 1) as f64).collect();
        let bytes = bytes_of(ty, Endian::Little, &values);
        let one = gz(&bytes);
        let fields = format!("type: {}\ndimension: 3\nsizes: 2 2 2\nendian: little\nencoding: gzip", nrrd_type(ty));
        let (files, scene) = match how {
            "raw-gz" => {
                let lines = format!("dims = [2, 2, 2]\ntype = \"{}\"\n", ty.name());
                (
                    vec![("v.raw.gz".into(), gz_two_members(&bytes, at)), ("one.raw.gz".into(), one)],
                    format!("[volume]\npath = \"v.raw.gz\"\n{lines}"),
                )
            }
            "nrrd-gzip" => (
                vec![
                    ("v.nrrd".into(), nrrd_attached(&fields, &gz_two_members(&bytes, at))),
                    ("one.nrrd".into(), nrrd_attached(&fields, &one)),
                ],
                "[volume]\npath = \"v.nrrd\"\n".into(),
            ),
            "nhdr-gzip" => (
                vec![
                    ("v.nhdr".into(), nrrd_detached(&fields, "v.raw.gz")),
                    ("v.raw.gz".into(), gz_two_members(&bytes, at)),
                    ("one.nhdr".into(), nrrd_detached(&fields, "one.raw.gz")),
                    ("one.raw.gz".into(), one),
                ],
                "[volume]\npath = \"v.nhdr\"\n".into(),
            ),
            _ => {
                // byte skip counts decompressed bytes across the member boundary.
                let mut skipped = vec![0xEE; 5];
                skipped.extend(&bytes);
                let f = format!("{fields}\nbyte skip: 5");
                (
                    vec![
                        ("v.nrrd".into(), nrrd_attached(&f, &gz_two_members(&skipped, at))),
                        ("one.nrrd".into(), nrrd_attached(&f, &gz(&skipped))),
                    ],
                    "[volume]\npath = \"v.nrrd\"\n".into(),
                )
            }
        };
        let (main, one_name) = match how {
            "raw-gz" => ("v.raw.gz", "one.raw.gz"),
            "nhdr-gzip" => ("v.nhdr", "one.nhdr"),
            _ => ("v.nrrd", "one.nrrd"),
        };
        let one_scene = scene.replace(main, one_name);
        let want = values.clone();
        out.push(Case {
            class: Class::TwoMember,
            name: format!("{how}-{}-split-{at}", ty.name()),
            files,
            scene,
            expect: Expect::Ok(Box::new(move |s: &Scene| {
                f64s_equal(&s.volume, &want)?;
                // The same voxels as the one-member file, loaded next to it.
                let dir = PathBuf::from(&s.volume.name).parent().unwrap().to_path_buf();
                let p = dir.join("one.toml");
                std::fs::write(&p, &one_scene).unwrap();
                let one = Scene::from_file(&p).map_err(|e| format!("one-member file: {e}"))?;
                if one.volume.data == s.volume.data {
                    Ok(())
                } else {
                    Err("differs from the one-member file".into())
                }
            })),
        });
    }
}

fn extent_cases(out: &mut Vec<Case>) {
    for (sp, shown) in [("1e308 1 1", "extent"), ("1e-320 1e-320 1e-320", "extent")] {
        out.push(Case {
            class: Class::Extent,
            name: format!("nrrd-spacings-{sp}"),
            files: vec![(
                "v.nrrd".into(),
                nrrd_attached(&format!("type: uchar\ndimension: 3\nsizes: 16 2 2\nspacings: {sp}\nencoding: raw"), &[7; 64]),
            )],
            scene: "[volume]\npath = \"v.nrrd\"\n".into(),
            expect: err(&["v.nrrd", "spacing", shown]),
        });
    }
}

fn corpus() -> Vec<Case> {
    let mut out = Vec::new();
    non_finite_cases(&mut out);
    replacement_cases(&mut out);
    extreme_cases(&mut out);
    phantom_cases(&mut out);
    huge_header_cases(&mut out);
    gzip_bomb_cases(&mut out);
    two_member_cases(&mut out);
    extent_cases(&mut out);
    out
}

/// Runs every case of `class`; all failures are listed together.
fn run_class(class: Class) {
    let cases: Vec<Case> = corpus().into_iter().filter(|c| c.class == class).collect();
    assert!(!cases.is_empty(), "no cases of {class:?}");
    let mut failures = Vec::new();
    for case in &cases {
        let dir = tempfile::tempdir().unwrap();
        for (name, bytes) in &case.files {
            std::fs::write(dir.path().join(name), bytes).unwrap();
        }
        let scene = dir.path().join("scene.toml");
        std::fs::write(&scene, &case.scene).unwrap();
        let outcome = guarded(LOAD_LIMIT, move || Scene::from_file(&scene).map_err(|e| volcast::error::chain(&e)));
        let verdict = match (outcome, &case.expect) {
            (Outcome::Panicked(p), _) => Err(format!("panicked: {p}")),
            (Outcome::Hung, _) => Err(format!("still running after {LOAD_LIMIT:?}")),
            (Outcome::Returned(Ok(_)), Expect::Err(_) | Expect::ErrStopsEarly(..)) => Err("loaded, want an error".into()),
            (Outcome::Returned(Err(m)), Expect::Ok(_)) => Err(format!("refused: {m}")),
            (Outcome::Returned(Ok(s)), Expect::Ok(check)) => check(&s),
            (Outcome::Returned(Err(m)), Expect::Err(parts)) => missing(&m, parts),
            (Outcome::Returned(Err(m)), Expect::ErrStopsEarly(parts, expected)) => {
                missing(&m, parts).and_then(|_| match number_after(&m, "found at least") {
                    Some(n) if n <= expected + OVERRUN_BOUND => Ok(()),
                    Some(n) => Err(format!("read {n} bytes past a {expected}-byte payload: {m}")),
                    None => Err(format!("no \"found at least\" count: {m}")),
                })
            }
        };
        if let Err(why) = verdict {
            failures.push(format!("{}: {why}", case.name));
        }
    }
    eprintln!("{class:?}: {} inputs, {} failed", cases.len(), failures.len());
    assert!(failures.is_empty(), "{} of {} {class:?} inputs failed:\n{}", failures.len(), cases.len(), failures.join("\n"));
}

fn missing(msg: &str, parts: &[String]) -> Result<(), String> {
    let absent: Vec<&String> = parts.iter().filter(|p| !msg.contains(p.as_str())).collect();
    if absent.is_empty() {
        Ok(())
    } else {
        Err(format!("message lacks {absent:?}: {msg}"))
    }
}

#[test]
fn corpus_has_at_least_60_inputs_over_every_class() {
    let c = corpus();
    assert!(c.len() >= 60, "{} inputs", c.len());
    for class in [
        Class::NonFinite,
        Class::Replacement,
        Class::Extreme,
        Class::Phantom,
        Class::HugeHeader,
        Class::GzipBomb,
        Class::TwoMember,
        Class::Extent,
    ] {
        assert!(c.iter().any(|x| x.class == class), "{class:?}");
    }
    let mut names: Vec<&str> = c.iter().map(|x| x.name.as_str()).collect();
    names.sort();
    names.dedup();
    assert_eq!(names.len(), c.len(), "case names must be unique");
}

#[test]
fn non_finite_voxels_are_refused_unless_replaced() {
    run_class(Class::NonFinite);
}

#[test]
fn replacements_outside_the_type_are_refused() {
    run_class(Class::Replacement);
}

#[test]
fn pm1e308_data_and_windows_map_without_overflow() {
    run_class(Class::Extreme);
}

#[test]
fn phantom_sizes_over_the_limit_are_refused_before_allocating() {
    run_class(Class::Phantom);
}

#[test]
fn huge_headers_are_refused_before_reading_and_endless_sources_stop() {
    run_class(Class::HugeHeader);
}

#[test]
fn gzip_bombs_stop_at_the_expected_size() {
    run_class(Class::GzipBomb);
}

#[test]
fn two_member_gzip_loads_like_one_member() {
    run_class(Class::TwoMember);
}

#[test]
fn extents_f64_cannot_scale_are_refused() {
    run_class(Class::Extent);
}

#[test]
fn volume_api_refuses_huge_dims_without_panicking() {
    let r = guarded(LOAD_LIMIT, || {
        Volume::new(Path::new("api"), [u32::MAX; 3], [1.0; 3], VoxelData::U8(vec![0; 8])).map(|_| ()).map_err(|e| e.to_string())
    });
    match r {
        Outcome::Returned(Err(m)) => assert!(m.contains("api") && m.contains("too large"), "{m}"),
        other => panic!("{other:?}"),
    }
}

// ------------------------------------------------------------------ renders

const SIZE: u32 = 16;
const N: u32 = 12;

/// The sphere ramp g in [0, 1] on an N^3 grid.
fn ramp() -> Vec<f64> {
    let mut out = Vec::new();
    let c = |i: u32| (i as f64 + 0.5) / N as f64 * 2.0 - 1.0;
    for k in 0..N {
        for j in 0..N {
            for i in 0..N {
                let r = (c(i).powi(2) + c(j).powi(2) + c(k).powi(2)).sqrt();
                out.push((1.0 - r / 0.9).clamp(0.0, 1.0));
            }
        }
    }
    out
}

/// A scene file over raw `values` of `ty` with the extra `[volume]` lines, loaded.
fn scene_of(dir: &Path, name: &str, ty: ScalarType, values: &[f64], extra: &str) -> Scene {
    let file = format!("{name}.raw");
    std::fs::write(dir.join(&file), bytes_of(ty, Endian::Little, values)).unwrap();
    let text = format!("[volume]\npath = \"{file}\"\ndims = [{N}, {N}, {N}]\ntype = \"{}\"\n{extra}", ty.name());
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    let mut sc = Scene::from_file(&p).unwrap_or_else(|e| panic!("{name}: {e}"));
    sc.camera = look_from([1.2, 0.8, 1.7], 40.0);
    sc.width = SIZE;
    sc.height = SIZE;
    sc.transfer = soft_tf();
    sc.background = [0.1, 0.2, 0.3];
    sc.filter = Filter::Exact;
    sc
}

fn guarded_render(kind: BackendKind, sc: &Scene) -> Frame {
    let sc = sc.clone();
    match guarded(Duration::from_secs(300), move || render(kind, &sc)) {
        Outcome::Returned(f) => f,
        Outcome::Panicked(p) => panic!("{} panicked: {p}", kind.name()),
        Outcome::Hung => panic!("{} still rendering after 300 s", kind.name()),
    }
}

fn assert_close(a: &Frame, b: &Frame, tol: Tolerance, labels: (&str, &str), name: &str) {
    assert_finite(a, labels.0);
    assert_finite(b, labels.1);
    let c = compare(a, b, tol, labels);
    eprintln!("{name}: {:?}", c.stats);
    let dir = std::env::temp_dir().join("volcast-hostile");
    if let Err(m) = c.check_in(&dir, name) {
        panic!("{m}");
    }
}

/// Not the background everywhere: the volume took part.
fn assert_not_blank(f: &Frame, what: &str) {
    let bg = [0.1f32, 0.2, 0.3];
    let differing = f.rgb.iter().filter(|p| p.iter().zip(bg).any(|(c, b)| (c - b).abs() > 1e-3)).count();
    assert!(differing > f.rgb.len() / 10, "{what}: only {differing} pixels differ from the background");
}

/// An f64 volume spanning +-1e308 with `window = [-1e308, 1e308]`, and its copy divided by
/// 1e308 with `window = [-1, 1]`: the same s everywhere, so the same image.
fn pm1e308_pair() -> (tempfile::TempDir, Scene, Scene) {
    let dir = tempfile::tempdir().unwrap();
    let big: Vec<f64> = ramp().iter().map(|g| (2.0 * g - 1.0) * 1e308).collect();
    assert!(big.contains(&-1e308));
    let small: Vec<f64> = big.iter().map(|v| v / 1e308).collect();
    let a = scene_of(dir.path(), "big", ScalarType::F64, &big, "window = [-1e308, 1e308]\n");
    let b = scene_of(dir.path(), "small", ScalarType::F64, &small, "window = [-1.0, 1.0]\n");
    (dir, a, b)
}

fn pm1e308_renders_like_its_rescaled_copy(kind: BackendKind) {
    let (_d, a, b) = pm1e308_pair();
    let fa = guarded_render(kind, &a);
    let fb = guarded_render(kind, &b);
    assert_not_blank(&fb, "rescaled copy");
    let tol = if kind == BackendKind::Cpu { RESCALE_CPU_TOL } else { RESCALE_GPU_TOL };
    assert_close(&fa, &fb, tol, ("pm1e308", "rescaled"), &format!("pm1e308-{}", kind.name()));
    if kind != BackendKind::Cpu {
        assert_close(&fa, &cpu(&a), GPU_CPU_EXACT_TOL, (kind.name(), "cpu"), &format!("pm1e308-{}-vs-cpu", kind.name()));
    }
}

/// A +-1e308 checkerboard, whose neighbours differ by 2e308 (past f64::MAX), against its copy
/// divided by 1e308.
fn pm1e308_checkerboard_renders_like_its_rescaled_copy(kind: BackendKind) {
    let dir = tempfile::tempdir().unwrap();
    let n = N as usize;
    let big: Vec<f64> =
        (0..n * n * n).map(|i| if (i % n + i / n % n + i / (n * n)).is_multiple_of(2) { 1e308 } else { -1e308 }).collect();
    let small: Vec<f64> = big.iter().map(|v| v / 1e308).collect();
    let a = scene_of(dir.path(), "big", ScalarType::F64, &big, "");
    let b = scene_of(dir.path(), "small", ScalarType::F64, &small, "");
    let fa = guarded_render(kind, &a);
    let fb = guarded_render(kind, &b);
    assert_not_blank(&fb, "rescaled checkerboard");
    let tol = if kind == BackendKind::Cpu { RESCALE_CPU_TOL } else { RESCALE_GPU_TOL };
    assert_close(&fa, &fb, tol, ("pm1e308", "rescaled"), &format!("checkerboard-{}", kind.name()));
}

/// `window = [-1e308, 1e308]` over u8 data puts every value at s = 1/2: the image of a volume
/// whose every sample is s = 1/2.
fn huge_window_renders_like_constant_half(kind: BackendKind) {
    let dir = tempfile::tempdir().unwrap();
    let vals: Vec<f64> = ramp().iter().map(|g| (g * 255.0).round()).collect();
    let a = scene_of(dir.path(), "u8", ScalarType::U8, &vals, "window = [-1e308, 1e308]\n");
    let b = scene_of(dir.path(), "half", ScalarType::F32, &vec![0.0; vals.len()], "window = [-1.0, 1.0]\n");
    let fa = guarded_render(kind, &a);
    let fb = guarded_render(kind, &b);
    assert_not_blank(&fb, "s = 1/2 everywhere");
    let tol = if kind == BackendKind::Cpu { RESCALE_CPU_TOL } else { RESCALE_GPU_TOL };
    assert_close(&fa, &fb, tol, ("window-pm1e308", "half"), &format!("huge-window-{}", kind.name()));
}

/// f32 ramp with +inf voxels that the scene replaces (`nan = 1e30`) and an explicit window
/// [0, 1]: the GPUs normalise by a range 1e30 wide, and must still match the CPU.
fn replaced_inf_with_window(replacement: &str) -> (tempfile::TempDir, Scene) {
    let dir = tempfile::tempdir().unwrap();
    let mut vals = ramp();
    for (i, j, k) in [(5, 5, 8), (6, 5, 8), (5, 6, 8), (6, 6, 9)] {
        vals[(i + N * (j + N * k)) as usize] = f64::INFINITY;
    }
    let extra = format!("nan = {replacement}\nwindow = [0.0, 1.0]\n");
    let sc = scene_of(dir.path(), "inf", ScalarType::F32, &vals, &extra);
    (dir, sc)
}

fn replaced_inf_above_renders_like_cpu(kind: BackendKind) {
    let (_d, sc) = replaced_inf_with_window("1e30");
    let reference = cpu(&sc);
    assert_not_blank(&reference, "cpu");
    let got = guarded_render(kind, &sc);
    assert_close(&got, &reference, GPU_CPU_EXACT_TOL, (kind.name(), "cpu"), &format!("inf-above-{}", kind.name()));
}

fn replaced_inf_below_renders_like_cpu(kind: BackendKind) {
    let (_d, sc) = replaced_inf_with_window("-1e30");
    let reference = cpu(&sc);
    assert_not_blank(&reference, "cpu");
    let got = guarded_render(kind, &sc);
    assert_close(&got, &reference, GPU_CPU_EXACT_TOL, (kind.name(), "cpu"), &format!("inf-below-{}", kind.name()));
}

mod cpu {
    use volcast::backend::BackendKind::Cpu;
    #[test]
    fn pm1e308_renders_like_its_rescaled_copy() {
        super::pm1e308_renders_like_its_rescaled_copy(Cpu)
    }
    #[test]
    fn pm1e308_checkerboard_renders_like_its_rescaled_copy() {
        super::pm1e308_checkerboard_renders_like_its_rescaled_copy(Cpu)
    }
    #[test]
    fn huge_window_renders_like_constant_half() {
        super::huge_window_renders_like_constant_half(Cpu)
    }
}

// Every GPU backend: wgpu compute, fragment and OpenCL, each against its own check.
for_each_gpu_backend! {
    pm1e308_renders_like_its_rescaled_copy => pm1e308_renders_like_its_rescaled_copy;
    huge_window_renders_like_constant_half => huge_window_renders_like_constant_half;
    replaced_inf_above_renders_like_cpu => replaced_inf_above_renders_like_cpu;
    pm1e308_checkerboard_renders_like_its_rescaled_copy => pm1e308_checkerboard_renders_like_its_rescaled_copy;
    replaced_inf_below_renders_like_cpu => replaced_inf_below_renders_like_cpu;
}

#[test]
fn upload_window_is_the_data_range_or_the_window_in_force() {
    // The upload window the wgpu backend picks for these scenes: the data range for the +-1e308
    // pair, the window in force for the outlier far below.
    let (_d, a, _) = pm1e308_pair();
    assert_eq!(a.volume.upload_window(a.window), Window { lo: a.volume.range[0], hi: a.volume.range[1] });
    let (_d, sc) = replaced_inf_with_window("-1e30");
    assert_eq!(sc.volume.upload_window(sc.window), Window { lo: 0.0, hi: 1.0 });
}
