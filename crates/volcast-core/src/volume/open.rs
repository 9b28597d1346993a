//! Opening a volume by its format: `Format::detect` (extension, else content), the options a
//! scene's `[volume]` passes (`LoadOptions`), and the dispatch to each loader, which refuses
//! `frame` and `series` for formats that have neither.

#[cfg(feature = "dicom")]
use super::dicom;
use super::{dicom_magic, metaimage, nifti, nrrd, tiff, Volume};
use crate::error::{Error, Result};
use std::path::Path;

/// A volume file format `open` recognises (docs/FORMATS.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Nrrd,
    Nifti,
    Dicom,
    MetaImage,
    Tiff,
}

impl Format {
    pub fn name(self) -> &'static str {
        match self {
            Format::Nrrd => "NRRD",
            Format::Nifti => "NIfTI",
            Format::Dicom => "DICOM",
            Format::MetaImage => "MetaImage",
            Format::Tiff => "TIFF",
        }
    }

    /// The format of `path`: by extension (`.nrrd .nhdr .nii .nii.gz .dcm .mhd .mha .tif
    /// .tiff`), else by content: a directory holding DICOM files or TIFFs, or a file with the
    /// DICOM preamble's `DICM` at byte 128 (series files often have no extension). None for
    /// anything else: a raw file, which needs dims and type from the scene.
    pub fn detect(path: &Path) -> Option<Format> {
        if path.is_dir() {
            return dicom_magic::is_dicom_dir(path)
                .then_some(Format::Dicom)
                .or_else(|| tiff::is_tiff_dir(path).then_some(Format::Tiff));
        }
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("").to_ascii_lowercase();
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
        match ext.as_str() {
            "nrrd" | "nhdr" => Some(Format::Nrrd),
            "nii" => Some(Format::Nifti),
            "gz" if name.ends_with(".nii.gz") => Some(Format::Nifti),
            "dcm" | "dicom" => Some(Format::Dicom),
            "mhd" | "mha" => Some(Format::MetaImage),
            "tif" | "tiff" => Some(Format::Tiff),
            _ => dicom_magic::has_dicom_magic(path).then_some(Format::Dicom),
        }
    }
}

/// The refusal of a directory that `Format::detect` does not recognise.
pub const NOT_A_VOLUME_DIR: &str =
    "a directory is a volume only if it holds DICOM files (a series) or .tif/.tiff files (a stack); this one holds neither";

/// What a scene's `[volume]` may tell a loader besides the path.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LoadOptions {
    /// Replace NaN and +-inf voxels by this value (`nan = <value>`).
    pub nan: Option<f64>,
    /// The time frame of a 4-D NIfTI file (`frame = N`, default 0).
    pub frame: Option<u64>,
    /// The Series Instance UID to read from a DICOM directory holding several (`series`).
    pub series: Option<String>,
    /// The scene's spacing: TIFF stacks, which carry no z spacing, take it from here.
    pub spacing: Option<[f64; 3]>,
}

/// Loads a volume file by its format (`Format::detect`) with default options; a file of no
/// known format needs a raw description, so it is refused here with a hint.
pub fn load(path: &Path) -> Result<Volume> {
    open(path, &LoadOptions::default())
}

/// Loads `path` in its format with `opts`; `frame` and `series` are refused, naming the key,
/// for formats that have no frames or series.
pub fn open(path: &Path, opts: &LoadOptions) -> Result<Volume> {
    let Some(format) = Format::detect(path) else {
        if path.is_dir() {
            return Err(Error::format(path, NOT_A_VOLUME_DIR));
        }
        return Err(Error::format(
            path,
            "not a volume format volcast recognises (NRRD .nrrd/.nhdr, NIfTI .nii/.nii.gz, DICOM .dcm or a DICOM directory, \
             MetaImage .mhd/.mha, TIFF .tif/.tiff or a TIFF directory); raw volumes need dims and type: use a scene file \
             with [volume] path, dims, type",
        ));
    };
    if opts.frame.is_some() && format != Format::Nifti {
        return Err(Error::Scene(format!(
            "[volume] frame is for 4-D NIfTI files; {} is {} (no time frames)",
            path.display(),
            format.name()
        )));
    }
    if opts.series.is_some() && format != Format::Dicom {
        return Err(Error::Scene(format!(
            "[volume] series is for DICOM directories; {} is {} (no series)",
            path.display(),
            format.name()
        )));
    }
    match format {
        Format::Nrrd => nrrd::load_with(path, opts.nan),
        Format::Nifti => nifti::load(path, opts),
        #[cfg(feature = "dicom")]
        Format::Dicom => dicom::load(path, opts),
        #[cfg(not(feature = "dicom"))]
        Format::Dicom => Err(Error::Format {
            path: path.to_path_buf(),
            msg: "is DICOM, and this build of volcast-core has no DICOM reader (its `dicom` feature is off)".into(),
        }),
        Format::MetaImage => metaimage::load(path, opts),
        Format::Tiff => tiff::load(path, opts),
    }
}
