//! Shared by the criterion benches: where the data lives, and the shared-data rule (missing
//! data fails under `CI`, skips with a message otherwise).

use std::path::PathBuf;

/// `$VOLCAST_DATA/volumes` or `../shared/data/volumes`, if it holds `needed`.
pub fn volumes_dir(needed: &str) -> Option<PathBuf> {
    let dir = std::env::var_os("VOLCAST_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data"))
        .join("volumes");
    if dir.join(needed).exists() {
        return Some(dir);
    }
    if std::env::var_os("CI").is_some() {
        panic!("CI is set but {} lacks {needed}", dir.display());
    }
    eprintln!("skipping benchmark: {} not found in {} (set VOLCAST_DATA)", needed, dir.display());
    None
}
