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

fn byte_map<S: ToString>(v: Vec<(S, u64)>) -> serde_json::Value {
    serde_json::Value::Object(v.into_iter().map(|(k, b)| (k.to_string(), b.into())).collect())
}

/// `--stats`: the frame's backend, adapter, scene facts, times and counters as JSON.
fn write_stats(path: &Path, sc: &Scene, b: &dyn Backend, f: &Frame) -> Result<()> {
    // 32-bit keys (u32, i32, f32 volumes whose classification ran on the device) take wider
    // min/max buffers.
    let wide = crate::skip::gpu_build::KeyKind::of(&sc.volume.data).is_some_and(|k| k.wide())
        && b.skip_built_on().as_deref() == Some("gpu");
    let v = serde_json::json!({
        "backend": b.name(),
        "adapter": b.device_name(),
        "volume": sc.volume.name,
        "mode": sc.mode.name(),
        "width": f.width,
        "height": f.height,
        "step": sc.step,
        "gpu_time_ms": f.gpu_time_ms,
        "wall_time_ms": f.wall_time_ms,
        "rays": f.counters.rays,
        "hits": f.counters.hits,
        "samples": f.counters.samples,
        "terminated": f.counters.terminated,
        // Multi-pass: rays processed by the intermediate and main pass, and samples, per pass.
        "passes": f.passes,
        // Multi-pass with geometry: intermediate and main rays per layer section.
        "layers": f.layers,
        // The fragment backend only: invocations per stage and passes run (README).
        "fragment": f.fragment,
        // Iso mode: surfaces composited and pixels the deferred shading pass shaded.
        "iso": f.iso,
        "lit": sc.is_lit(),
        "lights": sc.world_lights().len(),
        "gradient": sc.shading_in_force().map(|s| s.gradient.name()),
        // Accuracy options (docs/ACCURACY.md) and the volume's memory on the GPU.
        "integration": sc.integration.name(),
        "jitter": sc.jitter.on.then_some(sc.jitter.seed),
        "precision": sc.precision.name(),
        "bytes_per_voxel": crate::volume::precision::bytes_per_voxel(sc.precision, &sc.volume),
        "volume_bytes": crate::volume::precision::bytes_per_voxel(sc.precision, &sc.volume) as u64 * sc.volume.voxel_count() as u64,
        // The skip structures: build time of this frame's build (GPU timestamps when built on
        // the GPU), and the bytes of the renderer's structures and of the GPU build's buffers.
        "skip": sc.skip.name(),
        "nn_build": sc.nn_build.name(),
        // nn-octant: how its maps were read (atlas, bound: the frame's octant map, switch).
        "octant_lookup": b.last_feature_key().filter(|k| k.skip == crate::scene::SkipMode::NnOctant).map(|k| format!("{:?}", k.octant).to_lowercase()),
        "skip_build_ms": f.skip_build_ms,
        "skip_built_on": b.skip_built_on(),
        "skip_structure_bytes": byte_map(crate::skip::structure_bytes(sc.volume.dims, sc.skip)),
        "skip_gpu_build_bytes": b.skip_built_on().is_some_and(|w| w.starts_with("gpu")).then(|| byte_map(if b.name() == "opencl" {
            crate::backend::opencl::skip_build::memory(sc.volume.dims, sc.skip, wide)
        } else {
            crate::backend::wgpu::skip_build::memory(sc.volume.dims, sc.skip, wide)
        })),
    });
    let text = serde_json::to_string_pretty(&v)?;
    crate::output::write_text(path, &(text + "\n"))?;
    Ok(())
}
