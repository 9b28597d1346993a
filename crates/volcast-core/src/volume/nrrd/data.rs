//! Reading a NRRD's samples once its header is parsed: the raw, gzip (multi-member) and ASCII
//! encodings, byte and line skips, each stopping at the expected size plus one so a short, long
//! or endless source is reported, never read to the end. Split from `nrrd/mod.rs` (the header).

use super::*;

/// Positions `reader` past `line skip` lines and the byte skip, then decodes the samples.
#[allow(clippy::too_many_arguments)]
pub(super) fn read_samples<R: BufRead + Seek>(
    data_path: &Path,
    mut reader: R,
    scalar: ScalarType,
    endian: Endian,
    encoding: Encoding,
    dims: [u32; 3],
    byte_skip: ByteSkip,
    line_skip: u64,
    what: &str,
) -> Result<VoxelData> {
    let expected = expected_bytes(data_path, dims, scalar)?;
    if let ByteSkip::Bytes(n) = byte_skip {
        if n > MAX_SKIP_BYTES {
            return Err(Error::format(data_path, format!("byte skip: {n} is over the limit of {MAX_SKIP_BYTES} (2^32) bytes")));
        }
    }
    skip_lines(data_path, &mut reader, line_skip)?;
    let skip = match byte_skip {
        ByteSkip::Bytes(n) => n,
        ByteSkip::FromEnd => {
            let here = reader.stream_position().map_err(|e| Error::io(data_path, e))?;
            let end = reader.seek(SeekFrom::End(0)).map_err(|e| Error::io(data_path, e))?;
            let available = end.saturating_sub(here);
            if available < expected as u64 {
                return Err(Error::format(
                    data_path,
                    format!("data size mismatch: expected {expected} bytes for {what}, found {available} bytes"),
                ));
            }
            reader.seek(SeekFrom::End(-(expected as i64))).map_err(|e| Error::io(data_path, e))?;
            0
        }
    };
    match encoding {
        Encoding::Raw | Encoding::Gzip => {
            let gzip = encoding == Encoding::Gzip;
            let bytes = read_payload_from(data_path, reader, gzip, skip, expected, what)?;
            Ok(decode(scalar, endian, bytes))
        }
        Encoding::Ascii => {
            io::copy(&mut (&mut reader).take(skip), &mut io::sink()).map_err(|e| Error::io(data_path, e))?;
            let count = expected / scalar.size();
            read_ascii(data_path, reader, scalar, count, what)
        }
    }
}

/// Skips `lines` lines, at most `MAX_HEADER` bytes in all: line skip passes a text header before
/// the data, and an endless source without newlines must not keep it reading.
pub(super) fn skip_lines<R: BufRead>(path: &Path, reader: &mut R, lines: u64) -> Result<()> {
    let mut total = 0usize;
    for done in 0..lines {
        // Line content is not kept: a binary "line" may be arbitrarily long.
        loop {
            if total > MAX_HEADER {
                return Err(Error::format(
                    path,
                    format!("line skip of {lines}: {done} lines pass over {MAX_HEADER} bytes; not a text header"),
                ));
            }
            let buf = reader.fill_buf().map_err(|e| Error::io(path, e))?;
            if buf.is_empty() {
                return Err(Error::format(path, format!("file ends after {done} lines, inside the line skip of {lines}")));
            }
            match buf.iter().position(|&b| b == b'\n') {
                Some(i) => {
                    reader.consume(i + 1);
                    total += i + 1;
                    break;
                }
                None => {
                    let n = buf.len();
                    reader.consume(n);
                    total += n;
                }
            }
        }
    }
    Ok(())
}

/// Whitespace- (or comma-) separated text samples; exactly `count` of them.
pub(super) fn read_ascii<R: BufRead>(path: &Path, mut reader: R, ty: ScalarType, count: usize, what: &str) -> Result<VoxelData> {
    let fmt = |msg: String| Error::format(path, msg);
    let mut ints: Vec<i64> = Vec::new();
    let mut floats: Vec<f64> = Vec::new();
    let is_float = matches!(ty, ScalarType::F32 | ScalarType::F64);
    // Capped like the binary reader: the header's sizes may be bogus.
    let reserve = count.min(1 << 24);
    if is_float {
        floats.reserve(reserve)
    } else {
        ints.reserve(reserve)
    }
    let mut token = Vec::with_capacity(32);
    let mut n = 0usize;
    let mut push = |token: &[u8], n: &mut usize| -> Result<()> {
        if *n >= count {
            return Err(fmt(format!("data size mismatch: expected {count} values for {what}, found more")));
        }
        let s = std::str::from_utf8(token).unwrap_or("");
        // The header's count may be bogus: grow as values arrive, and report a failed allocation.
        let grown = if is_float { grow(&mut floats) } else { grow(&mut ints) };
        if !grown {
            return Err(fmt(format!("cannot allocate memory for {count} values for {what} ({} read)", *n)));
        }
        if is_float {
            let v: f64 = s.parse().map_err(|_| fmt(format!("value {} is not a number (value {})", shorten(s), *n)))?;
            floats.push(v);
        } else {
            let v: i64 = s.parse().map_err(|_| fmt(format!("value {} is not an integer (value {})", shorten(s), *n)))?;
            ints.push(v);
        }
        *n += 1;
        Ok(())
    };
    loop {
        let buf = reader.fill_buf().map_err(|e| Error::io(path, e))?;
        if buf.is_empty() {
            break;
        }
        let len = buf.len();
        for &b in buf {
            if b.is_ascii_whitespace() || b == b',' {
                if !token.is_empty() {
                    push(&token, &mut n)?;
                    token.clear();
                }
            } else if token.len() >= MAX_TOKEN {
                return Err(fmt(format!("value {} is longer than {MAX_TOKEN} characters", n)));
            } else {
                token.push(b);
            }
        }
        reader.consume(len);
    }
    if !token.is_empty() {
        push(&token, &mut n)?;
    }
    if n != count {
        return Err(fmt(format!("data size mismatch: expected {count} values for {what}, found {n}")));
    }
    if is_float {
        return Ok(match ty {
            ScalarType::F32 => VoxelData::F32(floats.into_iter().map(|v| v as f32).collect()),
            _ => VoxelData::F64(floats),
        });
    }
    let (lo, hi) = match ty {
        ScalarType::U8 => (u8::MIN as i64, u8::MAX as i64),
        ScalarType::I8 => (i8::MIN as i64, i8::MAX as i64),
        ScalarType::U16 => (u16::MIN as i64, u16::MAX as i64),
        ScalarType::I16 => (i16::MIN as i64, i16::MAX as i64),
        ScalarType::U32 => (u32::MIN as i64, u32::MAX as i64),
        _ => (i32::MIN as i64, i32::MAX as i64),
    };
    if let Some(i) = ints.iter().position(|v| !(lo..=hi).contains(v)) {
        return Err(fmt(format!("value {} (value {i}) is out of range for type {}", ints[i], ty.name())));
    }
    // In range by the check above, so the `as` casts are exact.
    Ok(match ty {
        ScalarType::U8 => VoxelData::U8(ints.iter().map(|&v| v as u8).collect()),
        ScalarType::I8 => VoxelData::I8(ints.iter().map(|&v| v as i8).collect()),
        ScalarType::U16 => VoxelData::U16(ints.iter().map(|&v| v as u16).collect()),
        ScalarType::I16 => VoxelData::I16(ints.iter().map(|&v| v as i16).collect()),
        ScalarType::U32 => VoxelData::U32(ints.iter().map(|&v| v as u32).collect()),
        _ => VoxelData::I32(ints.iter().map(|&v| v as i32).collect()),
    })
}

/// Makes room for one more element, doubling fallibly; false when the allocation fails.
pub(super) fn grow<T>(v: &mut Vec<T>) -> bool {
    v.len() < v.capacity() || v.try_reserve(v.len().max(1024)).is_ok()
}

/// Reads through the next `\n`, at most `limit` bytes.
pub(super) fn read_line<R: BufRead>(reader: &mut R, buf: &mut Vec<u8>, limit: usize) -> io::Result<usize> {
    reader.by_ref().take(limit as u64).read_until(b'\n', buf)
}

pub(super) fn trim_eol(line: &[u8]) -> &[u8] {
    let line = line.strip_suffix(b"\n").unwrap_or(line);
    line.strip_suffix(b"\r").unwrap_or(line)
}
