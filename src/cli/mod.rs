//! The `volcast` command line: the clap definitions of every command and the dispatch to the
//! files that run them (render.rs: render and demo; info.rs, crosscheck.rs, counts.rs,
//! compare.rs, bench.rs, study.rs), with the value types they share (values.rs) and the table printer
//! (table.rs).
//!
//! Every subcommand's `--help` explains its inputs; errors print the whole cause chain and
//! exit with status 1, never a panic. Status 2 means "over tolerance" (crosscheck, compare).

pub mod bench;
pub mod compare;
pub mod counts;
pub mod crosscheck;
pub mod info;
pub mod limit;
pub mod render;
pub mod study;
pub mod table;
pub mod values;
pub mod view;

use crate::backend::{self, BackendKind, BackendOptions};
use crate::scene::auto::Preset;
use crate::scene::input::{self, InputOptions};
use crate::scene::{Passes, Scene, SkipMode};
use anyhow::Result;
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use values::{enum_arg, Size};

#[derive(Parser, Debug)]
#[command(
    name = "volcast",
    version,
    about = "GPU volume ray caster: wgpu compute, OpenCL and a float64 CPU reference",
    long_about = "volcast renders scalar volumes (NRRD, NIfTI-1/2, DICOM files and series, MetaImage, TIFF \
stacks or raw; docs/FORMATS.md) by ray casting, as described by a TOML \
scene file (see the README's \"Scene files\"). Backends: wgpu (compute shaders, the main path), \
fragment (the same algorithms on wgpu's raster pipeline), cpu (float64 reference, the ground truth) \
and opencl.\n\nQuick start:\n  volcast demo -o demo.png\n  \
volcast info ../shared/data/volumes/engine_256x256x128_uint8.nhdr\n  volcast render scene.toml -o out.png --stats out.json\n  \
volcast compare scene.toml --csv cmp.csv --plot cmp.png\n  volcast bench scene.toml --tiles --size 1024x1024\n  \
volcast study scenes/engine.toml --axes step,integration --csv study.csv --plot study.png"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Render a scene file, or a volume with its automatic scene, to a PNG.
    ///
    /// SCENE is a TOML scene file, or a volume file or folder in any format `volcast info`
    /// reads: then the scene is built from the volume (window from the DICOM Window
    /// Center/Width or the 0.5-99.5 percentiles, a TF ramp from its histogram or --preset, the
    /// whole box framed from anterior or +x+y+z, 512x512; docs/AUTO_SCENE.md), and
    /// --save-scene writes it as a file that states every choice.
    ///
    /// Examples:
    ///   volcast render scan.nii.gz -o scan.png
    ///   volcast render dicom_folder/ -o ct.png --preset ct-bone --save-scene ct.toml
    ///   volcast render scenes/engine.toml -o engine.png --stats engine.json
    #[command(verbatim_doc_comment)]
    Render {
        /// The scene (TOML; volume paths in it are relative to this file), or a volume file or
        /// folder.
        scene: PathBuf,
        /// Output PNG (8-bit, linear values, as the model's section 6 says).
        #[arg(short, long)]
        output: PathBuf,
        /// Which renderer to use.
        #[arg(long, value_parser = enum_arg::<BackendKind>("backend"), default_value = "wgpu")]
        backend: BackendKind,
        /// Override the scene's image size, e.g. 1024x768.
        #[arg(long)]
        size: Option<Size>,
        /// Write frame statistics (backend, adapter, GPU time, counters) as JSON.
        #[arg(long)]
        stats: Option<PathBuf>,
        /// Write the scene rendered as a scene file (every setting explicit; `volcast render`
        /// of it renders the same image).
        #[arg(long)]
        save_scene: Option<PathBuf>,
        /// For a volume (a file or folder given instead of a scene): the automatic scene's TF
        /// preset (docs/AUTO_SCENE.md); default: a ramp placed from the volume's histogram.
        #[arg(long, value_parser = enum_arg::<Preset>("preset"))]
        preset: Option<Preset>,
        /// OpenCL device: `PLATFORM:DEVICE` indices, or part of the device or platform name
        /// (e.g. `NVIDIA`); an unknown one lists the devices there are.
        #[arg(long)]
        cl_device: Option<String>,
    },
    /// Render the built-in demo scene (a procedural Shepp-Logan head phantom, no data files).
    Demo {
        /// Output PNG.
        #[arg(short, long, default_value = "demo.png")]
        output: PathBuf,
        /// Which renderer to use.
        #[arg(long, value_parser = enum_arg::<BackendKind>("backend"), default_value = "wgpu")]
        backend: BackendKind,
        /// Image size, WIDTHxHEIGHT.
        #[arg(long, default_value = "512x512")]
        size: Size,
    },
    /// Render a scene with several backends and compare every pair: image statistics and counters.
    ///
    /// Prints, for each pair, mean / max / 99th percentile of the per-pixel difference (largest
    /// |a - b| over r, g, b, linear 0..1 units), the pixels over the p99 tolerance, and every
    /// counter side by side. Exits with status 2 when a pair is over its tolerance.
    Crosscheck {
        /// Scene files or volumes (each is checked in turn).
        #[arg(required = true)]
        scenes: Vec<PathBuf>,
        /// For a volume (a file or folder given instead of a scene): the automatic scene's TF
        /// preset (docs/AUTO_SCENE.md); default: a ramp placed from the volume's histogram.
        #[arg(long, value_parser = enum_arg::<Preset>("preset"))]
        preset: Option<Preset>,

        /// Backends to compare, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "cpu,wgpu,opencl", value_parser = enum_arg::<BackendKind>("backend"))]
        backends: Vec<BackendKind>,
        /// Override the scenes' image size, e.g. 256x256.
        #[arg(long)]
        size: Option<Size>,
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
        /// Scene files or volumes (columns).
        #[arg(required = true)]
        scenes: Vec<PathBuf>,
        /// For a volume (a file or folder given instead of a scene): the automatic scene's TF
        /// preset (docs/AUTO_SCENE.md); default: a ramp placed from the volume's histogram.
        #[arg(long, value_parser = enum_arg::<Preset>("preset"))]
        preset: Option<Preset>,

        /// Skip modes (rows), comma-separated.
        #[arg(long, value_delimiter = ',', default_value = ALL_SKIP_MODES, value_parser = enum_arg::<SkipMode>("skip mode"))]
        skip: Vec<SkipMode>,
        /// Which renderer counts (every backend counts the same way).
        #[arg(long, value_parser = enum_arg::<BackendKind>("backend"), default_value = "wgpu")]
        backend: BackendKind,
        /// Override the scenes' image size (the thesis used 500x500).
        #[arg(long)]
        size: Option<Size>,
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
        /// The scene (TOML), or a volume.
        scene: PathBuf,
        /// For a volume (a file or folder given instead of a scene): the automatic scene's TF
        /// preset (docs/AUTO_SCENE.md); default: a ramp placed from the volume's histogram.
        #[arg(long, value_parser = enum_arg::<Preset>("preset"))]
        preset: Option<Preset>,

        /// Skip modes, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = ALL_SKIP_MODES, value_parser = enum_arg::<SkipMode>("skip mode"))]
        skip: Vec<SkipMode>,
        /// Pass structures, comma-separated: multi (the thesis's passes) and/or single.
        #[arg(long, value_delimiter = ',', default_value = "multi,single", value_parser = enum_arg::<Passes>("pass structure"))]
        passes: Vec<Passes>,
        /// Override the scene's image size, e.g. 1024x1024.
        #[arg(long)]
        size: Option<Size>,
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
    #[command(verbatim_doc_comment)]
    Bench(bench::BenchArgs),
    /// Open an interactive window on a scene: orbit / pan / dolly, render settings, a TF editor
    /// over the volume's histogram, lighting and live GPU statistics (README "volcast view").
    ///
    /// Keys: R reset camera, X/Y/Z axis views, K next skip mode, S screenshot, Ctrl+S save the
    /// settings as a scene file, F12 window PNG, Ctrl+Q quit. With --script FILE the same
    /// handlers replay FILE's input events with no window.
    ///
    /// Example: volcast view scenes/engine.toml --size 512x512
    View(view::ViewArgs),
    /// What accuracy costs in time: sweep each scene's accuracy settings, time every
    /// configuration on a GPU backend and measure its error against a fine CPU reference.
    ///
    /// Per scene: one reference, rendered by the CPU backend (f64) at --reference-step with
    /// native precision, the midpoint rule, no jitter, no early termination, central gradients
    /// and iso surfaces refined to the CPU's tolerance; cached on disk by a SHA-256 of everything
    /// that determines it (a corrupt or foreign cache file is re-rendered, with a message).
    /// Then each axis is swept around the scene's own settings, one at a time:
    ///   step         0.25, 0.5, 1, 2, 4 x the scene's step
    ///   filter       hardware, exact
    ///   precision    native, u8, u16, f16, f32 (the volume as stored on the GPU)
    ///   integration  midpoint, preintegrated (composite, no geometry or lighting)
    ///   jitter       off, on
    ///   termination  0.9, 0.95, 0.99, 0.999, 0.9999 (composite and iso)
    ///   tf_table     256, 1024, 4096, 16384 entries (not iso)
    ///   gradient     central, precomputed (lit scenes)
    ///   refine       2, 4, 8, 12, 20 bisection steps (iso scenes)
    /// plus the grids step x integration and step x filter; duplicates are measured once, and
    /// what a scene cannot take is skipped with a note.
    ///
    /// Columns: * (on the Pareto front of time against RMSE), ms med / ms p90 (GPU time per
    /// frame from timestamp queries over --frames frames of the benchmark path's first view,
    /// after warm-up as bench does), clock (gpu, or wall when the backend has no GPU timer),
    /// rmse / p99 / max (of the per-pixel difference, largest |a - b| over r, g, b, linear
    /// 0..1), ssimu2 (SSIMULACRA 2: 100 identical, 90 visually lossless, 50 medium), MiB (the
    /// volume texture), depth mean/max (iso: hit depth against the reference, world units),
    /// config (what differs from the scene's own settings). docs/ACCURACY.md has the CSV's
    /// columns and the protocol.
    ///
    /// Examples:
    ///   volcast study scenes/engine.toml scenes/headsq.toml --size 512x512 --csv s.csv --plot s.png
    ///   volcast study scenes/hydrogen_orbital.toml --axes step,integration,precision --frames 50
    #[command(verbatim_doc_comment)]
    Study(study::StudyArgs),
    /// Describe a volume: dims, type, spacing, value range, a histogram and the format's facts
    /// (orientation, series UID, frames, rescale). Formats: NRRD (.nrrd/.nhdr), NIfTI-1/2
    /// (.nii/.nii.gz), DICOM (a file or a directory of one series; a directory of several is
    /// listed), MetaImage (.mhd/.mha), TIFF (multi-page .tif/.tiff or a directory of them).
    Info {
        /// A volume file or directory in one of the formats above, or a scene file (.toml)
        /// whose volume to describe.
        volume: PathBuf,
        /// Histogram bins.
        #[arg(long, default_value_t = 16)]
        bins: usize,
        /// The time frame of a 4-D NIfTI file (default 0).
        #[arg(long)]
        frame: Option<u64>,
        /// The Series Instance UID to describe, of a DICOM directory holding several.
        #[arg(long)]
        series: Option<String>,
        /// Print the volume's automatic scene as TOML instead (what `volcast render VOLUME`
        /// renders; docs/AUTO_SCENE.md).
        #[arg(long)]
        scene: bool,
        /// For a volume (a file or folder given instead of a scene): the automatic scene's TF
        /// preset (docs/AUTO_SCENE.md); default: a ramp placed from the volume's histogram.
        #[arg(long, value_parser = enum_arg::<Preset>("preset"))]
        preset: Option<Preset>,
        /// With --scene: the image size written, e.g. 1024x768 (default 512x512).
        #[arg(long)]
        size: Option<Size>,
    },
}

/// `--skip`'s default: every skip mode, in `SkipMode::ALL`'s order.
const ALL_SKIP_MODES: &str = "none,ert,block,nn-omni,nn-octant,nn-view";

/// The command line's `--size` and `--preset` as the scene loader takes them.
pub fn input_options(size: Option<Size>, preset: Option<Preset>) -> InputOptions {
    InputOptions { preset, size: size.map(|s| [s.width, s.height]) }
}

/// Reads a scene file, or a volume with its automatic scene, with the command's `--size` (the
/// one place a size override is applied) and `--preset`.
pub fn load_scene(path: &Path, size: Option<Size>, preset: Option<Preset>) -> crate::Result<Scene> {
    Ok(input::load(path, &input_options(size, preset))?.scene)
}

/// Entry point of the binary; returns the process exit code.
pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // Help and version go to stdout and succeed; a bad command line is an error like any
            // other (status 1: status 2 means "over tolerance" to crosscheck's and compare's callers).
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { 1 } else { 0 });
        }
    };
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("volcast: error: {}", error_message(&e));
            ExitCode::from(1)
        }
    }
}

/// An error and its causes, each said once (`error::report`).
pub fn error_message(e: &anyhow::Error) -> String {
    crate::error::report(e)
}

pub fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Render { scene, output, backend, size, stats, save_scene, preset, cl_device } => {
            let outs = [Some(output.as_path()), stats.as_deref(), save_scene.as_deref()];
            crate::output::check_outputs(&outs.into_iter().flatten().collect::<Vec<_>>())?;
            let args = render::RenderArgs {
                scene: &scene,
                output: &output,
                backend,
                size,
                stats: stats.as_deref(),
                save_scene: save_scene.as_deref(),
                preset,
                cl_device,
            };
            render::render(&args)?;
        }
        Command::Demo { output, backend, size } => {
            crate::output::check_outputs(&[output.as_path()])?;
            render::demo(&output, backend, size)?
        }
        Command::Crosscheck { scenes, preset, backends, size, save, cl_device } => {
            if !crosscheck::run(&crosscheck::CrosscheckArgs { scenes, preset, backends, size, save, cl_device })? {
                eprintln!("volcast: crosscheck: some pairs are over tolerance");
                return Ok(ExitCode::from(2));
            }
        }
        Command::Counts { scenes, preset, skip, backend, size, samples_per_pass, csv, cl_device } => {
            crate::output::check_outputs(&csv.as_deref().into_iter().collect::<Vec<_>>())?;
            let mut b = backend::create(backend, &BackendOptions { cl_device })?;
            let args = counts::CountsArgs { scenes: &scenes, preset, modes: &skip, size, samples_per_pass, csv: csv.as_deref() };
            counts::run(&args, b.as_mut())?;
        }
        Command::Compare { scene, preset, skip, passes, size, frames, warmup, csv, plot, save, no_fragment_counters } => {
            crate::output::check_outputs(&[csv.as_deref(), plot.as_deref()].into_iter().flatten().collect::<Vec<_>>())?;
            let args = compare::CompareArgs {
                scene_path: &scene,
                scene: load_scene(&scene, size, preset)?,
                modes: skip,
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
                return Ok(ExitCode::from(2));
            }
        }
        Command::Bench(mut args) => {
            crate::output::check_outputs(&[args.csv.as_deref(), args.plot.as_deref()].into_iter().flatten().collect::<Vec<_>>())?;
            args.frames = args.frames.max(1);
            bench::run(&args)?;
        }
        Command::Study(args) => {
            study::run(&args)?;
        }
        Command::Info { volume, bins, frame, series, scene, preset, size } => {
            if !scene {
                if preset.is_some() || size.is_some() {
                    anyhow::bail!("--preset and --size shape the automatic scene that --scene prints");
                }
                info::run(&volume, bins, frame, series)?
            } else if frame.is_some() || series.is_some() {
                anyhow::bail!(
                    "--scene prints the automatic scene of frame 0 / the only series; for another, write [volume] frame or series into the scene it prints"
                );
            } else {
                info::print_scene(&volume, &input_options(size, preset))?
            }
        }
        Command::View(args) => view::run(&args)?,
    }
    Ok(ExitCode::SUCCESS)
}
