//! Property tests (issue 13): the NRRD header parser and loader never panic on arbitrary bytes or
//! header lines, and round-trip headers written by a minimal NRRD writer (there is none in the
//! library); `TransferFunction::eval` is defined for every f64 (NaN, +-inf, subnormals), stays in
//! [0, 1] and agrees with clamping s at the ends; the window and upload maps stay finite for
//! every finite window, +-1e308 included. 256 cases a property, so CI stays fast.

use crate::common::hostile;

use hostile::{bytes_of, guarded, gz, Outcome};
use proptest::prelude::*;
use std::io::Cursor;
use std::path::Path;
use std::time::Duration;
use volcast::transfer::TransferFunction;
use volcast::volume::nrrd::{self, ByteSkip, Encoding};
use volcast::volume::{Endian, ScalarType, TexelMap, Window};

const CASES: u32 = 256;

fn config() -> ProptestConfig {
    ProptestConfig { cases: CASES, failure_persistence: None, ..ProptestConfig::default() }
}

// ------------------------------------------------------------------ NRRD: arbitrary input

/// A known field with a value of its own shape, often valid, so that parsing gets deep.
fn plausible_line() -> impl Strategy<Value = String> {
    prop_oneof![
        "type: (uchar|short|ushort|int|float|double|signed char|int64|block|[a-z ]{0,10})",
        "dimension: -?[0-9]{1,3}",
        "sizes:( -?[0-9]{1,7}){0,4}",
        "encoding: (raw|gzip|gz|ascii|text|hex|bz2|[a-z]{0,5})",
        "endian: (little|big|[a-z]{0,4})",
        "spacings:( (-?[0-9]{1,3}(\\.[0-9]{1,3})?(e-?[0-9]{1,3})?|nan|inf|NaN)){0,4}",
        "space directions:( (\\((-?[0-9]{1,2}(\\.[0-9])?, ?){0,2}-?[0-9]{1,2}\\)|none|\\([0-9.e,]{0,6}\\)?)){0,4}",
        "byte ?skip: -?[0-9]{1,4}",
        "line ?skip: -?[0-9]{1,3}",
        "(kinds|space|content|centers|units|min|max): [ -~]{0,20}",
    ]
}

/// Header-like lines: known fields with values of their shape or arbitrary ones, `key:=value`,
/// comments, junk.
fn header_line() -> impl Strategy<Value = String> {
    let key = prop::sample::select(vec![
        "type",
        "dimension",
        "sizes",
        "encoding",
        "endian",
        "spacings",
        "space directions",
        "byte skip",
        "line skip",
        "kinds",
        "space",
        "content",
        "min",
        "max",
        "centers",
    ]);
    let value = prop_oneof![
        "[ -~]{0,40}",
        "(-?[0-9]{1,12} ?){0,5}",
        prop::sample::select(vec![
            "raw", "gzip", "ascii", "hex", "little", "big", "float", "double", "uchar", "-1", "nan", "inf"
        ])
        .prop_map(String::from),
    ];
    prop_oneof![
        8 => plausible_line(),
        3 => (key, value).prop_map(|(k, v)| format!("{k}: {v}")),
        1 => "[a-z ]{1,12}:=[ -~]{0,20}",
        1 => "#[ -~]{0,30}",
        1 => "[ -~\t]{0,50}",
    ]
}

/// Bytes after the magic: header lines, maybe a blank line, then arbitrary bytes.
fn nrrd_like() -> impl Strategy<Value = Vec<u8>> {
    (
        prop::sample::select(vec!["NRRD0001", "NRRD0004", "NRRD0005", "NRRD0009", "nrrd0004", ""]),
        prop::collection::vec(header_line(), 0..10),
        any::<bool>(),
        prop::collection::vec(any::<u8>(), 0..64),
    )
        .prop_map(|(magic, lines, blank, tail)| {
            let mut out = format!("{magic}\n{}\n", lines.join("\n")).into_bytes();
            if blank {
                out.push(b'\n');
            }
            out.extend(tail);
            out
        })
}

/// Runs `nrrd::load` on `bytes` written to a temp `.nrrd` file, on a guarded thread.
fn load_bytes(bytes: Vec<u8>) -> Outcome<Result<volcast::volume::Volume, String>> {
    guarded(Duration::from_secs(30), move || {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("fuzz.nrrd");
        std::fs::write(&p, &bytes).unwrap();
        nrrd::load(&p).map_err(|e| e.to_string())
    })
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn header_parser_never_panics_on_arbitrary_bytes(bytes in prop::collection::vec(any::<u8>(), 0..2048)) {
        let _ = nrrd::parse_header(Path::new("fuzz.nhdr"), &mut Cursor::new(bytes));
    }

    #[test]
    fn header_parser_never_panics_on_arbitrary_lines(bytes in nrrd_like()) {
        let r = nrrd::parse_header(Path::new("fuzz.nhdr"), &mut Cursor::new(bytes));
        if let Err(e) = r {
            prop_assert!(e.to_string().contains("fuzz.nhdr"), "error does not name the file: {e}");
        }
    }

    #[test]
    fn loader_returns_on_arbitrary_files(bytes in prop::collection::vec(any::<u8>(), 0..512)) {
        match load_bytes(bytes) {
            Outcome::Returned(Ok(_)) | Outcome::Returned(Err(_)) => {}
            Outcome::Panicked(p) => prop_assert!(false, "panicked: {p}"),
            Outcome::Hung => prop_assert!(false, "still running after 30 s"),
        }
    }

    #[test]
    fn loader_returns_on_arbitrary_headers(bytes in nrrd_like()) {
        match load_bytes(bytes) {
            Outcome::Returned(Ok(v)) => prop_assert!(v.range.iter().all(|r| r.is_finite())),
            Outcome::Returned(Err(m)) => prop_assert!(m.contains("fuzz.nrrd"), "error does not name the file: {m}"),
            Outcome::Panicked(p) => prop_assert!(false, "panicked: {p}"),
            Outcome::Hung => prop_assert!(false, "still running after 30 s"),
        }
    }
}

// ------------------------------------------------------------------ NRRD: round trip

/// What the minimal writer puts in a header.
#[derive(Debug, Clone)]
struct Spec {
    ty: ScalarType,
    spelling: &'static str,
    sizes: [u32; 3],
    encoding: Encoding,
    endian: Option<Endian>,
    /// Some: `spacings`; None: `space directions` of these lengths (`spacing_alt`).
    spacings: Option<[f64; 3]>,
    spacing_alt: [f64; 3],
    byte_skip: u64,
    line_skip: u64,
    values: Vec<f64>,
}

fn spellings(ty: ScalarType) -> Vec<&'static str> {
    match ty {
        ScalarType::U8 => vec!["uchar", "unsigned char", "uint8", "uint8_t"],
        ScalarType::I8 => vec!["signed char", "int8", "int8_t"],
        ScalarType::U16 => vec!["ushort", "unsigned short", "uint16", "unsigned short int"],
        ScalarType::I16 => vec!["short", "short int", "signed short", "int16"],
        ScalarType::U32 => vec!["uint", "unsigned int", "uint32"],
        ScalarType::I32 => vec!["int", "signed int", "int32"],
        ScalarType::F32 => vec!["float"],
        ScalarType::F64 => vec!["double"],
    }
}

fn value_of(ty: ScalarType) -> BoxedStrategy<f64> {
    match ty {
        ScalarType::U8 => any::<u8>().prop_map(f64::from).boxed(),
        ScalarType::I8 => any::<i8>().prop_map(f64::from).boxed(),
        ScalarType::U16 => any::<u16>().prop_map(f64::from).boxed(),
        ScalarType::I16 => any::<i16>().prop_map(f64::from).boxed(),
        ScalarType::U32 => any::<u32>().prop_map(f64::from).boxed(),
        ScalarType::I32 => any::<i32>().prop_map(f64::from).boxed(),
        // Finite values only: non-finite voxels are refused (tests/hostile_values.rs).
        ScalarType::F32 => prop::num::f32::NORMAL.prop_map(f64::from).boxed(),
        ScalarType::F64 => (prop::num::f64::NORMAL | prop::num::f64::SUBNORMAL | prop::num::f64::ZERO).boxed(),
    }
}

fn spec() -> impl Strategy<Value = Spec> {
    let tys = vec![
        ScalarType::U8,
        ScalarType::I8,
        ScalarType::U16,
        ScalarType::I16,
        ScalarType::U32,
        ScalarType::I32,
        ScalarType::F32,
        ScalarType::F64,
    ];
    (prop::sample::select(tys), [1u32..4, 1u32..4, 1u32..4]).prop_flat_map(|(ty, sizes)| {
        let n = (sizes[0] * sizes[1] * sizes[2]) as usize;
        let spacing = || prop::sample::select(vec![0.25, 0.5, 1.0, 1.5, 2.0, 1e-3, 1e3, 0.1]);
        (
            prop::sample::select(spellings(ty)),
            prop::sample::select(vec![Encoding::Raw, Encoding::Gzip, Encoding::Ascii]),
            prop::option::of(prop::sample::select(vec![Endian::Little, Endian::Big])),
            prop::option::of([spacing(), spacing(), spacing()]),
            [spacing(), spacing(), spacing()],
            0u64..4,
            0u64..3,
            prop::collection::vec(value_of(ty), n),
        )
            .prop_map(move |(spelling, encoding, endian, spacings, spacing_alt, byte_skip, line_skip, values)| {
                // Multi-byte binary data need an endian; the writer adds one where NRRD requires it.
                let endian = match (endian, ty.size(), encoding) {
                    (None, s, Encoding::Raw | Encoding::Gzip) if s > 1 => Some(Endian::Big),
                    (e, _, _) => e,
                };
                Spec { ty, spelling, sizes, encoding, endian, spacings, spacing_alt, byte_skip, line_skip, values }
            })
    })
}

/// The minimal NRRD writer: an attached file for `s`.
fn write_nrrd(s: &Spec) -> Vec<u8> {
    let mut h = String::from("NRRD0004\n# written by tests/proptest_parsers.rs\n");
    h += &format!("type: {}\ndimension: 3\nsizes: {} {} {}\n", s.spelling, s.sizes[0], s.sizes[1], s.sizes[2]);
    let enc = match s.encoding {
        Encoding::Raw => "raw",
        Encoding::Gzip => "gzip",
        Encoding::Ascii => "ascii",
    };
    h += &format!("encoding: {enc}\n");
    if let Some(e) = s.endian {
        h += if e == Endian::Little { "endian: little\n" } else { "endian: big\n" };
    }
    match s.spacings {
        Some(sp) => h += &format!("spacings: {:?} {:?} {:?}\n", sp[0], sp[1], sp[2]),
        None => {
            let d = s.spacing_alt;
            h += &format!("space directions: ({:?},0,0) (0,{:?},0) (0,0,{:?})\n", d[0], d[1], d[2]);
        }
    }
    if s.byte_skip > 0 {
        h += &format!("byte skip: {}\n", s.byte_skip);
    }
    if s.line_skip > 0 {
        h += &format!("line skip: {}\n", s.line_skip);
    }
    h += "content:=round trip\n\n";
    let mut out = h.into_bytes();
    for i in 0..s.line_skip {
        out.extend(format!("skipped line {i}\n").as_bytes());
    }
    let skipped = vec![0xA5u8; s.byte_skip as usize];
    let endian = s.endian.unwrap_or(Endian::Little);
    match s.encoding {
        Encoding::Raw => {
            out.extend(&skipped);
            out.extend(bytes_of(s.ty, endian, &s.values));
        }
        Encoding::Gzip => {
            // byte skip counts decompressed bytes.
            let mut body = skipped;
            body.extend(bytes_of(s.ty, endian, &s.values));
            out.extend(gz(&body));
        }
        Encoding::Ascii => {
            out.extend(b"#".repeat(s.byte_skip as usize));
            let text: Vec<String> = s
                .values
                .iter()
                .map(|&v| match s.ty {
                    ScalarType::F32 => format!("{:?}", v as f32),
                    ScalarType::F64 => format!("{v:?}"),
                    _ => format!("{}", v as i64),
                })
                .collect();
            out.extend(text.join(" ").as_bytes());
            out.push(b'\n');
        }
    }
    out
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn written_headers_parse_back_to_their_fields(s in spec()) {
        let bytes = write_nrrd(&s);
        let (h, blank) = nrrd::parse_header(Path::new("rt.nrrd"), &mut Cursor::new(&bytes)).unwrap();
        prop_assert!(blank, "the blank line ends an attached header");
        prop_assert_eq!(h.scalar, Some(s.ty));
        prop_assert_eq!(h.dimension, Some(3));
        prop_assert_eq!(h.sizes, Some(s.sizes.iter().map(|&d| d as i64).collect::<Vec<_>>()));
        prop_assert_eq!(h.encoding, Some(s.encoding));
        prop_assert_eq!(h.endian, s.endian);
        prop_assert_eq!(h.spacings, s.spacings.map(|sp| sp.to_vec()));
        if s.spacings.is_none() {
            prop_assert_eq!(h.direction_norms, Some(s.spacing_alt.iter().map(|&d| Some(d)).collect::<Vec<_>>()));
        }
        prop_assert_eq!(h.byte_skip, if s.byte_skip > 0 { Some(ByteSkip::Bytes(s.byte_skip)) } else { None });
        prop_assert_eq!(h.line_skip, if s.line_skip > 0 { Some(s.line_skip) } else { None });
        prop_assert_eq!(h.data_file, None);
    }

    #[test]
    fn written_files_load_back_to_their_voxels(s in spec()) {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("rt.nrrd");
        std::fs::write(&p, write_nrrd(&s)).unwrap();
        let v = nrrd::load(&p).unwrap_or_else(|e| panic!("{e}\n{s:?}"));
        prop_assert_eq!(v.dims, s.sizes);
        prop_assert_eq!(v.spacing, s.spacings.unwrap_or(s.spacing_alt));
        prop_assert_eq!(v.data.scalar_type(), s.ty);
        for (i, &want) in s.values.iter().enumerate() {
            let want = if s.ty == ScalarType::F32 { want as f32 as f64 } else { want };
            prop_assert_eq!(v.data.get(i), want, "voxel {}", i);
        }
    }
}

// ------------------------------------------------------------------ the transfer function

/// Every class of f64: NaN, +-inf, +-0, subnormals, normals of any magnitude.
fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        any::<f64>(),
        prop::num::f64::ANY,
        prop::num::f64::SUBNORMAL | prop::num::f64::NEGATIVE,
        prop::sample::select(vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -0.0, 0.0, 1.0, f64::MAX, f64::MIN, 1e308, -1e308]),
        -0.5f64..1.5,
    ]
}

fn tf_points() -> impl Strategy<Value = Vec<[f64; 5]>> {
    let unit = || prop_oneof![0.0f64..=1.0, prop::sample::select(vec![0.0, 1.0, 0.5, 1e-300])];
    prop::collection::vec([unit(), unit(), unit(), unit(), unit()], 1..7)
}

/// Points whose colour and opacity never decrease with s.
fn monotone_points() -> impl Strategy<Value = Vec<[f64; 5]>> {
    tf_points().prop_map(|mut p| {
        p.sort_by(|a, b| a[0].total_cmp(&b[0]));
        for c in 1..5 {
            let mut col: Vec<f64> = p.iter().map(|q| q[c]).collect();
            col.sort_by(f64::total_cmp);
            for (q, v) in p.iter_mut().zip(col) {
                q[c] = v;
            }
        }
        p
    })
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn tf_eval_is_finite_in_unit_range_for_every_f64(points in tf_points(), s in any_f64()) {
        let tf = TransferFunction::new(points).unwrap();
        let c = tf.eval(s);
        prop_assert!(c.iter().all(|v| v.is_finite() && (0.0..=1.0).contains(v)), "eval({s:e}) = {c:?}");
    }

    #[test]
    fn tf_eval_agrees_with_clamping_at_the_ends(points in tf_points(), s in any_f64()) {
        let tf = TransferFunction::new(points).unwrap();
        let clamped = if s.is_nan() { 0.0 } else { s.clamp(0.0, 1.0) };
        prop_assert_eq!(tf.eval(s), tf.eval(clamped), "s = {:e}", s);
        prop_assert_eq!(tf.eval(f64::NEG_INFINITY), tf.eval(0.0));
        prop_assert_eq!(tf.eval(f64::INFINITY), tf.eval(1.0));
        let last = *tf.points().last().unwrap();
        prop_assert_eq!(tf.eval(1.0), [last[1], last[2], last[3], last[4]]);
    }

    #[test]
    fn tf_eval_is_monotone_for_monotone_points(points in monotone_points(), a in any_f64(), b in any_f64()) {
        let tf = TransferFunction::new(points).unwrap();
        let key = |s: f64| if s.is_nan() { 0.0 } else { s };
        let (lo, hi) = if key(a) <= key(b) { (a, b) } else { (b, a) };
        let (x, y) = (tf.eval(lo), tf.eval(hi));
        for c in 0..4 {
            // A lerp rounds by at most an ulp past its segment's end.
            prop_assert!(x[c] <= y[c] + 1e-15, "channel {c}: eval({lo:e}) = {x:?} > eval({hi:e}) = {y:?}");
        }
    }

    #[test]
    fn constant_and_ramp_tfs_clamp_their_arguments(v in any_f64()) {
        for tf in [TransferFunction::constant([v, 0.5, v, v]), TransferFunction::linear_ramp(v)] {
            for s in [0.0, 0.5, 1.0, f64::NAN] {
                prop_assert!(tf.eval(s).iter().all(|c| (0.0..=1.0).contains(c)));
            }
        }
    }
}

// ------------------------------------------------------------------ windows and upload maps

/// Finite bounds of every size, the extremes weighted in.
fn finite_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        prop::num::f64::NORMAL | prop::num::f64::SUBNORMAL | prop::num::f64::ZERO,
        -1e3f64..1e3,
        prop::sample::select(vec![f64::MAX, f64::MIN, 1e308, -1e308, 1e-308, -5e-324, 0.0]),
    ]
}

fn window() -> impl Strategy<Value = Window> {
    (finite_f64(), finite_f64()).prop_filter_map("lo < hi", |(a, b)| {
        let (lo, hi) = if a < b { (a, b) } else { (b, a) };
        (lo < hi).then_some(Window { lo, hi })
    })
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn window_maps_every_f64_into_unit_range_monotonically(w in window(), a in any_f64(), b in any_f64()) {
        let (wa, wb) = w.affine();
        prop_assert!(wa.is_finite() && wa > 0.0 && wb.is_finite(), "{w:?}: affine ({wa}, {wb})");
        let (sa, sb) = (w.normalize(a), w.normalize(b));
        prop_assert!((0.0..=1.0).contains(&sa) && (0.0..=1.0).contains(&sb));
        if !a.is_nan() && !b.is_nan() && a <= b {
            prop_assert!(sa <= sb, "{w:?}: normalize({a:e}) = {sa} > normalize({b:e}) = {sb}");
        }
    }

    #[test]
    fn window_ends_map_to_0_and_1_where_f64_resolves_them(w in window()) {
        // The affine form loses ~|lo| / (hi - lo) ulps of s; within 2^10 of the span it is exact
        // to 1e-9, and that is what this checks, +-1e308 and f64::MAX spans included.
        let far = w.lo.abs().max(w.hi.abs());
        let resolvable = (1.0 / (w.hi - w.lo)).is_finite() || !(w.hi - w.lo).is_finite();
        prop_assume!(resolvable && far / 1024.0 <= w.hi / 2.0 - w.lo / 2.0);
        prop_assert!(w.normalize(w.lo).abs() <= 1e-9, "{w:?}: lo -> {}", w.normalize(w.lo));
        prop_assert!((w.normalize(w.hi) - 1.0).abs() <= 1e-9, "{w:?}: hi -> {}", w.normalize(w.hi));
        let mid = w.lo / 2.0 + w.hi / 2.0;
        prop_assert!((w.normalize(mid) - 0.5).abs() <= 1e-9, "{w:?}: mid -> {}", w.normalize(mid));
    }

    #[test]
    fn upload_texels_are_finite_and_undo_to_the_window(w in window(), v in any_f64(), t in 0.0f64..=1.0) {
        let m = TexelMap::of(w);
        prop_assert!(m.texel(v).is_finite(), "{w:?}: texel({v:e}) = {}", m.texel(v));
        let (ta, tb) = m.affine();
        prop_assert!(ta.is_finite() && tb.is_finite());
        // Inside the window, the shaders' composition `texel * (ta * a) + (tb * a + b)` gives s
        // to f32 precision wherever the window's span is resolvable (not narrower than 1/MAX).
        let (a, b) = w.affine();
        let far = w.lo.abs().max(w.hi.abs());
        let resolvable = (1.0 / (w.hi - w.lo)).is_finite() || !(w.hi - w.lo).is_finite();
        if resolvable && far / 1024.0 <= w.hi / 2.0 - w.lo / 2.0 {
            // lo + (hi - lo) t, in halves so that it cannot overflow.
            let x = ((w.lo / 2.0 + (w.hi / 2.0 - w.lo / 2.0) * t) * 2.0).clamp(w.lo, w.hi);
            let s = m.texel(x) as f64 * (ta * a) + (tb * a + b);
            prop_assert!((s - w.normalize(x)).abs() <= 1e-5, "{w:?}: x {x:e}: {s} vs {}", w.normalize(x));
        }
    }
}
