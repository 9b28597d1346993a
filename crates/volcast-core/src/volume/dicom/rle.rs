//! RLE Lossless (DICOM PS3.5 Annex G), decoded here rather than by dicom-pixeldata 0.10, whose
//! decoder refuses 32 bits allocated (the RT dose grids) and panics on a short segment. One
//! fragment per frame: a 64-byte header (segment count, 15 offsets), then one PackBits segment
//! per sample byte, most significant byte first.

use crate::error::{Error, Result};
use std::path::Path;

/// Decodes one frame's fragment into `rows * cols` samples of `bytes` bytes each, in
/// little-endian order; every offset and run is checked against the fragment's length.
pub(super) fn decode_frame(path: &Path, frame: usize, fragment: &[u8], pixels: usize, bytes: usize) -> Result<Vec<u8>> {
    let bad = |msg: String| Error::format(path, format!("RLE frame {frame}: {msg}"));
    if fragment.len() < 64 {
        return Err(bad(format!("{} bytes, shorter than the 64-byte RLE header", fragment.len())));
    }
    let word =
        |i: usize| u32::from_le_bytes([fragment[4 * i], fragment[4 * i + 1], fragment[4 * i + 2], fragment[4 * i + 3]]) as usize;
    let segments = word(0);
    if segments != bytes {
        return Err(bad(format!("{segments} segments for {bytes}-byte samples (one segment per byte expected)")));
    }
    let mut out = vec![0u8; pixels * bytes];
    for s in 0..segments {
        let start = word(1 + s);
        let end = if s + 1 < segments { word(2 + s) } else { fragment.len() };
        if start < 64 || start > end || end > fragment.len() {
            return Err(bad(format!("segment {s} spans bytes {start}..{end} of a {}-byte fragment", fragment.len())));
        }
        let plane = packbits(&fragment[start..end], pixels)
            .ok_or_else(|| bad(format!("segment {s} decodes to fewer than {pixels} bytes (truncated or corrupt)")))?;
        // Segment 0 holds the most significant byte: it goes last in little-endian order.
        let byte = bytes - 1 - s;
        for (k, v) in plane.into_iter().enumerate() {
            out[k * bytes + byte] = v;
        }
    }
    Ok(out)
}

/// PackBits: a header byte n of 0..=127 copies the next n + 1 bytes, -127..=-1 repeats the
/// next byte 1 - n times, -128 does nothing. None if the data end before `want` bytes.
fn packbits(data: &[u8], want: usize) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(want);
    let mut i = 0;
    while out.len() < want {
        let n = *data.get(i)? as i8;
        i += 1;
        if n >= 0 {
            let len = n as usize + 1;
            out.extend_from_slice(data.get(i..i + len)?);
            i += len;
        } else if n != -128 {
            let v = *data.get(i)?;
            i += 1;
            out.extend(std::iter::repeat_n(v, 1 + (-(n as i16)) as usize));
        }
    }
    out.truncate(want);
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn packbits_literals_and_runs() {
        // 2 literals, a run of 4 sevens, a no-op, 1 literal.
        let data = [1u8, 10, 11, 0xFD, 7, 0x80, 0, 99];
        assert_eq!(packbits(&data, 7), Some(vec![10, 11, 7, 7, 7, 7, 99]));
        assert_eq!(packbits(&data[..4], 7), None);
    }

    #[test]
    fn frame_reassembles_bytes_msb_first() {
        let mut f = vec![0u8; 64];
        f[0] = 2;
        f[4] = 64;
        f[8] = 67;
        f.extend([1, 0x12, 0x34]); // segment 0: high bytes
        f.extend([1, 0x56, 0x78]); // segment 1: low bytes
        let out = decode_frame(Path::new("x.dcm"), 0, &f, 2, 2).unwrap();
        assert_eq!(out, [0x56, 0x12, 0x78, 0x34]);
        let e = decode_frame(Path::new("x.dcm"), 3, &f[..66], 2, 2).unwrap_err().to_string();
        assert!(e.contains("x.dcm") && e.contains("RLE frame 3"), "{e}");
    }
}
