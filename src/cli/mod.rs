//! The `volcast` command line: render, demo, info (and the commands later issues add).
//!
//! Every subcommand's `--help` explains its inputs; errors print the whole cause chain and
//! exit with status 1, never a panic.

pub mod bench;
pub mod compare;

use crate::backend::{self, BackendKind, BackendOptions, Frame};
use crate::camera::{Camera, Projection};
use crate::error::Error;
use crate::scene::{Mode, Scene};
use crate::transfer::TransferFunction;
use crate::volume::{self, procedural};
use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use glam::DVec3;
use std::path::{Path, PathBuf};

#[derive(Parser, Debug)]
#[command(
    name = "volcast",
    version,
    about = "GPU volume ray caster: wgpu compute, OpenCL and a float64 CPU reference",
    long_about = "volcast renders scalar volumes (NRRD or raw) by ray casting, as described by a TOML \
scene file (see the README's \"Scene files\"). Backends: wgpu (compute shaders, the main path), \
fragment (the same algorithms on wgpu's raster pipeline), cpu (float64 reference, the ground truth) \
and opencl.\n\nQuick start:\n  volcast demo -o demo.png\n  \
volcast info ../shared/data/volumes/engine_256x256x128_uint8.nhdr\n  volcast render scene.toml -o out.png --stats out.json\n  \
volcast compare scene.toml --csv cmp.csv --plot cmp.png\n  volcast bench scene.toml --tiles --size 1024x1024"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Render a scene file to a PNG.
    Render {
        /// The scene (TOML); volume paths in it are relative to this file.
        scene: PathBuf,
        /// Output PNG (8-bit, linear values, as the model's section 6 says).
        #[arg(short, long)]
        output: PathBuf,
        /// Which renderer to use.
        #[arg(long, value_enum, default_value = "wgpu")]
        backend: BackendKind,
        /// Override the scene's image size, e.g. 1024x768.
        #[arg(long, value_parser = parse_size)]
        size: Option<(u32, u32)>,
        /// Write frame statistics (backend, adapter, GPU time, counters) as JSON.
        #[arg(long)]
        stats: Option<PathBuf>,
        /// OpenCL device: `PLATFORM:DEVICE` indices, or part of the device or platform name
        /// (e.g. `NVIDIA`); an unknown one lists the devices there are.
        #[arg(long)]
        cl_device: Option<String>,
    },
    /// Render the built-in demo scene (a procedural Shepp-Logan head phantom, no data files).
    Demo {
        #[arg(short, long, default_value = "demo.png")]
        output: PathBuf,
        #[arg(long, value_enum, default_value = "wgpu")]
        backend: BackendKind,
        #[arg(long, value_parser = parse_size, default_value = "512x512")]
        size: (u32, u32),
    },
    /// Render a scene with several backends and compare every pair: image statistics and counters.
    ///
    /// Prints, for each pair, mean / max / 99th percentile of the per-pixel difference (largest
    /// |a - b| over r, g, b, linear 0..1 units), the pixels over the p99 tolerance, and every
    /// counter side by side. Exits with status 2 when a pair is over its tolerance.
    Crosscheck {
        /// Scene files (each is checked in turn).
        #[arg(required = true)]
        scenes: Vec<PathBuf>,
        /// Backends to compare, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "cpu,wgpu,opencl")]
        backends: Vec<BackendKind>,
        /// Override the scenes' image size, e.g. 256x256.
        #[arg(long, value_parser = parse_size)]
        size: Option<(u32, u32)>,
        /// Write each image and a difference heat map per pair as PNG into this directory.
        #[arg(long)]
        save: Option<PathBuf>,
        /// OpenCL device: `PLATFORM:DEVICE` indices, or part of the device or platform name
        /// (e.g. `NVIDIA`); an unknown one lists the devices there are.
        #[arg(long)]
        cl_device: Option<String>,
    },
    /// Count the work of each skip mode, multi-pass, in the layout of the thesis's Tables 1 and 2.
    ///
    /// Scenes are columns, skip modes rows; each count is followed by its percentage of the
    /// `block` row (the thesis's reference). Three tables: rays processed by the intermediate
    /// stage, rays processed by the main stage, and samples taken, summed over all passes.
    /// A scene with meshes or clips also gets the thesis's chapter 6 tables: main and
    /// intermediate counts per layer section (layer 0 = from the eye to the first transparent
    /// layer), one row per skip mode.
    Counts {
        /// Scene files (columns).
        #[arg(required = true)]
        scenes: Vec<PathBuf>,
        /// Skip modes (rows), comma-separated: none, ert, block, nn-omni, nn-octant, nn-view.
        #[arg(long, value_delimiter = ',', default_value = "none,ert,block,nn-omni,nn-octant,nn-view")]
        skip: Vec<String>,
        /// Which renderer counts (every backend counts the same way).
        #[arg(long, value_enum, default_value = "wgpu")]
        backend: BackendKind,
        /// Override the scenes' image size (the thesis used 500x500).
        #[arg(long, value_parser = parse_size)]
        size: Option<(u32, u32)>,
        /// Samples per main pass (the thesis's M).
        #[arg(long, default_value_t = crate::scene::DEFAULT_SAMPLES_PER_PASS)]
        samples_per_pass: u32,
        /// Write every count, per pass and in total, as CSV (geometry scenes add one row per
        /// layer section, `pass` = `layer0`, `layer1`, ...).
        #[arg(long)]
        csv: Option<PathBuf>,
        /// OpenCL device: `PLATFORM:DEVICE` indices, or part of the device or platform name
        /// (e.g. `NVIDIA`); an unknown one lists the devices there are.
        #[arg(long)]
        cl_device: Option<String>,
    },
    /// Compare the compute and the fragment (raster) pipelines on one scene, mode by mode.
    ///
    /// For each skip mode (and pass structure), renders the scene with wgpu's compute ray caster
    /// and with the fragment-shader one on the same device: the image difference (mean / max /
    /// p99 of the per-pixel |difference|, linear 0..1, as crosscheck), the rays processed by the
    /// main and intermediate passes, the median GPU time of the timed frames (timestamp
    /// queries) and fragment / compute, plus the fragment path's passes run before its
    /// occlusion query found no ray left. Exits with status 2 when a mode's images or counters
    /// disagree beyond crosscheck's bounds.
    ///
    /// Example: volcast compare scenes/engine.toml --skip none,ert,nn-octant --csv cmp.csv --plot cmp.png
    Compare {
        /// The scene (TOML).
        scene: PathBuf,
        /// Skip modes, comma-separated: none, ert, block, nn-omni, nn-octant, nn-view.
        #[arg(long, value_delimiter = ',', default_value = "none,ert,block,nn-omni,nn-octant,nn-view")]
        skip: Vec<String>,
        /// Pass structures, comma-separated: multi (the thesis's passes) and/or single.
        #[arg(long, value_delimiter = ',', default_value = "multi,single")]
        passes: Vec<String>,
        /// Override the scene's image size, e.g. 1024x1024.
        #[arg(long, value_parser = parse_size)]
        size: Option<(u32, u32)>,
        /// Timed frames per mode and path (the median is reported).
        #[arg(long, default_value_t = 5)]
        frames: usize,
        /// Untimed frames before the timed ones.
        #[arg(long, default_value_t = 1)]
        warmup: usize,
        /// Write every row (both paths) as CSV.
        #[arg(long)]
        csv: Option<PathBuf>,
        /// Write a bar chart of the GPU times per mode (PNG).
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Write both images and a difference heat map per mode into this directory.
        #[arg(long)]
        save: Option<PathBuf>,
        /// Compile the fragment path's counters (atomics per fragment) out, to time it without
        /// them; its counts then read 0 and only the images are compared.
        #[arg(long)]
        no_fragment_counters: bool,
    },
    /// Benchmark scenes with the VTK GPU ray-cast protocol: warm-up, then N frames each turning
    /// the camera 1 degree in azimuth and 1 in elevation.
    ///
    /// Per scene and configuration (skip mode x pass structure x compute/fragment, or with
    /// --tiles every workgroup shape x pixel order of the single-pass compute ray caster):
    /// median and 90th-percentile GPU time per frame (timestamp queries), wall time (includes
    /// skip-structure rebuilds: nn-view rebuilds on every new view), samples per frame, and with
    /// --error the difference of frame 0 from the CPU reference. Only numbers from a real GPU
    /// mean anything; on lavapipe (a CPU) compare ratios only.
    ///
    /// Examples:
    ///   volcast bench scenes/engine.toml --skip ert,nn-octant --passes single,multi --paths compute,fragment
    ///   volcast bench scenes/engine.toml --tiles --skip ert --size 1024x1024 --csv tiles.csv --plot tiles.png
    ///   volcast bench scenes/engine.toml --mode mip --error --peer-spec peer/   (then benches/peers/)
    Bench {
        /// Scene files.
        #[arg(required = true)]
        scenes: Vec<PathBuf>,
        /// Timed frames per configuration.
        #[arg(long, default_value_t = 50)]
        frames: usize,
        /// Untimed frames before them (on the same camera path).
        #[arg(long, default_value_t = 5)]
        warmup: usize,
        /// Skip modes, comma-separated (default: each scene's own).
        #[arg(long, value_delimiter = ',')]
        skip: Option<Vec<String>>,
        /// Pass structures, comma-separated: single, multi (default: each scene's own).
        #[arg(long, value_delimiter = ',')]
        passes: Option<Vec<String>>,
        /// Pipelines, comma-separated: compute, fragment.
        #[arg(long, value_delimiter = ',', default_value = "compute")]
        paths: Vec<String>,
        /// Sweep the tile shapes (8x8 16x8 16x16 32x4 32x8 64x1 256x1) and pixel orders (linear,
        /// tile, morton) of the single-pass compute ray caster, per skip mode.
        #[arg(long)]
        tiles: bool,
        /// Tile for every configuration, e.g. 16x8 or 32x4-morton (default: each scene's own).
        #[arg(long)]
        tile: Option<String>,
        /// Override the scenes' render mode: composite, mip, xray.
        #[arg(long)]
        mode: Option<String>,
        /// Override the scenes' image size, e.g. 1024x1024.
        #[arg(long, value_parser = parse_size)]
        size: Option<(u32, u32)>,
        /// Also report frame 0's difference from the CPU reference (mean / max / p99, 0..1).
        #[arg(long)]
        error: bool,
        /// Write per-configuration results as CSV.
        #[arg(long)]
        csv: Option<PathBuf>,
        /// Write a bar chart (log scale) of the median GPU times.
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Write, per scene, the pygfx peer's spec (NAME.peer.json: volume, TF, the same camera
        /// path, image) and the CPU reference of frame 0 (NAME.reference.png) into this folder.
        #[arg(long)]
        peer_spec: Option<PathBuf>,
        /// Compile the fragment path's counters out (its sample counts then read 0).
        #[arg(long)]
        no_fragment_counters: bool,
    },
    /// Describe a volume: dims, type, spacing, value range and a histogram.
    Info {
        /// A NRRD file (.nrrd / .nhdr), or a scene file (.toml) whose volume to describe.
        volume: PathBuf,
        /// Histogram bins.
        #[arg(long, default_value_t = 16)]
        bins: usize,
    },
}

fn parse_size(s: &str) -> std::result::Result<(u32, u32), String> {
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(|| format!("{s:?}: expected WIDTHxHEIGHT, e.g. 512x512"))?;
    let w: u32 = w.trim().parse().map_err(|_| format!("{s:?}: bad width"))?;
    let h: u32 = h.trim().parse().map_err(|_| format!("{s:?}: bad height"))?;
    if w == 0 || h == 0 {
        return Err(format!("{s:?}: width and height must be > 0"));
    }
    Ok((w, h))
}

fn parse_passes(p: &str) -> Result<crate::scene::Passes> {
    match p {
        "multi" => Ok(crate::scene::Passes::Multi),
        "single" => Ok(crate::scene::Passes::Single),
        other => Err(anyhow::anyhow!("unknown pass structure {other:?}: use multi, single")),
    }
}

fn parse_skip_modes(names: &[String]) -> Result<Vec<crate::scene::SkipMode>> {
    names
        .iter()
        .map(|m| {
            crate::scene::SkipMode::parse(m)
                .ok_or_else(|| anyhow::anyhow!("unknown skip mode {m:?}: use none, ert, block, nn-omni, nn-octant, nn-view"))
        })
        .collect()
}

/// Entry point of the binary; returns the process exit code.
pub fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("volcast: error: {e:#}");
            std::process::ExitCode::from(1)
        }
    }
}

pub fn run(cli: Cli) -> Result<std::process::ExitCode> {
    match cli.command {
        Command::Render { scene, output, backend, size, stats, cl_device } => {
            let mut sc = Scene::from_file(&scene)?;
            if let Some((w, h)) = size {
                sc.width = w;
                sc.height = h;
            }
            let opts = BackendOptions { cl_device };
            let mut b = backend::create(backend, &opts)?;
            let frame = b.render(&sc).with_context(|| format!("rendering {}", scene.display()))?;
            frame.save_png(&output)?;
            if let Some(p) = stats {
                write_stats(&p, &sc, b.as_ref(), &frame)?;
            }
            eprintln!(
                "{}: {}x{} with {} on {}{}",
                output.display(),
                frame.width,
                frame.height,
                b.name(),
                b.device_name(),
                frame.gpu_time_ms.map(|t| format!(", GPU {t:.3} ms")).unwrap_or_default()
            );
        }
        Command::Demo { output, backend, size } => {
            let sc = demo_scene(size)?;
            let mut b = backend::create(backend, &BackendOptions::default())
                .context("try `volcast demo --backend cpu` if no GPU driver is installed")?;
            let frame = b.render(&sc)?;
            frame.save_png(&output)?;
            eprintln!("{}: demo rendered with {} on {}", output.display(), b.name(), b.device_name());
        }
        Command::Crosscheck { scenes, backends, size, save, cl_device } => {
            let opts = BackendOptions { cl_device };
            let mut made = Vec::new();
            for k in &backends {
                if !made.iter().any(|(kk, _): &(BackendKind, _)| kk == k) {
                    made.push((*k, backend::create(*k, &opts)?));
                }
            }
            let mut ok = true;
            for path in &scenes {
                let mut sc = Scene::from_file(path)?;
                if let Some((w, h)) = size {
                    sc.width = w;
                    sc.height = h;
                }
                ok &= crosscheck(path, &sc, &mut made, save.as_deref())?;
            }
            if !ok {
                eprintln!("volcast: crosscheck: some pairs are over tolerance");
                return Ok(std::process::ExitCode::from(2));
            }
        }
        Command::Counts { scenes, skip, backend, size, samples_per_pass, csv, cl_device } => {
            let modes = parse_skip_modes(&skip)?;
            let mut b = backend::create(backend, &BackendOptions { cl_device })?;
            counts(&scenes, &modes, b.as_mut(), size, samples_per_pass, csv.as_deref())?;
        }
        Command::Compare { scene, skip, passes, size, frames, warmup, csv, plot, save, no_fragment_counters } => {
            let modes = parse_skip_modes(&skip)?;
            let passes = passes.iter().map(|p| parse_passes(p)).collect::<Result<Vec<_>>>()?;
            let mut sc = Scene::from_file(&scene)?;
            if let Some((w, h)) = size {
                sc.width = w;
                sc.height = h;
            }
            let args = compare::CompareArgs {
                scene_path: &scene,
                scene: sc,
                modes,
                passes,
                frames: frames.max(1),
                warmup,
                csv: csv.as_deref(),
                plot: plot.as_deref(),
                save: save.as_deref(),
                no_fragment_counters,
            };
            let (_, ok) = compare::run(&args)?;
            if !ok {
                eprintln!("volcast: compare: some modes disagree between compute and fragment");
                return Ok(std::process::ExitCode::from(2));
            }
        }
        Command::Bench {
            scenes,
            frames,
            warmup,
            skip,
            passes,
            paths,
            tiles,
            tile,
            mode,
            size,
            error,
            csv,
            plot,
            peer_spec,
            no_fragment_counters,
        } => {
            let passes = passes.map(|v| v.iter().map(|p| parse_passes(p)).collect::<Result<Vec<_>>>()).transpose()?;
            let paths = paths
                .iter()
                .map(|p| match p.as_str() {
                    "compute" => Ok(crate::bench::Path::Compute),
                    "fragment" => Ok(crate::bench::Path::Fragment),
                    other => Err(anyhow::anyhow!("unknown path {other:?}: use compute, fragment")),
                })
                .collect::<Result<Vec<_>>>()?;
            let tile = tile
                .map(|t| {
                    let parsed = crate::scene::Tile::parse(&t)
                        .ok_or_else(|| anyhow::anyhow!("tile {t:?}: expected WxH or WxH-ORDER (linear, tile, morton), e.g. 16x8-morton"))?;
                    parsed.validate()?;
                    Ok::<_, anyhow::Error>(parsed)
                })
                .transpose()?;
            let mode = mode
                .map(|m| match m.as_str() {
                    "composite" => Ok(Mode::Composite),
                    "mip" => Ok(Mode::Mip),
                    "xray" => Ok(Mode::Xray),
                    other => Err(anyhow::anyhow!("unknown mode {other:?}: use composite, mip, xray")),
                })
                .transpose()?;
            let args = bench::BenchArgs {
                scenes,
                frames: frames.max(1),
                warmup,
                skip: skip.map(|s| parse_skip_modes(&s)).transpose()?,
                passes,
                paths,
                tiles,
                tile,
                mode,
                size,
                error,
                csv,
                plot,
                peer_spec,
                no_fragment_counters,
            };
            bench::run(&args)?;
        }
        Command::Info { volume, bins } => {
            let (vol, window) = if volume.extension().is_some_and(|e| e == "toml") {
                let sc = Scene::from_file(&volume)?;
                ((*sc.volume).clone(), sc.window)
            } else {
                let v = volume::load(&volume)?;
                let w = v.natural_window;
                (v, w)
            };
            print_info(&vol, window, bins.clamp(1, 256));
        }
    }
    Ok(std::process::ExitCode::SUCCESS)
}

/// The demo: the 3-D Shepp-Logan phantom, skull faint, inner ellipsoids in colour.
pub fn demo_scene(size: (u32, u32)) -> crate::Result<Scene> {
    let vol = procedural::phantom("shepp-logan", [128, 128, 128])?;
    let mut sc = Scene::new(vol);
    sc.transfer = TransferFunction::new(vec![
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [0.15, 0.2, 0.3, 0.8, 0.0],
        [0.2, 0.3, 0.45, 0.9, 0.015],
        [0.25, 0.9, 0.5, 0.2, 0.05],
        [0.3, 1.0, 0.6, 0.2, 0.5],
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
    sc.width = size.0;
    sc.height = size.1;
    sc.background = [0.05, 0.05, 0.08];
    sc.mode = Mode::Composite;
    sc.validate()?;
    Ok(sc)
}

/// Renders `sc` on every backend and prints the comparison tables; false when a pair fails.
fn crosscheck(
    path: &Path,
    sc: &Scene,
    backends: &mut [(BackendKind, Box<dyn backend::Backend>)],
    save: Option<&Path>,
) -> Result<bool> {
    use crate::compare::{diff, heat_map, counters_within_bound, CROSSCHECK_EXACT_TOL, CROSSCHECK_HARDWARE_TOL};
    use crate::scene::Filter;
    println!(
        "crosscheck {} ({}x{}, {}, step {}, filter {:?}, volume {})",
        path.display(),
        sc.width,
        sc.height,
        sc.mode.name(),
        sc.step,
        sc.filter,
        sc.volume.name
    );
    let mut frames: Vec<(BackendKind, Frame)> = Vec::new();
    println!("  {:<8} {:>10} {:>10}  device", "backend", "gpu ms", "wall ms");
    for (kind, b) in backends.iter_mut() {
        let f = b.render(sc).with_context(|| format!("{} on {}", kind.name(), path.display()))?;
        let gpu = f.gpu_time_ms.map(|t| format!("{t:.3}")).unwrap_or_else(|| "-".into());
        println!("  {:<8} {:>10} {:>10.1}  {}", kind.name(), gpu, f.wall_time_ms, b.device_name());
        frames.push((*kind, f));
    }
    if let Some(dir) = save {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("scene").to_string();
    let mut all_ok = true;
    println!(
        "  {:<14} {:>10} {:>10} {:>10} {:>8}  {:<22} {}",
        "pair", "mean", "max", "p99", "over", "tol mean/max/p99", "result"
    );
    for i in 0..frames.len() {
        for j in (i + 1)..frames.len() {
            let (ka, fa) = &frames[i];
            let (kb, fb) = &frames[j];
            // The CPU reference always reconstructs exactly; a GPU image follows the scene.
            let hardware = |k: &BackendKind| *k != BackendKind::Cpu && sc.filter == Filter::Hardware;
            let tol = if hardware(ka) || hardware(kb) { CROSSCHECK_HARDWARE_TOL } else { CROSSCHECK_EXACT_TOL };
            let d = diff(fb, fa, &tol);
            let counters = counters_within_bound(&fa.counters, &fb.counters)
                .and_then(|()| crate::compare::sections_within_bound(&fa.layers, &fb.layers));
            let pass = d.within(&tol) && counters.is_ok();
            all_ok &= pass;
            println!(
                "  {:<14} {:>10.3e} {:>10.3e} {:>10.3e} {:>8}  {:<22} {}",
                format!("{}-{}", kb.name(), ka.name()),
                d.mean,
                d.max,
                d.p99,
                d.over,
                format!("{:.0e}/{:.0e}/{:.0e}", tol.mean, tol.max, tol.p99),
                match (&counters, d.within(&tol)) {
                    (Ok(()), true) => "ok".to_string(),
                    (Ok(()), false) => "IMAGE OVER TOLERANCE".to_string(),
                    (Err(m), _) => format!("COUNTERS: {m}"),
                }
            );
            if let Some(dir) = save {
                let p = dir.join(format!("{stem}.{}-{}.diff.png", kb.name(), ka.name()));
                backend::save_png_atomic(&heat_map(fb, fa, tol.max), &p)?;
            }
        }
    }
    if sc.has_geometry() {
        all_ok &= crosscheck_layers(sc, backends)?;
    }
    let names: Vec<&str> = frames.iter().map(|(k, _)| k.name()).collect();
    print!("  {:<12}", "counter");
    for n in &names {
        print!(" {:>12}", n);
    }
    for i in 1..names.len() {
        print!(" {:>12}", format!("{}-{}", names[i], names[0]));
    }
    println!();
    for (fi, (cname, _)) in frames[0].1.counters.fields().iter().enumerate() {
        print!("  {:<12}", cname);
        let vals: Vec<u64> = frames.iter().map(|(_, f)| f.counters.fields()[fi].1).collect();
        for v in &vals {
            print!(" {:>12}", v);
        }
        for v in &vals[1..] {
            print!(" {:>+12}", *v as i64 - vals[0] as i64);
        }
        println!();
    }
    if let Some(dir) = save {
        for (k, f) in &frames {
            f.save_png(&dir.join(format!("{stem}.{}.png", k.name())))?;
        }
        println!("  images written to {}", dir.display());
    }
    Ok(all_ok)
}

/// Layer depths of every backend that peels its own layers (OpenCL, wgpu) against the CPU's exact
/// `LayerImage` (`to_gpu`: f32, from the GPU rays' origins): mean / max / p99 |depth
/// difference| in world units over the entries both have, and the pixels whose number of
/// layers, opaque surfaces or clip flips differs. Returns whether every peel is within bounds.
fn crosscheck_layers(sc: &Scene, backends: &[(BackendKind, Box<dyn backend::Backend>)]) -> Result<bool> {
    use crate::compare::{layer_count_bound, layer_diff, CROSSCHECK_LAYER_TOL};
    let tol = CROSSCHECK_LAYER_TOL;
    let reference = crate::geometry::Geometry::from_scene(sc).layer_image(&sc.camera, sc.width, sc.height, sc.layers).to_gpu(&sc.camera);
    let mut ok = true;
    let mut header = false;
    for (kind, b) in backends {
        let Some(peel) = b.last_layers()? else { continue };
        if !header {
            println!(
                "  {:<14} {:>10} {:>10} {:>10} {:>8}  {:<22} {}",
                "layers (world)", "mean", "max", "p99", "differ", "tol mean/max/p99", "result"
            );
            header = true;
        }
        let d = layer_diff(&peel, &reference);
        let bound = layer_count_bound(d.pixels);
        let pass = d.within(&tol, bound);
        ok &= pass;
        println!(
            "  {:<14} {:>10.3e} {:>10.3e} {:>10.3e} {:>8}  {:<22} {}",
            format!("{}-cpu", kind.name()),
            d.mean,
            d.max,
            d.p99,
            d.count_mismatch,
            format!("{:.0e}/{:.0e}/{:.0e}", tol.mean, tol.max, tol.p99),
            match (d.within(&tol, usize::MAX), d.count_mismatch <= bound) {
                (true, true) => "ok".to_string(),
                (false, _) => "DEPTHS OVER TOLERANCE".to_string(),
                (true, false) => format!("LAYER COUNTS: {} pixels differ (bound {bound})", d.count_mismatch),
            }
        );
    }
    Ok(ok)
}

/// One column of the counts tables.
struct CountColumn {
    name: String,
    /// Per mode: per-pass counts.
    rows: Vec<Vec<crate::backend::PassCounts>>,
    /// Per mode: per-layer-section counts (scenes with meshes or clips; empty otherwise).
    sections: Vec<Vec<crate::backend::LayerCounts>>,
    build_ms: Vec<Option<f64>>,
}

fn counts(
    scenes: &[PathBuf],
    modes: &[crate::scene::SkipMode],
    b: &mut dyn backend::Backend,
    size: Option<(u32, u32)>,
    samples_per_pass: u32,
    csv: Option<&Path>,
) -> Result<()> {
    use crate::scene::Passes;
    let mut cols = Vec::new();
    let bar = indicatif::ProgressBar::new((scenes.len() * modes.len()) as u64);
    for path in scenes {
        let mut sc = Scene::from_file(path)?;
        if let Some((w, h)) = size {
            sc.width = w;
            sc.height = h;
        }
        sc.passes = Passes::Multi;
        sc.samples_per_pass = samples_per_pass;
        let name = path.file_stem().and_then(|s| s.to_str()).unwrap_or("scene").to_string();
        let mut col = CountColumn { name, rows: Vec::new(), sections: Vec::new(), build_ms: Vec::new() };
        for &m in modes {
            sc.skip = m;
            bar.set_message(format!("{} {}", col.name, m.name()));
            let f = b.render(&sc).with_context(|| format!("{} with skip {}", path.display(), m.name()))?;
            col.rows.push(f.passes.clone());
            col.sections.push(f.layers.clone());
            col.build_ms.push(f.skip_build_ms);
            bar.inc(1);
        }
        cols.push(col);
    }
    bar.finish_and_clear();
    println!("counts on {} (multi-pass, M = {samples_per_pass})", b.device_name());
    let block = modes.iter().position(|m| *m == crate::scene::SkipMode::Block);
    let tables: [(&str, fn(&crate::backend::PassCounts) -> u64); 3] = [
        ("Table 1: rays processed in the intermediate pass", |p| p.intermediate),
        ("Table 2: rays processed in the main pass", |p| p.main),
        ("Table 3: samples taken", |p| p.samples),
    ];
    for (title, get) in tables {
        println!("\n{title}");
        print!("  {:<10}", "");
        for c in &cols {
            print!(" {:>22}", c.name);
        }
        println!();
        for (mi, m) in modes.iter().enumerate() {
            print!("  {:<10}", m.name());
            for c in &cols {
                let v: u64 = c.rows[mi].iter().map(get).sum();
                let pct = block.map(|bi| c.rows[bi].iter().map(get).sum::<u64>()).filter(|&x| x > 0);
                let cell = match pct {
                    Some(base) if Some(mi) != block => format!("{} ({:.0}%)", group_digits(v), 100.0 * v as f64 / base as f64),
                    _ => group_digits(v),
                };
                print!(" {:>22}", cell);
            }
            println!();
        }
    }
    for c in cols.iter().filter(|c| c.sections.iter().any(|s| !s.is_empty())) {
        print_section_tables(c, modes);
    }
    println!("\nskip-structure build time (ms, CPU)");
    for (mi, m) in modes.iter().enumerate() {
        print!("  {:<10}", m.name());
        for c in &cols {
            let t = c.build_ms[mi].map(|t| format!("{t:.1}")).unwrap_or_else(|| "-".into());
            print!(" {:>22}", t);
        }
        println!();
    }
    if let Some(p) = csv {
        let mut out = String::from("scene,skip,pass,intermediate,main,samples\n");
        for c in &cols {
            for (mi, m) in modes.iter().enumerate() {
                let mut total = crate::backend::PassCounts::default();
                for (pi, pc) in c.rows[mi].iter().enumerate() {
                    out += &format!("{},{},{pi},{},{},{}\n", c.name, m.name(), pc.intermediate, pc.main, pc.samples);
                    total.intermediate += pc.intermediate;
                    total.main += pc.main;
                    total.samples += pc.samples;
                }
                out += &format!("{},{},total,{},{},{}\n", c.name, m.name(), total.intermediate, total.main, total.samples);
                // Geometry: one row per layer section (no samples column: a section's samples
                // are not counted apart).
                for (k, l) in c.sections[mi].iter().enumerate() {
                    out += &format!("{},{},layer{k},{},{},\n", c.name, m.name(), l.intermediate, l.main);
                }
            }
        }
        let tmp = p.with_extension("csv.partial");
        std::fs::write(&tmp, out).map_err(|e| Error::io(&tmp, e))?;
        std::fs::rename(&tmp, p).map_err(|e| Error::io(p, e))?;
        println!("\nper-pass counts written to {}", p.display());
    }
    Ok(())
}

/// The thesis's chapter 6 tables for one scene with geometry: rows are skip modes, columns the
/// layer sections (layer 0 from the eye to the first transparent layer) up to the last that
/// did any work, and their sum. A main count sums to more than the per-pass total where marches
/// cross layers (such a ray counts in both sections of its pass).
fn print_section_tables(c: &CountColumn, modes: &[crate::scene::SkipMode]) {
    let used = c.sections.iter().map(|s| s.iter().rposition(|l| *l != crate::backend::LayerCounts::default()).map_or(1, |k| k + 1)).max().unwrap_or(1);
    let tables: [(&str, fn(&crate::backend::LayerCounts) -> u64); 2] =
        [("main pass", |l| l.main), ("intermediate pass", |l| l.intermediate)];
    for (what, get) in tables {
        println!("\n{}: rays processed in the {what}, per layer section", c.name);
        print!("  {:<10}", "");
        for k in 0..used {
            print!(" {:>12}", format!("layer {k}"));
        }
        println!(" {:>12}", "sum");
        for (mi, m) in modes.iter().enumerate() {
            print!("  {:<10}", m.name());
            let s = &c.sections[mi];
            for k in 0..used {
                print!(" {:>12}", group_digits(s.get(k).map_or(0, get)));
            }
            println!(" {:>12}", group_digits(s.iter().map(get).sum()));
        }
    }
}

fn group_digits(v: u64) -> String {
    let s = v.to_string();
    let mut out = String::new();
    for (i, ch) in s.chars().enumerate() {
        if i > 0 && (s.len() - i) % 3 == 0 {
            out.push(',');
        }
        out.push(ch);
    }
    out
}

fn write_stats(path: &Path, sc: &Scene, b: &dyn backend::Backend, f: &Frame) -> Result<()> {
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
    });
    let text = serde_json::to_string_pretty(&v)?;
    let tmp = path.with_extension("json.partial");
    std::fs::write(&tmp, text + "\n").map_err(|e| Error::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))?;
    Ok(())
}

fn print_info(vol: &volume::Volume, window: volume::Window, bins: usize) {
    let [nx, ny, nz] = vol.dims;
    println!("volume:   {}", vol.name);
    println!("dims:     {nx} x {ny} x {nz} ({} voxels)", vol.voxel_count());
    println!("type:     {}", vol.data.scalar_type().name());
    println!("spacing:  {} x {} x {}", vol.spacing[0], vol.spacing[1], vol.spacing[2]);
    let e = vol.extent();
    println!("extent:   {} x {} x {} (world box longest side 1)", e[0], e[1], e[2]);
    println!("range:    {} .. {}", vol.range[0], vol.range[1]);
    println!("window:   {} .. {} (s = clamp((v - lo) / (hi - lo), 0, 1))", window.lo, window.hi);
    let h = vol.histogram(window, bins);
    let total = vol.voxel_count() as f64;
    let peak = h.iter().copied().max().unwrap_or(1).max(1) as f64;
    let sum: f64 = (0..vol.voxel_count()).map(|i| window.normalize(vol.data.get(i))).sum();
    println!("mean s:   {:.4}", sum / total);
    let nonzero = (0..vol.voxel_count()).filter(|&i| window.normalize(vol.data.get(i)) > 0.0).count();
    println!("s > 0:    {:.2} % of voxels", 100.0 * nonzero as f64 / total);
    println!("histogram of s ({bins} bins, log-scaled bars):");
    for (i, &c) in h.iter().enumerate() {
        let lo = i as f64 / bins as f64;
        let hi = (i + 1) as f64 / bins as f64;
        let bar = if c == 0 { 0 } else { (((c as f64).ln_1p() / peak.ln_1p()) * 40.0).round() as usize };
        println!("  [{lo:.3}, {hi:.3}) {:>6.2} % {}", 100.0 * c as f64 / total, "#".repeat(bar));
    }
}
