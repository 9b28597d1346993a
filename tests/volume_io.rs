//! Volume loaders (raw, NRRD) against files written here and the shared data's MANIFEST.json.
//!
//! Every error test checks that the message names the file and the problem; the shared-data
//! test needs ../shared/data/volumes (skipped without it, except under CI where it fails).

use sha2::{Digest, Sha256};
use std::io::Write;
use std::path::{Path, PathBuf};
use volcast::error::Error;
use volcast::volume::raw::{self, RawSpec};
use volcast::volume::{nrrd, Endian, ScalarType, Volume, VoxelData};

// ---------------------------------------------------------------- helpers

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

fn write(path: &Path, bytes: &[u8]) {
    std::fs::write(path, bytes).unwrap_or_else(|e| panic!("writing {}: {e}", path.display()));
}

/// An attached NRRD: `header` lines (without magic), a blank line, then `payload`.
fn attached(path: &Path, header: &str, payload: &[u8]) {
    let mut f = format!("NRRD0004\n{header}\n\n").into_bytes();
    f.extend_from_slice(payload);
    write(path, &f);
}

fn err_of(r: volcast::error::Result<Volume>) -> (Error, String) {
    match r {
        Ok(v) => panic!("expected an error, loaded {} {:?}", v.name, v.dims),
        Err(e) => {
            let s = e.to_string();
            (e, s)
        }
    }
}

fn assert_has(msg: &str, parts: &[&str]) {
    for p in parts {
        assert!(msg.contains(p), "message {msg:?} lacks {p:?}");
    }
}

/// The stored voxels re-encoded little-endian: what the manifest's sha256 covers.
fn le_bytes(d: &VoxelData) -> Vec<u8> {
    match d {
        VoxelData::U8(v) => v.clone(),
        VoxelData::I8(v) => v.iter().map(|&x| x as u8).collect(),
        VoxelData::U16(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        VoxelData::I16(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        VoxelData::U32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        VoxelData::I32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        VoxelData::F32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        VoxelData::F64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
    }
}

fn be_bytes(d: &VoxelData) -> Vec<u8> {
    match d {
        VoxelData::U8(v) => v.clone(),
        VoxelData::I8(v) => v.iter().map(|&x| x as u8).collect(),
        VoxelData::U16(v) => v.iter().flat_map(|x| x.to_be_bytes()).collect(),
        VoxelData::I16(v) => v.iter().flat_map(|x| x.to_be_bytes()).collect(),
        VoxelData::U32(v) => v.iter().flat_map(|x| x.to_be_bytes()).collect(),
        VoxelData::I32(v) => v.iter().flat_map(|x| x.to_be_bytes()).collect(),
        VoxelData::F32(v) => v.iter().flat_map(|x| x.to_be_bytes()).collect(),
        VoxelData::F64(v) => v.iter().flat_map(|x| x.to_be_bytes()).collect(),
    }
}

/// `n` voxels of type `ty` covering its extremes, so that sign and byte order errors show.
fn sample(ty: ScalarType, n: usize) -> VoxelData {
    let i = 0..n as i64;
    match ty {
        ScalarType::U8 => VoxelData::U8(i.map(|k| (k * 37 % 256) as u8).collect()),
        ScalarType::I8 => VoxelData::I8(i.map(|k| (k * 37 % 256 - 128) as i8).collect()),
        ScalarType::U16 => VoxelData::U16(i.map(|k| (k * 4099 % 65536) as u16).collect()),
        ScalarType::I16 => VoxelData::I16(i.map(|k| (k * 4099 % 65536 - 32768) as i16).collect()),
        ScalarType::U32 => VoxelData::U32(i.map(|k| (k as u32).wrapping_mul(2_654_435_761)).collect()),
        ScalarType::I32 => VoxelData::I32(i.map(|k| (k as u32).wrapping_mul(2_654_435_761) as i32).collect()),
        ScalarType::F32 => VoxelData::F32(i.map(|k| (k as f32 - 20.0) * 1.25e3).collect()),
        ScalarType::F64 => VoxelData::F64(i.map(|k| (k as f64 - 20.0) * -3.0e-7).collect()),
    }
}

const ALL_TYPES: [(ScalarType, &str); 8] = [
    (ScalarType::U8, "uchar"),
    (ScalarType::I8, "signed char"),
    (ScalarType::U16, "unsigned short"),
    (ScalarType::I16, "short"),
    (ScalarType::U32, "uint"),
    (ScalarType::I32, "int"),
    (ScalarType::F32, "float"),
    (ScalarType::F64, "double"),
];

/// The shared data directory, or `None` (with a note) when it is absent outside CI. Under CI the
/// data is part of the contract, so its absence fails the run instead of skipping silently.
fn shared_volumes_dir() -> Option<PathBuf> {
    let dir = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data/volumes"));
    if dir.is_dir() {
        return Some(dir);
    }
    if std::env::var_os("CI").is_some() {
        panic!("../shared/data/volumes not found (looked at {}); CI must provide the shared data", dir.display());
    }
    eprintln!("skipping: ../shared/data/volumes not found");
    None
}

// ---------------------------------------------------------------- round trips

#[test]
fn nrrd_attached_gzip_roundtrips_every_type() {
    let dir = tempfile::tempdir().unwrap();
    for (ty, spelling) in ALL_TYPES {
        let want = sample(ty, 3 * 4 * 5);
        let p = dir.path().join(format!("{}.nrrd", ty.name()));
        attached(
            &p,
            &format!("type: {spelling}\ndimension: 3\nsizes: 3 4 5\nspacings: 0.5 1 2\nendian: little\nencoding: gzip"),
            &gzip(&le_bytes(&want)),
        );
        let v = nrrd::load(&p).unwrap_or_else(|e| panic!("{}: {e}", ty.name()));
        assert_eq!(v.dims, [3, 4, 5]);
        assert_eq!(v.spacing, [0.5, 1.0, 2.0]);
        assert_eq!(v.data, want, "{}", ty.name());
    }
}

#[test]
fn nrrd_attached_raw_roundtrips_every_type() {
    let dir = tempfile::tempdir().unwrap();
    for (ty, spelling) in ALL_TYPES {
        let want = sample(ty, 2 * 3 * 4);
        let p = dir.path().join(format!("{}.nrrd", ty.name()));
        attached(&p, &format!("type: {spelling}\ndimension: 3\nsizes: 2 3 4\nendian: little\nencoding: raw"), &le_bytes(&want));
        let v = nrrd::load(&p).unwrap_or_else(|e| panic!("{}: {e}", ty.name()));
        assert_eq!(v.spacing, [1.0; 3], "spacing defaults to 1");
        assert_eq!(v.data, want, "{}", ty.name());
    }
}

#[test]
fn nrrd_big_endian_int16_decodes() {
    let dir = tempfile::tempdir().unwrap();
    let want = VoxelData::I16(vec![-32768, -1, 0, 1, 258, 32767, -300, 12345]);
    let p = dir.path().join("be.nrrd");
    attached(&p, "type: int16\ndimension: 3\nsizes: 2 2 2\nendian: big\nencoding: raw", &be_bytes(&want));
    assert_eq!(nrrd::load(&p).unwrap().data, want);

    // The same bytes read as little-endian must differ: the header's byte order is honoured.
    let q = dir.path().join("le.nrrd");
    attached(&q, "type: int16\ndimension: 3\nsizes: 2 2 2\nendian: little\nencoding: raw", &be_bytes(&want));
    assert_ne!(nrrd::load(&q).unwrap().data, want);
}

#[test]
fn nrrd_big_endian_every_type_decodes_gzipped() {
    let dir = tempfile::tempdir().unwrap();
    for (ty, spelling) in ALL_TYPES {
        let want = sample(ty, 8);
        let p = dir.path().join(format!("be_{}.nrrd", ty.name()));
        attached(
            &p,
            &format!("type: {spelling}\ndimension: 3\nsizes: 2 2 2\nendian: big\nencoding: gz"),
            &gzip(&be_bytes(&want)),
        );
        assert_eq!(nrrd::load(&p).unwrap().data, want, "{}", ty.name());
    }
}

#[test]
fn nrrd_every_type_spelling_is_accepted() {
    let dir = tempfile::tempdir().unwrap();
    let spellings: &[(&str, ScalarType)] = &[
        ("uchar", ScalarType::U8),
        ("unsigned char", ScalarType::U8),
        ("uint8", ScalarType::U8),
        ("uint8_t", ScalarType::U8),
        ("signed char", ScalarType::I8),
        ("int8", ScalarType::I8),
        ("int8_t", ScalarType::I8),
        ("short", ScalarType::I16),
        ("short int", ScalarType::I16),
        ("signed short", ScalarType::I16),
        ("signed short int", ScalarType::I16),
        ("int16", ScalarType::I16),
        ("int16_t", ScalarType::I16),
        ("ushort", ScalarType::U16),
        ("unsigned short", ScalarType::U16),
        ("unsigned short int", ScalarType::U16),
        ("uint16", ScalarType::U16),
        ("uint16_t", ScalarType::U16),
        ("int", ScalarType::I32),
        ("signed int", ScalarType::I32),
        ("int32", ScalarType::I32),
        ("int32_t", ScalarType::I32),
        ("uint", ScalarType::U32),
        ("unsigned int", ScalarType::U32),
        ("uint32", ScalarType::U32),
        ("uint32_t", ScalarType::U32),
        ("float", ScalarType::F32),
        ("double", ScalarType::F64),
    ];
    for (i, &(spelling, ty)) in spellings.iter().enumerate() {
        let p = dir.path().join(format!("t{i}.nrrd"));
        attached(
            &p,
            &format!("type: {spelling}\ndimension: 3\nsizes: 1 1 1\nendian: little\nencoding: raw"),
            &vec![0u8; ty.size()],
        );
        let v = nrrd::load(&p).unwrap_or_else(|e| panic!("{spelling:?}: {e}"));
        assert_eq!(v.data.scalar_type(), ty, "{spelling:?}");
    }
}

#[test]
fn nrrd_every_magic_version_is_accepted_and_others_are_not() {
    let dir = tempfile::tempdir().unwrap();
    for version in 1..=5 {
        let p = dir.path().join(format!("v{version}.nrrd"));
        let mut f = format!("NRRD000{version}\ntype: uchar\ndimension: 3\nsizes: 1 1 1\nencoding: raw\n\n").into_bytes();
        f.push(9);
        write(&p, &f);
        assert_eq!(nrrd::load(&p).unwrap().data, VoxelData::U8(vec![9]), "NRRD000{version}");
    }
    for bad in ["NRRD0006", "NRRD0000", "NRRD00041", "nrrd0004", "P5"] {
        let p = dir.path().join("bad_magic.nrrd");
        write(&p, format!("{bad}\ntype: uchar\ndimension: 3\nsizes: 1 1 1\nencoding: raw\n\n\x09").as_bytes());
        let (_, msg) = err_of(nrrd::load(&p));
        assert_has(&msg, &["bad_magic.nrrd", "missing NRRD magic"]);
    }
}

#[test]
fn raw_loads_plain_and_gzipped_with_header_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let want = sample(ScalarType::U16, 4 * 3 * 2);
    let mut bytes = b"HEADER".to_vec();
    bytes.extend(be_bytes(&want));
    let spec =
        RawSpec { dims: [4, 3, 2], scalar: ScalarType::U16, endian: Endian::Big, spacing: [1.0, 2.0, 3.0], header_bytes: 6 };
    let plain = dir.path().join("v.raw");
    write(&plain, &bytes);
    let v = raw::load(&plain, &spec).unwrap();
    assert_eq!((v.dims, v.spacing), ([4, 3, 2], [1.0, 2.0, 3.0]));
    assert_eq!(v.data, want);

    // For .gz the skip counts decompressed bytes (the header was compressed with the voxels).
    let gz = dir.path().join("v.raw.gz");
    write(&gz, &gzip(&bytes));
    assert_eq!(raw::load(&gz, &spec).unwrap().data, want);

    assert_eq!(raw::read_payload(&gz, true, 6, 48).unwrap(), be_bytes(&want));
}

// ---------------------------------------------------------------- detached headers

#[test]
fn detached_header_resolves_data_file_relative_to_header() {
    let dir = tempfile::tempdir().unwrap();
    let hdr_dir = dir.path().join("headers");
    let data_dir = dir.path().join("blobs");
    std::fs::create_dir_all(&hdr_dir).unwrap();
    std::fs::create_dir_all(&data_dir).unwrap();
    let want = sample(ScalarType::F32, 2 * 2 * 3);
    write(&data_dir.join("vol.raw.gz"), &gzip(&le_bytes(&want)));
    write(&hdr_dir.join("same_dir.raw"), &le_bytes(&want));

    // Relative to the header's directory, not to the process's working directory.
    let h = hdr_dir.join("up.nhdr");
    write(
        &h,
        b"NRRD0005\ntype: float\ndimension: 3\nsizes: 2 2 3\nendian: little\nencoding: gzip\ndata file: ../blobs/vol.raw.gz\n",
    );
    assert_eq!(nrrd::load(&h).unwrap().data, want);

    // `datafile:` spelling, sitting beside the header.
    let h2 = hdr_dir.join("beside.nhdr");
    write(&h2, b"NRRD0004\ntype: float\ndimension: 3\nsizes: 2 2 3\nendian: little\nencoding: raw\ndatafile: same_dir.raw\n");
    assert_eq!(nrrd::load(&h2).unwrap().data, want);

    // An absolute path is used as is.
    let h3 = dir.path().join("abs.nhdr");
    let abs = data_dir.join("vol.raw.gz");
    write(
        &h3,
        format!(
            "NRRD0004\ntype: float\ndimension: 3\nsizes: 2 2 3\nendian: little\nencoding: gzip\ndata file: {}\n",
            abs.display()
        )
        .as_bytes(),
    );
    assert_eq!(nrrd::load(&h3).unwrap().data, want);
}

#[test]
fn missing_data_file_is_an_io_error_with_its_path() {
    let dir = tempfile::tempdir().unwrap();
    let h = dir.path().join("lonely.nhdr");
    write(&h, b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: nowhere.raw\n");
    let (e, msg) = err_of(nrrd::load(&h));
    assert!(matches!(e, Error::Io { .. }), "{e:?}");
    assert_has(&msg, &["nowhere.raw"]);
}

#[test]
fn data_file_list_form_is_rejected() {
    let dir = tempfile::tempdir().unwrap();
    let h = dir.path().join("list.nhdr");
    write(&h, b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: LIST\na.raw\nb.raw\n");
    let (_, msg) = err_of(nrrd::load(&h));
    assert_has(&msg, &["list.nhdr", "LIST", "not supported"]);

    let h = dir.path().join("numbered.nhdr");
    write(&h, b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: slice%03d.raw 1 2 1\n");
    let (_, msg) = err_of(nrrd::load(&h));
    assert_has(&msg, &["numbered.nhdr", "slice%03d.raw", "not supported"]);
}

#[test]
fn byte_skip_and_line_skip_position_the_data() {
    let dir = tempfile::tempdir().unwrap();
    let want = sample(ScalarType::I32, 8);
    let mut data = b"first line\nsecond line\n".to_vec();
    data.extend([0xAB; 5]);
    data.extend(le_bytes(&want));
    write(&dir.path().join("skip.raw"), &data);
    let h = dir.path().join("skip.nhdr");
    write(
        &h,
        b"NRRD0004\ntype: int32\ndimension: 3\nsizes: 2 2 2\nendian: little\nencoding: raw\nline skip: 2\nbyte skip: 5\ndata file: skip.raw\n",
    );
    assert_eq!(nrrd::load(&h).unwrap().data, want);

    // -1: the data are the file's last bytes, whatever precedes them.
    let h = dir.path().join("tail.nhdr");
    write(
        &h,
        b"NRRD0004\ntype: int32\ndimension: 3\nsizes: 2 2 2\nendian: little\nencoding: raw\nbyte skip: -1\ndata file: skip.raw\n",
    );
    assert_eq!(nrrd::load(&h).unwrap().data, want);

    let h = dir.path().join("neg.nhdr");
    write(
        &h,
        b"NRRD0004\ntype: int32\ndimension: 3\nsizes: 2 2 2\nendian: little\nencoding: raw\nbyte skip: -2\ndata file: skip.raw\n",
    );
    let (_, msg) = err_of(nrrd::load(&h));
    assert_has(&msg, &["neg.nhdr", "byte skip", "-2"]);

    let h = dir.path().join("gzneg.nhdr");
    write(&h, b"NRRD0004\ntype: int32\ndimension: 3\nsizes: 2 2 2\nendian: little\nencoding: gzip\nbyte skip: -1\ndata file: skip.raw\n");
    let (_, msg) = err_of(nrrd::load(&h));
    assert_has(&msg, &["gzneg.nhdr", "byte skip: -1", "raw"]);
}

// ---------------------------------------------------------------- header features

#[test]
fn comments_key_values_and_unknown_fields_are_ignored() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("extras.nrrd");
    attached(
        &p,
        "# a comment: type: double\nType: uchar\ncontent: a: b\nmodality:=CT\nkinds: domain domain domain\n\
         centers: cell cell cell\nspace: right-anterior-superior\nspace origin: (0,0,0)\nold min: 3\n\
         dimension: 3\r\nsizes: 2 1 1\nencoding: raw",
        &[4, 5],
    );
    let v = nrrd::load(&p).unwrap();
    assert_eq!(v.data, VoxelData::U8(vec![4, 5]));
}

#[test]
fn space_directions_give_spacing_when_spacings_is_absent() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("dirs.nrrd");
    attached(
        &p,
        "type: uchar\ndimension: 3\nsizes: 1 1 1\nspace: left-posterior-superior\n\
         space directions: (0,0.5,0) (3, 4, 0) (0,0,-2)\nencoding: raw",
        &[1],
    );
    assert_eq!(nrrd::load(&p).unwrap().spacing, [0.5, 5.0, 2.0]);
}

#[test]
fn ascii_encoding_decodes() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("text.nrrd");
    attached(&p, "type: float\ndimension: 3\nsizes: 2 2 1\nencoding: ascii", b"1.5 -2\n3e2\t0.25\n");
    assert_eq!(nrrd::load(&p).unwrap().data, VoxelData::F32(vec![1.5, -2.0, 300.0, 0.25]));

    let q = dir.path().join("short_text.nrrd");
    attached(&q, "type: short\ndimension: 3\nsizes: 2 2 1\nencoding: text", b"1 2 3\n");
    let (_, msg) = err_of(nrrd::load(&q));
    assert_has(&msg, &["short_text.nrrd", "expected 4 values", "found 3"]);
}

// ---------------------------------------------------------------- errors

#[test]
fn raw_size_mismatch_names_file_and_sizes() {
    let dir = tempfile::tempdir().unwrap();
    let spec = RawSpec { dims: [4, 4, 4], scalar: ScalarType::U16, endian: Endian::Little, spacing: [1.0; 3], header_bytes: 0 };
    let short = dir.path().join("short.raw");
    write(&short, &[0u8; 100]);
    let (_, msg) = err_of(raw::load(&short, &spec));
    assert_has(&msg, &["short.raw", "expected 128 bytes", "4x4x4", "u16", "found 100 bytes"]);

    let long = dir.path().join("long.raw.gz");
    write(&long, &gzip(&[0u8; 200]));
    let (_, msg) = err_of(raw::load(&long, &spec));
    assert_has(&msg, &["long.raw.gz", "expected 128 bytes", "4x4x4", "u16", "found 200 bytes"]);
}

#[test]
fn nrrd_size_mismatch_names_data_file_and_sizes() {
    let dir = tempfile::tempdir().unwrap();
    write(&dir.path().join("small.raw"), &[0u8; 7]);
    let h = dir.path().join("small.nhdr");
    write(&h, b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: small.raw\n");
    let (_, msg) = err_of(nrrd::load(&h));
    assert_has(&msg, &["small.raw", "small.nhdr", "expected 8 bytes", "2x2x2", "u8", "found 7 bytes"]);

    let p = dir.path().join("long.nrrd");
    attached(&p, "type: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw", &[0u8; 9]);
    let (_, msg) = err_of(nrrd::load(&p));
    assert_has(&msg, &["long.nrrd", "expected 8 bytes", "found 9 bytes"]);
}

#[test]
fn truncated_gzip_is_an_error_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let full = gzip(&le_bytes(&sample(ScalarType::F64, 10 * 10 * 10)));
    for cut in [full.len() / 2, full.len() - 4, 12] {
        let data = dir.path().join("cut.raw.gz");
        write(&data, &full[..cut]);
        let h = dir.path().join("cut.nhdr");
        write(
            &h,
            b"NRRD0004\ntype: double\ndimension: 3\nsizes: 10 10 10\nendian: little\nencoding: gzip\ndata file: cut.raw.gz\n",
        );
        let (e, msg) = err_of(nrrd::load(&h));
        assert!(matches!(e, Error::Format { .. }), "{e:?}");
        assert_has(&msg, &["cut.raw.gz", "gzip stream is truncated or corrupt"]);

        let spec =
            RawSpec { dims: [10, 10, 10], scalar: ScalarType::F64, endian: Endian::Little, spacing: [1.0; 3], header_bytes: 0 };
        let (_, msg) = err_of(raw::load(&data, &spec));
        assert_has(&msg, &["cut.raw.gz", "gzip stream is truncated or corrupt"]);
    }

    // Not gzip at all behind a gzip encoding.
    let p = dir.path().join("notgz.nrrd");
    attached(&p, "type: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: gzip", &[1, 2, 3, 4, 5, 6, 7, 8]);
    let (_, msg) = err_of(nrrd::load(&p));
    assert_has(&msg, &["notgz.nrrd", "gzip stream is truncated or corrupt"]);

    // A flipped byte inside the deflate data (or its CRC) is caught too.
    let mut flipped = full.clone();
    let mid = flipped.len() / 2;
    flipped[mid] ^= 0xFF;
    let q = dir.path().join("flipped.nrrd");
    attached(&q, "type: double\ndimension: 3\nsizes: 10 10 10\nendian: little\nencoding: gzip", &flipped);
    let (_, msg) = err_of(nrrd::load(&q));
    assert!(msg.contains("gzip stream is truncated or corrupt") || msg.contains("data size mismatch"), "{msg}");
    assert_has(&msg, &["flipped.nrrd"]);
}

#[test]
fn nan_voxel_is_an_error_with_its_position() {
    let dir = tempfile::tempdir().unwrap();
    let mut v = vec![0.5f32; 4 * 4 * 4];
    v[1 + 4 * (2 + 4 * 3)] = f32::NAN;
    let p = dir.path().join("nan.nrrd");
    attached(&p, "type: float\ndimension: 3\nsizes: 4 4 4\nendian: little\nencoding: raw", &le_bytes(&VoxelData::F32(v)));
    let (_, msg) = err_of(nrrd::load(&p));
    assert_has(&msg, &["nan.nrrd", "voxel (1, 2, 3) is NaN"]);

    let q = dir.path().join("nan_text.nrrd");
    attached(&q, "type: double\ndimension: 3\nsizes: 2 1 1\nencoding: ascii", b"1 nan\n");
    let (_, msg) = err_of(nrrd::load(&q));
    assert_has(&msg, &["nan_text.nrrd", "voxel (1, 0, 0) is NaN"]);
}

#[test]
fn zero_dim_is_rejected() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("zero.nrrd");
    attached(&p, "type: uchar\ndimension: 3\nsizes: 4 0 4\nencoding: raw", &[]);
    let (_, msg) = err_of(nrrd::load(&p));
    assert_has(&msg, &["zero.nrrd", "zero or negative size 0"]);

    let p = dir.path().join("negsize.nrrd");
    attached(&p, "type: uchar\ndimension: 3\nsizes: 4 -3 4\nencoding: raw", &[]);
    let (_, msg) = err_of(nrrd::load(&p));
    assert_has(&msg, &["negsize.nrrd", "zero or negative size -3"]);

    let r = dir.path().join("zero.raw");
    write(&r, &[]);
    let spec = RawSpec { dims: [4, 0, 4], scalar: ScalarType::U8, endian: Endian::Little, spacing: [1.0; 3], header_bytes: 0 };
    let (_, msg) = err_of(raw::load(&r, &spec));
    assert_has(&msg, &["zero.raw", "zero axis"]);
}

#[test]
fn negative_spacing_is_rejected() {
    let dir = tempfile::tempdir().unwrap();
    for (name, spacings, shown) in [
        ("neg.nrrd", "1 -0.5 1", "-0.5"),
        ("zero_sp.nrrd", "1 1 0", "found 0"),
        ("nan_sp.nrrd", "nan 1 1", "NaN"),
        ("inf_sp.nrrd", "1 inf 1", "inf"),
    ] {
        let p = dir.path().join(name);
        attached(&p, &format!("type: uchar\ndimension: 3\nsizes: 1 1 1\nspacings: {spacings}\nencoding: raw"), &[0]);
        let (_, msg) = err_of(nrrd::load(&p));
        assert_has(&msg, &[name, "spacing", "must be finite and > 0", shown]);
    }
    let r = dir.path().join("neg.raw");
    write(&r, &[0]);
    let spec =
        RawSpec { dims: [1, 1, 1], scalar: ScalarType::U8, endian: Endian::Little, spacing: [1.0, 1.0, -2.0], header_bytes: 0 };
    let (_, msg) = err_of(raw::load(&r, &spec));
    assert_has(&msg, &["neg.raw", "must be finite and > 0", "-2"]);
}

#[test]
fn unknown_encoding_is_named() {
    let dir = tempfile::tempdir().unwrap();
    for (enc, problem) in [("bzip2", "not supported"), ("hex", "not supported"), ("zstd-ish", "unknown encoding")] {
        let p = dir.path().join(format!("enc_{enc}.nrrd"));
        attached(&p, &format!("type: uchar\ndimension: 3\nsizes: 1 1 1\nencoding: {enc}"), &[0]);
        let (_, msg) = err_of(nrrd::load(&p));
        assert_has(&msg, &[&format!("enc_{enc}.nrrd"), enc, problem]);
    }
}

#[test]
fn unknown_type_is_named() {
    let dir = tempfile::tempdir().unwrap();
    for (ty, problem) in [("quaternion", "unknown type"), ("int64", "not supported"), ("block", "not supported")] {
        let p = dir.path().join("type.nrrd");
        attached(&p, &format!("type: {ty}\ndimension: 3\nsizes: 1 1 1\nencoding: raw"), &[0; 8]);
        let (_, msg) = err_of(nrrd::load(&p));
        assert_has(&msg, &["type.nrrd", ty, problem]);
    }
}

#[test]
fn missing_required_field_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let all = ["type: uchar", "dimension: 3", "sizes: 1 1 1", "encoding: raw"];
    for skip in 0..all.len() {
        let field = all[skip].split(':').next().unwrap();
        let header: Vec<&str> = all.iter().enumerate().filter(|(i, _)| *i != skip).map(|(_, l)| *l).collect();
        let p = dir.path().join(format!("no_{field}.nrrd"));
        attached(&p, &header.join("\n"), &[0]);
        let (_, msg) = err_of(nrrd::load(&p));
        assert_has(&msg, &[&format!("no_{field}.nrrd"), "missing required field", &format!("`{field}`")]);
    }

    // Byte order matters only for multi-byte types.
    let p = dir.path().join("no_endian.nrrd");
    attached(&p, "type: ushort\ndimension: 3\nsizes: 1 1 1\nencoding: raw", &[0, 0]);
    let (_, msg) = err_of(nrrd::load(&p));
    assert_has(&msg, &["no_endian.nrrd", "`endian` is required", "u16"]);
}

#[test]
fn sizes_must_match_a_dimension_of_3() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("mismatch.nrrd");
    attached(&p, "type: uchar\ndimension: 3\nsizes: 2 2\nencoding: raw", &[0; 4]);
    let (_, msg) = err_of(nrrd::load(&p));
    assert_has(&msg, &["mismatch.nrrd", "sizes has 2 values", "dimension is 3"]);

    for d in [1, 2, 4] {
        let p = dir.path().join(format!("dim{d}.nrrd"));
        let sizes = vec!["1"; d].join(" ");
        attached(&p, &format!("type: uchar\ndimension: {d}\nsizes: {sizes}\nencoding: raw"), &[0]);
        let (_, msg) = err_of(nrrd::load(&p));
        assert_has(&msg, &[&format!("dim{d}.nrrd"), &format!("dimension {d} is not supported")]);
    }
}

#[test]
fn bogus_sizes_do_not_allocate_or_overflow() {
    let dir = tempfile::tempdir().unwrap();
    // ~2^96 bytes: the product itself overflows.
    let p = dir.path().join("huge.nrrd");
    attached(&p, "type: double\ndimension: 3\nsizes: 4294967295 4294967295 4294967295\nendian: little\nencoding: raw", &[0; 8]);
    let (_, msg) = err_of(nrrd::load(&p));
    assert_has(&msg, &["huge.nrrd", "too large"]);

    // ~1 TB claimed over 8 bytes: a size mismatch, found quickly.
    let p = dir.path().join("big.nrrd");
    attached(&p, "type: uchar\ndimension: 3\nsizes: 10000 10000 10000\nencoding: gzip", &gzip(&[0; 8]));
    let (_, msg) = err_of(nrrd::load(&p));
    assert_has(&msg, &["big.nrrd", "expected 1000000000000 bytes", "found 8 bytes"]);

    let p = dir.path().join("toolarge.nrrd");
    attached(&p, "type: uchar\ndimension: 3\nsizes: 1 1 99999999999\nencoding: raw", &[0]);
    let (_, msg) = err_of(nrrd::load(&p));
    assert_has(&msg, &["toolarge.nrrd", "too large"]);
}

#[test]
fn malformed_headers_are_errors_never_panics() {
    let dir = tempfile::tempdir().unwrap();
    let good = "NRRD0004\ntype: short\ndimension: 3\nsizes: 2 2 2\nspacings: 1 1 1\nspace directions: (1,0,0) (0,1,0) (0,0,1)\nendian: big\nencoding: raw\nbyte skip: 0\nline skip: 0\n\n";
    let mut file = good.as_bytes().to_vec();
    file.extend([1u8; 16]);
    let p = dir.path().join("fuzz.nrrd");
    write(&p, &file);
    nrrd::load(&p).unwrap();

    // Every truncation, and every single-byte replacement by a few nasty bytes, must return.
    for cut in 0..file.len() {
        write(&p, &file[..cut]);
        let _ = nrrd::load(&p);
    }
    for i in 0..good.len() {
        for b in [b':', b'\n', b'(', b')', b'-', b'9', 0xFF, b' ', b'='] {
            let mut f = file.clone();
            f[i] = b;
            write(&p, &f);
            let _ = nrrd::load(&p);
        }
    }

    // A binary file without any newline.
    write(&p, &vec![0xA5u8; 3 << 20]);
    let (_, msg) = err_of(nrrd::load(&p));
    assert_has(&msg, &["fuzz.nrrd", "missing NRRD magic"]);
    // A header whose blank line never comes.
    let mut f = b"NRRD0004\ntype: uchar\n".to_vec();
    f.extend(vec![b'x'; 2 << 20]);
    write(&p, &f);
    let (_, msg) = err_of(nrrd::load(&p));
    assert_has(&msg, &["fuzz.nrrd", "longer than"]);
    // No data at all.
    write(&p, b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 1 1 1\nencoding: raw\n");
    let (_, msg) = err_of(nrrd::load(&p));
    assert_has(&msg, &["fuzz.nrrd", "no `data file`"]);
}

// ---------------------------------------------------------------- shared data

#[derive(serde::Deserialize)]
struct ManifestEntry {
    name: String,
    dims: [u32; 3],
    dtype: String,
    spacing: [f64; 3],
    sha256: String,
    min: f64,
    max: f64,
    header: String,
}

#[test]
fn shared_volumes_match_manifest() {
    let Some(dir) = shared_volumes_dir() else { return };
    let manifest = dir.join("MANIFEST.json");
    let text = std::fs::read_to_string(&manifest).unwrap_or_else(|e| panic!("{}: {e}", manifest.display()));
    let entries: Vec<ManifestEntry> = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", manifest.display()));
    assert!(!entries.is_empty(), "{} lists no volumes", manifest.display());
    for m in &entries {
        let v = nrrd::load(&dir.join(&m.header)).unwrap_or_else(|e| panic!("{}: {e}", m.name));
        assert_eq!(v.dims, m.dims, "{}: dims", m.name);
        assert_eq!(v.spacing, m.spacing, "{}: spacing", m.name);
        let ty = ScalarType::parse(&m.dtype).unwrap_or_else(|| panic!("{}: dtype {}", m.name, m.dtype));
        assert_eq!(v.data.scalar_type(), ty, "{}: type", m.name);
        assert_eq!(v.range, [m.min, m.max], "{}: min/max", m.name);
        let digest: String = Sha256::digest(le_bytes(&v.data)).iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(digest, m.sha256, "{}: sha256 of the decoded little-endian bytes", m.name);
    }
}
