//! The viewer's state and its one input handler: the scene being viewed (as loaded and as
//! edited), the TF editor, the scene file's watch, and `ViewState::handle`, which the window
//! (ui.rs, app.rs) and `--script` (script.rs) both call with the same `Input`s.

use super::camera_control as cc;
use super::settings::Settings;
use super::tf_editor::{TfEditor, TfInput};
use crate::error::{Error, Result};
use crate::scene::input::{self, InputOptions, Loaded};
use crate::scene::{Scene, SceneFile, SkipMode};
use std::path::{Path, PathBuf};
use std::time::SystemTime;

/// Bins of the TF editor's histogram of s.
pub const HISTOGRAM_BINS: usize = 128;

/// One input, whatever produced it.
#[derive(Debug, Clone, PartialEq)]
pub enum Input {
    /// Left drag by (dx, dy) pixels.
    Orbit { dx: f64, dy: f64 },
    /// Middle or shift drag by (dx, dy) pixels over an image `height` pixels high.
    Pan { dx: f64, dy: f64, height: f64 },
    /// Wheel steps (positive: towards the target).
    Dolly(f64),
    /// R: the loaded scene's camera.
    ResetCamera,
    /// X / Y / Z (shift: from the negative side).
    AxisView { axis: usize, negative: bool },
    /// K / shift+K: the next / previous skip mode.
    CycleSkip { forward: bool },
    /// A TF editor gesture with the pick radius in the editor's normalised units.
    Tf(TfInput, [f64; 2]),
    /// The side panel's (or a script's `set`) settings.
    Settings(Box<Settings>),
    /// S: a full-resolution screenshot (PNG); the path, or the next free one.
    Screenshot(Option<PathBuf>),
    /// Ctrl+S: the settings as a scene file; the path, or `--save-scene`'s.
    SaveScene(Option<PathBuf>),
    /// F12: a PNG of the whole window (the window only; a script has none).
    WindowShot(Option<PathBuf>),
    /// Ctrl+Q or closing the window.
    Quit,
}

/// What an input asks of the caller beyond the state's own change.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    Nothing,
    /// The scene changed: render it.
    Changed,
    /// Render the scene at full resolution into this PNG.
    Screenshot(PathBuf),
    /// Capture the window into this PNG.
    WindowShot(PathBuf),
    Quit,
}

pub struct ViewState {
    /// The scene file, or the volume whose automatic scene is viewed.
    pub scene_path: PathBuf,
    /// `--size` and `--preset`, for every reload.
    opts: InputOptions,
    /// The file as parsed or as the automatic scene wrote it (for Ctrl+S), the folder its
    /// paths are relative to, the automatic scene's notes, and the scene it resolved to (for R).
    file: SceneFile,
    dir: PathBuf,
    notes: Vec<String>,
    pub loaded: Scene,
    /// The scene being viewed.
    pub scene: Scene,
    pub editor: TfEditor,
    /// Voxels per bin of s over [0, 1] (the window in force).
    pub histogram: Vec<u64>,
    /// The last error (an invalid edit of the file or a setting), shown until the next success.
    pub error: Option<String>,
    /// Where Ctrl+S writes and where screenshots go.
    pub save_path: PathBuf,
    pub shots_dir: PathBuf,
    shots_taken: u32,
    mtime: Option<SystemTime>,
}

impl ViewState {
    /// Loads the scene file, or the volume's automatic scene (with `--size` and `--preset`).
    pub fn load(path: &Path, opts: InputOptions, save_path: Option<PathBuf>, shots_dir: Option<PathBuf>) -> Result<ViewState> {
        let Loaded { file, dir: file_dir, scene, notes } = input::load(path, &opts)?;
        let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "scene".into());
        // A scene's copy goes beside it; a volume's into the current folder (data folders are
        // often read-only).
        let dir = match notes.is_empty() {
            true => path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new(".")),
            false => Path::new("."),
        };
        let save_path = save_path.unwrap_or_else(|| dir.join(format!("{stem}.view.toml")));
        let histogram = scene.volume.histogram(scene.window, HISTOGRAM_BINS);
        Ok(ViewState {
            scene_path: path.to_path_buf(),
            opts,
            editor: TfEditor::new(&scene.transfer),
            file,
            dir: file_dir,
            notes,
            loaded: scene.clone(),
            scene,
            histogram,
            error: None,
            save_path,
            shots_dir: shots_dir.unwrap_or_else(|| PathBuf::from(".")),
            shots_taken: 0,
            mtime: mtime(path),
        })
    }

    pub fn settings(&self) -> Settings {
        Settings::of(&self.scene)
    }

    /// The one handler of every input.
    pub fn handle(&mut self, input: Input) -> Outcome {
        let cam = self.scene.camera;
        let moved = match input {
            Input::Orbit { dx, dy } => cc::orbit(&cam, dx, dy),
            Input::Pan { dx, dy, height } => cc::pan(&cam, dx, dy, height),
            Input::Dolly(steps) => cc::dolly(&cam, steps),
            Input::ResetCamera => self.loaded.camera,
            Input::AxisView { axis, negative } => cc::axis_view(&cam, axis, negative),
            Input::CycleSkip { forward } => {
                let all = SkipMode::ALL;
                let i = all.iter().position(|m| *m == self.scene.skip).unwrap_or(0);
                let n = all.len();
                let mut s = self.settings();
                s.skip = all[if forward { (i + 1) % n } else { (i + n - 1) % n }];
                return self.apply_settings(&s);
            }
            Input::Tf(t, pick) => {
                if !self.editor.handle(t, pick) {
                    return Outcome::Nothing;
                }
                return match self.editor.transfer(self.scene.transfer.table_size()) {
                    Ok(tf) => {
                        self.scene.transfer = tf;
                        Outcome::Changed
                    }
                    Err(e) => self.fail(e),
                };
            }
            Input::Settings(s) => return self.apply_settings(&s),
            Input::Screenshot(path) => return Outcome::Screenshot(path.unwrap_or_else(|| self.next_shot("view"))),
            Input::WindowShot(path) => return Outcome::WindowShot(path.unwrap_or_else(|| self.next_shot("window"))),
            Input::SaveScene(path) => {
                let path = path.unwrap_or_else(|| self.save_path.clone());
                return match self.save_scene(&path) {
                    Ok(()) => {
                        println!("volcast view: scene saved to {}", path.display());
                        Outcome::Nothing
                    }
                    Err(e) => self.fail(e),
                };
            }
            Input::Quit => return Outcome::Quit,
        };
        if moved.validate().is_err() || moved == cam {
            return Outcome::Nothing;
        }
        self.scene.camera = moved;
        Outcome::Changed
    }

    /// The settings applied to a copy of the scene, kept if it validates.
    fn apply_settings(&mut self, s: &Settings) -> Outcome {
        if *s == self.settings() {
            return Outcome::Nothing;
        }
        let mut next = self.scene.clone();
        s.apply(&mut next);
        match next.validate() {
            Ok(()) => {
                self.scene = next;
                self.error = None;
                Outcome::Changed
            }
            Err(e) => self.fail(e),
        }
    }

    fn fail(&mut self, e: Error) -> Outcome {
        self.error = Some(chain(&e));
        Outcome::Nothing
    }

    /// Writes the current settings as a scene file.
    pub fn save_scene(&self, path: &Path) -> Result<()> {
        let loaded =
            Loaded { file: self.file.clone(), dir: self.dir.clone(), scene: self.scene.clone(), notes: self.notes.clone() };
        let header = loaded.header(&self.scene_path, "volcast view");
        crate::scene::save::write_scene(path, &self.file, &self.dir, &self.scene, &header)
    }

    /// The next screenshot file `<stem>-<what>-NNNN.png` in the shots folder not yet taken.
    fn next_shot(&mut self, what: &str) -> PathBuf {
        let stem = self.scene_path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        loop {
            self.shots_taken += 1;
            let p = self.shots_dir.join(format!("{stem}-{what}-{:04}.png", self.shots_taken));
            if !p.exists() {
                return p;
            }
        }
    }

    /// Checks the scene file's modification time; when it changed, reloads it: a valid file
    /// replaces the scene (camera and TF included: the file is what the user edited), an invalid
    /// one leaves the scene as it was and sets `error`. Returns whether the scene changed.
    pub fn poll_file(&mut self) -> bool {
        let now = mtime(&self.scene_path);
        if now == self.mtime {
            return false;
        }
        self.mtime = now;
        match input::load(&self.scene_path, &self.opts) {
            Ok(Loaded { file, dir, scene, notes }) => {
                self.histogram = scene.volume.histogram(scene.window, HISTOGRAM_BINS);
                self.editor = TfEditor::new(&scene.transfer);
                self.file = file;
                self.dir = dir;
                self.notes = notes;
                self.loaded = scene.clone();
                self.scene = scene;
                self.error = None;
                true
            }
            Err(e) => {
                self.error = Some(chain(&e));
                false
            }
        }
    }
}

/// The error and its causes, `: `-separated (as the command line prints them).
pub fn chain(e: &dyn std::error::Error) -> String {
    crate::error::chain(e)
}

fn mtime(path: &Path) -> Option<SystemTime> {
    std::fs::metadata(path).and_then(|m| m.modified()).ok()
}
