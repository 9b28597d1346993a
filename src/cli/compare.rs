//! `volcast compare`: the same scene through the compute and the fragment (raster) pipelines,
//! mode by mode: image difference, counts, GPU time and their ratio; CSV and a bar chart.
//!
//! Both paths run on one `WgpuBackend`, so they share the device, the uploaded volume and the
//! skip structures, and each frame differs only in the pipeline that casts the rays.

use super::table::{Column, Table};
use crate::backend::wgpu::{Readback, WgpuBackend};
use crate::backend::Frame;
use crate::bench::{self, Path as GpuPath, Timing};
use crate::compare::{counters_within_bound, diff, DiffStats, CROSSCHECK_EXACT_TOL, CROSSCHECK_HARDWARE_TOL};
use crate::scene::{Filter, Passes, Scene, SkipMode};
use anyhow::{Context, Result};
use std::path::Path;

/// What `compare` was asked for.
pub struct CompareArgs<'a> {
    pub scene_path: &'a Path,
    pub scene: Scene,
    pub modes: Vec<SkipMode>,
    pub passes: Vec<Passes>,
    pub frames: usize,
    pub warmup: usize,
    pub csv: Option<&'a Path>,
    pub plot: Option<&'a Path>,
    pub save: Option<&'a Path>,
    /// Compile the fragment path's counters out (its counts then read 0 and are not compared).
    pub no_fragment_counters: bool,
}

/// One row: a skip mode and pass structure on both paths.
pub struct Row {
    pub mode: SkipMode,
    pub passes: Passes,
    pub frames: [Frame; 2],
    pub timing: [Timing; 2],
    pub diff: DiffStats,
    pub verdict: Result<(), String>,
}

fn totals(f: &Frame) -> (u64, u64) {
    (f.passes.iter().map(|p| p.intermediate).sum(), f.passes.iter().map(|p| p.main).sum())
}

fn ms(v: Option<f64>) -> String {
    v.map(|t| format!("{t:.3}")).unwrap_or_else(|| "-".into())
}

/// Runs the comparison; returns the rows and whether every row agreed within tolerance.
pub fn run(args: &CompareArgs) -> Result<(Vec<Row>, bool)> {
    let mut b = WgpuBackend::new()?;
    b.fragment_counters = !args.no_fragment_counters;
    let device = crate::Backend::device_name(&b);
    let total = (args.modes.len() * args.passes.len() * 2 * (args.frames + args.warmup + 1)) as u64;
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg:24} [{bar:30}] {pos}/{len} frames, {elapsed}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut rows = Vec::new();
    for &passes in &args.passes {
        for &mode in &args.modes {
            let mut sc = args.scene.clone();
            sc.skip = mode;
            sc.passes = passes;
            let mut got: Vec<(Frame, Timing)> = Vec::new();
            for path in [GpuPath::Compute, GpuPath::Fragment] {
                bar.set_message(format!("{} {} {}", mode.name(), passes_name(passes), path.name()));
                // One full frame for the image (its first run also builds pipelines and skip
                // structures), then the timed frames without the image readback.
                let image = bench::render(&mut b, path, &sc, Readback::Full)
                    .with_context(|| format!("{} on {}, skip {}", path.name(), args.scene_path.display(), mode.name()))?;
                bar.inc(1);
                let (_, t) = bench::time_frames(&mut b, path, &sc, args.warmup, &[], args.frames, || bar.inc(1))?;
                bar.inc(args.warmup as u64);
                got.push((image, t));
            }
            let (fragment, tf) = got.pop().expect("two paths");
            let (compute, tc) = got.pop().expect("two paths");
            let hardware = sc.filter == Filter::Hardware;
            let tol = if hardware { CROSSCHECK_HARDWARE_TOL } else { CROSSCHECK_EXACT_TOL };
            let d = diff(&fragment, &compute, &tol);
            let mut verdict =
                if args.no_fragment_counters { Ok(()) } else { counters_within_bound(&compute.counters, &fragment.counters) };
            if verdict.is_ok() && !d.within(&tol) {
                verdict = Err(format!("image over tolerance {:.0e}/{:.0e}/{:.0e}", tol.mean, tol.max, tol.p99));
            }
            if let Some(dir) = args.save {
                std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
                let stem = format!("{}.{}", mode.name(), passes_name(passes));
                compute.save_png(&dir.join(format!("{stem}.compute.png")))?;
                fragment.save_png(&dir.join(format!("{stem}.fragment.png")))?;
                crate::backend::save_png_atomic(
                    &crate::compare::heat_map(&fragment, &compute, tol.max),
                    &dir.join(format!("{stem}.diff.png")),
                )?;
            }
            rows.push(Row { mode, passes, frames: [compute, fragment], timing: [tc, tf], diff: d, verdict });
        }
    }
    bar.finish_and_clear();
    print_table(args, &device, &rows);
    if let Some(p) = args.csv {
        crate::output::write_text(p, &csv(&rows, &device))?;
        eprintln!("{}: written", p.display());
    }
    if let Some(p) = args.plot {
        chart(&rows, &device, args).save(p, 1200, 700)?;
        eprintln!("{}: written", p.display());
    }
    let ok = rows.iter().all(|r| r.verdict.is_ok());
    Ok((rows, ok))
}

pub fn passes_name(p: Passes) -> &'static str {
    match p {
        Passes::Single => "single",
        Passes::Multi => "multi",
    }
}

fn print_table(args: &CompareArgs, device: &str, rows: &[Row]) {
    let sc = &args.scene;
    println!(
        "compare {} ({}x{}, {}, filter {:?}) on {device}; median of {} frames after {} warm-up",
        args.scene_path.display(),
        sc.width,
        sc.height,
        sc.mode.name(),
        sc.filter,
        args.frames,
        args.warmup
    );
    let table = Table::new(
        2,
        vec![
            Column::left("skip", 10),
            Column::left("passes", 6),
            Column::right("compute ms", 11),
            Column::right("fragment ms", 11),
            Column::right("f/c", 7),
            Column::right("mean", 9).gap(2),
            Column::right("max", 9),
            Column::right("p99", 9),
            Column::right("main c", 12).gap(2),
            Column::right("main f", 12),
            Column::right("inter c", 12),
            Column::right("inter f", 12),
            Column::right("runs", 6),
            Column::left("result", 0).gap(2),
        ],
    );
    table.print_header();
    for r in rows {
        let (gc, gf) = (r.timing[0].gpu_median(), r.timing[1].gpu_median());
        let ratio = match (gc, gf) {
            (Some(c), Some(f)) if c > 0.0 => format!("{:.2}", f / c),
            _ => "-".into(),
        };
        let (ic, mc) = totals(&r.frames[0]);
        let (iff, mf) = totals(&r.frames[1]);
        let runs = r.frames[1].fragment.as_ref().map(|s| s.passes_run).unwrap_or(0);
        table.print_row(&[
            r.mode.name().to_string(),
            passes_name(r.passes).to_string(),
            ms(gc),
            ms(gf),
            ratio,
            format!("{:.2e}", r.diff.mean),
            format!("{:.2e}", r.diff.max),
            format!("{:.2e}", r.diff.p99),
            mc.to_string(),
            mf.to_string(),
            ic.to_string(),
            iff.to_string(),
            if r.passes == Passes::Multi { runs.to_string() } else { "-".into() },
            match &r.verdict {
                Ok(()) => "ok".to_string(),
                Err(e) => e.clone(),
            },
        ]);
    }
    if let Some(s) = rows.iter().find_map(|r| r.frames[1].fragment.as_ref()) {
        println!(
            "  fragment main pass early depth test: {}",
            if s.early_depth_test { "forced (@early_depth_test(force))" } else { "driver's choice (feature missing)" }
        );
    }
}

fn csv(rows: &[Row], device: &str) -> String {
    let header = [
        "skip",
        "passes",
        "path",
        "gpu_ms_median",
        "gpu_ms_p90",
        "wall_ms_median",
        "frames",
        "diff_mean",
        "diff_max",
        "diff_p99",
        "rays",
        "hits",
        "samples",
        "terminated",
        "intermediate_rays",
        "main_rays",
        "intermediate_invocations",
        "main_invocations",
        "passes_run",
        "device",
    ];
    let mut out = Vec::new();
    for r in rows {
        for (i, path) in ["compute", "fragment"].iter().enumerate() {
            let f = &r.frames[i];
            let t = &r.timing[i];
            let (inter, main) = totals(f);
            let (ii, mi, runs) = match &f.fragment {
                Some(st) => (
                    st.intermediate_invocations.iter().sum::<u64>().to_string(),
                    (st.main_invocations.iter().sum::<u64>() + st.single_invocations).to_string(),
                    st.passes_run.to_string(),
                ),
                None => (String::new(), String::new(), String::new()),
            };
            let opt = |v: Option<f64>| v.map(|x| format!("{x:.4}")).unwrap_or_default();
            out.push(vec![
                r.mode.name().to_string(),
                passes_name(r.passes).to_string(),
                path.to_string(),
                opt(t.gpu_median()),
                opt(t.gpu_p90()),
                opt(t.wall_median()),
                t.wall_ms.len().to_string(),
                format!("{:.3e}", r.diff.mean),
                format!("{:.3e}", r.diff.max),
                format!("{:.3e}", r.diff.p99),
                f.counters.rays.to_string(),
                f.counters.hits.to_string(),
                f.counters.samples.to_string(),
                f.counters.terminated.to_string(),
                inter.to_string(),
                main.to_string(),
                ii,
                mi,
                runs,
                device.to_string(),
            ]);
        }
    }
    super::table::csv_text(&header, out)
}

fn chart(rows: &[Row], device: &str, args: &CompareArgs) -> crate::plot::BarChart {
    use crate::plot::{BarChart, Series};
    let categories = rows.iter().map(|r| format!("{} {}", r.mode.name(), passes_name(r.passes))).collect();
    let series = [("compute", 0usize), ("fragment", 1)]
        .iter()
        .map(|&(name, i)| Series {
            name: name.to_string(),
            values: rows.iter().map(|r| r.timing[i].gpu_median().unwrap_or(f64::NAN)).collect(),
            whiskers: Some(rows.iter().map(|r| r.timing[i].gpu_p90().unwrap_or(f64::NAN)).collect()),
        })
        .collect();
    BarChart {
        title: format!(
            "{} {}x{}: compute vs fragment on {}",
            args.scene_path.file_stem().and_then(|s| s.to_str()).unwrap_or("scene"),
            args.scene.width,
            args.scene.height,
            device.split(" (").next().unwrap_or(device)
        ),
        x_label: "skip mode, pass structure".into(),
        y_label: "GPU ms per frame (median; whisker: p90)".into(),
        categories,
        series,
        log_y: false,
    }
}
