//! DICOM volumes through dicom-rs (`dicom-object`, `dicom-pixeldata`): one file (one slice or
//! a multi-frame grid such as an RT dose), or a directory holding a series of slice files,
//! stacked by position along the slice normal (docs/FORMATS.md gives the rules).
//!
//! Headers are read without pixel data first (`read_until(PIXEL_DATA)`), so that a series is
//! grouped, sorted and checked, and its dims checked against the limits, before any pixels are
//! decoded; then the slices are decoded one file at a time into the one output vector.

mod lengths;
mod rle;

use super::stream::{rescaled_type, Builder, Rescale};
use super::{check_dims_and_spacing, voxel_count, Endian, LoadOptions, ScalarType, Volume, Window};
use crate::error::{Error, Result};
use dicom_core::value::{PrimitiveValue, Value};
use dicom_core::VR;
use dicom_dictionary_std::tags;
use dicom_encoding::transfer_syntax::TransferSyntaxIndex;
use dicom_object::{DefaultDicomObject, OpenFileOptions, Tag};
use dicom_pixeldata::PixelDecoder;
use dicom_transfer_syntax_registry::TransferSyntaxRegistry;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Slice gaps may differ from their mean by this fraction (positions are decimal strings of a
/// few digits); more is an uneven series, which volcast refuses: its grid is regular.
const GAP_TOLERANCE: f64 = 0.01;
/// Image Orientation (Patient) direction cosines of one series agree to this.
const ORIENTATION_TOLERANCE: f64 = 1e-4;
/// Media Storage Directory (a DICOMDIR): an index, not an image.
const DICOMDIR_SOP_CLASS: &str = "1.2.840.10008.1.3.10";
const RLE_LOSSLESS: &str = "1.2.840.10008.1.2.5";

use super::dicom_magic::dir_files;
pub use super::dicom_magic::{has_dicom_magic, is_dicom_dir};

/// One series of a directory, as `volcast info DIR` lists it.
#[derive(Debug, Clone, PartialEq)]
pub struct SeriesSummary {
    pub uid: String,
    pub modality: String,
    pub description: String,
    pub files: usize,
}

/// The header facts of one slice file, read without its pixel data.
#[derive(Debug, Clone)]
struct SliceHeader {
    path: PathBuf,
    series: String,
    modality: String,
    description: String,
    rows: u32,
    cols: u32,
    frames: u32,
    position: Option<[f64; 3]>,
    orientation: Option<[f64; 6]>,
    pixel_spacing: Option<[f64; 2]>,
    /// Window Center and Width (0028,1050/1051), the first pair where several are given.
    window: Option<(f64, f64)>,
}

fn open_header(path: &Path) -> Result<DefaultDicomObject> {
    lengths::check(path)?;
    OpenFileOptions::new()
        .read_until(tags::PIXEL_DATA)
        .open_file(path)
        .map_err(|e| Error::format(path, format!("cannot read the DICOM header: {}", chain(&e))))
}

fn open_full(path: &Path) -> Result<DefaultDicomObject> {
    lengths::check(path)?;
    dicom_object::open_file(path)
        .map_err(|e| Error::format(path, format!("cannot read the DICOM file (truncated or corrupt?): {}", chain(&e))))
}

/// An element whose VR the writer did not know (UN, as rtdose_rle.dcm stores Pixel Spacing and
/// Grid Frame Offset Vector) holds its raw bytes; dicom-rs reads them as bytes, not by the
/// dictionary's VR, so text and numbers are recovered from them here.
fn un_bytes(obj: &DefaultDicomObject, tag: Tag) -> Option<Vec<u8>> {
    let e = obj.element_opt(tag).ok().flatten()?;
    (e.vr() == VR::UN).then(|| e.to_bytes().ok().map(|b| b.into_owned())).flatten()
}

fn text(obj: &DefaultDicomObject, tag: Tag) -> Option<String> {
    let s = match un_bytes(obj, tag) {
        Some(b) => String::from_utf8_lossy(&b).into_owned(),
        None => obj.element_opt(tag).ok().flatten()?.to_str().ok()?.into_owned(),
    };
    let s = s.trim_matches(|c: char| c == '\0' || c.is_whitespace());
    (!s.is_empty()).then(|| s.to_string())
}

/// A DS/IS value's numbers (from UN bytes: their text, split at backslashes).
fn numbers(obj: &DefaultDicomObject, tag: Tag) -> Option<Vec<f64>> {
    if un_bytes(obj, tag).is_some() {
        let t = text(obj, tag)?;
        return t.split('\\').map(|w| w.trim().parse::<f64>().ok()).collect();
    }
    obj.element_opt(tag).ok().flatten()?.to_multi_float64().ok()
}

fn number(obj: &DefaultDicomObject, tag: Tag) -> Option<f64> {
    numbers(obj, tag)?.first().copied()
}

/// A US/UL value (from UN bytes: 2 or 4 bytes little-endian, UN's encoding in the
/// little-endian syntaxes).
fn uint(obj: &DefaultDicomObject, tag: Tag) -> Option<u32> {
    if let Some(b) = un_bytes(obj, tag) {
        return match b.len() {
            2 => Some(u16::from_le_bytes([b[0], b[1]]) as u32),
            4 => Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            _ => None,
        };
    }
    obj.element_opt(tag).ok().flatten()?.to_int::<u32>().ok()
}

fn fixed<const N: usize>(v: Option<Vec<f64>>) -> Option<[f64; N]> {
    v.and_then(|v| <[f64; N]>::try_from(v).ok()).filter(|a| a.iter().all(|x| x.is_finite()))
}

fn slice_header(path: &Path, obj: &DefaultDicomObject) -> Result<SliceHeader> {
    let need = |tag: Tag, name: &str| uint(obj, tag).ok_or_else(|| Error::format(path, format!("no {name}: not an image")));
    Ok(SliceHeader {
        path: path.to_path_buf(),
        series: text(obj, tags::SERIES_INSTANCE_UID).unwrap_or_default(),
        modality: text(obj, tags::MODALITY).unwrap_or_default(),
        description: text(obj, tags::SERIES_DESCRIPTION).unwrap_or_default(),
        rows: need(tags::ROWS, "Rows (0028,0010)")?,
        cols: need(tags::COLUMNS, "Columns (0028,0011)")?,
        frames: text(obj, tags::NUMBER_OF_FRAMES).and_then(|s| s.parse().ok()).unwrap_or(1),
        position: fixed(numbers(obj, tags::IMAGE_POSITION_PATIENT)),
        orientation: fixed(numbers(obj, tags::IMAGE_ORIENTATION_PATIENT)),
        pixel_spacing: fixed(numbers(obj, tags::PIXEL_SPACING)),
        window: match (number(obj, tags::WINDOW_CENTER), number(obj, tags::WINDOW_WIDTH)) {
            (Some(c), Some(w)) if c.is_finite() && w.is_finite() && w >= 1.0 => Some((c, w)),
            _ => None,
        },
    })
}

/// The image files of `dir` (a DICOMDIR and other non-images are skipped), headers only.
fn scan(dir: &Path) -> Result<Vec<SliceHeader>> {
    let mut out = Vec::new();
    for f in dir_files(dir)?.into_iter().filter(|f| has_dicom_magic(f)) {
        let obj = open_header(&f)?;
        if obj.meta().media_storage_sop_class_uid().trim_end_matches('\0') == DICOMDIR_SOP_CLASS
            || uint(&obj, tags::ROWS).is_none()
        {
            continue;
        }
        out.push(slice_header(&f, &obj)?);
    }
    if out.is_empty() {
        return Err(Error::format(dir, "the directory holds no DICOM image files"));
    }
    Ok(out)
}

/// The series of a DICOM directory, by UID.
pub fn list_series(dir: &Path) -> Result<Vec<SeriesSummary>> {
    Ok(list_series_of(&scan(dir)?))
}

fn series_list(series: &[SeriesSummary]) -> String {
    series
        .iter()
        .map(|s| {
            format!(
                "\n  {} ({} files, {}{})",
                s.uid,
                s.files,
                s.modality,
                if s.description.is_empty() { String::new() } else { format!(", {:?}", s.description) }
            )
        })
        .collect()
}

/// Loads a DICOM file or a directory holding one series (or `opts.series` of several).
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Volume> {
    if path.is_dir() {
        return load_dir(path, opts);
    }
    if opts.series.is_some() {
        return Err(Error::Scene(format!("[volume] series is for DICOM directories; {} is one file", path.display())));
    }
    load_file(path, opts)
}

/// The physical z positions' common gap, refusing duplicates and uneven spacing.
fn regular_gap(path: &Path, sorted: &[f64], what: &str) -> Result<f64> {
    let n = sorted.len();
    let mean = (sorted[n - 1] - sorted[0]) / (n - 1) as f64;
    for (k, w) in sorted.windows(2).enumerate() {
        let gap = w[1] - w[0];
        if gap.abs() < 1e-6 {
            return Err(Error::format(
                path,
                format!("two slices lie at {} mm {what}: a volume has one slice per position", w[0]),
            ));
        }
        if (gap - mean).abs() > GAP_TOLERANCE * mean.abs() {
            return Err(Error::format(
                path,
                format!(
                    "slices are unevenly spaced: the gap between slices {k} and {} (at {} and {} mm {what}) is {gap:.4} mm, the mean gap is {mean:.4} mm (more than {}% apart); volcast needs a regular grid",
                    k + 1,
                    w[0],
                    w[1],
                    GAP_TOLERANCE * 100.0
                ),
            ));
        }
    }
    Ok(mean.abs())
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn load_dir(dir: &Path, opts: &LoadOptions) -> Result<Volume> {
    let all = scan(dir)?;
    let series = list_series_of(&all);
    let uid = match (&opts.series, series.len()) {
        (Some(want), _) => {
            if !series.iter().any(|s| &s.uid == want) {
                return Err(Error::format(
                    dir,
                    format!("[volume] series = {want:?} is not in the directory; its series:{}", series_list(&series)),
                ));
            }
            want.clone()
        }
        (None, 1) => series[0].uid.clone(),
        (None, n) => {
            return Err(Error::format(
                dir,
                format!("the directory holds {n} series: pick one with [volume] series = \"UID\":{}", series_list(&series)),
            ))
        }
    };
    let mut slices: Vec<SliceHeader> = all.into_iter().filter(|s| s.series == uid).collect();
    if slices.len() == 1 {
        // One file: its own frames (or its single slice) are the volume.
        return load_file(&slices[0].path, &LoadOptions { series: None, ..opts.clone() });
    }
    let first = slices[0].clone();
    for s in &slices {
        if s.frames != 1 {
            return Err(Error::format(
                &s.path,
                format!("a multi-frame file ({} frames) in a series directory: name the file itself as the volume", s.frames),
            ));
        }
        if (s.rows, s.cols) != (first.rows, first.cols) {
            return Err(Error::format(
                &s.path,
                format!(
                    "{}x{} pixels, but {} has {}x{}: a series' slices must agree",
                    s.cols,
                    s.rows,
                    first.path.display(),
                    first.cols,
                    first.rows
                ),
            ));
        }
    }
    let orientation = |s: &SliceHeader| {
        s.orientation.ok_or_else(|| {
            Error::format(&s.path, "no valid Image Orientation (Patient) (0020,0037): cannot place the slice in the series")
        })
    };
    let iop = orientation(&first)?;
    for s in &slices {
        let o = orientation(s)?;
        if o.iter().zip(&iop).any(|(a, b)| (a - b).abs() > ORIENTATION_TOLERANCE) {
            return Err(Error::format(
                &s.path,
                format!(
                    "Image Orientation (Patient) {o:?} differs from {iop:?} of {}: the slices are not parallel, so they do not stack into one grid",
                    first.path.display()
                ),
            ));
        }
    }
    let normal = cross([iop[0], iop[1], iop[2]], [iop[3], iop[4], iop[5]]);
    let mut keyed = Vec::with_capacity(slices.len());
    for s in slices.drain(..) {
        let p = s.position.ok_or_else(|| {
            Error::format(&s.path, "no valid Image Position (Patient) (0020,0032): cannot place the slice in the series")
        })?;
        keyed.push((dot(p, normal), s));
    }
    keyed.sort_by(|a, b| a.0.total_cmp(&b.0));
    let positions: Vec<f64> = keyed.iter().map(|k| k.0).collect();
    let dz = regular_gap(dir, &positions, "along the slice normal")?;
    let [dy, dx] = first.pixel_spacing.unwrap_or([1.0, 1.0]);
    let dims = [first.cols, first.rows, u32::try_from(keyed.len()).unwrap_or(u32::MAX)];
    let spacing = [dx, dy, dz];
    check_dims_and_spacing(dir, dims, spacing)?;

    // Pixel format and rescale of every slice, from its own header: a CT series may rescale
    // each slice differently, so one non-identity rescale makes the whole volume float.
    let mut objs_meta = Vec::with_capacity(keyed.len());
    for (_, s) in &keyed {
        let obj = open_header(&s.path)?;
        objs_meta.push((pixel_format(&s.path, &obj)?, slice_rescale(&s.path, &obj)?));
    }
    let src = objs_meta[0].0;
    if let Some(((_, s), _)) = keyed.iter().zip(&objs_meta).find(|(_, m)| m.0 != src) {
        return Err(Error::format(
            &s.path,
            format!("pixel type {} differs from the series' first slice ({})", src.name(), objs_meta[0].0.name()),
        ));
    }
    let any_rescale = objs_meta.iter().find_map(|m| m.1 .0);
    let n = voxel_count(dir, dims, if any_rescale.is_some() { rescaled_type(src) } else { src })? as usize;
    let mut b = Builder::new(dir, src, native(), n, any_rescale.map(|_| Rescale { slope: 1.0, inter: 0.0 }))?;
    let mut syntaxes = Vec::new();
    for ((_, s), (_, (r, _))) in keyed.iter().zip(&objs_meta) {
        let obj = open_full(&s.path)?;
        let syntax = check_syntax(&s.path, &obj)?;
        if !syntaxes.contains(&syntax.name) {
            syntaxes.push(syntax.name.clone());
        }
        if any_rescale.is_some() {
            b.set_rescale(r.unwrap_or(Rescale { slope: 1.0, inter: 0.0 }));
        }
        push_frames(&s.path, &obj, &mut b, &[0], &syntax)?;
    }
    let data = b.finish(dir, "series")?;
    let mut vol = Volume::new_with_nan(dir, dims, spacing, data, opts.nan)?;
    let rescale_fact = match any_rescale {
        Some(_) => format!(
            "Rescale Slope/Intercept per slice (first {}); {} stored as {}",
            objs_meta[0].1 .1,
            src.name(),
            vol.data.scalar_type().name()
        ),
        None => "none".into(),
    };
    vol.facts = vec![
        ("format".into(), format!("DICOM series ({})", syntaxes.join(", "))),
        ("modality".into(), first.modality.clone()),
        ("series UID".into(), uid),
        (
            "slices".into(),
            format!("{} files, sorted by Image Position (Patient) along the slice normal {normal:.4?}", keyed.len()),
        ),
        (
            "positions".into(),
            format!("{:.4} .. {:.4} mm along the normal, gap {dz:.4} mm", positions[0], positions[positions.len() - 1]),
        ),
        ("rescale".into(), rescale_fact),
        ("orientation".into(), orientation_fact(iop, normal)),
    ];
    vol.display_window = first.window.map(display_window);
    vol.patient_axes = Some(patient_axes(iop, normal));
    if let Some(w) = vol.display_window {
        vol.facts.push(("window".into(), window_fact(first.window, w)));
    }
    Ok(vol)
}

fn list_series_of(all: &[SliceHeader]) -> Vec<SeriesSummary> {
    let mut by_uid: BTreeMap<&str, SeriesSummary> = BTreeMap::new();
    for s in all {
        by_uid
            .entry(&s.series)
            .or_insert_with(|| SeriesSummary {
                uid: s.series.clone(),
                modality: s.modality.clone(),
                description: s.description.clone(),
                files: 0,
            })
            .files += 1;
    }
    by_uid.into_values().collect()
}

/// Decoded pixel data are in this machine's byte order (dicom-rs decodes into native form).
fn native() -> Endian {
    if cfg!(target_endian = "big") {
        Endian::Big
    } else {
        Endian::Little
    }
}

/// The stored type of one grey sample; colour and odd bit depths are refused.
fn pixel_format(path: &Path, obj: &DefaultDicomObject) -> Result<ScalarType> {
    let spp = uint(obj, tags::SAMPLES_PER_PIXEL).unwrap_or(1);
    if spp != 1 {
        let pi = text(obj, tags::PHOTOMETRIC_INTERPRETATION).unwrap_or_default();
        return Err(Error::format(
            path,
            format!("{spp} samples per pixel ({pi}): volcast reads grey-scale (one sample) images only"),
        ));
    }
    let bits = uint(obj, tags::BITS_ALLOCATED).ok_or_else(|| Error::format(path, "no Bits Allocated (0028,0100)"))?;
    let signed = uint(obj, tags::PIXEL_REPRESENTATION).unwrap_or(0) == 1;
    Ok(match (bits, signed) {
        (8, false) => ScalarType::U8,
        (8, true) => ScalarType::I8,
        (16, false) => ScalarType::U16,
        (16, true) => ScalarType::I16,
        (32, false) => ScalarType::U32,
        (32, true) => ScalarType::I32,
        (b, _) => return Err(Error::format(path, format!("Bits Allocated {b}: volcast reads 8, 16 or 32")))?,
    })
}

/// Rescale Slope/Intercept, times Dose Grid Scaling for RT dose; None for the identity. The
/// string says where it came from.
fn slice_rescale(path: &Path, obj: &DefaultDicomObject) -> Result<(Option<Rescale>, String)> {
    let slope = number(obj, tags::RESCALE_SLOPE);
    let inter = number(obj, tags::RESCALE_INTERCEPT);
    let dose = number(obj, tags::DOSE_GRID_SCALING);
    let (s, i) = (slope.unwrap_or(1.0) * dose.unwrap_or(1.0), inter.unwrap_or(0.0));
    if !(s.is_finite() && i.is_finite()) {
        return Err(Error::format(path, format!("rescale slope {s} and intercept {i} must be finite")));
    }
    let mut what = Vec::new();
    if slope.is_some() || inter.is_some() {
        what.push(format!("Rescale Slope {} Intercept {}", slope.unwrap_or(1.0), i));
    }
    if let Some(d) = dose {
        what.push(format!("Dose Grid Scaling {d}"));
    }
    let what = if what.is_empty() { "none".to_string() } else { format!("v * {s} + {i} ({})", what.join(", ")) };
    Ok((Rescale::non_identity(s, i), what))
}

/// The transfer syntax, refusing (by name) those the built-in decoders cannot decode.
fn check_syntax(path: &Path, obj: &DefaultDicomObject) -> Result<Syntax> {
    let uid = obj.meta().transfer_syntax().trim_end_matches('\0').to_string();
    let ts = TransferSyntaxRegistry
        .get(&uid)
        .ok_or_else(|| Error::format(path, format!("unknown transfer syntax {uid}: volcast cannot decode its pixel data")))?;
    if !ts.can_decode_all() {
        return Err(Error::format(
            path,
            format!(
                "transfer syntax {} ({uid}) is not supported: volcast has no decoder for it (docs/FORMATS.md lists those it decodes); convert the file, e.g. to Explicit VR Little Endian",
                ts.name()
            ),
        ));
    }
    // Native big-endian pixel data parsed as OW are swapped per 16-bit word; 8- and 32-bit
    // samples then need their bytes or words put back in order.
    let ow = obj.element(tags::PIXEL_DATA).is_ok_and(|e| matches!(e.value(), Value::Primitive(PrimitiveValue::U16(_))));
    Ok(Syntax {
        name: ts.name().to_string(),
        regroup: ts.endianness() == dicom_encoding::Endianness::Big && ow,
        rle: uid == RLE_LOSSLESS,
    })
}

/// An error and its sources, `: `-joined (dicom-rs puts the cause in the sources).
fn chain(e: &dyn std::error::Error) -> String {
    crate::error::chain(e)
}

/// Undoes a big-endian OW parse for samples that are not 16 bits: in native (little-endian)
/// memory an 8-bit pair comes out swapped, and a 32-bit sample's two words in reverse order.
fn regroup_words(bytes: &[u8], bits: u16) -> Vec<u8> {
    let mut out = bytes.to_vec();
    match bits {
        8 => out.chunks_exact_mut(2).for_each(|c| c.swap(0, 1)),
        32 => out.chunks_exact_mut(4).for_each(|c| {
            c.swap(0, 2);
            c.swap(1, 3);
        }),
        _ => {}
    }
    out
}

/// How one file's pixel data are laid out, from `check_syntax`.
struct Syntax {
    name: String,
    /// Big-endian OW: 8- and 32-bit samples need `regroup_words`.
    regroup: bool,
    /// RLE Lossless: decoded by `rle`, not dicom-pixeldata, whose decoder refuses 32-bit samples
    /// and indexes past a short segment (a panic, found by tests/formats.rs's damaged files).
    rle: bool,
}

/// Decodes `obj`'s pixel data and appends `frames` (in that order) to `b`.
fn push_frames(path: &Path, obj: &DefaultDicomObject, b: &mut Builder, frames: &[u32], syntax: &Syntax) -> Result<()> {
    if syntax.rle {
        return push_rle_frames(path, obj, b, frames);
    }
    let px = obj.decode_pixel_data().map_err(|e| Error::format(path, format!("cannot decode the pixel data: {}", chain(&e))))?;
    let bits = px.bits_allocated();
    let (stored, signed) = (px.bits_stored(), px.pixel_representation() == dicom_pixeldata::PixelRepresentation::Signed);
    let expected = px.rows() as usize * px.columns() as usize * (bits as usize).div_ceil(8);
    for &f in frames {
        let bytes = px.frame_data(f).map_err(|_| {
            Error::format(
                path,
                format!("pixel data end before frame {f} of {} ends: the file is truncated", px.number_of_frames()),
            )
        })?;
        if bytes.len() != expected {
            return Err(Error::format(path, format!("frame {f} has {} bytes of pixel data, {expected} expected", bytes.len())));
        }
        let regrouped = (syntax.regroup && bits != 16 && native() == Endian::Little).then(|| regroup_words(bytes, bits));
        push_samples(path, b, regrouped.as_deref().unwrap_or(bytes), bits, stored, signed)?;
    }
    Ok(())
}

/// RLE Lossless frames, one fragment each, through `rle::decode_frame` (`pixel_format` has
/// checked one sample of 8, 16 or 32 bits).
fn push_rle_frames(path: &Path, obj: &DefaultDicomObject, b: &mut Builder, frames: &[u32]) -> Result<()> {
    let rows = uint(obj, tags::ROWS).unwrap_or(0) as usize;
    let cols = uint(obj, tags::COLUMNS).unwrap_or(0) as usize;
    let bits = uint(obj, tags::BITS_ALLOCATED).unwrap_or(0) as u16;
    if !matches!(bits, 8 | 16 | 32) {
        return Err(Error::format(path, format!("Bits Allocated {bits}: volcast reads 8, 16 or 32")));
    }
    let stored = uint(obj, tags::BITS_STORED).unwrap_or(bits as u32) as u16;
    let signed = uint(obj, tags::PIXEL_REPRESENTATION).unwrap_or(0) == 1;
    let pd = obj.element(tags::PIXEL_DATA).map_err(|_| Error::format(path, "no Pixel Data (7FE0,0010)"))?;
    let fragments = pd.value().fragments().ok_or_else(|| Error::format(path, "RLE pixel data are not encapsulated"))?;
    for &f in frames {
        let frag = fragments.get(f as usize).ok_or_else(|| {
            Error::format(
                path,
                format!(
                    "RLE pixel data hold {} fragments, frame {f} has none (one fragment per frame expected)",
                    fragments.len()
                ),
            )
        })?;
        let bytes = rle::decode_frame(path, f as usize, frag.as_ref(), rows * cols, bits as usize / 8)?;
        push_samples(path, b, &bytes, bits, stored, signed)?;
    }
    Ok(())
}

/// Appends one frame's native samples, masked to Bits Stored.
fn push_samples(path: &Path, b: &mut Builder, bytes: &[u8], bits: u16, stored: u16, signed: bool) -> Result<()> {
    if stored == 0 || stored > bits {
        return Err(Error::format(path, format!("Bits Stored {stored} must be 1 ..= Bits Allocated {bits}")));
    }
    if stored < bits {
        b.push_bytes(&mask_bits(bytes, bits, stored, signed));
    } else {
        b.push_bytes(bytes);
    }
    Ok(())
}

/// Samples with fewer stored bits than allocated: the bits above Bits Stored cleared (they may
/// hold overlays), and signed values sign-extended from the stored top bit.
fn mask_bits(bytes: &[u8], bits: u16, stored: u16, signed: bool) -> Vec<u8> {
    let size = bits as usize / 8;
    let mask: u32 = if stored >= 32 { u32::MAX } else { (1u32 << stored) - 1 };
    let top = 1u32 << (stored - 1);
    let little = native() == Endian::Little;
    let mut out = bytes.to_vec();
    for c in out.chunks_exact_mut(size) {
        let mut a = [0u8; 4];
        let mut v = if little {
            a[..size].copy_from_slice(c);
            u32::from_le_bytes(a)
        } else {
            a[4 - size..].copy_from_slice(c);
            u32::from_be_bytes(a)
        } & mask;
        if signed && v & top != 0 {
            v |= !mask;
        }
        if little {
            c.copy_from_slice(&v.to_le_bytes()[..size]);
        } else {
            c.copy_from_slice(&v.to_be_bytes()[4 - size..]);
        }
    }
    out
}

fn load_file(path: &Path, opts: &LoadOptions) -> Result<Volume> {
    // The header first: dims and limits are checked before the pixel data are read.
    let head = open_header(path)?;
    let s = slice_header(path, &head)?;
    let src = pixel_format(path, &head)?;
    let (rescale, rescale_what) = slice_rescale(path, &head)?;
    let frames = s.frames.max(1);
    let [dy, dx] = s.pixel_spacing.unwrap_or([1.0, 1.0]);
    // Frame order and z spacing: a Grid Frame Offset Vector (RT dose) gives each frame's
    // offset along the normal, sorted here like a series' positions; else Spacing Between
    // Slices, else Slice Thickness, else 1.
    let gfov = numbers(&head, tags::GRID_FRAME_OFFSET_VECTOR).filter(|v| frames > 1 && !v.is_empty());
    let mut order: Vec<u32> = (0..frames).collect();
    let (dz, z_what) = match &gfov {
        Some(v) if v.len() != frames as usize => {
            return Err(Error::format(path, format!("Grid Frame Offset Vector has {} values for {frames} frames", v.len())))
        }
        Some(v) => {
            order.sort_by(|&a, &b| v[a as usize].total_cmp(&v[b as usize]));
            let sorted: Vec<f64> = order.iter().map(|&i| v[i as usize]).collect();
            (regular_gap(path, &sorted, "in the Grid Frame Offset Vector")?, "Grid Frame Offset Vector".to_string())
        }
        None => match (number(&head, tags::SPACING_BETWEEN_SLICES), number(&head, tags::SLICE_THICKNESS)) {
            (Some(d), _) if d > 0.0 => (d, "Spacing Between Slices".into()),
            (_, Some(t)) if t > 0.0 => (t, "Slice Thickness".into()),
            _ => (1.0, "none given: 1".into()),
        },
    };
    let dims = [s.cols, s.rows, frames];
    let spacing = [dx, dy, dz];
    check_dims_and_spacing(path, dims, spacing)?;
    let out = if rescale.is_some() { rescaled_type(src) } else { src };
    let n = voxel_count(path, dims, out)? as usize;
    drop(head);

    let obj = open_full(path)?;
    let syntax = check_syntax(path, &obj)?;
    let ts = syntax.name.clone();
    let mut b = Builder::new(path, src, native(), n, rescale)?;
    push_frames(path, &obj, &mut b, &order, &syntax)?;
    drop(obj);
    let data = b.finish(path, "pixel data")?;
    let mut vol = Volume::new_with_nan(path, dims, spacing, data, opts.nan)?;
    let mut facts = vec![
        ("format".into(), format!("DICOM ({ts})")),
        ("modality".into(), s.modality.clone()),
        ("series UID".into(), s.series.clone()),
    ];
    facts.push(("frames".into(), format!("{frames} (z spacing from {z_what})")));
    let stored =
        if rescale.is_some() { format!("; {} stored as {}", src.name(), vol.data.scalar_type().name()) } else { String::new() };
    facts.push(("rescale".into(), format!("{rescale_what}{stored}")));
    if let Some(iop) = s.orientation {
        let normal = cross([iop[0], iop[1], iop[2]], [iop[3], iop[4], iop[5]]);
        facts.push(("orientation".into(), orientation_fact(iop, normal)));
        vol.patient_axes = Some(patient_axes(iop, normal));
    }
    vol.display_window = s.window.map(display_window);
    if let Some(w) = vol.display_window {
        facts.push(("window".into(), window_fact(s.window, w)));
    }
    vol.facts = facts;
    Ok(vol)
}

/// DICOM's linear VOI function (PS3.3 C.11.2.1.2): values at or below `c - 0.5 - (w - 1) / 2`
/// show black, values above `c - 0.5 + (w - 1) / 2` white; that interval is the window.
fn display_window((c, w): (f64, f64)) -> Window {
    Window { lo: c - 0.5 - (w - 1.0) / 2.0, hi: c - 0.5 + (w - 1.0) / 2.0 }
}

fn window_fact(cw: Option<(f64, f64)>, w: Window) -> String {
    let (c, width) = cw.unwrap_or_default();
    format!("Window Center {c} Width {width}: {} .. {} (the automatic scene's window)", w.lo, w.hi)
}

/// The LPS+ direction of each index axis: i along a row, j down a column, k along the normal
/// (the order slices and frames are stacked in), each normalised.
fn patient_axes(iop: [f64; 6], normal: [f64; 3]) -> [[f64; 3]; 3] {
    let unit = |v: [f64; 3]| {
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if n > 0.0 {
            v.map(|x| x / n)
        } else {
            v
        }
    };
    [unit([iop[0], iop[1], iop[2]]), unit([iop[3], iop[4], iop[5]]), unit(normal)]
}

/// The index axes' patient directions (LPS+, DICOM's convention), and the rendering policy.
fn orientation_fact(iop: [f64; 6], normal: [f64; 3]) -> String {
    let m = [[iop[0], iop[3], normal[0]], [iop[1], iop[4], normal[1]], [iop[2], iop[5], normal[2]]];
    let codes = super::nifti::axis_codes(m, ['L', 'P', 'S'], ['R', 'A', 'I']);
    format!("axes {codes} (i = row direction, j = column direction, k = normal); not applied: rendered in index order")
}
