//! Runs a study: per scene the reference (cached), the plan of configurations, their timing on
//! the GPU backend given (bench's protocol: warm-up, then N frames of the benchmark camera
//! path's first view, GPU time from timestamp queries) and their error against the reference.
//!
//! In three phases, as `volcast bench` runs: every piece of host work first (scenes, CPU
//! references, precision conversions), then every timing back to back (seconds of host work
//! between timed configurations let a GPU's clock fall: docs/BENCHMARKS.md section 9), then
//! one fully read-back frame per configuration for its error.

use super::metrics::{self, ErrorStats};
use super::reference::{self, Reference, Source};
use super::{load_native, pareto, plan, Axis, Planned, Settings, StoredVolumes};
use crate::backend::opencl::OpenClBackend;
use crate::backend::wgpu::{Readback, WgpuBackend};
use crate::backend::{Backend, BackendKind, Frame};
use crate::bench::{self, Timing};
use crate::scene::Scene;
use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};

/// The GPU backend a study times.
pub enum Gpu {
    /// wgpu's compute ray caster or its raster (fragment) pipeline.
    Wgpu(Box<WgpuBackend>, bench::Path),
    OpenCl(Box<OpenClBackend>),
}

impl Gpu {
    /// The backend `kind` names (wgpu, fragment or opencl; the CPU has no GPU time to study).
    pub fn new(kind: BackendKind, cl_device: Option<&str>) -> Result<Gpu> {
        Ok(match kind {
            BackendKind::Wgpu => Gpu::Wgpu(Box::new(WgpuBackend::new()?), bench::Path::Compute),
            BackendKind::Fragment => Gpu::Wgpu(Box::new(WgpuBackend::new()?), bench::Path::Fragment),
            BackendKind::Opencl => Gpu::OpenCl(Box::new(OpenClBackend::new(cl_device)?)),
            BackendKind::Cpu => {
                bail!("--backend cpu: the study times a GPU backend (wgpu, fragment or opencl) against the CPU reference")
            }
        })
    }

    pub fn name(&self) -> &'static str {
        match self {
            Gpu::Wgpu(_, bench::Path::Compute) => "wgpu",
            Gpu::Wgpu(_, bench::Path::Fragment) => "fragment",
            Gpu::OpenCl(_) => "opencl",
        }
    }

    pub fn device_name(&self) -> String {
        match self {
            Gpu::Wgpu(b, _) => b.device_name(),
            Gpu::OpenCl(b) => b.device_name(),
        }
    }

    /// One frame; OpenCL always reads everything back.
    pub fn frame(&mut self, scene: &Scene, readback: Readback) -> crate::Result<Frame> {
        match self {
            Gpu::Wgpu(b, path) => bench::render(b, *path, scene, readback),
            Gpu::OpenCl(b) => b.render(scene),
        }
    }
}

/// What `volcast study` was asked for.
#[derive(Debug, Clone)]
pub struct Options {
    pub axes: Vec<Axis>,
    /// Replaces every scene's image size.
    pub size: Option<(u32, u32)>,
    /// The TF preset of a volume given instead of a scene (its automatic scene).
    pub preset: Option<crate::scene::auto::Preset>,
    /// Timed frames per configuration.
    pub frames: usize,
    /// Untimed frames before them (at least bench::MIN_WARMUP_S of them).
    pub warmup: usize,
    pub reference_step: f64,
    pub cache_dir: PathBuf,
}

/// Which clock a row's times come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, strum::IntoStaticStr)]
#[strum(serialize_all = "kebab-case")]
pub enum Clock {
    /// Timestamp queries (wgpu) or kernel event profiling (OpenCL).
    Gpu,
    /// Host wall time, submit to read-back: the backend had no GPU timer.
    Wall,
}

impl Clock {
    pub fn name(self) -> &'static str {
        self.into()
    }
}

/// One measured configuration of a scene.
pub struct Row {
    pub planned: Planned,
    pub timing: Timing,
    pub clock: Clock,
    pub error: ErrorStats,
    /// Bytes a voxel of the volume takes on the GPU at this configuration's precision.
    pub bytes_per_voxel: usize,
    pub volume_bytes: u64,
    /// On the Pareto front of time against RMSE (among this scene's rows).
    pub pareto: bool,
}

impl Row {
    /// Median and 90th-percentile time per frame, ms, by `clock`.
    pub fn ms_median(&self) -> Option<f64> {
        match self.clock {
            Clock::Gpu => self.timing.gpu_median(),
            Clock::Wall => self.timing.wall_median(),
        }
    }
    pub fn ms_p90(&self) -> Option<f64> {
        match self.clock {
            Clock::Gpu => self.timing.gpu_p90(),
            Clock::Wall => self.timing.wall_p90(),
        }
    }
}

/// A scene's study: its rows (in plan order), what was skipped, and its reference.
pub struct SceneStudy {
    pub name: String,
    pub path: PathBuf,
    pub width: u32,
    pub height: u32,
    pub rows: Vec<Row>,
    pub notes: Vec<String>,
    pub reference_source: Source,
    pub reference_path: PathBuf,
    pub reference_ms: f64,
}

impl SceneStudy {
    /// The row of the scene's own configuration.
    pub fn default_row(&self) -> Option<&Row> {
        self.rows.iter().find(|r| r.planned.is_default)
    }
}

/// The scene's name in tables: its file stem.
pub fn scene_name(p: &Path) -> String {
    p.file_stem().and_then(|s| s.to_str()).unwrap_or("scene").to_string()
}

/// Runs the study of `scenes` on `gpu`; `log` gets one line per event worth telling (reference
/// cached or rendered, a cache file re-rendered and why).
pub fn run(scenes: &[PathBuf], opts: &Options, gpu: &mut Gpu, log: &mut dyn FnMut(&str)) -> Result<Vec<SceneStudy>> {
    struct Prepared {
        study: SceneStudy,
        runs: Vec<(Planned, Scene)>,
        reference: Frame,
        voxels: u64,
        base: Scene,
    }
    // Phase 1: host work.
    let mut prepared = Vec::new();
    for path in scenes {
        let name = scene_name(path);
        let (base, precision) =
            load_native(path, opts.size, opts.preset).with_context(|| format!("study of {}", path.display()))?;
        let default = Settings::of(&base, precision);
        let ref_scene = reference::reference_scene(&base, opts.reference_step)
            .with_context(|| format!("{}: reference at step {}", path.display(), opts.reference_step))?;
        if opts.axes.contains(&Axis::Step) && opts.reference_step >= default.step * super::STEP_FACTORS[0] {
            log(&format!(
                "{name}: the reference step {} is not finer than the finest swept step {}; its error is not meaningful",
                opts.reference_step,
                default.step * super::STEP_FACTORS[0]
            ));
        }
        let reference = obtain_reference(&name, &ref_scene, &opts.cache_dir, log)
            .with_context(|| format!("{}: CPU reference", path.display()))?;
        let mut stored = StoredVolumes::default();
        let (planned, notes) = plan(&base, &default, &opts.axes, &mut stored);
        let runs = planned
            .into_iter()
            .map(|p| {
                let s = p.settings.apply(&base, &mut stored).with_context(|| format!("{} {}", path.display(), p.label))?;
                Ok((p, s))
            })
            .collect::<Result<Vec<_>>>()?;
        prepared.push(Prepared {
            study: SceneStudy {
                name,
                path: path.clone(),
                width: base.width,
                height: base.height,
                rows: Vec::new(),
                notes,
                reference_source: reference.source,
                reference_path: reference.path,
                reference_ms: reference.render_ms,
            },
            runs,
            reference: reference.frame,
            voxels: base.volume.voxel_count() as u64,
            base,
        });
    }
    // Phase 2: timing, back to back.
    let per_run = (opts.frames + opts.warmup) as u64;
    let total: u64 = prepared.iter().map(|p| p.runs.len() as u64 * per_run).sum();
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg:40} [{bar:30}] {pos}/{len} frames, {elapsed}, eta {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut timings = Vec::new();
    let mut first = true;
    let gpu_name = gpu.name();
    for p in &prepared {
        for (planned, s) in &p.runs {
            bar.set_message(format!("{}: {}", p.study.name, planned.label));
            let what = || format!("{} {} on {gpu_name}", p.study.path.display(), planned.label);
            let mut render = |sc: &Scene, r: Readback| gpu.frame(sc, r);
            if std::mem::take(&mut first) {
                bench::warm_up_with(&mut render, s, bench::FIRST_WARMUP_S).with_context(what)?;
            }
            let (_, timing) =
                bench::time_frames_with(&mut render, s, opts.warmup, &[], &[], opts.frames, || bar.inc(1)).with_context(what)?;
            bar.inc(opts.warmup as u64);
            timings.push(timing);
        }
    }
    bar.finish_and_clear();
    // Phase 3: one full frame per configuration, against the reference.
    let mut timings = timings.into_iter();
    let mut out = Vec::new();
    for p in prepared {
        let mut study = p.study;
        for (planned, s) in p.runs {
            let timing = timings.next().expect("one timing per run");
            let f = gpu
                .frame(&s, Readback::Full)
                .with_context(|| format!("{} {} on {}", study.path.display(), planned.label, gpu.name()))?;
            let clock =
                if timing.gpu_ms.len() == timing.wall_ms.len() && !timing.gpu_ms.is_empty() { Clock::Gpu } else { Clock::Wall };
            let bytes_per_voxel = crate::volume::precision::bytes_per_voxel(planned.settings.precision, &p.base.volume);
            study.rows.push(Row {
                error: metrics::error(&f, &p.reference),
                timing,
                clock,
                bytes_per_voxel,
                volume_bytes: bytes_per_voxel as u64 * p.voxels,
                pareto: false,
                planned,
            });
        }
        mark_front(&mut study.rows);
        out.push(study);
    }
    Ok(out)
}

/// Sets each row's `pareto` (time by its clock against RMSE).
pub fn mark_front(rows: &mut [Row]) {
    let pts: Vec<(f64, f64)> = rows.iter().map(|r| (r.ms_median().unwrap_or(f64::NAN), r.error.rmse)).collect();
    for (r, on) in rows.iter_mut().zip(pareto::front(&pts)) {
        r.pareto = on;
    }
}

/// The reference from the cache or the CPU, telling `log` which and why.
fn obtain_reference(name: &str, scene: &Scene, dir: &Path, log: &mut dyn FnMut(&str)) -> Result<Reference> {
    let what = format!("CPU reference at step {} ({}x{})", scene.step, scene.width, scene.height);
    log(&format!("{name}: {what}: looking in {}", dir.display()));
    let r = reference::obtain(scene, dir)?;
    match &r.source {
        Source::Cached => log(&format!("{name}: reference cache hit: {}", r.path.display())),
        Source::Rendered => {
            log(&format!("{name}: reference rendered in {:.1} s, cached as {}", r.render_ms / 1e3, r.path.display()))
        }
        Source::Rerendered(why) => log(&format!(
            "{name}: the cache file {} {why}; re-rendered in {:.1} s and replaced",
            r.path.display(),
            r.render_ms / 1e3
        )),
    }
    if let Some(e) = &r.write_error {
        log(&format!("{name}: warning: the reference could not be cached: {e}"));
    }
    Ok(r)
}
