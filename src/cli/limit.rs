//! `volcast bench --limit`: the fetch-rate roofline per scene (each texture format through the
//! texture unit and as eight loads, then the ray caster's loop rebuilt stage by stage), the
//! copy bandwidth, and each timed configuration's samples a second as a fraction of the limit.

use super::table::{Column, Table};
use crate::backend::wgpu::context::GpuContext;
use crate::backend::wgpu::limit::{copy_bandwidth, run_limit, Bandwidth, Fetch, LimitRun, Stage};
use crate::bench::{self, protocol_cameras};
use crate::scene::{Filter, Precision, Scene};
use anyhow::{Context, Result};

/// Timed copies (`--limit-copy-mib`, default 1 GiB: milliseconds on an HBM card, far past any
/// cache).
pub const COPY_REPEATS: usize = 10;

/// One scene's limit runs.
pub struct SceneLimit {
    pub scene: String,
    /// (precision asked, run): the scene's own format and filter at every stage after
    /// `fetch`, then the four formats at stage `fetch`, both fetches.
    pub runs: Vec<(Precision, LimitRun)>,
    /// The scene's own format and filter at stage `fetch`: what its configurations are
    /// measured against.
    pub own: Option<f64>,
}

/// The formats the limit is measured in: r8unorm, r16unorm, r16float, r32float.
const FORMATS: [Precision; 4] = [Precision::U8, Precision::U16, Precision::F16, Precision::F32];

/// Limit kernels run per scene (bars count their frames).
pub const RUNS_PER_SCENE: usize = FORMATS.len() * Fetch::ALL.len() + Stage::ALL.len() - 1;

fn fetch_of(sc: &Scene) -> Fetch {
    if sc.filter == Filter::Exact {
        Fetch::Loads
    } else {
        Fetch::Texture
    }
}

/// Runs the limit kernels of every scene and the copy; `bar` counts frames.
/// `frames` timed frames a run (bench's `--frames`), `copy_mib` MiB copied for the bandwidth
/// (`--limit-copy-mib`).
pub fn measure(
    frames: usize,
    copy_mib: u64,
    ctx: &GpuContext,
    scenes: &[(String, Scene)],
    bar: &indicatif::ProgressBar,
) -> Result<(Vec<SceneLimit>, Option<Bandwidth>)> {
    let mut out = Vec::new();
    let mut first = true;
    for (stem, sc) in scenes {
        let cameras = protocol_cameras(&sc.camera, frames.max(1));
        let mut runs = Vec::new();
        let mut own = None;
        // The scene's own format at the later stages first: the fetch-stage run in that format
        // and the scene's filter is the limit its configurations are measured against.
        let mut plan: Vec<(Precision, Fetch, Stage)> =
            Stage::ALL[1..].iter().map(|&s| (Precision::Native, fetch_of(sc), s)).collect();
        for p in FORMATS {
            for f in Fetch::ALL {
                plan.push((p, f, Stage::Fetch));
            }
        }
        let mut native = None;
        for (p, fetch, stage) in plan {
            bar.set_message(format!("{stem}: limit {} {} {}", p.name(), fetch.name(), stage.name()));
            let stored = sc.clone().with_precision(p).with_context(|| format!("{stem}: precision {}", p.name()))?;
            let warm = if std::mem::take(&mut first) { bench::FIRST_WARMUP_S } else { bench::MIN_WARMUP_S };
            match run_limit(ctx, &stored, fetch, stage, &cameras, warm) {
                Ok(r) => {
                    if p == Precision::Native {
                        native = Some(r.format);
                    }
                    if own.is_none() && Some(r.format) == native && fetch == fetch_of(sc) && stage == Stage::Fetch {
                        own = r.g_per_s();
                    }
                    runs.push((p, r));
                }
                // A format the device cannot filter: said in the table, the rest goes on.
                Err(crate::Error::DeviceLimit(m)) => eprintln!("{stem}: {m}"),
                Err(e) => return Err(e).with_context(|| format!("{stem}: limit {} {}", p.name(), fetch.name())),
            }
            bar.inc(cameras.len() as u64);
        }
        out.push(SceneLimit { scene: stem.clone(), runs, own });
    }
    bar.set_message("copy bandwidth");
    let bw = copy_bandwidth(ctx, copy_mib << 20, COPY_REPEATS, false).context("copy bandwidth")?.0;
    Ok((out, Some(bw)))
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map(|x| format!("{x:.digits$}")).unwrap_or_else(|| "-".into())
}

/// A rate with three significant digits (G/s on an H100 and on lavapipe differ 10^4-fold).
pub fn sig3(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() && x > 0.0 => {
            let digits = (2 - x.log10().floor() as i32).max(0) as usize;
            format!("{x:.digits$}")
        }
        Some(x) => format!("{x}"),
        None => "-".into(),
    }
}

/// The words that name a run in the table and the CSV: scene, precision, format, fetch, stage
/// and samples per frame.
fn run_words(scene: &str, p: Precision, r: &LimitRun) -> Vec<String> {
    vec![
        scene.to_string(),
        p.name().to_string(),
        format!("{:?}", r.format),
        r.fetch.name().to_string(),
        r.stage.name().to_string(),
        format!("{:.0}", r.mean_samples()),
    ]
}

/// The roofline table, then the copy's bandwidth.
pub fn print(device: &str, frames: usize, limits: &[SceneLimit], bw: Option<&Bandwidth>) {
    println!(
        "fetch limit on {device}: {frames} frames, the ray caster's rays, tile and sample points; \
         stage `fetch` fetches and sums s, later stages add the ray caster's loop back"
    );
    let table = Table::new(
        2,
        vec![
            Column::left("scene", 16),
            Column::left("precision", 9),
            Column::left("format", 10),
            Column::left("fetch", 8),
            Column::left("stage", 13),
            Column::right("samples/frame", 13),
            Column::right("gpu med", 9),
            Column::right("gpu p90", 9),
            Column::right("G fetch/s", 10),
        ],
    );
    table.print_header();
    for l in limits {
        for (p, r) in &l.runs {
            let mut row = run_words(&l.scene, *p, r);
            row.extend([
                opt(bench::percentile(&r.gpu_ms, 50.0), 3),
                opt(bench::percentile(&r.gpu_ms, 90.0), 3),
                sig3(r.g_per_s()),
            ]);
            table.print_row(&row);
        }
    }
    if let Some(b) = bw {
        println!(
            "copy bandwidth: {} MiB copied, gpu median {} ms, {} GB/s (read + write)",
            b.bytes >> 20,
            opt(bench::percentile(&b.gpu_ms, 50.0), 3),
            sig3(b.gb_per_s())
        );
    }
}

/// The limit rows as CSV (one per run, then one `copy` row).
pub fn csv(device: &str, limits: &[SceneLimit], bw: Option<&Bandwidth>) -> String {
    let header = [
        "scene",
        "precision",
        "format",
        "fetch",
        "stage",
        "samples_per_frame",
        "gpu_ms_median",
        "gpu_ms_p90",
        "g_fetch_per_s",
        "copy_gb_per_s",
        "device",
    ];
    let o = |v: Option<f64>| v.map(|x| format!("{x:.4}")).unwrap_or_default();
    let mut rows = Vec::new();
    for l in limits {
        for (p, r) in &l.runs {
            let mut row = run_words(&l.scene, *p, r);
            row.extend([
                o(bench::percentile(&r.gpu_ms, 50.0)),
                o(bench::percentile(&r.gpu_ms, 90.0)),
                o(r.g_per_s()),
                String::new(),
                device.into(),
            ]);
            rows.push(row);
        }
    }
    if let Some(b) = bw {
        rows.push(vec![
            "copy".into(),
            String::new(),
            format!("{} bytes", b.bytes),
            String::new(),
            "copy".into(),
            String::new(),
            o(bench::percentile(&b.gpu_ms, 50.0)),
            o(bench::percentile(&b.gpu_ms, 90.0)),
            String::new(),
            o(b.gb_per_s()),
            device.into(),
        ]);
    }
    super::table::csv_text(&header, rows)
}
