//! Whether a file or a directory is DICOM, by the preamble alone: compiled with or without the
//! `dicom` feature, so that a build without it still names a DICOM input as one (and refuses it
//! with a clear message) rather than mistaking it for a raw file.

use crate::error::{Error, Result};
use std::io::Read;
use std::path::{Path, PathBuf};

/// A file with the DICOM preamble: `DICM` at byte 128.
pub fn has_dicom_magic(path: &Path) -> bool {
    let mut head = [0u8; 132];
    std::fs::File::open(path).and_then(|mut f| f.read_exact(&mut head)).is_ok() && &head[128..] == b"DICM"
}

/// A directory with at least one DICOM file (by its preamble) directly in it.
pub fn is_dicom_dir(dir: &Path) -> bool {
    dir_files(dir).map(|files| files.iter().any(|f| has_dicom_magic(f))).unwrap_or(false)
}

/// The regular, non-hidden files directly in `dir`, by name (sorting is by position later;
/// this only makes the scan and its messages deterministic).
pub(super) fn dir_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let hidden = entry.file_name().to_string_lossy().starts_with('.');
        if !hidden && entry.path().is_file() {
            files.push(entry.path());
        }
    }
    files.sort();
    Ok(files)
}
