//! The one error type of the library: every failure names the file or the limit it is about.
//!
//! Loaders, scene parsing and the backends all return `Result<T, Error>`; the CLI prints the
//! chain through anyhow. Nothing in the library panics on bad input.

use std::path::{Path, PathBuf};

pub type Result<T, E = Error> = std::result::Result<T, E>;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The file could not be opened or read at all.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The file was read, but its contents are wrong (bad header, wrong size, NaN voxels...).
    #[error("{path}: {msg}")]
    Format { path: PathBuf, msg: String },
    /// A scene value is out of range or inconsistent (no file, e.g. for scenes built in code).
    #[error("invalid scene: {0}")]
    Scene(String),
    /// The device cannot take this work (texture size, buffer size, missing feature).
    #[error("device limit: {0}")]
    DeviceLimit(String),
    /// An error in a file a scene refers to, with the scene named too.
    #[error("{scene}: {source}")]
    InScene {
        scene: PathBuf,
        #[source]
        source: Box<Error>,
    },
    /// No usable adapter / platform, or the driver failed.
    #[error("device: {0}")]
    Device(String),
}

impl Error {
    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        Error::Io { path: path.as_ref().to_path_buf(), source }
    }
    pub fn format(path: impl AsRef<Path>, msg: impl Into<String>) -> Self {
        Error::Format { path: path.as_ref().to_path_buf(), msg: msg.into() }
    }
}

/// An error and its causes, each said once, as the command line and the viewer print them: the
/// library's errors already print their source in their own message (`Error::Io`'s "path:
/// reason"), so a cause that the message so far ends with is left out rather than repeated as
/// anyhow's `{:#}` would.
pub fn report(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let s = cause.to_string();
        if out.ends_with(&s) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&s);
    }
    out
}
