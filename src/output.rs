//! The one way volcast writes an output file: into a temporary file next to it, then renamed over
//! it, so a failure (or a crash) never leaves a truncated PNG, CSV or JSON behind.
//!
//! The temporary file is `.NAME.PID-N.partial` in the target's directory (the same file system,
//! so the rename is atomic); it is removed on every failure, a panic of the writing closure
//! included, and errors name the file the user asked for, never the temporary one.

use crate::error::{Error, Result};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Writes `path` through `write`, which gets a buffered writer into the temporary file. The
/// target changes only if `write` succeeds and everything reaches the file: an existing file
/// survives a failed write untouched. The error is an `Error::Io` naming `path`.
pub fn write_atomic<F>(path: &Path, write: F) -> Result<()>
where
    F: FnOnce(&mut dyn Write) -> std::io::Result<()>,
{
    let (mut tmp, file) = Temp::create(path)?;
    let mut w = BufWriter::new(file);
    write(&mut w).map_err(|e| Error::io(path, e))?;
    drop(w.into_inner().map_err(|e| Error::io(path, e.into_error()))?);
    std::fs::rename(&tmp.path, path).map_err(|e| Error::io(path, e))?;
    tmp.renamed = true;
    Ok(())
}

/// Writes `text` to `path` atomically.
pub fn write_text(path: &Path, text: &str) -> Result<()> {
    write_atomic(path, |w| w.write_all(text.as_bytes()))
}

/// Encodes `img` as PNG (8-bit RGB or RGBA, as the buffer is) into `path` atomically.
pub fn write_png<P>(path: &Path, img: &image::ImageBuffer<P, Vec<u8>>) -> Result<()>
where
    P: image::PixelWithColorType<Subpixel = u8>,
{
    use image::ImageEncoder as _;
    write_atomic(path, |w| {
        image::codecs::png::PngEncoder::new(w)
            .write_image(img.as_raw(), img.width(), img.height(), P::COLOR_TYPE)
            .map_err(|e| match e {
                image::ImageError::IoError(e) => e,
                other => std::io::Error::other(format!("cannot write PNG: {other}")),
            })
    })
}

/// The temporary file; removed when dropped, unless it has been renamed to the target.
struct Temp {
    path: PathBuf,
    renamed: bool,
}

impl Temp {
    /// Creates a new, empty temporary file next to `path`; never opens an existing one.
    fn create(path: &Path) -> Result<(Temp, std::fs::File)> {
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let name = path.file_name().ok_or_else(|| Error::format(path, "not a file name"))?;
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let tmp_name = format!(".{}.{}-{n}.partial", name.to_string_lossy(), std::process::id());
        let tmp = path.with_file_name(tmp_name);
        let file = std::fs::File::create_new(&tmp).map_err(|e| Error::io(path, e))?;
        Ok((Temp { path: tmp, renamed: false }, file))
    }
}

impl Drop for Temp {
    fn drop(&mut self) {
        if !self.renamed {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}
