//! What a command takes where it takes a scene: a TOML scene file, or a volume file or folder in
//! any format `volcast info` reads, which gets the automatic scene (scene/auto.rs). One loader
//! for every command and the viewer, so each accepts the same inputs with the same errors.

use super::auto::{self, Preset};
use super::{in_scene, Scene, SceneFile, VolumeSection};
use crate::error::{Error, Result};
use crate::volume;
use std::path::{Path, PathBuf};

/// What the command line adds to an input.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct InputOptions {
    /// `--preset`: volumes only.
    pub preset: Option<Preset>,
    /// `--size`: replaces a scene file's image size; an automatic scene's size.
    pub size: Option<[u32; 2]>,
}

/// An input loaded: the scene file's sections (as read, or as the automatic scene wrote them),
/// the folder its relative paths start from, the resolved scene and, for a volume, what each
/// automatic choice came from.
#[derive(Debug, Clone)]
pub struct Loaded {
    pub file: SceneFile,
    pub dir: PathBuf,
    pub scene: Scene,
    /// Empty for a scene file.
    pub notes: Vec<String>,
}

impl Loaded {
    pub fn is_volume(&self) -> bool {
        !self.notes.is_empty()
    }

    /// The header of a saved copy: where it came from and, for an automatic scene, each choice.
    pub fn header(&self, path: &Path, by: &str) -> Vec<String> {
        let mut h =
            vec![format!("Written by `{by}` from {}: `volcast render` of this file renders the same image.", path.display())];
        if self.is_volume() {
            h.push("The automatic scene (docs/AUTO_SCENE.md):".into());
            h.extend(self.notes.iter().map(|n| format!("  {n}")));
        }
        h
    }
}

/// Whether `path` is read as a scene file: a `.toml` file, or a file that is neither a folder
/// nor of a volume format `volume::Format::detect` knows (then it must parse as a scene).
pub fn is_scene_path(path: &Path) -> bool {
    path.extension().is_some_and(|e| e.eq_ignore_ascii_case("toml")) || (!path.is_dir() && volume::Format::detect(path).is_none())
}

/// Loads `path` as a scene file or as a volume with its automatic scene.
pub fn load(path: &Path, opts: &InputOptions) -> Result<Loaded> {
    if !path.exists() {
        return Err(Error::io(path, std::io::Error::new(std::io::ErrorKind::NotFound, "no such scene or volume file")));
    }
    if is_scene_path(path) {
        if opts.preset.is_some() {
            return Err(Error::format(
                path,
                "--preset is for volume files and folders (an automatic scene); a scene file gives its own [transfer]",
            ));
        }
        let file = read_scene_file(path)?;
        let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        let mut scene = file.resolve(&dir).map_err(|e| in_scene(path, e))?;
        if let Some([w, h]) = opts.size {
            scene.width = w;
            scene.height = h;
        }
        return Ok(Loaded { file, dir, scene, notes: Vec::new() });
    }
    // The volume's path is written as given, relative to the current folder.
    let dir = PathBuf::from(".");
    let section = VolumeSection { path: Some(path.to_path_buf()), ..Default::default() };
    let vol = section.load(&dir)?;
    let auto = auto::scene_file(&vol, path, opts.preset, opts.size).map_err(|e| in_volume(path, e))?;
    let scene = auto.file.resolve_with(&dir, vol).map_err(|e| in_volume(path, e))?;
    Ok(Loaded { file: auto.file, dir, scene, notes: auto.notes })
}

/// A scene file's sections; a file that is not one is refused with why it is not a volume
/// either, so that a wrong file says what was expected.
fn read_scene_file(path: &Path) -> Result<SceneFile> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let parsed = match std::str::from_utf8(&bytes) {
        Ok(text) => toml::from_str::<SceneFile>(text).map_err(|e| e.to_string()),
        Err(_) => Err("not UTF-8 text".to_string()),
    };
    match parsed {
        Ok(file) => Ok(file),
        // A .toml file is a scene: its errors are the scene's.
        Err(e) if path.extension().is_some_and(|x| x.eq_ignore_ascii_case("toml")) => {
            Err(Error::format(path, format!("scene file: {e}")))
        }
        Err(e) => Err(Error::format(
            path,
            format!(
                "is not a TOML scene ({}) and not a volume volcast reads: its name and content match no volume format (.nrrd/.nhdr, \
                 .nii/.nii.gz, .dcm or a DICOM file, .mhd/.mha, .tif/.tiff, or a DICOM or TIFF folder); a raw file needs a scene \
                 with [volume] dims and type",
                e.trim().lines().next().unwrap_or("")
            ),
        )),
    }
}

fn in_volume(path: &Path, e: Error) -> Error {
    match e {
        Error::Scene(msg) => Error::format(path, msg),
        other => other,
    }
}
