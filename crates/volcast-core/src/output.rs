//! The one way volcast writes an output file: into a temporary file next to it, then renamed over
//! it, so a failure (or a crash) never leaves a truncated PNG, CSV or JSON behind.
//!
//! The temporary file is `.NAME.PID-N.partial` in the target's directory (the same file system,
//! so the rename is atomic); it is removed on every failure, a panic of the writing closure
//! included, and errors name the file the user asked for, never the temporary one.
//!
//! What the path names: a symbolic link is written through (the file it points to is
//! replaced, the link stays); a character device or FIFO (`/dev/null`, a pipe) is written
//! directly, never replaced by a regular file; a directory or any other non-regular file is
//! refused. `check_outputs` applies the same rules before a command renders, so a bad output
//! path fails in milliseconds, not after the frame, and two outputs naming one file are refused.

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
    let target = match resolve(path)? {
        Target::Stream => {
            // A device or pipe: written in place (there is nothing to rename over).
            let file = std::fs::OpenOptions::new().write(true).open(path).map_err(|e| Error::io(path, e))?;
            let mut w = BufWriter::new(file);
            write(&mut w).map_err(|e| Error::io(path, e))?;
            return w.flush().map_err(|e| Error::io(path, e));
        }
        Target::File(t) => t,
    };
    let (mut tmp, file) = Temp::create(path, &target)?;
    let mut w = BufWriter::new(file);
    write(&mut w).map_err(|e| Error::io(path, e))?;
    let file = w.into_inner().map_err(|e| Error::io(path, e.into_error()))?;
    // A full disk may only show when the data is flushed to it.
    file.sync_all().map_err(|e| Error::io(path, e))?;
    drop(file);
    std::fs::rename(&tmp.path, &target).map_err(|e| Error::io(path, e))?;
    tmp.renamed = true;
    Ok(())
}

/// Where a write to `path` goes.
enum Target {
    /// A regular file (or none yet) at this path: the link's target for a symbolic link.
    File(PathBuf),
    /// A character device or FIFO, written in place.
    Stream,
}

fn resolve(path: &Path) -> Result<Target> {
    if path.as_os_str().is_empty() || path.file_name().is_none() {
        return Err(Error::format(path, "the output path names no file"));
    }
    // Follows links: a link is written through to what it points to.
    let target = match std::fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_symlink() => std::fs::canonicalize(path).map_err(|e| {
            Error::io(path, std::io::Error::new(e.kind(), format!("the symbolic link points nowhere usable: {e}")))
        })?,
        _ => path.to_path_buf(),
    };
    match std::fs::metadata(&target) {
        Ok(m) if m.is_file() => Ok(Target::File(target)),
        Ok(m) if m.is_dir() => Err(Error::format(path, "is a directory; give a file name")),
        Ok(m) => {
            #[cfg(unix)]
            {
                use std::os::unix::fs::FileTypeExt;
                let t = m.file_type();
                if t.is_char_device() || t.is_fifo() {
                    return Ok(Target::Stream);
                }
            }
            let _ = m;
            Err(Error::format(path, "is not a regular file, a character device or a pipe; refusing to replace it"))
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            let dir = match target.parent() {
                Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
                _ => PathBuf::from("."),
            };
            if !dir.is_dir() {
                return Err(Error::format(path, format!("its directory {} does not exist", dir.display())));
            }
            Ok(Target::File(target))
        }
        Err(e) => Err(Error::io(path, e)),
    }
}

/// Checks output paths before any work: each must be writable as `write_atomic` writes it (its
/// directory exists, it is no directory), and no two may name the same file (`-o a.png
/// --stats a.png` would write the JSON over the PNG). Errors name the user's paths.
pub fn check_outputs(paths: &[&Path]) -> Result<()> {
    let mut seen: Vec<(PathBuf, &Path)> = Vec::new();
    for &p in paths {
        let key = match resolve(p)? {
            Target::Stream => continue,
            Target::File(t) => identity(&t),
        };
        if let Some((_, first)) = seen.iter().find(|(k, _)| *k == key) {
            return Err(Error::format(p, format!("names the same file as {}; give each output its own file", first.display())));
        }
        seen.push((key, p));
    }
    Ok(())
}

/// A file's identity for `check_outputs`: its canonical directory and its name.
fn identity(t: &Path) -> PathBuf {
    let dir = match t.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let dir = std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf());
    dir.join(t.file_name().unwrap_or_default())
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
        image::codecs::png::PngEncoder::new(w).write_image(img.as_raw(), img.width(), img.height(), P::COLOR_TYPE).map_err(|e| {
            match e {
                image::ImageError::IoError(e) => e,
                other => std::io::Error::other(format!("cannot write PNG: {other}")),
            }
        })
    })
}

/// The temporary file; removed when dropped, unless it has been renamed to the target.
struct Temp {
    path: PathBuf,
    renamed: bool,
}

impl Temp {
    /// Creates a new, empty temporary file next to `target` (what `path` resolves to); never
    /// opens an existing one. Errors name `path`.
    fn create(path: &Path, target: &Path) -> Result<(Temp, std::fs::File)> {
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let name = target.file_name().ok_or_else(|| Error::format(path, "not a file name"))?;
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let tmp_name = format!(".{}.{}-{n}.partial", name.to_string_lossy(), std::process::id());
        let tmp = target.with_file_name(tmp_name);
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
