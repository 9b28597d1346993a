//! NRRD volume files (NRRD0001..NRRD0005): attached or detached header, raw/gzip/ascii encoding.
//!
//! Limits: 3-D scalar volumes of 8..32-bit integers, f32 or f64; one data file (no `LIST` or
//! format-string multi-file forms); no hex or bzip2; `space directions` give only spacing (their
//! norms), orientation and origin are ignored. Every malformed input is an `Error`, never a panic.

mod data;
use super::raw::{check_dims_and_spacing, decode, dims_str, expected_bytes, read_payload_from, MAX_SKIP_BYTES};
use super::{Endian, ScalarType, Volume, VoxelData};
use crate::error::{Error, Result};
use data::*;
use std::fs::File;
use std::io::{self, BufRead, BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// A header line longer than this is not a NRRD header (binary data without a blank line, or a
/// wrong file): refusing it keeps a bogus file from being read into one huge line.
const MAX_LINE: usize = 1 << 20;
/// Likewise for the whole header.
const MAX_HEADER: usize = 16 << 20;
/// ASCII values longer than this are not numbers.
const MAX_TOKEN: usize = 256;

/// How the samples are stored.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Encoding {
    Raw,
    Gzip,
    Ascii,
}

/// Where the samples are: after the header's blank line, or in another file.
enum DataSource {
    Attached,
    Detached(PathBuf),
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ByteSkip {
    Bytes(u64),
    /// `byte skip: -1`: the data are the last bytes of the file (raw encoding only).
    FromEnd,
}

/// The header fields that decide how the samples are read and placed, as given (each checked
/// for its own syntax; `load` checks them against each other). Other fields are ignored.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Header {
    pub scalar: Option<ScalarType>,
    pub dimension: Option<usize>,
    pub sizes: Option<Vec<i64>>,
    pub encoding: Option<Encoding>,
    pub endian: Option<Endian>,
    pub spacings: Option<Vec<f64>>,
    /// Norms of the `space directions` vectors; `None` entries are non-spatial axes.
    pub direction_norms: Option<Vec<Option<f64>>>,
    pub byte_skip: Option<ByteSkip>,
    pub line_skip: Option<u64>,
    pub data_file: Option<String>,
}

/// Reads a header from `reader` (magic line through the blank line or the end) without touching
/// any data; `path` names it in errors. Returns the fields and whether a blank line ended the
/// header (the data follow it). Every malformed header is an `Error`, never a panic.
pub fn parse_header<R: BufRead>(path: &Path, reader: &mut R) -> Result<(Header, bool)> {
    read_header(path, reader)
}

/// Loads a `.nrrd` (attached) or `.nhdr` (detached) volume.
pub fn load(path: &Path) -> Result<Volume> {
    load_with(path, None)
}

/// `load`, replacing NaN voxels by `nan` when given (a scene's `nan = <value>`).
pub fn load_with(path: &Path, nan: Option<f64>) -> Result<Volume> {
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    let mut reader = BufReader::new(file);
    let (mut fields, ended_by_blank_line) = read_header(path, &mut reader)?;

    let fmt = |msg: String| Error::format(path, msg);
    let scalar = fields.scalar.ok_or_else(|| fmt(missing("type")))?;
    let dimension = fields.dimension.ok_or_else(|| fmt(missing("dimension")))?;
    let sizes = fields.sizes.take().ok_or_else(|| fmt(missing("sizes")))?;
    let encoding = fields.encoding.ok_or_else(|| fmt(missing("encoding")))?;
    if dimension != 3 {
        return Err(fmt(format!("dimension {dimension} is not supported: volumes need dimension 3")));
    }
    if sizes.len() != dimension {
        return Err(fmt(format!("sizes has {} values ({}) but dimension is {dimension}", sizes.len(), join(&sizes))));
    }
    let mut dims = [0u32; 3];
    for (d, &s) in dims.iter_mut().zip(&sizes) {
        *d = match u32::try_from(s) {
            Ok(v) if v > 0 => v,
            _ if s <= 0 => return Err(fmt(format!("sizes {} has a zero or negative size {s}", join(&sizes)))),
            _ => return Err(fmt(format!("sizes {}: size {s} is too large", join(&sizes)))),
        };
    }
    let spacing = spacing(path, &fields, dimension)?;
    check_dims_and_spacing(path, dims, spacing)?;
    // The size limit, before the data file is opened or a byte of data read.
    expected_bytes(path, dims, scalar)?;
    let endian = match (fields.endian, scalar.size(), encoding) {
        (Some(e), _, _) => e,
        // Byte order is moot for single bytes and for text.
        (None, 1, _) | (None, _, Encoding::Ascii) => Endian::Little,
        (None, _, _) => {
            return Err(fmt(format!(
                "field `endian` is required for type {} with encoding {}",
                scalar.name(),
                encoding_name(encoding)
            )))
        }
    };
    let byte_skip = fields.byte_skip.unwrap_or(ByteSkip::Bytes(0));
    if byte_skip == ByteSkip::FromEnd && encoding != Encoding::Raw {
        return Err(fmt(format!(
            "byte skip: -1 (data at the end of the file) needs encoding raw, not {}",
            encoding_name(encoding)
        )));
    }
    let line_skip = fields.line_skip.unwrap_or(0);

    let source = match &fields.data_file {
        Some(name) => DataSource::Detached(data_file_path(path, name)),
        None if ended_by_blank_line => DataSource::Attached,
        None => return Err(fmt("no `data file` field and no blank line before attached data: the header has no data".into())),
    };
    let what = format!("dims {} of {}", dims_str(dims), scalar.name());
    let data = match source {
        DataSource::Attached => read_samples(path, reader, scalar, endian, encoding, dims, byte_skip, line_skip, &what)?,
        DataSource::Detached(data_path) => {
            // The header's reader is no longer needed; close it before opening the data.
            drop(reader);
            let file = File::open(&data_path).map_err(|e| Error::io(&data_path, e))?;
            let what = format!("{what} (data file of {})", path.display());
            read_samples(&data_path, BufReader::new(file), scalar, endian, encoding, dims, byte_skip, line_skip, &what)?
        }
    };
    Volume::new_with_nan(path, dims, spacing, data, nan)
}

/// Reads header lines up to the blank line (or the end of a detached header). Returns the fields
/// and whether a blank line ended the header, leaving `reader` at the first data byte.
fn read_header<R: BufRead>(path: &Path, reader: &mut R) -> Result<(Header, bool)> {
    let fmt = |msg: String| Error::format(path, msg);
    let mut line = Vec::new();
    let mut total = 0usize;

    // Magic first, and on a short read, so that a binary file is named as not NRRD rather than as
    // a long line.
    let n = read_line(reader, &mut line, 64).map_err(|e| Error::io(path, e))?;
    total += n;
    let magic = String::from_utf8_lossy(trim_eol(&line)).into_owned();
    let version = magic.strip_prefix("NRRD000").and_then(|v| v.parse::<u8>().ok());
    if !matches!(version, Some(1..=5)) || magic.len() != 8 {
        let shown: String = magic.chars().take(40).collect();
        return Err(fmt(format!("missing NRRD magic: the first line must be NRRD0001..NRRD0005, found {shown:?}")));
    }

    let mut fields = Header::default();
    let mut line_no = 1usize;
    loop {
        line.clear();
        let n = read_line(reader, &mut line, MAX_LINE + 1).map_err(|e| Error::io(path, e))?;
        if n == 0 {
            return Ok((fields, false));
        }
        line_no += 1;
        total += n;
        if line.len() > MAX_LINE || total > MAX_HEADER {
            return Err(fmt(format!(
                "header line {line_no} makes the header longer than {} bytes: missing blank line before the data?",
                if line.len() > MAX_LINE { MAX_LINE } else { MAX_HEADER }
            )));
        }
        let text = String::from_utf8_lossy(trim_eol(&line)).into_owned();
        if text.trim().is_empty() {
            return Ok((fields, true));
        }
        if text.starts_with('#') {
            continue;
        }
        parse_line(path, &mut fields, &text, line_no)?;
    }
}

fn parse_line(path: &Path, f: &mut Header, text: &str, line_no: usize) -> Result<()> {
    let fmt = |msg: String| Error::format(path, msg);
    let Some(colon) = text.find(':') else {
        return Err(fmt(format!("header line {line_no} ({}) is not `field: value`", shorten(text))));
    };
    let (key, rest) = text.split_at(colon);
    let rest = &rest[1..]; // `:` is one byte, so this cannot split a character.
    if rest.starts_with('=') {
        // `key:=value` pairs carry no geometry.
        return Ok(());
    }
    let key = key.trim().to_ascii_lowercase();
    let value = rest.trim();
    let bad = |what: &str| fmt(format!("field `{key}`: {what}, found {:?}", shorten(value)));
    let once = |present: bool| -> Result<()> {
        if present {
            Err(fmt(format!("field `{key}` is given twice (line {line_no})")))
        } else {
            Ok(())
        }
    };
    match key.as_str() {
        "type" => {
            once(f.scalar.is_some())?;
            f.scalar = Some(parse_type(value).map_err(fmt)?);
        }
        "dimension" => {
            once(f.dimension.is_some())?;
            let d: i64 = value.parse().map_err(|_| bad("expected an integer"))?;
            if d < 1 {
                return Err(bad("dimension must be at least 1"));
            }
            f.dimension = Some(d.try_into().map_err(|_| bad("dimension is too large"))?);
        }
        "sizes" => {
            once(f.sizes.is_some())?;
            let v: std::result::Result<Vec<i64>, _> = value.split_whitespace().map(str::parse).collect();
            f.sizes = Some(v.map_err(|_| bad("expected integers"))?);
        }
        "encoding" => {
            once(f.encoding.is_some())?;
            f.encoding = Some(match value.to_ascii_lowercase().as_str() {
                "raw" => Encoding::Raw,
                "gzip" | "gz" => Encoding::Gzip,
                "ascii" | "text" | "txt" => Encoding::Ascii,
                "hex" | "bzip2" | "bz2" | "zrl" => {
                    return Err(fmt(format!("encoding {value:?} is not supported (supported: raw, gzip, ascii)")))
                }
                _ => return Err(fmt(format!("unknown encoding {:?} (supported: raw, gzip, ascii)", shorten(value)))),
            });
        }
        "endian" => {
            once(f.endian.is_some())?;
            f.endian = Some(match value.to_ascii_lowercase().as_str() {
                "little" => Endian::Little,
                "big" => Endian::Big,
                _ => return Err(bad("expected little or big")),
            });
        }
        "spacings" => {
            once(f.spacings.is_some())?;
            // `nan` (unknown spacing) parses and is refused later with the other bad spacings.
            let v: std::result::Result<Vec<f64>, _> = value.split_whitespace().map(str::parse).collect();
            f.spacings = Some(v.map_err(|_| bad("expected numbers"))?);
        }
        "space directions" => {
            once(f.direction_norms.is_some())?;
            f.direction_norms = Some(parse_directions(value).map_err(|m| bad(&m))?);
        }
        "byte skip" | "byteskip" => {
            once(f.byte_skip.is_some())?;
            let n: i64 = value.parse().map_err(|_| bad("expected an integer"))?;
            f.byte_skip = Some(match n {
                -1 => ByteSkip::FromEnd,
                n if n >= 0 => ByteSkip::Bytes(n as u64),
                _ => return Err(bad("must be >= 0, or -1 for data at the end of the file")),
            });
        }
        "line skip" | "lineskip" => {
            once(f.line_skip.is_some())?;
            let n: i64 = value.parse().map_err(|_| bad("expected an integer"))?;
            f.line_skip = Some(u64::try_from(n).map_err(|_| bad("must be >= 0"))?);
        }
        "data file" | "datafile" => {
            once(f.data_file.is_some())?;
            if value.is_empty() {
                return Err(bad("expected a file name"));
            }
            // Checked here: after `LIST` come file names, not fields.
            check_single_data_file(path, value)?;
            f.data_file = Some(value.to_string());
        }
        // Fields that do not change how the samples are read or placed (kinds, centers, labels,
        // units, content, min/max, space, space origin, ...) are ignored, as are unknown ones.
        _ => {}
    }
    Ok(())
}

/// Every spelling NRRD allows for the types a `Volume` holds; 64-bit integers and `block` are
/// named as unsupported rather than unknown.
fn parse_type(value: &str) -> std::result::Result<ScalarType, String> {
    let norm = value.split_whitespace().collect::<Vec<_>>().join(" ").to_ascii_lowercase();
    Ok(match norm.as_str() {
        "uchar" | "unsigned char" | "uint8" | "uint8_t" => ScalarType::U8,
        "signed char" | "int8" | "int8_t" => ScalarType::I8,
        "short" | "short int" | "signed short" | "signed short int" | "int16" | "int16_t" => ScalarType::I16,
        "ushort" | "unsigned short" | "unsigned short int" | "uint16" | "uint16_t" => ScalarType::U16,
        "int" | "signed int" | "int32" | "int32_t" => ScalarType::I32,
        "uint" | "unsigned int" | "uint32" | "uint32_t" => ScalarType::U32,
        "float" => ScalarType::F32,
        "double" => ScalarType::F64,
        "longlong"
        | "long long"
        | "long long int"
        | "signed long long"
        | "signed long long int"
        | "int64"
        | "int64_t"
        | "ulonglong"
        | "unsigned long long"
        | "unsigned long long int"
        | "uint64"
        | "uint64_t"
        | "block" => return Err(format!("type {value:?} is not supported (8- to 32-bit integers, float, double)")),
        _ => return Err(format!("unknown type {:?}", shorten(value))),
    })
}

/// `(1,0,0) (0,1.5,0) none ...` → the vector norms, `None` for `none`.
fn parse_directions(value: &str) -> std::result::Result<Vec<Option<f64>>, String> {
    let mut out = Vec::new();
    let mut rest = value.trim_start();
    while !rest.is_empty() {
        if let Some(inner) = rest.strip_prefix('(') {
            let close = inner.find(')').ok_or("a vector has no closing `)`")?;
            let (vec, after) = inner.split_at(close);
            let comps: std::result::Result<Vec<f64>, _> = vec.split(',').map(|c| c.trim().parse::<f64>()).collect();
            let comps = comps.map_err(|_| "vector components must be numbers".to_string())?;
            out.push(Some(comps.iter().map(|c| c * c).sum::<f64>().sqrt()));
            rest = after[1..].trim_start(); // skips the one-byte `)`
        } else {
            let end = rest.find(char::is_whitespace).unwrap_or(rest.len());
            let (word, after) = rest.split_at(end);
            if !word.eq_ignore_ascii_case("none") {
                return Err("expected `(x,y,z)` vectors or `none`".into());
            }
            out.push(None);
            rest = after.trim_start();
        }
    }
    Ok(out)
}

/// `spacings`, else the norms of `space directions`, else 1 on every axis.
fn spacing(path: &Path, f: &Header, dimension: usize) -> Result<[f64; 3]> {
    let fmt = |msg: String| Error::format(path, msg);
    let mut out = [1.0f64; 3];
    if let Some(s) = &f.spacings {
        if s.len() != dimension {
            return Err(fmt(format!("spacings has {} values but dimension is {dimension}", s.len())));
        }
        out.copy_from_slice(s);
    } else if let Some(n) = &f.direction_norms {
        if n.len() != dimension {
            return Err(fmt(format!("space directions has {} entries but dimension is {dimension}", n.len())));
        }
        for (o, v) in out.iter_mut().zip(n) {
            // A non-spatial axis has no physical step; one voxel is one unit.
            *o = v.unwrap_or(1.0);
        }
    }
    if let Some(bad) = out.iter().find(|s| !(s.is_finite() && **s > 0.0)) {
        return Err(fmt(format!("spacing {out:?} must be finite and > 0 (found {bad})")));
    }
    Ok(out)
}

/// Refuses the multi-file forms of `data file:` (`LIST`, `name%03d.raw min max step`).
fn check_single_data_file(header: &Path, value: &str) -> Result<()> {
    let tokens: Vec<&str> = value.split_whitespace().collect();
    if tokens.first().is_some_and(|t| *t == "LIST") {
        return Err(Error::format(
            header,
            "data file: LIST (one data file per line) is not supported; join the slices into one file",
        ));
    }
    let looks_numeric = |t: &&str| t.parse::<i64>().is_ok();
    if value.contains('%') && tokens.len() >= 4 && tokens[1..].iter().all(looks_numeric) {
        return Err(Error::format(
            header,
            format!("data file: {value:?} (numbered files) is not supported; join the slices into one file"),
        ));
    }
    Ok(())
}

/// Resolves `data file:` against the header's directory (an absolute path stays as it is).
fn data_file_path(header: &Path, value: &str) -> PathBuf {
    let dir = header.parent().unwrap_or_else(|| Path::new(""));
    dir.join(value)
}

fn missing(field: &str) -> String {
    format!("missing required field `{field}`")
}

fn encoding_name(e: Encoding) -> &'static str {
    match e {
        Encoding::Raw => "raw",
        Encoding::Gzip => "gzip",
        Encoding::Ascii => "ascii",
    }
}

fn join(v: &[i64]) -> String {
    v.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(" ")
}

/// Header text as shown in messages: long binary junk is cut to a readable length.
fn shorten(s: &str) -> String {
    let mut out: String = s.chars().take(60).collect();
    if out.len() < s.len() {
        out.push_str("...");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_type_spelling_parses() {
        for (names, ty) in [
            ("uchar|unsigned char|uint8|uint8_t|UINT8|unsigned  char", ScalarType::U8),
            ("signed char|int8|int8_t", ScalarType::I8),
            ("short|short int|signed short|signed short int|int16|int16_t", ScalarType::I16),
            ("ushort|unsigned short|unsigned short int|uint16|uint16_t", ScalarType::U16),
            ("int|signed int|int32|int32_t", ScalarType::I32),
            ("uint|unsigned int|uint32|uint32_t", ScalarType::U32),
            ("float", ScalarType::F32),
            ("double", ScalarType::F64),
        ] {
            for n in names.split('|') {
                assert_eq!(parse_type(n), Ok(ty), "{n}");
            }
        }
        assert!(parse_type("int64").unwrap_err().contains("not supported"));
        assert!(parse_type("quux").unwrap_err().contains("unknown type"));
    }

    #[test]
    fn space_direction_norms() {
        let n = parse_directions("(3,4,0) (0, 0.5 ,0)none").unwrap();
        assert_eq!(n, vec![Some(5.0), Some(0.5), None]);
        assert!(parse_directions("(1,0,0").is_err());
        assert!(parse_directions("(1,x,0)").is_err());
        assert!(parse_directions("junk").is_err());
        assert_eq!(parse_directions("").unwrap(), vec![]);
    }

    #[test]
    fn line_skip_passes_long_lines() {
        let mut data: Vec<u8> = vec![b'a'; 100_000];
        data.extend(b"\nline2\nrest");
        let mut r = std::io::Cursor::new(data);
        skip_lines(Path::new("x"), &mut r, 2).unwrap();
        let mut rest = String::new();
        r.read_to_string(&mut rest).unwrap();
        assert_eq!(rest, "rest");
        let e = skip_lines(Path::new("x"), &mut std::io::Cursor::new(b"one\n".to_vec()), 3).unwrap_err();
        assert!(e.to_string().contains("ends after 1 lines"), "{e}");
    }

    #[test]
    fn ascii_values_are_range_checked() {
        let e = read_ascii(Path::new("x"), &b"1 2 300"[..], ScalarType::U8, 3, "t").unwrap_err();
        assert!(e.to_string().contains("out of range for type u8"), "{e}");
        let v = read_ascii(Path::new("x"), &b"1,\n-2\t3\n"[..], ScalarType::I16, 3, "t").unwrap();
        assert_eq!(v, VoxelData::I16(vec![1, -2, 3]));
    }
}
