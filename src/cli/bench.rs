//! `volcast bench`: the VTK GPU ray-cast benchmark protocol over scenes and configurations
//! (skip modes, pass structures, compute or fragment, tile shapes): warm-up frames, then N
//! frames each turning the camera 1 degree in azimuth and 1 in elevation; median and p90 GPU
//! time (timestamp queries) and wall time per frame, samples, structure builds; optionally the
//! error of frame 0 against the CPU reference, and a spec for the pygfx peer (benches/peers).

use super::compare::passes_name;
use super::table::{Column, Table};
use super::values::{enum_arg, parse_tile, Size};
use crate::backend::cpu::CpuBackend;
use crate::backend::wgpu::{Readback, WgpuBackend};
use crate::backend::{Backend, Frame};
use crate::bench::{self, protocol_cameras, Path as GpuPath, Timing};
use crate::compare::{diff, DiffStats, CROSSCHECK_HARDWARE_TOL};
use crate::scene::{Mode, Passes, Scene, SkipMode, Tile};
use anyhow::{Context, Result};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One configuration of a scene to time.
#[derive(Debug, Clone, Copy)]
pub struct Config {
    pub path: GpuPath,
    pub passes: Passes,
    pub skip: SkipMode,
    pub tile: Tile,
    pub lighting: Lighting,
    /// `[render] compaction`: None keeps the scene's.
    pub compaction: Option<bool>,
}

impl Config {
    pub fn label(&self) -> String {
        let mut s = format!("{} {} {}", self.path.name(), passes_name(self.passes), self.skip.name());
        if self.path == GpuPath::Compute && self.passes == Passes::Single {
            let _ = write!(s, " {}", self.tile.label());
        }
        if self.lighting != Lighting::Scene {
            let _ = write!(s, " {}", self.lighting.name());
        }
        match self.compaction {
            Some(true) => s.push_str(" compacted"),
            Some(false) => s.push_str(" naive"),
            None => {}
        }
        s
    }
}

/// `--lighting`: what a configuration lights (docs/LIGHTING.md), to time what lighting costs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Lighting {
    /// As the scene file says.
    Scene,
    /// No lighting (composite scenes only: iso is always lit).
    Unlit,
    /// Lit with the model's central differences (the scene's [shading], else the defaults).
    Central,
    /// Lit with the precomputed gradient texture.
    Precomputed,
}

impl Lighting {
    pub fn name(self) -> &'static str {
        match self {
            Lighting::Scene => "scene-lighting",
            Lighting::Unlit => "unlit",
            Lighting::Central => "lit-central",
            Lighting::Precomputed => "lit-precomputed",
        }
    }

    /// `sc` lit as this choice says; an error for an unlit iso scene.
    pub fn apply(self, sc: &mut Scene) -> Result<()> {
        let gradient = match self {
            Lighting::Scene => return Ok(()),
            Lighting::Unlit if sc.mode == Mode::Iso => anyhow::bail!("--lighting unlit: iso scenes are always lit"),
            Lighting::Unlit => {
                sc.shading = None;
                sc.lights.clear();
                return Ok(());
            }
            Lighting::Central => crate::scene::Gradient::Central,
            Lighting::Precomputed => crate::scene::Gradient::Precomputed,
        };
        if !sc.mode.can_be_lit() {
            anyhow::bail!("--lighting {}: mode {} is unlit", self.name(), sc.mode.name());
        }
        let mut sh = sc.shading_in_force().unwrap_or_default();
        sh.gradient = gradient;
        sc.shading = Some(sh);
        Ok(())
    }
}

/// `volcast bench`'s options (clap parses them straight into this).
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Scene files, or volumes (each with its automatic scene).
    #[arg(required = true)]
    pub scenes: Vec<PathBuf>,
    /// For a volume (a file or folder given instead of a scene): the automatic scene's TF
    /// preset (docs/AUTO_SCENE.md); default: a ramp placed from the volume's histogram.
    #[arg(long, value_parser = enum_arg::<crate::scene::auto::Preset>("preset"))]
    pub preset: Option<crate::scene::auto::Preset>,
    /// Timed frames per configuration.
    #[arg(long, default_value_t = 50)]
    pub frames: usize,
    /// Untimed frames before them (on the same camera path), lasting at least 0.3 s; the first
    /// config gets 1 s of them, so the GPU's clock has risen after loading and CPU references.
    #[arg(long, default_value_t = 5)]
    pub warmup: usize,
    /// Skip modes, comma-separated (default: each scene's own).
    #[arg(long, value_delimiter = ',', value_parser = enum_arg::<SkipMode>("skip mode"))]
    pub skip: Option<Vec<SkipMode>>,
    /// Pass structures, comma-separated (default: each scene's own).
    #[arg(long, value_delimiter = ',', value_parser = enum_arg::<Passes>("pass structure"))]
    pub passes: Option<Vec<Passes>>,
    /// Pipelines, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "compute", value_parser = enum_arg::<GpuPath>("path"))]
    pub paths: Vec<GpuPath>,
    /// Sweep the tile shapes (8x8 16x8 16x16 32x4 32x8 64x1 256x1) and pixel orders (linear,
    /// tile, morton) of the single-pass compute ray caster, per skip mode.
    #[arg(long)]
    pub tiles: bool,
    /// Tile for every configuration, WxH or WxH-ORDER (linear, tile, morton), e.g. 16x8 or
    /// 32x4-morton; both sides powers of two, at most 1024 invocations (default: each scene's own).
    #[arg(long, value_parser = parse_tile)]
    pub tile: Option<Tile>,
    /// Override the scenes' render mode.
    #[arg(long, value_parser = enum_arg::<Mode>("mode"))]
    pub mode: Option<Mode>,
    /// Override the scenes' image size, e.g. 1024x1024.
    #[arg(long)]
    pub size: Option<Size>,
    /// Also report frame 0's difference from the CPU reference (mean / max / p99, 0..1).
    #[arg(long)]
    pub error: bool,
    /// Write per-configuration results as CSV.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Write a bar chart (log scale) of the median GPU times.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Write, per scene, the pygfx peer's spec (NAME.peer.json: volume, TF, the same camera
    /// path, image) and the CPU reference of frame 0 (NAME.reference.png) into this folder.
    #[arg(long)]
    pub peer_spec: Option<PathBuf>,
    /// Compile the fragment path's counters out (its sample counts then read 0).
    #[arg(long)]
    pub no_fragment_counters: bool,
    /// Lighting variants, comma-separated, to time what lighting costs: scene (as written),
    /// unlit, central (the model's gradients: six extra fetches a lit sample), precomputed (the
    /// gradient texture).
    #[arg(long, value_delimiter = ',', default_value = "scene", value_parser = enum_arg::<Lighting>("lighting"))]
    pub lighting: Vec<Lighting>,
    /// Compaction, comma-separated true / false (default: each scene's own): multi-pass stages
    /// over compacted ray lists or every ray, and iso mode's deferred shading over the list of
    /// pixels that hit or every pixel.
    #[arg(long, value_delimiter = ',')]
    pub compaction: Option<Vec<bool>>,
    /// Move the TF's opacity ramp every frame while the camera rotates (a user dragging a TF
    /// control point): every interior control point shifts by 0.03 sin(2 pi i / 24) in s, so
    /// each frame rebuilds the skip structures keyed on the TF, and its wall time includes the
    /// rebuild ("build ms": the build's own time, GPU timestamps for `nn_build = "gpu"`).
    /// The table then also gives each configuration's wall time against `ert`'s.
    #[arg(long)]
    pub tf_sweep: bool,
    /// First measure the fetch-rate limit on each scene (docs/BENCHMARKS.md section 11): the
    /// ray caster's rays, tile and sample points with only the trilinear fetches left in the
    /// loop, in r8unorm, r16unorm, r16float and r32float, through the texture unit and as eight
    /// loads; then the loop rebuilt stage by stage (+tf, +composite, +termination) and a buffer
    /// copy for the memory bandwidth (--limit-copy-mib). The configurations' table then gives samples a
    /// second and their fraction of the scene's limit (its own format and filter).
    #[arg(long)]
    pub limit: bool,
    /// Write the --limit table as CSV.
    #[arg(long, requires = "limit")]
    pub limit_csv: Option<PathBuf>,
    /// MiB the --limit copy kernel copies (capped by the device's storage-binding limit).
    #[arg(long, default_value_t = 1024, value_parser = clap::value_parser!(u64).range(1..=65536))]
    pub limit_copy_mib: u64,
}

pub struct Result1 {
    pub scene: String,
    pub config: Config,
    pub timing: Timing,
    pub last: Frame,
    pub error: Option<DiffStats>,
}

/// The configurations to time for `sc` (its own skip mode and passes unless overridden).
pub fn configs(args: &BenchArgs, sc: &Scene) -> Vec<Config> {
    let skips = args.skip.clone().unwrap_or_else(|| vec![sc.skip]);
    let mut out = Vec::new();
    if args.tiles {
        // Tiles shape only the single-pass compute dispatch.
        for &skip in &skips {
            for size in Tile::SHAPES {
                for order in crate::scene::PixelOrder::ALL {
                    for &lighting in &args.lighting {
                        out.push(Config {
                            path: GpuPath::Compute,
                            passes: Passes::Single,
                            skip,
                            tile: Tile { size, order },
                            lighting,
                            compaction: None,
                        });
                    }
                }
            }
        }
        return out;
    }
    let passes = args.passes.clone().unwrap_or_else(|| vec![sc.passes]);
    for &p in &passes {
        for &skip in &skips {
            for &path in &args.paths {
                for &lighting in &args.lighting {
                    for compaction in compactions(args) {
                        out.push(Config { path, passes: p, skip, tile: args.tile.unwrap_or(sc.tile), lighting, compaction });
                    }
                }
            }
        }
    }
    out
}

/// The compaction settings to sweep (one None: the scene's own).
fn compactions(args: &BenchArgs) -> Vec<Option<bool>> {
    match &args.compaction {
        Some(v) => v.iter().map(|&c| Some(c)).collect(),
        None => vec![None],
    }
}

pub fn run(args: &BenchArgs) -> Result<Vec<Result1>> {
    let mut b = WgpuBackend::new()?;
    b.fragment_counters = !args.no_fragment_counters;
    let device = b.device_name();
    let mut scenes = Vec::new();
    for p in &args.scenes {
        let mut sc = super::load_scene(p, args.size, args.preset)?;
        if let Some(m) = args.mode {
            sc.mode = m;
        }
        let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or("scene").to_string();
        scenes.push((p.clone(), stem, sc));
    }
    let mut total: usize = scenes.iter().map(|(_, _, sc)| configs(args, sc).len() * (args.frames + args.warmup)).sum();
    if args.limit {
        total += scenes.len() * super::limit::RUNS_PER_SCENE * args.frames.max(1);
    }
    let bar = indicatif::ProgressBar::new(total as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg:40} [{bar:30}] {pos}/{len} frames, {elapsed}, eta {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    // Three phases, so the GPU's timing runs back to back: seconds of host work (a CPU
    // reference) between timed configs let the GPU's clock fall, and the next configs ran up
    // to 5x slow on an H100 (docs/BENCHMARKS.md section 9). 1: every CPU reference (the
    // scene's, and one per lighting variant for --error); 2: timing; 3: the error frames.
    struct Planned {
        stem: String,
        path: PathBuf,
        cameras: Vec<crate::camera::Camera>,
        runs: Vec<(Config, Scene)>,
        reference: Option<Frame>,
        lit_refs: Vec<(Lighting, Frame)>,
    }
    // The limit first, on a GPU not yet warmed by the configurations (each kernel warms up).
    let limits = if args.limit {
        let named: Vec<(String, Scene)> = scenes.iter().map(|(_, stem, sc)| (stem.clone(), sc.clone())).collect();
        Some(super::limit::measure(args.frames, args.limit_copy_mib, b.context(), &named, &bar)?)
    } else {
        None
    };
    let mut plans = Vec::new();
    for (path, stem, sc) in &scenes {
        let cameras = protocol_cameras(&sc.camera, args.frames.max(1));
        let reference = if args.error || args.peer_spec.is_some() {
            bar.set_message(format!("{stem}: CPU reference of frame 0"));
            let mut cpu = CpuBackend::new();
            Some(cpu.render(sc).with_context(|| format!("CPU reference of {}", path.display()))?)
        } else {
            None
        };
        if let (Some(dir), Some(r)) = (&args.peer_spec, &reference) {
            write_peer_spec(dir, path, stem, sc, &cameras, args.warmup, r)?;
        }
        let runs: Vec<(Config, Scene)> = configs(args, sc)
            .into_iter()
            .map(|config| {
                let mut s = sc.clone();
                s.skip = config.skip;
                s.passes = config.passes;
                s.tile = config.tile;
                config.lighting.apply(&mut s).with_context(|| path.display().to_string())?;
                if let Some(c) = config.compaction {
                    s.compaction = Some(c);
                }
                Ok((config, s))
            })
            .collect::<Result<_>>()?;
        // --error against the reference of the lighting in force (frame 0 of each variant).
        let mut lit_refs: Vec<(Lighting, Frame)> = Vec::new();
        for (config, s) in &runs {
            if args.error && config.lighting != Lighting::Scene && !lit_refs.iter().any(|(l, _)| *l == config.lighting) {
                bar.set_message(format!("{stem}: CPU reference of frame 0, {}", config.lighting.name()));
                let f = CpuBackend::new().render(s).with_context(|| format!("CPU reference of {}", path.display()))?;
                lit_refs.push((config.lighting, f));
            }
        }
        plans.push(Planned { stem: stem.clone(), path: path.clone(), cameras, runs, reference, lit_refs });
    }
    let mut timed = Vec::new();
    let mut first = true;
    for plan in &plans {
        for (config, s) in &plan.runs {
            bar.set_message(format!("{}: {}", plan.stem, config.label()));
            if std::mem::take(&mut first) {
                bench::warm_up(&mut b, config.path, s, bench::FIRST_WARMUP_S)
                    .with_context(|| format!("{} {}", plan.path.display(), config.label()))?;
            }
            let tfs = if args.tf_sweep { bench::tf_sweep(&s.transfer, 24) } else { Vec::new() };
            let (last, timing) = bench::time_frames_with(
                &mut |s, r| bench::render(&mut b, config.path, s, r),
                s,
                args.warmup,
                &plan.cameras,
                &tfs,
                0,
                || bar.inc(1),
            )
            .with_context(|| format!("{} {}", plan.path.display(), config.label()))?;
            bar.inc(args.warmup as u64);
            timed.push((last, timing));
        }
    }
    let mut results = Vec::new();
    let mut timed = timed.into_iter();
    for plan in &plans {
        for (config, s) in &plan.runs {
            let (last, timing) = timed.next().expect("one timing per run");
            let reference = match plan.lit_refs.iter().find(|(l, _)| *l == config.lighting) {
                Some((_, f)) => Some(f),
                None => plan.reference.as_ref(),
            };
            let error = match reference {
                Some(r) if args.error => {
                    bar.set_message(format!("{}: error of {}", plan.stem, config.label()));
                    let f = bench::render(&mut b, config.path, s, Readback::Full)
                        .with_context(|| format!("{} {}", plan.path.display(), config.label()))?;
                    Some(diff(&f, r, &CROSSCHECK_HARDWARE_TOL))
                }
                _ => None,
            };
            results.push(Result1 { scene: plan.stem.clone(), config: *config, timing, last, error });
        }
    }
    bar.finish_and_clear();
    if let Some((l, bw)) = &limits {
        super::limit::print(&device, args.frames, l, bw.as_ref());
        if let Some(p) = &args.limit_csv {
            crate::output::write_text(p, &super::limit::csv(&device, l, bw.as_ref()))?;
            eprintln!("{}: written", p.display());
        }
    }
    let own_limit = |scene: &str| limits.as_ref().and_then(|(l, _)| l.iter().find(|x| x.scene == scene)).and_then(|x| x.own);
    print_table(args, &device, &results, &own_limit);
    if let Some(p) = &args.csv {
        crate::output::write_text(p, &csv(&results, &device, &own_limit))?;
        eprintln!("{}: written", p.display());
    }
    if let Some(p) = &args.plot {
        chart(&results, &device, args).save(p, 1400, 800)?;
        eprintln!("{}: written", p.display());
    }
    Ok(results)
}

fn ms(v: Option<f64>) -> String {
    v.map(|t| format!("{t:.3}")).unwrap_or_else(|| "-".into())
}

/// 10^9 samples a second of a result (median GPU time), and its fraction of `limit` (G/s).
fn rate(r: &Result1, limit: Option<f64>) -> (Option<f64>, Option<f64>) {
    let g = r.timing.gpu_median().filter(|&ms| ms > 0.0).map(|ms| r.timing.mean_samples() / (ms * 1e6));
    (g, g.zip(limit).map(|(g, l)| g / l))
}

fn print_table(args: &BenchArgs, device: &str, rs: &[Result1], limit: &dyn Fn(&str) -> Option<f64>) {
    println!(
        "bench on {device}: {} frames after {} warm-up, camera +1 deg azimuth and elevation per frame{}",
        args.frames,
        args.warmup,
        if args.tf_sweep { ", TF ramp moved every frame (wall times include the rebuilds)" } else { "" }
    );
    let table = Table::new(
        2,
        vec![
            Column::left("scene", 16),
            Column::left("config", 44),
            Column::right("gpu med", 10),
            Column::right("gpu p90", 10),
            Column::right("wall med", 10),
            Column::right("wall p90", 10),
            Column::right("samples/frame", 13),
            Column::right("build ms", 9),
            Column::right("wall/ert", 9),
            Column::right("G samp/s", 9),
            Column::right("of limit", 8),
            Column::left("error mean/max/p99", 0).gap(2),
        ],
    );
    table.print_header();
    for r in rs {
        let build = bench::percentile(&r.timing.build_ms, 50.0).map(|b| format!("{b:.1}")).unwrap_or_else(|| "-".into());
        let err = r.error.map(|d| format!("{:.1e}/{:.1e}/{:.1e}", d.mean, d.max, d.p99)).unwrap_or_else(|| "-".into());
        // The same scene and pipeline's ert run (any pass structure: ert single pass is the
        // baseline a skip mode has to beat).
        let ert = rs
            .iter()
            .filter(|e| e.scene == r.scene && e.config.path == r.config.path && e.config.skip == SkipMode::Ert)
            .filter_map(|e| e.timing.wall_median())
            .reduce(f64::min);
        let vs_ert = match (r.timing.wall_median(), ert) {
            (Some(w), Some(e)) if e > 0.0 => format!("{:.2}", w / e),
            _ => "-".into(),
        };
        table.print_row(&[
            r.scene.clone(),
            r.config.label(),
            ms(r.timing.gpu_median()),
            ms(r.timing.gpu_p90()),
            ms(r.timing.wall_median()),
            ms(r.timing.wall_p90()),
            format!("{:.0}", r.timing.mean_samples()),
            build,
            vs_ert,
            super::limit::sig3(rate(r, limit(&r.scene)).0),
            rate(r, limit(&r.scene)).1.map(|f| format!("{f:.2}")).unwrap_or_else(|| "-".into()),
            err,
        ]);
    }
}

fn csv(rs: &[Result1], device: &str, limit: &dyn Fn(&str) -> Option<f64>) -> String {
    let header = [
        "scene",
        "path",
        "passes",
        "skip",
        "tile",
        "lighting",
        "compaction",
        "gpu_ms_median",
        "gpu_ms_p90",
        "wall_ms_median",
        "wall_ms_p90",
        "frames",
        "samples_per_frame",
        "build_ms_median",
        "width",
        "height",
        "error_mean",
        "error_max",
        "error_p99",
        "g_samples_per_s",
        "of_limit",
        "device",
    ];
    let opt = |v: Option<f64>| v.map(|x| format!("{x:.4}")).unwrap_or_default();
    let mut rows = Vec::new();
    for r in rs {
        let e = |f: fn(&DiffStats) -> f64| r.error.as_ref().map(|d| format!("{:.3e}", f(d))).unwrap_or_default();
        rows.push(vec![
            r.scene.clone(),
            r.config.path.name().to_string(),
            passes_name(r.config.passes).to_string(),
            r.config.skip.name().to_string(),
            r.config.tile.label(),
            r.config.lighting.name().to_string(),
            r.config.compaction.map_or("scene", |c| if c { "true" } else { "false" }).to_string(),
            opt(r.timing.gpu_median()),
            opt(r.timing.gpu_p90()),
            opt(r.timing.wall_median()),
            opt(r.timing.wall_p90()),
            r.timing.wall_ms.len().to_string(),
            format!("{:.0}", r.timing.mean_samples()),
            opt(bench::percentile(&r.timing.build_ms, 50.0)),
            r.last.width.to_string(),
            r.last.height.to_string(),
            e(|d| d.mean),
            e(|d| d.max),
            e(|d| d.p99),
            opt(rate(r, limit(&r.scene)).0),
            opt(rate(r, limit(&r.scene)).1),
            device.to_string(),
        ]);
    }
    super::table::csv_text(&header, rows)
}

fn chart(rs: &[Result1], device: &str, args: &BenchArgs) -> crate::plot::BarChart {
    use crate::plot::{BarChart, Series};
    let mut categories: Vec<String> = Vec::new();
    let mut scenes: Vec<String> = Vec::new();
    for r in rs {
        let c = r.config.label();
        if !categories.contains(&c) {
            categories.push(c);
        }
        if !scenes.contains(&r.scene) {
            scenes.push(r.scene.clone());
        }
    }
    let series = scenes
        .iter()
        .map(|sc| {
            let find = |c: &String| rs.iter().find(|r| &r.scene == sc && &r.config.label() == c);
            Series {
                name: sc.clone(),
                values: categories.iter().map(|c| find(c).and_then(|r| r.timing.gpu_median()).unwrap_or(f64::NAN)).collect(),
                whiskers: Some(categories.iter().map(|c| find(c).and_then(|r| r.timing.gpu_p90()).unwrap_or(f64::NAN)).collect()),
            }
        })
        .collect();
    BarChart {
        title: format!(
            "volcast bench, {} frames{} on {}",
            args.frames,
            args.size.map(|s| format!(" at {s}")).unwrap_or_default(),
            device.split(" (").next().unwrap_or(device)
        ),
        x_label: "configuration: pipeline, passes, skip mode (tile)".into(),
        y_label: "GPU ms per frame (median; whisker: p90)".into(),
        categories,
        series,
        log_y: true,
    }
}

/// The peer spec of benches/peers/README.md: volume, TF, camera path, image, and the CPU
/// reference of frame 0 next to it.
fn write_peer_spec(
    dir: &Path,
    scene_path: &Path,
    stem: &str,
    sc: &Scene,
    cameras: &[crate::camera::Camera],
    warmup: usize,
    reference: &Frame,
) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let vol_path = PathBuf::from(&sc.volume.name);
    let vol_path = std::fs::canonicalize(&vol_path).unwrap_or(vol_path);
    let (lo, hi) = sc.volume.world_box();
    let frames: Vec<serde_json::Value> = cameras
        .iter()
        .map(|c| {
            let fov = match c.projection {
                crate::camera::Projection::Perspective { fov_deg } => fov_deg,
                crate::camera::Projection::Orthographic { .. } => f64::NAN,
            };
            serde_json::json!({"eye": c.eye.to_array(), "target": c.target.to_array(), "up": c.up.to_array(), "fov_deg": fov})
        })
        .collect();
    let ref_name = format!("{stem}.reference.png");
    reference.save_png(&dir.join(&ref_name))?;
    let spec = serde_json::json!({
        "scene": scene_path.display().to_string(),
        "volume": {
            "path": vol_path.display().to_string(),
            "dims": sc.volume.dims,
            "spacing": sc.volume.spacing,
            "box_min": lo,
            "box_max": hi,
            "window": [sc.window.lo, sc.window.hi],
        },
        "transfer": sc.transfer.points(),
        "mode": sc.mode.name(),
        // Iso mode: the surfaces (normalised value, rgb, opacity) and the shading terms.
        "iso": sc.iso.iter().map(|s| serde_json::json!({"value": s.value, "color": s.color, "opacity": s.opacity})).collect::<Vec<_>>(),
        "shading": sc.shading_in_force().map(|s| serde_json::json!({
            "ambient": s.ambient, "diffuse": s.diffuse, "specular": s.specular, "shininess": s.shininess, "gradient": s.gradient.name()
        })),
        "step_voxels": sc.step,
        "reference_length": sc.volume.reference_length(),
        "termination": sc.termination,
        "image": [sc.width, sc.height],
        "background": sc.background,
        "warmup": warmup,
        "frames": frames,
        "reference_png": ref_name,
    });
    let p = dir.join(format!("{stem}.peer.json"));
    crate::output::write_text(&p, &serde_json::to_string_pretty(&spec).context("spec to JSON")?)?;
    eprintln!("{}: peer spec written (reference {})", p.display(), ref_name);
    Ok(())
}
