//! `volcast render` (a scene file, or a volume with its automatic scene, to a PNG, optionally
//! with frame statistics as JSON and the scene as a file) and `volcast demo` (the built-in
//! Shepp-Logan phantom scene, no data files needed).

use super::values::Size;
use crate::backend::{self, Backend, BackendKind, BackendOptions, Frame};
use crate::camera::{Camera, Projection};
use crate::scene::{Mode, Scene};
use crate::transfer::TransferFunction;
use crate::volume::procedural;
use anyhow::{Context, Result};
use glam::DVec3;
use std::path::Path;

/// What `render` was asked for.
pub struct RenderArgs<'a> {
    pub scene: &'a Path,
    pub output: &'a Path,
    pub backend: BackendKind,
    pub size: Option<Size>,
    pub stats: Option<&'a Path>,
    pub save_scene: Option<&'a Path>,
    pub preset: Option<crate::scene::auto::Preset>,
    pub cl_device: Option<String>,
}

pub fn render(args: &RenderArgs) -> Result<()> {
    let loaded = crate::scene::input::load(args.scene, &super::input_options(args.size, args.preset))?;
    for n in &loaded.notes {
        eprintln!("{}: {n}", args.scene.display());
    }
    let sc = &loaded.scene;
    let opts = BackendOptions { cl_device: args.cl_device.clone() };
    let mut b = backend::create(args.backend, &opts)?;
    let frame = b.render(sc).with_context(|| format!("rendering {}", args.scene.display()))?;
    frame.save_png(args.output)?;
    if let Some(p) = args.stats {
        write_stats(p, sc, b.as_ref(), &frame)?;
    }
    if let Some(p) = args.save_scene {
        let header = loaded.header(args.scene, "volcast render");
        crate::scene::save::write_scene(p, &loaded.file, &loaded.dir, sc, &header)?;
        eprintln!("{}: the scene rendered", p.display());
    }
    eprintln!(
        "{}: {}x{} with {} on {}{}",
        args.output.display(),
        frame.width,
        frame.height,
        b.name(),
        b.device_name(),
        frame.gpu_time_ms.map(|t| format!(", GPU {t:.3} ms")).unwrap_or_default()
    );
    Ok(())
}

pub fn demo(output: &Path, backend: BackendKind, size: Size) -> Result<()> {
    let sc = demo_scene(size)?;
    let mut b = backend::create(backend, &BackendOptions::default())
        .context("try `volcast demo --backend cpu` if no GPU driver is installed")?;
    let frame = b.render(&sc)?;
    frame.save_png(output)?;
    eprintln!("{}: demo rendered with {} on {}", output.display(), b.name(), b.device_name());
    Ok(())
}

/// The demo: the 3-D Shepp-Logan phantom, skull faint, inner ellipsoids in colour. The
/// wood-grain rings it once showed are partial volumes, not sampling (docs/ACCURACY.md section
/// 6): voxels straddling the skull (1.0) and the brain (0.2) interpolate through 0.3, the
/// inner ellipsoids' intensity, so the TF's band there paints the skull's voxel layers. No
/// step, filter, integration or jitter removes them; averaged voxels (3^3 sub-samples) and a
/// band of opacity 0.15 instead of 0.5 (the ellipsoids are thick, the skull's crossing thin)
/// leave them faint.
pub fn demo_scene(size: Size) -> crate::Result<Scene> {
    let vol = procedural::phantom_antialiased("shepp-logan", [128, 128, 128], 3)?;
    let mut sc = Scene::new(vol);
    sc.transfer = TransferFunction::new(vec![
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [0.15, 0.2, 0.3, 0.8, 0.0],
        [0.2, 0.3, 0.45, 0.9, 0.015],
        [0.25, 0.9, 0.5, 0.2, 0.05],
        [0.3, 1.0, 0.6, 0.2, 0.15],
        [0.35, 1.0, 0.8, 0.5, 0.0],
        [0.9, 1.0, 1.0, 1.0, 0.0],
        [1.0, 1.0, 0.95, 0.9, 0.04],
    ])?;
    sc.camera = Camera {
        eye: DVec3::new(1.4, 0.9, 1.6),
        target: DVec3::ZERO,
        up: DVec3::Z,
        projection: Projection::Perspective { fov_deg: 35.0 },
    };
    size.apply(&mut sc);
    sc.background = [0.05, 0.05, 0.08];
    sc.mode = Mode::Composite;
    sc.validate()?;
    Ok(sc)
}

/// `--stats`: `crate::stats::frame_stats` (the Python module's stats share its keys) as JSON.
fn write_stats(path: &Path, sc: &Scene, b: &dyn Backend, f: &Frame) -> Result<()> {
    let text = serde_json::to_string_pretty(&crate::stats::frame_stats(sc, b, f))?;
    crate::output::write_text(path, &(text + "\n"))?;
    Ok(())
}
