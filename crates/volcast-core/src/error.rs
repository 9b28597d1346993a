//! The one error type of the library: every failure names the file or the limit it is about.
//!
//! Loaders, scene parsing and the backends all return `Result<T, Error>`. Each error's message
//! says only its own level and `source()` gives the cause (`Io`'s "path", its `io::Error`), so
//! a chain is printed once, level by level: `report` (the CLI, the viewer) and `chain` (one
//! error, e.g. as a Python exception's text) join the levels with ": ". Nothing in the library
//! panics on bad input.

use std::path::{Path, PathBuf};

pub type Result<T, E = Error> = std::result::Result<T, E>;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The file could not be opened or read at all (why: `source`).
    #[error("{path}")]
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
    /// An error in a file a scene refers to (`source`), with the scene named too.
    #[error("{scene}")]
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

/// An anyhow error and its causes, each said once, as the command line and the viewer print
/// them: every level's own message, ": "-joined (anyhow's `{:#}` does the same).
pub fn report(e: &anyhow::Error) -> String {
    e.chain().map(|c| c.to_string()).collect::<Vec<_>>().join(": ")
}

/// One error and its sources, ": "-joined: the whole message of a library error (`Io`'s
/// "path: reason") where it is shown without anyhow, and of third-party errors that keep their
/// cause in `source()` (dicom-rs).
pub fn chain(e: &dyn std::error::Error) -> String {
    let mut out = e.to_string();
    let mut cur = e.source();
    while let Some(c) = cur {
        out.push_str(": ");
        out.push_str(&c.to_string());
        cur = c.source();
    }
    out
}
