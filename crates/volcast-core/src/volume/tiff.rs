//! TIFF stacks through the `tiff` crate: a multi-page TIFF (one page per z slice) or a directory
//! of single-page TIFFs in natural name order; grey 8/16/32-bit integers and 32/64-bit floats.
//! TIFF has no z spacing: it comes from the scene's `[volume] spacing`, with a warning without.

use super::stream::Builder;
use super::{check_dims_and_spacing, voxel_count, Endian, LoadOptions, ScalarType, Volume};
use crate::error::{Error, Result};
use ::tiff::decoder::{Decoder, DecodingResult};
use ::tiff::ColorType;
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

fn is_tiff_name(p: &Path) -> bool {
    p.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("tif") || e.eq_ignore_ascii_case("tiff"))
}

/// A directory with at least one `.tif`/`.tiff` file directly in it.
pub fn is_tiff_dir(dir: &Path) -> bool {
    tiff_files(dir).map(|f| !f.is_empty()).unwrap_or(false)
}

/// The TIFF files of `dir` in natural order: digit runs compare as numbers, so `z2.tif` comes
/// before `z10.tif` (zero-padded names sort the same either way).
fn tiff_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for e in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let p = e.map_err(|e| Error::io(dir, e))?.path();
        let hidden = p.file_name().is_some_and(|n| n.to_string_lossy().starts_with('.'));
        if !hidden && p.is_file() && is_tiff_name(&p) {
            files.push(p);
        }
    }
    files.sort_by_cached_key(|p| natural_key(&p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()));
    Ok(files)
}

/// Digit runs as (0, number, text) and other runs as (1, 0, text), in order.
fn natural_key(name: &str) -> Vec<(u8, u128, String)> {
    let mut key = Vec::new();
    let mut run = String::new();
    let mut digits = false;
    let flush = |run: &mut String, digits: bool, key: &mut Vec<(u8, u128, String)>| {
        if !run.is_empty() {
            let n = if digits { run.parse().unwrap_or(u128::MAX) } else { 0 };
            key.push((u8::from(!digits), n, std::mem::take(run)));
        }
    };
    for c in name.chars() {
        if c.is_ascii_digit() != digits {
            flush(&mut run, digits, &mut key);
            digits = c.is_ascii_digit();
        }
        run.push(c);
    }
    flush(&mut run, digits, &mut key);
    key
}

fn open(path: &Path) -> Result<Decoder<BufReader<File>>> {
    let f = File::open(path).map_err(|e| Error::io(path, e))?;
    Decoder::new(BufReader::new(f)).map_err(|e| Error::format(path, format!("not a readable TIFF: {e}")))
}

fn tiff_err(path: &Path, page: usize, e: ::tiff::TiffError) -> Error {
    Error::format(path, format!("page {page}: {e}"))
}

/// The page's width, height and sample type, refusing colour and unsupported samples.
fn page_format(path: &Path, page: usize, d: &mut Decoder<BufReader<File>>) -> Result<(u32, u32, ColorType)> {
    let (w, h) = d.dimensions().map_err(|e| tiff_err(path, page, e))?;
    let c = d.colortype().map_err(|e| tiff_err(path, page, e))?;
    match c {
        ColorType::Gray(8 | 16 | 32 | 64) => Ok((w, h, c)),
        other => {
            Err(Error::format(path, format!("page {page} is {other:?}: volcast reads grey-scale 8-, 16-, 32- or 64-bit pages")))
        }
    }
}

/// Counts the pages of a multi-page file, checking each one's size and sample type against the
/// first, without decoding any pixels.
fn scan_pages(path: &Path) -> Result<(u32, u32, ColorType, u32)> {
    let mut d = open(path)?;
    let (w, h, c) = page_format(path, 0, &mut d)?;
    let mut pages = 1u32;
    while d.more_images() {
        d.next_image().map_err(|e| tiff_err(path, pages as usize, e))?;
        let f = page_format(path, pages as usize, &mut d)?;
        if f != (w, h, c) {
            return Err(Error::format(
                path,
                format!("page {pages} is {}x{} {:?}, page 0 {w}x{h} {c:?}: a stack's pages must agree", f.0, f.1, f.2),
            ));
        }
        pages = pages.saturating_add(1);
    }
    Ok((w, h, c, pages))
}

fn scalar_of(path: &Path, r: &DecodingResult) -> Result<ScalarType> {
    Ok(match r {
        DecodingResult::U8(_) => ScalarType::U8,
        DecodingResult::I8(_) => ScalarType::I8,
        DecodingResult::U16(_) => ScalarType::U16,
        DecodingResult::I16(_) => ScalarType::I16,
        DecodingResult::U32(_) => ScalarType::U32,
        DecodingResult::I32(_) => ScalarType::I32,
        DecodingResult::F32(_) => ScalarType::F32,
        DecodingResult::F64(_) => ScalarType::F64,
        DecodingResult::U64(_) | DecodingResult::I64(_) | DecodingResult::F16(_) => {
            return Err(Error::format(path, "64-bit integer and 16-bit float samples are not supported"))
        }
    })
}

/// Decodes every page of `d` (from its current page on) into `b`; `ty` is fixed by the first.
fn push_pages(
    path: &Path,
    d: &mut Decoder<BufReader<File>>,
    b: &mut Option<Builder>,
    ty: &mut Option<ScalarType>,
    n: usize,
) -> Result<u32> {
    let mut page = 0u32;
    loop {
        let img = d.read_image().map_err(|e| tiff_err(path, page as usize, e))?;
        let t = scalar_of(path, &img)?;
        match ty {
            Some(first) if *first != t => {
                return Err(Error::format(
                    path,
                    format!("page {page} holds {}, the stack's first page {}", t.name(), first.name()),
                ))
            }
            _ => *ty = Some(t),
        }
        if b.is_none() {
            *b = Some(Builder::new(path, t, native(), n, None)?);
        }
        if let Some(b) = b.as_mut() {
            b.push_bytes(bytes_of(&img));
        }
        page += 1;
        if !d.more_images() {
            return Ok(page);
        }
        d.next_image().map_err(|e| tiff_err(path, page as usize, e))?;
    }
}

fn bytes_of(r: &DecodingResult) -> &[u8] {
    match r {
        DecodingResult::U8(v) => v,
        DecodingResult::I8(v) => bytemuck::cast_slice(v),
        DecodingResult::U16(v) => bytemuck::cast_slice(v),
        DecodingResult::I16(v) => bytemuck::cast_slice(v),
        DecodingResult::U32(v) => bytemuck::cast_slice(v),
        DecodingResult::I32(v) => bytemuck::cast_slice(v),
        DecodingResult::F32(v) => bytemuck::cast_slice(v),
        DecodingResult::F64(v) => bytemuck::cast_slice(v),
        // Refused by `scalar_of` before any bytes are taken.
        DecodingResult::U64(_) | DecodingResult::I64(_) | DecodingResult::F16(_) => &[],
    }
}

/// The `tiff` crate decodes samples into this machine's byte order.
fn native() -> Endian {
    if cfg!(target_endian = "big") {
        Endian::Big
    } else {
        Endian::Little
    }
}

/// Loads a multi-page TIFF or a directory of TIFFs, one page per z slice.
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Volume> {
    let files = if path.is_dir() { tiff_files(path)? } else { vec![path.to_path_buf()] };
    if files.is_empty() {
        return Err(Error::format(path, "the directory holds no .tif/.tiff files"));
    }
    // Every page's size and sample layout first: dims are checked before pixels are decoded.
    let mut slices = 0u32;
    let mut first: Option<(u32, u32, ColorType, PathBuf)> = None;
    for f in &files {
        let (w, h, c, pages) = scan_pages(f)?;
        match &first {
            Some((w0, h0, c0, p0)) if (w, h, c) != (*w0, *h0, *c0) => {
                return Err(Error::format(
                    f,
                    format!("{w}x{h} {c:?}, but {} is {w0}x{h0} {c0:?}: a stack's slices must agree", p0.display()),
                ))
            }
            Some(_) => {}
            None => first = Some((w, h, c, f.clone())),
        }
        slices = slices.checked_add(pages).ok_or_else(|| Error::format(path, "too many pages"))?;
    }
    let Some((w, h, c, _)) = first else { return Err(Error::format(path, "no pages")) };
    let spacing = match opts.spacing {
        Some(s) => s,
        None => {
            eprintln!(
                "warning: {}: TIFF has no voxel spacing; using 1 x 1 x 1 (give [volume] spacing = [dx, dy, dz] in the scene)",
                path.display()
            );
            [1.0; 3]
        }
    };
    let dims = [w, h, slices];
    check_dims_and_spacing(path, dims, spacing)?;
    let bits = match c {
        ColorType::Gray(b) => b,
        _ => 8,
    };
    let widest = if bits == 64 { ScalarType::F64 } else { ScalarType::F32 };
    // Checked with the widest type of the page's bit depth: the sample format is known at decode.
    let n = voxel_count(path, dims, widest)? as usize;
    let mut b = None;
    let mut ty = None;
    for f in &files {
        let mut d = open(f)?;
        push_pages(f, &mut d, &mut b, &mut ty, n)?;
    }
    let b = b.ok_or_else(|| Error::format(path, "no pages decoded"))?;
    let data = b.finish(path, "TIFF pages")?;
    let mut vol = Volume::new_with_nan(path, dims, spacing, data, opts.nan)?;
    vol.facts = vec![
        (
            "format".into(),
            format!(
                "TIFF stack ({} file{}, {slices} pages, grey {bits}-bit)",
                files.len(),
                if files.len() == 1 { "" } else { "s" }
            ),
        ),
        (
            "spacing from".into(),
            if opts.spacing.is_some() { "the scene's [volume] spacing".into() } else { "none given: 1 x 1 x 1".into() },
        ),
    ];
    Ok(vol)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn natural_order_compares_numbers() {
        let mut v = vec!["z10.tif", "z2.tif", "z1.tif", "a.tif"];
        v.sort_by_key(|s| natural_key(s));
        assert_eq!(v, ["a.tif", "z1.tif", "z2.tif", "z10.tif"]);
    }
}
