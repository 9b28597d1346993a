//! `volcast study`: the command line of `crate::study` (docs/ACCURACY.md): its options, the
//! table per scene (sorted by time, Pareto rows marked), the CSV and the log-log charts.

use super::table::{Column, Table};
use super::values::{enum_arg, Size};
use crate::backend::BackendKind;
use crate::study::run::{self, Clock, Gpu, Options, Row, SceneStudy};
use crate::study::{Axis, DEFAULT_REFERENCE_STEP};
use anyhow::Result;
use std::path::PathBuf;

/// Every axis, `--axes`'s default.
pub const ALL_AXES: &str = "step,filter,precision,integration,jitter,termination,tf_table,gradient,refine";

/// The CSV's header (docs/ACCURACY.md "CSV columns" says what each holds).
pub const CSV_HEADER: &str = "scene,config,origin,default,pareto,step,filter,precision,integration,jitter,jitter_seed,\
termination,tf_table,gradient,iso_refine,clock,ms_median,ms_p90,frames,rmse,p99,max,ssimulacra2,depth_mean,depth_max,\
depth_mismatched,non_finite,bytes_per_voxel,volume_bytes,samples_per_frame,width,height,reference,reference_step,\
reference_ms,backend,device";

/// `volcast study`'s options (clap parses them straight into this).
#[derive(Debug, clap::Args)]
pub struct StudyArgs {
    /// Scene files or volumes (each with its automatic scene); each gets its own reference, sweep, table and chart panel.
    #[arg(required = true)]
    pub scenes: Vec<PathBuf>,
    /// Axes to sweep around each scene's own settings, comma-separated; one axis varies at a
    /// time, plus the grids step x integration and step x filter when both of a pair are given.
    /// An axis a scene cannot take is skipped with a note.
    #[arg(long, value_delimiter = ',', default_value = ALL_AXES, value_parser = enum_arg::<Axis>("axis"))]
    pub axes: Vec<Axis>,
    /// The GPU backend timed: wgpu (compute), fragment (raster) or opencl.
    #[arg(long, value_parser = enum_arg::<BackendKind>("backend"), default_value = "wgpu")]
    pub backend: BackendKind,
    /// For a volume (a file or folder given instead of a scene): the automatic scene's TF
    /// preset (docs/AUTO_SCENE.md); default: a ramp placed from the volume's histogram.
    #[arg(long, value_parser = enum_arg::<crate::scene::auto::Preset>("preset"))]
    pub preset: Option<crate::scene::auto::Preset>,
    /// Override the scenes' image size, e.g. 512x512.
    #[arg(long)]
    pub size: Option<Size>,
    /// Timed frames per configuration (median and p90 are reported).
    #[arg(long, default_value_t = 20)]
    pub frames: usize,
    /// Untimed frames before them, lasting at least 0.3 s (the first configuration gets 1 s).
    #[arg(long, default_value_t = 5)]
    pub warmup: usize,
    /// The reference's step, voxels of the finest axis (CPU, f64): finer than every step swept.
    #[arg(long, default_value_t = DEFAULT_REFERENCE_STEP)]
    pub reference_step: f64,
    /// Write one row per scene and configuration as CSV.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Write RMSE against time on log axes, one panel per scene, the front drawn, the default
    /// ringed (PNG).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Where references are cached [default: $XDG_CACHE_HOME/volcast/study, else
    /// ~/.cache/volcast/study].
    #[arg(long)]
    pub cache_dir: Option<PathBuf>,
    /// OpenCL device: `PLATFORM:DEVICE` indices, or part of the device or platform name.
    #[arg(long)]
    pub cl_device: Option<String>,
}

pub fn run(args: &StudyArgs) -> Result<Vec<SceneStudy>> {
    crate::output::check_outputs(&[args.csv.as_deref(), args.plot.as_deref()].into_iter().flatten().collect::<Vec<_>>())?;
    let mut axes = args.axes.clone();
    axes.dedup();
    let opts = Options {
        axes,
        size: args.size.map(|s| (s.width, s.height)),
        preset: args.preset,
        frames: args.frames.max(1),
        warmup: args.warmup,
        reference_step: args.reference_step,
        cache_dir: args.cache_dir.clone().unwrap_or_else(crate::study::reference::default_cache_dir),
    };
    let mut gpu = Gpu::new(args.backend, args.cl_device.as_deref())?;
    let device = gpu.device_name();
    let studies = run::run(&args.scenes, &opts, &mut gpu, &mut |line| eprintln!("volcast study: {line}"))?;
    print(&studies, &opts, gpu.name(), &device);
    if let Some(p) = &args.csv {
        crate::output::write_text(p, &csv(&studies, &opts, gpu.name(), &device))?;
        eprintln!("{}: written", p.display());
    }
    if let Some(p) = &args.plot {
        chart(&studies, &device).save(p, (900, 650))?;
        eprintln!("{}: written", p.display());
    }
    Ok(studies)
}

fn ms(v: Option<f64>) -> String {
    v.map(|t| format!("{t:.3}")).unwrap_or_else(|| "-".into())
}

/// Rows in the order the table shows them: by time, then RMSE.
fn by_time(rows: &[Row]) -> Vec<&Row> {
    let mut v: Vec<&Row> = rows.iter().collect();
    let t = |r: &Row| r.ms_median().unwrap_or(f64::INFINITY);
    v.sort_by(|a, b| t(a).total_cmp(&t(b)).then(a.error.rmse.total_cmp(&b.error.rmse)));
    v
}

fn print(studies: &[SceneStudy], opts: &Options, backend: &str, device: &str) {
    println!(
        "study on {device} ({backend}): {} frames after {} warm-up per configuration, the benchmark path's first view; \
         error against the CPU f64 reference at step {}",
        opts.frames, opts.warmup, opts.reference_step
    );
    if studies.iter().flat_map(|s| &s.rows).any(|r| r.clock == Clock::Wall) {
        println!(
            "  warning: {backend} on {device} has no GPU timer (timestamp queries / event profiling): times are host wall \
             clock, submit to read-back, marked 'wall'"
        );
    }
    for s in studies {
        println!();
        println!(
            "{} ({}x{}; reference {}: {}, {:.1} s on the CPU)",
            s.name,
            s.width,
            s.height,
            s.reference_source.name(),
            s.reference_path.display(),
            s.reference_ms / 1e3
        );
        for n in &s.notes {
            println!("  note: {n}");
        }
        let iso = s.rows.iter().any(|r| r.error.depth.is_some());
        let mut cols = vec![
            Column::left("", 1),
            Column::right("ms med", 9),
            Column::right("ms p90", 9),
            Column::left("clock", 5),
            Column::right("rmse", 9),
            Column::right("p99", 9),
            Column::right("max", 9),
            Column::right("ssimu2", 7),
            Column::right("MiB", 7),
        ];
        if iso {
            cols.push(Column::right("depth mean/max", 17));
        }
        cols.push(Column::left("config", 0).gap(2));
        let table = Table::new(2, cols);
        table.print_header();
        for r in by_time(&s.rows) {
            let e = &r.error;
            let mut cells = vec![
                if r.pareto { "*" } else { "" }.to_string(),
                ms(r.ms_median()),
                ms(r.ms_p90()),
                r.clock.name().to_string(),
                format!("{:.2e}", e.rmse),
                format!("{:.2e}", e.p99),
                format!("{:.2e}", e.max),
                e.ssimulacra2.map(|v| format!("{v:.1}")).unwrap_or_else(|| "-".into()),
                format!("{:.2}", r.volume_bytes as f64 / 1048576.0),
            ];
            if iso {
                cells.push(e.depth.map(|d| format!("{:.1e}/{:.1e}", d.mean, d.max)).unwrap_or_else(|| "-".into()));
            }
            cells.push(if r.planned.is_default { format!("{} (the scene's)", r.planned.label) } else { r.planned.label.clone() });
            table.print_row(&cells);
        }
        if let Some(line) = verdict(s) {
            println!("  {line}");
        }
    }
    println!();
    println!("  * = on the Pareto front of time against RMSE (no configuration is as fast and as accurate, and better in one)");
}

/// Whether the default is on the front, and if not the fastest row at least as accurate.
fn verdict(s: &SceneStudy) -> Option<String> {
    let d = s.default_row()?;
    let (dt, de) = (d.ms_median()?, d.error.rmse);
    if d.pareto {
        return Some("the default is on the front".into());
    }
    let better = s
        .rows
        .iter()
        .filter(|r| r.error.rmse <= de && r.ms_median().is_some_and(|t| t < dt))
        .min_by(|a, b| a.ms_median().unwrap_or(f64::MAX).total_cmp(&b.ms_median().unwrap_or(f64::MAX)));
    let Some(better) = better else {
        return Some("the default is not on the front: a configuration as fast is more accurate".into());
    };
    Some(format!(
        "the default is not on the front: {} is {:.2}x faster at RMSE {:.2e} <= {de:.2e}",
        better.planned.label,
        dt / better.ms_median()?,
        better.error.rmse
    ))
}

fn csv(studies: &[SceneStudy], opts: &Options, backend: &str, device: &str) -> String {
    let mut rows = Vec::new();
    let opt = |v: Option<f64>, f: &dyn Fn(f64) -> String| v.map(f).unwrap_or_default();
    for s in studies {
        for r in &s.rows {
            let (st, e) = (&r.planned.settings, &r.error);
            let cells: Vec<String> = vec![
                s.name.clone(),
                r.planned.label.clone(),
                r.planned.origin.clone(),
                r.planned.is_default.to_string(),
                r.pareto.to_string(),
                format!("{}", st.step),
                crate::study::filter_name(st.filter).into(),
                st.precision.name().into(),
                st.integration.name().into(),
                st.jitter.on.to_string(),
                st.jitter.seed.to_string(),
                format!("{}", st.termination),
                st.tf_table.to_string(),
                st.gradient.map(|g| g.name().to_string()).unwrap_or_default(),
                st.iso_refine.map(|n| n.to_string()).unwrap_or_default(),
                r.clock.name().into(),
                opt(r.ms_median(), &|v| format!("{v:.4}")),
                opt(r.ms_p90(), &|v| format!("{v:.4}")),
                r.timing.wall_ms.len().to_string(),
                format!("{:.4e}", e.rmse),
                format!("{:.4e}", e.p99),
                format!("{:.4e}", e.max),
                opt(e.ssimulacra2, &|v| format!("{v:.3}")),
                opt(e.depth.map(|d| d.mean), &|v| format!("{v:.4e}")),
                opt(e.depth.map(|d| d.max), &|v| format!("{v:.4e}")),
                e.depth.map(|d| d.mismatched.to_string()).unwrap_or_default(),
                e.non_finite.to_string(),
                r.bytes_per_voxel.to_string(),
                r.volume_bytes.to_string(),
                format!("{:.0}", r.timing.mean_samples()),
                s.width.to_string(),
                s.height.to_string(),
                s.reference_source.name().into(),
                format!("{}", opts.reference_step),
                format!("{:.1}", s.reference_ms),
                backend.into(),
                device.to_string(),
            ];
            rows.push(cells);
        }
    }
    super::table::csv_text(&CSV_HEADER.split(',').collect::<Vec<_>>(), rows)
}

/// Smallest RMSE drawn: a configuration that matches the reference exactly sits on this floor.
pub const PLOT_RMSE_FLOOR: f64 = 1e-7;

fn chart(studies: &[SceneStudy], device: &str) -> crate::plot::scatter::ScatterChart {
    use crate::plot::scatter::{Panel, Point, ScatterChart};
    let wall = studies.iter().flat_map(|s| &s.rows).any(|r| r.clock == Clock::Wall);
    let panels = studies
        .iter()
        .map(|s| Panel {
            title: format!("{} ({}x{})", s.name, s.width, s.height),
            points: s
                .rows
                .iter()
                .map(|r| Point {
                    x: r.ms_median().unwrap_or(f64::NAN),
                    y: r.error.rmse.max(PLOT_RMSE_FLOOR),
                    on_front: r.pareto,
                    is_default: r.planned.is_default,
                    label: r.planned.label.clone(),
                })
                .collect(),
        })
        .collect();
    ScatterChart {
        title: format!("volcast study on {}: error against time", device.split(" (").next().unwrap_or(device)),
        x_label: if wall { "wall ms per frame (median; no GPU timer)" } else { "GPU ms per frame (median)" }.into(),
        y_label: "RMSE against the CPU reference (0..1)".into(),
        panels,
    }
}
