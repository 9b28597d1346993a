//! MetaImage (ITK MetaIO) volumes: `.mhd` headers with a separate data file, `.mha` with the
//! data after the header, raw or zlib (`CompressedData = True`). A small reader of the keys a
//! scalar image needs (docs/FORMATS.md); the voxels are streamed into the output vector.

use super::stream;
use super::{check_dims_and_spacing, volume_bytes, Endian, LoadOptions, ScalarType, Volume};
use crate::error::{Error, Result};
use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;

/// A header longer than this is not a MetaImage header (binary data read as text).
const MAX_HEADER_BYTES: u64 = 1 << 20;

/// The header's keys, as written (later keys replace earlier ones, as in MetaIO).
#[derive(Debug, Default)]
struct Header {
    keys: Vec<(String, String)>,
}

impl Header {
    fn get(&self, key: &str) -> Option<&str> {
        self.keys.iter().rev().find(|(k, _)| k.eq_ignore_ascii_case(key)).map(|(_, v)| v.as_str())
    }
    fn flag(&self, path: &Path, key: &str) -> Result<bool> {
        match self.get(key).map(|v| v.to_ascii_lowercase()) {
            None => Ok(false),
            Some(v) if v == "true" || v == "1" => Ok(true),
            Some(v) if v == "false" || v == "0" => Ok(false),
            Some(v) => Err(Error::format(path, format!("{key} = {v}: use True or False"))),
        }
    }
    fn numbers(&self, path: &Path, key: &str) -> Result<Option<Vec<f64>>> {
        let Some(v) = self.get(key) else { return Ok(None) };
        v.split_whitespace()
            .map(|w| w.parse::<f64>().map_err(|_| Error::format(path, format!("{key} = {v}: {w:?} is not a number"))))
            .collect::<Result<Vec<_>>>()
            .map(Some)
    }
}

fn scalar_type(path: &Path, name: &str) -> Result<ScalarType> {
    Ok(match name.to_ascii_uppercase().as_str() {
        "MET_UCHAR" => ScalarType::U8,
        "MET_CHAR" => ScalarType::I8,
        "MET_USHORT" => ScalarType::U16,
        "MET_SHORT" => ScalarType::I16,
        "MET_UINT" => ScalarType::U32,
        "MET_INT" => ScalarType::I32,
        "MET_FLOAT" => ScalarType::F32,
        "MET_DOUBLE" => ScalarType::F64,
        other => {
            return Err(Error::format(
                path,
                format!("ElementType {other} is not supported: volcast reads MET_(U)CHAR, MET_(U)SHORT, MET_(U)INT, MET_FLOAT, MET_DOUBLE"),
            ))
        }
    })
}

/// Loads a `.mhd` or `.mha` file.
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Volume> {
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    let mut reader = BufReader::new(file);
    let h = read_header(path, &mut reader)?;

    if let Some(t) = h.get("ObjectType") {
        if !t.eq_ignore_ascii_case("Image") {
            return Err(Error::format(path, format!("ObjectType = {t}: only Image objects hold volumes")));
        }
    }
    let ndims = h.get("NDims").ok_or_else(|| Error::format(path, "no NDims key"))?;
    let ndims: usize = match ndims.parse() {
        Ok(n @ 1..=3) => n,
        _ => return Err(Error::format(path, format!("NDims = {ndims}: volcast reads 1- to 3-D images"))),
    };
    let size = h.numbers(path, "DimSize")?.ok_or_else(|| Error::format(path, "no DimSize key"))?;
    if size.len() != ndims || size.iter().any(|d| d.fract() != 0.0 || *d < 1.0 || *d > u32::MAX as f64) {
        return Err(Error::format(path, format!("DimSize {size:?} must be {ndims} whole numbers 1 ..= {}", u32::MAX)));
    }
    let mut dims = [1u32; 3];
    for (d, s) in dims.iter_mut().zip(&size) {
        *d = *s as u32;
    }
    let mut spacing = [1.0; 3];
    if let Some(sp) = h.numbers(path, "ElementSpacing")?.or(h.numbers(path, "ElementSize")?) {
        if sp.len() != ndims {
            return Err(Error::format(path, format!("ElementSpacing {sp:?} needs {ndims} values")));
        }
        spacing[..ndims].copy_from_slice(&sp);
    }
    check_dims_and_spacing(path, dims, spacing)?;
    if let Some(c) = h.get("ElementNumberOfChannels") {
        if c.trim() != "1" {
            return Err(Error::format(path, format!("ElementNumberOfChannels = {c}: volcast reads scalar (1-channel) images")));
        }
    }
    let src = scalar_type(path, h.get("ElementType").ok_or_else(|| Error::format(path, "no ElementType key"))?)?;
    let msb = h.flag(path, "BinaryDataByteOrderMSB")? || h.flag(path, "ElementByteOrderMSB")?;
    let endian = if msb { Endian::Big } else { Endian::Little };
    let compressed = h.flag(path, "CompressedData")?;
    let bytes = volume_bytes(path, dims, src)?;
    let n = bytes / src.size();
    let data_file = h.get("ElementDataFile").ok_or_else(|| Error::format(path, "no ElementDataFile key (it ends the header)"))?;

    let mut facts = vec![("format".into(), format!("MetaImage{}", if compressed { " (zlib)" } else { "" }))];
    let data = if data_file.eq_ignore_ascii_case("LOCAL") {
        facts.push(("data file".into(), "LOCAL (after the header)".into()));
        read_data(path, &mut reader, src, endian, n, compressed)?
    } else {
        if data_file.eq_ignore_ascii_case("LIST") || data_file.contains('%') || data_file.contains(' ') {
            return Err(Error::format(
                path,
                format!("ElementDataFile = {data_file}: slice lists and file patterns are not supported; one data file only"),
            ));
        }
        let dpath = path.parent().unwrap_or(Path::new("")).join(data_file);
        let file = File::open(&dpath).map_err(|e| Error::io(&dpath, e))?;
        let len = file.metadata().map_err(|e| Error::io(&dpath, e))?.len();
        let mut r = BufReader::new(file);
        // HeaderSize -1: the data are the file's last bytes (uncompressed only).
        let skip = match h.numbers(path, "HeaderSize")?.as_deref() {
            None | Some([0.0]) => 0,
            Some([-1.0]) if !compressed => len
                .checked_sub(bytes as u64)
                .ok_or_else(|| Error::format(&dpath, format!("file is {len} bytes, shorter than the {bytes} bytes of data")))?,
            Some([s]) if *s > 0.0 && s.fract() == 0.0 => *s as u64,
            Some(s) => {
                return Err(Error::format(path, format!("HeaderSize {s:?} must be a whole number >= 0, or -1 for raw data")))
            }
        };
        stream::skip(&dpath, &mut r, skip, "HeaderSize bytes before the data")?;
        facts.push(("data file".into(), dpath.display().to_string()));
        read_data(&dpath, &mut r, src, endian, n, compressed)?
    };
    let mut vol = Volume::new_with_nan(path, dims, spacing, data, opts.nan)?;
    if let Some(m) = h.get("TransformMatrix") {
        facts.push(("transform".into(), m.to_string()));
    }
    if let Some(o) = h.get("AnatomicalOrientation") {
        facts.push(("orientation".into(), format!("{o}; not applied: rendered in index order")));
    }
    if let Some(o) = h.get("Offset").or(h.get("Position")).or(h.get("Origin")) {
        facts.push(("offset".into(), o.to_string()));
    }
    vol.facts = facts;
    Ok(vol)
}

fn read_data<R: BufRead>(
    path: &Path,
    r: &mut R,
    src: ScalarType,
    endian: Endian,
    n: usize,
    zlib: bool,
) -> Result<super::VoxelData> {
    if zlib {
        let mut z = flate2::bufread::ZlibDecoder::new(r);
        stream::read_voxels(path, &mut z, src, endian, n, None, true)
    } else {
        stream::read_voxels(path, r, src, endian, n, None, false)
    }
}

/// `Key = Value` lines up to and including `ElementDataFile`, which MetaIO writes last.
fn read_header<R: BufRead>(path: &Path, r: &mut R) -> Result<Header> {
    let mut h = Header::default();
    let mut total = 0u64;
    loop {
        let mut line = Vec::new();
        let got = r
            .by_ref()
            .take(MAX_HEADER_BYTES - total.min(MAX_HEADER_BYTES))
            .read_until(b'\n', &mut line)
            .map_err(|e| Error::io(path, e))?;
        total += got as u64;
        if got == 0 {
            return Err(Error::format(path, "header ends without ElementDataFile (or is not a MetaImage header)"));
        }
        let line =
            std::str::from_utf8(&line).map_err(|_| Error::format(path, "header line is not text: not a MetaImage header"))?;
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let (k, v) = line
            .split_once('=')
            .ok_or_else(|| Error::format(path, format!("header line {line:?} is not `Key = Value`: not a MetaImage header")))?;
        let (k, v) = (k.trim().to_string(), v.trim().to_string());
        let last = k.eq_ignore_ascii_case("ElementDataFile");
        h.keys.push((k, v));
        if last {
            return Ok(h);
        }
    }
}
