//! Criterion benchmark of the skip modes: engine and vispy_mri_head at 1024x1024, every skip
//! mode multi-pass with and without compaction, and single pass with in-loop skipping. Reports
//! GPU time (timestamp queries) per frame, and prints a summary table (median / p90 GPU ms,
//! samples, skip-structure build time) that docs/BENCHMARKS.md records.
//!
//! Data: `$VOLCAST_DATA/volumes` or `../shared/data/volumes` (missing: fails under `CI`,
//! skips otherwise). `VOLCAST_BENCH_SIZE=WxH` shrinks the image (CI smoke runs).

mod common;

use criterion::{criterion_group, criterion_main, Criterion};
use std::time::Duration;
use volcast::backend::wgpu::{Readback, WgpuBackend};
use volcast::camera::{Camera, Projection};
use volcast::scene::{Passes, SkipMode};
use volcast::transfer::TransferFunction;
use volcast::Scene;

/// Under `cargo test` (no `--bench` argument) criterion runs each benchmark once: keep that a
/// smoke test (small image, the 66^3 neghip volume) so CI stays fast.
fn smoke() -> bool {
    !std::env::args().any(|a| a == "--bench")
}

fn size() -> (u32, u32) {
    if smoke() {
        return (48, 48);
    }
    std::env::var("VOLCAST_BENCH_SIZE")
        .ok()
        .and_then(|s| s.split_once('x').and_then(|(w, h)| Some((w.parse().ok()?, h.parse().ok()?))))
        .unwrap_or((1024, 1024))
}

/// The two benchmark volumes with the thesis's linear TF (transparent below s = 0.1).
fn scenes(dir: &std::path::Path) -> Vec<(&'static str, Scene)> {
    let (w, h) = size();
    let files: &[&str] =
        if smoke() { &["neghip_66x66x66_uint8"] } else { &["engine_256x256x128_uint8", "vispy_mri_head_256x256x256_uint8"] };
    files
        .iter()
        .map(|f| {
            let vol = volcast::volume::nrrd::load(&dir.join(format!("{f}.nhdr"))).expect("volume");
            let mut sc = Scene::new(vol);
            sc.transfer =
                TransferFunction::new(vec![[0.0, 0.0, 0.0, 0.0, 0.0], [0.1, 0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0, 1.0]])
                    .unwrap();
            sc.camera = Camera {
                eye: glam::DVec3::new(1.2, 0.9, 1.4),
                target: glam::DVec3::ZERO,
                up: glam::DVec3::Z,
                projection: Projection::Perspective { fov_deg: 40.0 },
            };
            sc.width = w;
            sc.height = h;
            (f.split("_").next().unwrap_or("volume"), sc)
        })
        .collect()
}

struct Row {
    volume: &'static str,
    config: String,
    gpu_ms: Vec<f64>,
    samples: u64,
    build_ms: Option<f64>,
}

fn bench(c: &mut Criterion) {
    let needed = if smoke() { "neghip_66x66x66_uint8.nhdr" } else { "vispy_mri_head_256x256x256_uint8.nhdr" };
    let Some(dir) = common::volumes_dir(needed) else { return };
    let mut b = WgpuBackend::new().expect("wgpu adapter");
    let adapter = volcast::Backend::device_name(&b);
    eprintln!("adapter: {adapter}");
    let mut rows: Vec<Row> = Vec::new();
    for (name, base) in scenes(&dir) {
        let mut g = c.benchmark_group(format!("skip_{name}_{}x{}", base.width, base.height));
        g.sample_size(10).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_millis(500));
        for skip in SkipMode::ALL {
            for (passes, compaction, tag) in
                [(Passes::Multi, true, "multi"), (Passes::Multi, false, "multi-naive"), (Passes::Single, true, "single")]
            {
                let mut sc = base.clone();
                sc.skip = skip;
                sc.passes = passes;
                sc.compaction = Some(compaction);
                // The first frame builds (or reuses) the skip structure; its time is reported apart.
                let first = b.render_with(&sc, Readback::CountersOnly).expect("frame");
                let config = format!("{}/{tag}", skip.name());
                let mut row = Row {
                    volume: name,
                    config: config.clone(),
                    gpu_ms: Vec::new(),
                    samples: first.counters.samples,
                    build_ms: first.skip_build_ms,
                };
                g.bench_function(&config, |it| {
                    it.iter_custom(|n| {
                        let mut total = Duration::ZERO;
                        for _ in 0..n {
                            let f = b.render_with(&sc, Readback::CountersOnly).unwrap();
                            let ms = f.gpu_time_ms.expect("the adapter has no timestamp queries");
                            row.gpu_ms.push(ms);
                            total += Duration::from_secs_f64(ms * 1e-3);
                        }
                        total
                    })
                });
                rows.push(row);
            }
        }
        g.finish();
    }
    println!("\nsummary on {adapter}");
    println!("| volume | config | median GPU ms | p90 GPU ms | samples | structure build ms |");
    println!("|---|---|---:|---:|---:|---:|");
    for r in &mut rows {
        r.gpu_ms.sort_by(|a, b| a.total_cmp(b));
        let q = |p: f64| r.gpu_ms.get(((r.gpu_ms.len() as f64 - 1.0) * p).round() as usize).copied().unwrap_or(f64::NAN);
        let build = r.build_ms.map(|t| format!("{t:.0}")).unwrap_or_else(|| "cached".into());
        println!("| {} | {} | {:.3} | {:.3} | {} | {} |", r.volume, r.config, q(0.5), q(0.9), r.samples, build);
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
