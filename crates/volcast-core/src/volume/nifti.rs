//! NIfTI-1 and NIfTI-2 single-file volumes (`.nii`, `.nii.gz`): one 3-D frame, pixdim spacing,
//! scl_slope/scl_inter applied, qform/sform reported but not applied (docs/FORMATS.md).
//!
//! The NIfTI-1 header is parsed by the `nifti` crate (0.18); that crate reads no NIfTI-2, so the
//! NIfTI-2 header (the same fields, 64-bit) is parsed here. The voxels of both are streamed by
//! `stream::read_voxels` into the one output vector, after skipping the frames before the one
//! wanted, so that a 4-D file costs one frame of memory.

use super::stream::{self, Rescale};
use super::{check_dims_and_spacing, volume_bytes, Endian, LoadOptions, ScalarType, Volume};
use crate::error::{Error, Result};
use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;

const NIFTI1_HEADER: usize = 348;
const NIFTI2_HEADER: usize = 540;

/// The header fields volcast uses, from either version.
#[derive(Debug, Clone)]
struct Header {
    version: u8,
    endian: Endian,
    /// `dim[0]` is the number of dimensions, `dim[1..=dim[0]]` the sizes.
    dim: [i64; 8],
    datatype: i16,
    pixdim: [f64; 8],
    vox_offset: f64,
    scl_slope: f64,
    scl_inter: f64,
    qform_code: i32,
    sform_code: i32,
    quatern: [f64; 3],
    srow: [[f64; 4]; 3],
}

/// Loads frame `opts.frame` (default 0) of a NIfTI-1 or NIfTI-2 file, plain or gzip (by its
/// content, not its name).
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Volume> {
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    let mut buf = BufReader::new(file);
    let gzip = buf.fill_buf().map_err(|e| Error::io(path, e))?.starts_with(&[0x1f, 0x8b]);
    let mut reader: Box<dyn Read> = if gzip { Box::new(flate2::bufread::MultiGzDecoder::new(buf)) } else { Box::new(buf) };
    let (h, header_len) = read_header(path, &mut reader, gzip)?;

    let ndim = h.dim[0];
    if !(1..=7).contains(&ndim) {
        return Err(Error::format(path, format!("dim[0] = {ndim}: a NIfTI file has 1 to 7 dimensions")));
    }
    let ndim = ndim as usize;
    let size = |axis: usize| if axis <= ndim { h.dim[axis] } else { 1 };
    let mut dims = [0u32; 3];
    for (a, d) in dims.iter_mut().enumerate() {
        let n = size(a + 1);
        *d = u32::try_from(n).map_err(|_| Error::format(path, format!("dim[{}] = {n} must be 1 ..= {}", a + 1, u32::MAX)))?;
    }
    let mut frames = 1u64;
    for axis in 4..=7 {
        let n = size(axis);
        if n < 1 {
            return Err(Error::format(path, format!("dim[{axis}] = {n} must be at least 1")));
        }
        frames = frames.saturating_mul(n as u64);
    }
    // Axes past dim[0] have no meaningful pixdim (often 0): one unit.
    let spacing = [1, 2, 3].map(|a| if a <= ndim { h.pixdim[a] } else { 1.0 });
    check_dims_and_spacing(path, dims, spacing)?;
    let src = scalar_type(path, h.datatype)?;
    let frame_bytes = volume_bytes(path, dims, src)? as u64;
    let frame = opts.frame.unwrap_or(0);
    if frame >= frames {
        return Err(Error::format(
            path,
            format!("[volume] frame = {frame} is out of range: the file has {frames} frame(s), 0 ..= {}", frames - 1),
        ));
    }
    let rescale = rescale(path, &h)?;

    // Extensions (if any) lie between the header and vox_offset.
    if !(h.vox_offset.is_finite() && h.vox_offset >= header_len as f64 && h.vox_offset < 1e15) {
        return Err(Error::format(
            path,
            format!("vox_offset {} must be at least the {header_len}-byte header (single-file NIfTI)", h.vox_offset),
        ));
    }
    let before = (h.vox_offset as u64 - header_len as u64).saturating_add(frame.saturating_mul(frame_bytes));
    stream::skip(path, &mut reader, before, &format!("extensions and frames before frame {frame}"))?;
    let n = frame_bytes as usize / src.size();
    let data = stream::read_voxels(path, &mut reader, src, h.endian, n, rescale, gzip)?;
    let mut vol = Volume::new_with_nan(path, dims, spacing, data, opts.nan)?;
    vol.facts = facts(&h, gzip, frames, frame, rescale, src, &vol);
    vol.patient_axes = patient_axes(&h);
    Ok(vol)
}

/// Reads and decodes the header; returns it with its length (348 or 540).
fn read_header(path: &Path, r: &mut dyn Read, gzip: bool) -> Result<(Header, usize)> {
    let mut raw = vec![0u8; NIFTI2_HEADER];
    let short = |got: usize, need: usize| {
        let gz = if gzip { " (decompressed)" } else { "" };
        Error::format(path, format!("file ends after {got} bytes{gz}, inside the {need}-byte NIfTI header"))
    };
    let got = read_full(path, r, &mut raw[..4])?;
    if got < 4 {
        return Err(short(got, NIFTI1_HEADER));
    }
    let first = [raw[0], raw[1], raw[2], raw[3]];
    let (version, endian) = match (i32::from_le_bytes(first), i32::from_be_bytes(first)) {
        (348, _) => (1, Endian::Little),
        (_, 348) => (1, Endian::Big),
        (540, _) => (2, Endian::Little),
        (_, 540) => (2, Endian::Big),
        (le, _) => {
            return Err(Error::format(
                path,
                format!("not a NIfTI file: sizeof_hdr is {le}, not 348 (NIfTI-1) or 540 (NIfTI-2), in either byte order"),
            ))
        }
    };
    let len = if version == 1 { NIFTI1_HEADER } else { NIFTI2_HEADER };
    let got = 4 + read_full(path, r, &mut raw[4..len])?;
    if got < len {
        return Err(short(got, len));
    }
    let h = if version == 1 { nifti1(path, &raw[..len], endian)? } else { nifti2(path, &raw[..len], endian)? };
    Ok((h, len))
}

/// Fills `buf` unless the stream ends first; returns the bytes read.
fn read_full(path: &Path, r: &mut dyn Read, buf: &mut [u8]) -> Result<usize> {
    let mut got = 0;
    while got < buf.len() {
        match r.read(&mut buf[got..]) {
            Ok(0) => break,
            Ok(k) => got += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(Error::format(path, format!("cannot read the NIfTI header: {e}"))),
        }
    }
    Ok(got)
}

fn nifti1(path: &Path, raw: &[u8], endian: Endian) -> Result<Header> {
    match &raw[344..348] {
        b"n+1\0" => {}
        b"ni1\0" => {
            return Err(Error::format(
                path,
                "a NIfTI-1 header/image pair (.hdr/.img) is not supported: convert it to one .nii file",
            ))
        }
        m => return Err(Error::format(path, format!("NIfTI-1 magic {m:?} is not \"n+1\\0\""))),
    }
    let h = ::nifti::NiftiHeader::from_reader(raw).map_err(|e| Error::format(path, format!("bad NIfTI-1 header: {e}")))?;
    Ok(Header {
        version: 1,
        endian,
        dim: h.dim.map(|d| d as i64),
        datatype: h.datatype,
        pixdim: h.pixdim.map(|p| p as f64),
        vox_offset: h.vox_offset as f64,
        scl_slope: h.scl_slope as f64,
        scl_inter: h.scl_inter as f64,
        qform_code: h.qform_code as i32,
        sform_code: h.sform_code as i32,
        quatern: [h.quatern_b, h.quatern_c, h.quatern_d].map(|q| q as f64),
        srow: [h.srow_x, h.srow_y, h.srow_z].map(|r| r.map(|v| v as f64)),
    })
}

/// The NIfTI-2 layout (nifti2.h): the NIfTI-1 fields widened to 64 bits and reordered.
fn nifti2(path: &Path, raw: &[u8], endian: Endian) -> Result<Header> {
    match &raw[4..12] {
        b"n+2\0\r\n\x1a\n" => {}
        b"ni2\0\r\n\x1a\n" => {
            return Err(Error::format(
                path,
                "a NIfTI-2 header/image pair (.hdr/.img) is not supported: convert it to one .nii file",
            ))
        }
        m => return Err(Error::format(path, format!("NIfTI-2 magic {m:?} is not \"n+2\\0\\r\\n\\x1a\\n\""))),
    }
    let b8 = |o: usize| -> [u8; 8] {
        let mut a = [0u8; 8];
        a.copy_from_slice(&raw[o..o + 8]);
        a
    };
    let i64_at = |o: usize| match endian {
        Endian::Little => i64::from_le_bytes(b8(o)),
        Endian::Big => i64::from_be_bytes(b8(o)),
    };
    let f64_at = |o: usize| match endian {
        Endian::Little => f64::from_le_bytes(b8(o)),
        Endian::Big => f64::from_be_bytes(b8(o)),
    };
    let i32_at = |o: usize| {
        let a = [raw[o], raw[o + 1], raw[o + 2], raw[o + 3]];
        match endian {
            Endian::Little => i32::from_le_bytes(a),
            Endian::Big => i32::from_be_bytes(a),
        }
    };
    let i16_at = |o: usize| match endian {
        Endian::Little => i16::from_le_bytes([raw[o], raw[o + 1]]),
        Endian::Big => i16::from_be_bytes([raw[o], raw[o + 1]]),
    };
    Ok(Header {
        version: 2,
        endian,
        dim: std::array::from_fn(|i| i64_at(16 + 8 * i)),
        datatype: i16_at(12),
        pixdim: std::array::from_fn(|i| f64_at(104 + 8 * i)),
        vox_offset: i64_at(168) as f64,
        scl_slope: f64_at(176),
        scl_inter: f64_at(184),
        qform_code: i32_at(344),
        sform_code: i32_at(348),
        quatern: [f64_at(352), f64_at(360), f64_at(368)],
        srow: std::array::from_fn(|r| std::array::from_fn(|c| f64_at(400 + 32 * r + 8 * c))),
    })
}

fn scalar_type(path: &Path, datatype: i16) -> Result<ScalarType> {
    Ok(match datatype {
        2 => ScalarType::U8,
        4 => ScalarType::I16,
        8 => ScalarType::I32,
        16 => ScalarType::F32,
        64 => ScalarType::F64,
        256 => ScalarType::I8,
        512 => ScalarType::U16,
        768 => ScalarType::U32,
        other => {
            let name = match other {
                1 => "binary (1 bit)",
                32 => "complex64",
                128 => "rgb24",
                1024 => "int64",
                1280 => "uint64",
                1536 => "float128",
                1792 => "complex128",
                2048 => "complex256",
                2304 => "rgba32",
                _ => "unknown",
            };
            return Err(Error::format(
                path,
                format!(
                    "datatype {other} ({name}) is not supported: volcast reads uint8, int8, (u)int16, (u)int32, float32, float64"
                ),
            ));
        }
    })
}

/// scl_slope 0 means no scaling (NIfTI-1 standard); a slope of 1 and intercept of 0 neither.
fn rescale(path: &Path, h: &Header) -> Result<Option<Rescale>> {
    if h.scl_slope == 0.0 {
        return Ok(None);
    }
    if !(h.scl_slope.is_finite() && h.scl_inter.is_finite()) {
        return Err(Error::format(path, format!("scl_slope {} and scl_inter {} must be finite", h.scl_slope, h.scl_inter)));
    }
    Ok(Rescale::non_identity(h.scl_slope, h.scl_inter))
}

fn xform_name(code: i32) -> &'static str {
    match code {
        0 => "unknown",
        1 => "scanner anat",
        2 => "aligned anat",
        3 => "Talairach",
        4 => "MNI 152",
        5 => "template other",
        _ => "invalid code",
    }
}

/// The world direction (RAS+, NIfTI's convention) each voxel axis runs towards most: the
/// column of `m` (world from index) with its largest component, e.g. "LAS".
pub(crate) fn axis_codes(m: [[f64; 3]; 3], pos: [char; 3], neg: [char; 3]) -> String {
    (0..3)
        .map(|col| {
            let (row, v) =
                (0..3).map(|r| (r, m[r][col])).fold((0, 0.0f64), |b, (r, v)| if v.abs() > b.1.abs() { (r, v) } else { b });
            if v > 0.0 {
                pos[row]
            } else if v < 0.0 {
                neg[row]
            } else {
                '?'
            }
        })
        .collect()
}

/// Each index axis's direction in DICOM's LPS+ frame (NIfTI's RAS+ with x and y negated), from
/// the sform where its code is set, else the qform, else None; columns normalised, so that
/// pixdim scaling drops out.
fn patient_axes(h: &Header) -> Option<[[f64; 3]; 3]> {
    let m: [[f64; 3]; 3] = if h.sform_code > 0 {
        std::array::from_fn(|r| std::array::from_fn(|c| h.srow[r][c]))
    } else if h.qform_code > 0 {
        qform_rotation(h)
    } else {
        return None;
    };
    let mut axes = [[0.0; 3]; 3];
    for (c, axis) in axes.iter_mut().enumerate() {
        let v = [-m[0][c], -m[1][c], m[2][c]];
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if !(n.is_finite() && n > 0.0) {
            return None;
        }
        *axis = v.map(|x| x / n);
    }
    Some(axes)
}

/// The qform's rotation from its quaternion (b, c, d; a from the unit norm), third column times
/// qfac = pixdim[0] sign.
fn qform_rotation(h: &Header) -> [[f64; 3]; 3] {
    let [b, c, d] = h.quatern;
    let a = (1.0 - (b * b + c * c + d * d)).max(0.0).sqrt();
    let q = if h.pixdim[0] < 0.0 { -1.0 } else { 1.0 };
    [
        [a * a + b * b - c * c - d * d, 2.0 * (b * c - a * d), q * 2.0 * (b * d + a * c)],
        [2.0 * (b * c + a * d), a * a + c * c - b * b - d * d, q * 2.0 * (c * d - a * b)],
        [2.0 * (b * d - a * c), 2.0 * (c * d + a * b), q * (a * a + d * d - c * c - b * b)],
    ]
}

fn facts(
    h: &Header,
    gzip: bool,
    frames: u64,
    frame: u64,
    rescale: Option<Rescale>,
    src: ScalarType,
    vol: &Volume,
) -> Vec<(String, String)> {
    const RAS: [char; 3] = ['R', 'A', 'S'];
    const LPI: [char; 3] = ['L', 'P', 'I'];
    let mut f = vec![("format".to_string(), format!("NIfTI-{}{}", h.version, if gzip { " (gzip)" } else { "" }))];
    f.push(("frames".into(), format!("{frames} (showing frame {frame}; [volume] frame = N picks one)")));
    f.push((
        "rescale".into(),
        match rescale {
            Some(r) => format!(
                "v * {} + {} (scl_slope, scl_inter); {} stored as {}",
                r.slope,
                r.inter,
                src.name(),
                vol.data.scalar_type().name()
            ),
            None => "none".into(),
        },
    ));
    let q = if h.qform_code > 0 { axis_codes(qform_rotation(h), RAS, LPI) } else { "-".into() };
    f.push(("qform".into(), format!("code {} ({}), axes {q}", h.qform_code, xform_name(h.qform_code))));
    let m = std::array::from_fn(|r| std::array::from_fn(|c| h.srow[r][c]));
    let s = if h.sform_code > 0 { axis_codes(m, RAS, LPI) } else { "-".into() };
    f.push(("sform".into(), format!("code {} ({}), axes {s}", h.sform_code, xform_name(h.sform_code))));
    f.push(("orientation".into(), "not applied: rendered in index order (x = i, y = j, z = k)".into()));
    f
}
