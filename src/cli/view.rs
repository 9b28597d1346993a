//! `volcast view`: the interactive window, or with `--script` the same handlers replayed with
//! no window (src/view/).

use super::values::Size;
use crate::backend::BackendKind;
use crate::view::{app, script, state::ViewState};
use anyhow::{bail, Context, Result};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct ViewArgs {
    /// The scene (TOML), or a volume file or folder with its automatic scene
    /// (docs/AUTO_SCENE.md); it is watched, and an edit on disk reloads it.
    pub scene: PathBuf,
    /// For a volume: the automatic scene's TF preset (docs/AUTO_SCENE.md); default: a ramp
    /// placed from the volume's histogram.
    #[arg(long, value_parser = super::values::enum_arg::<crate::scene::auto::Preset>("preset"))]
    pub preset: Option<crate::scene::auto::Preset>,
    /// Override the scene's image size (the full resolution of frames and screenshots).
    #[arg(long)]
    pub size: Option<Size>,
    /// wgpu (the compute ray caster) or fragment (its raster twin).
    #[arg(long, value_parser = super::values::enum_arg::<BackendKind>("backend"), default_value = "wgpu")]
    pub backend: BackendKind,
    /// Replay the input events of FILE through the viewer's handlers with no window, then exit
    /// (commands: orbit, pan, dolly, key, tf, set, render, screenshot, save, reload,
    /// print-camera; README "volcast view").
    #[arg(long)]
    pub script: Option<PathBuf>,
    /// Where Ctrl+S writes the scene (default: `<stem>.view.toml` in SCENE's folder, or in the
    /// current folder for a volume).
    #[arg(long)]
    pub save_scene: Option<PathBuf>,
    /// Folder of the S screenshots and F12 window PNGs (default: the current folder).
    #[arg(long)]
    pub shots: Option<PathBuf>,
    /// Print the final camera as a [camera] section on exit.
    #[arg(long)]
    pub print_camera: bool,
}

pub fn run(a: &ViewArgs) -> Result<()> {
    if !matches!(a.backend, BackendKind::Wgpu | BackendKind::Fragment) {
        bail!("volcast view runs the wgpu backends: --backend wgpu or fragment (not {})", a.backend.name());
    }
    if let Some(dir) = &a.shots {
        std::fs::create_dir_all(dir).with_context(|| format!("creating the screenshot folder {}", dir.display()))?;
    }
    let opts = super::input_options(a.size, a.preset);
    let mut state = ViewState::load(&a.scene, opts, a.save_scene.clone(), a.shots.clone())?;
    match &a.script {
        Some(file) => {
            let mut backend = crate::backend::create(a.backend, &Default::default())?;
            script::run(&mut state, backend.as_mut(), file)?;
            if a.print_camera {
                print!("{}", crate::scene::save::camera_toml(&state.scene.camera));
            }
            Ok(())
        }
        None => app::run(state, app::WindowOptions { backend: a.backend, print_camera: a.print_camera }),
    }
}
