//! Raw volume files (headerless voxels, optionally gzipped) and the payload reader NRRD shares.
//!
//! Limits: one file per volume, 3-D only; the byte count must match dims * type size exactly.
//! `header_bytes` / NRRD `byte skip` count decompressed bytes, as teem does for gzip.

pub(crate) use super::check_dims_and_spacing;
use super::{Endian, ScalarType, Volume, VoxelData};
use crate::error::{Error, Result};
use std::fs::File;
use std::io::{self, BufRead, BufReader, IsTerminal, Read};
use std::path::Path;

/// How to read a headerless volume file: the scene file gives these, the file says nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct RawSpec {
    pub dims: [u32; 3],
    pub scalar: ScalarType,
    pub endian: Endian,
    pub spacing: [f64; 3],
    /// Bytes to skip before the voxels (after gunzip for `.gz` files).
    pub header_bytes: u64,
}

/// Payloads above this get a progress bar (when stderr is a terminal): smaller ones load in well
/// under a second, and a bar that flashes by is noise.
const PROGRESS_MIN_BYTES: usize = 32 << 20;

/// The first allocation is capped so that a bogus header claiming terabytes costs nothing; the
/// buffer grows only as real bytes arrive.
const INITIAL_CAPACITY_CAP: usize = 256 << 20;

/// After a payload turns out too long (reading stops one byte past the expected size), at most
/// this many further bytes are counted, not stored, so that the message can say how long a
/// slightly long file is; a gzip bomb costs at most this much inflating past the expected size.
const OVERRUN_COUNT_CAP: u64 = 1 << 20;

/// Most bytes skipped before the data (`header_bytes`, NRRD `byte skip`): 2^32, past any header
/// a format puts before its voxels, and a few seconds of reading or inflating, so that an endless
/// source (a device, a gzip bomb) cannot keep a skip running for hours.
pub const MAX_SKIP_BYTES: u64 = 1 << 32;

/// Loads a headerless volume: `.gz` names are gunzipped on the fly.
pub fn load(path: &Path, spec: &RawSpec) -> Result<Volume> {
    load_with(path, spec, None)
}

/// `load`, replacing NaN voxels by `nan` when given (a scene's `nan = <value>`).
pub fn load_with(path: &Path, spec: &RawSpec, nan: Option<f64>) -> Result<Volume> {
    // Checked before reading so that a bad scene does not cost a read of a large file.
    check_dims_and_spacing(path, spec.dims, spec.spacing)?;
    let expected = expected_bytes(path, spec.dims, spec.scalar)?;
    let gzip = has_gz_extension(path);
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    let what = format!("dims {} of {}", dims_str(spec.dims), spec.scalar.name());
    let bytes = read_payload_from(path, BufReader::new(file), gzip, spec.header_bytes, expected, &what)?;
    let data = decode(spec.scalar, spec.endian, bytes);
    Volume::new_with_nan(path, spec.dims, spec.spacing, data, nan)
}

/// Reads exactly `expected_bytes` after skipping `skip` (decompressed) bytes; a shorter or longer
/// payload, or a gzip stream that is truncated or corrupt, is an `Error::format` naming `path`.
pub fn read_payload(path: &Path, gzip: bool, skip: u64, expected_bytes: usize) -> Result<Vec<u8>> {
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    read_payload_from(path, BufReader::new(file), gzip, skip, expected_bytes, "")
}

/// `read_payload` on an already positioned reader (NRRD attached data, line-skipped files);
/// `what` (e.g. "dims 4x4x4 of u16") goes into the size-mismatch message when not empty.
pub(crate) fn read_payload_from<R: BufRead>(
    path: &Path,
    reader: R,
    gzip: bool,
    skip: u64,
    expected_bytes: usize,
    what: &str,
) -> Result<Vec<u8>> {
    if skip > MAX_SKIP_BYTES {
        return Err(Error::format(
            path,
            format!("{skip} bytes to skip before the data is over the limit of {MAX_SKIP_BYTES} (2^32)"),
        ));
    }
    let gz = if gzip { " (decompressed)" } else { "" };
    let read_err = |e: io::Error, done: usize| -> Error {
        if e.kind() == io::ErrorKind::OutOfMemory {
            Error::format(path, format!("cannot allocate memory for the {expected_bytes} bytes of data ({done} read)"))
        } else if gzip {
            Error::format(
                path,
                format!(
                    "gzip stream is truncated or corrupt after {done} of the {expected_bytes} expected bytes (decompressed): {e}"
                ),
            )
        } else {
            Error::io(path, e)
        }
    };
    // Multi-member: `cat a.gz b.gz` is one valid gzip file (RFC 1952), and NRRD allows it.
    let mut stream: Box<dyn Read + '_> =
        if gzip { Box::new(flate2::bufread::MultiGzDecoder::new(reader)) } else { Box::new(reader) };

    if skip > 0 {
        let skipped = io::copy(&mut (&mut stream).take(skip), &mut io::sink()).map_err(|e| read_err(e, 0))?;
        if skipped < skip {
            return Err(Error::format(
                path,
                format!("file ends after {skipped} bytes{gz}, inside the {skip} bytes to skip before the data"),
            ));
        }
    }

    let bar = (expected_bytes > PROGRESS_MIN_BYTES && io::stderr().is_terminal()).then(|| {
        let bar = indicatif::ProgressBar::with_draw_target(Some(expected_bytes as u64), indicatif::ProgressDrawTarget::stderr());
        if let Ok(style) = indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {bytes}/{total_bytes} ({eta})") {
            bar.set_style(style.progress_chars("=> "));
        }
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        bar.set_message(format!("reading {name}"));
        bar
    });
    if let Some(bar) = &bar {
        stream = Box::new(bar.wrap_read(stream));
    }

    let cap = (expected_bytes as u64).saturating_add(1);
    let mut buf = Vec::new();
    buf.try_reserve_exact(expected_bytes.min(INITIAL_CAPACITY_CAP))
        .map_err(|_| Error::format(path, format!("cannot allocate {expected_bytes} bytes for the data")))?;
    // +1 so that a payload longer than expected is seen without reading all of it. The buffer
    // grows only as bytes arrive, and fallibly: `read_to_end` reports a failed allocation.
    let read = (&mut stream).take(cap).read_to_end(&mut buf);
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    read.map_err(|e| read_err(e, buf.len()))?;

    if buf.len() != expected_bytes {
        let found = if buf.len() > expected_bytes {
            // Errors past the expected length are ignored: the size is what is wrong.
            let more = io::copy(&mut (&mut stream).take(OVERRUN_COUNT_CAP), &mut io::sink()).unwrap_or(0);
            let total = buf.len() as u64 + more;
            if more >= OVERRUN_COUNT_CAP {
                format!("at least {total} bytes")
            } else {
                format!("{total} bytes")
            }
        } else {
            format!("{} bytes", buf.len())
        };
        let skipped = if skip > 0 { format!(" after skipping {skip}") } else { String::new() };
        let what = if what.is_empty() { String::new() } else { format!(" for {what}") };
        return Err(Error::format(
            path,
            format!("data size mismatch: expected {expected_bytes} bytes{what}, found {found}{gz}{skipped}"),
        ));
    }
    Ok(buf)
}

/// `dims * size` in bytes, refusing sizes over `MAX_VOXELS` or that overflow (only a bogus
/// header or a typo gets there), before anything is allocated or read.
pub(crate) fn expected_bytes(path: &Path, dims: [u32; 3], ty: ScalarType) -> Result<usize> {
    super::volume_bytes(path, dims, ty)
}

/// `VoxelData::from_bytes`, but u8 takes the buffer as is: no second copy of the largest volumes.
pub(crate) fn decode(ty: ScalarType, endian: Endian, bytes: Vec<u8>) -> VoxelData {
    match ty {
        ScalarType::U8 => VoxelData::U8(bytes),
        _ => VoxelData::from_bytes(ty, endian, &bytes),
    }
}

pub(crate) fn dims_str(dims: [u32; 3]) -> String {
    format!("{}x{}x{}", dims[0], dims[1], dims[2])
}

fn has_gz_extension(path: &Path) -> bool {
    path.extension().is_some_and(|e| e.eq_ignore_ascii_case("gz"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn gz(bytes: &[u8]) -> Vec<u8> {
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
        e.write_all(bytes).unwrap();
        e.finish().unwrap()
    }

    #[test]
    fn payload_exact_length_is_returned() {
        let data: Vec<u8> = (0..=255).collect();
        let got = read_payload_from(Path::new("x"), &data[..], false, 0, 256, "").unwrap();
        assert_eq!(got, data);
    }

    #[test]
    fn payload_too_long_reports_true_length() {
        let data = [7u8; 100];
        let e = read_payload_from(Path::new("x.raw"), &data[..], false, 10, 50, "dims 5x5x2 of u8").unwrap_err().to_string();
        assert!(e.contains("expected 50 bytes for dims 5x5x2 of u8, found 90 bytes"), "{e}");
    }

    #[test]
    fn gzip_skip_counts_decompressed_bytes() {
        let mut data = vec![0xEEu8; 5];
        data.extend(1..=8u8);
        let got = read_payload_from(Path::new("x.gz"), &gz(&data)[..], true, 5, 8, "").unwrap();
        assert_eq!(got, (1..=8u8).collect::<Vec<_>>());
    }

    #[test]
    fn skip_past_end_is_an_error() {
        let e = read_payload_from(Path::new("x.raw"), &[1u8, 2][..], false, 9, 1, "").unwrap_err().to_string();
        assert!(e.contains("inside the 9 bytes to skip"), "{e}");
    }

    #[test]
    fn corrupt_gzip_is_a_format_error() {
        let mut z = gz(&[5u8; 1000]);
        let n = z.len();
        z.truncate(n / 2);
        let e = read_payload_from(Path::new("x.gz"), &z[..], true, 0, 1000, "").unwrap_err();
        assert!(matches!(e, Error::Format { .. }), "{e:?}");
        assert!(e.to_string().contains("gzip stream is truncated or corrupt"), "{e}");
    }

    #[test]
    fn overflowing_dims_are_refused() {
        let e = expected_bytes(Path::new("x"), [u32::MAX; 3], ScalarType::F64).unwrap_err();
        assert!(e.to_string().contains("too large"), "{e}");
    }

    #[test]
    fn huge_expected_size_does_not_allocate_it() {
        // A header claiming ~1 TB over a 3-byte payload must fail on size, not on allocation.
        let e = read_payload_from(Path::new("x"), &[1u8, 2, 3][..], false, 0, 1 << 40, "").unwrap_err().to_string();
        assert!(e.contains("found 3 bytes"), "{e}");
    }
}
