//! Criterion benchmark of the single-pass compute ray caster's tile dispatch: every workgroup
//! shape (8x8 16x8 16x16 32x4 32x8 64x1 256x1) and pixel order (linear, tile, morton), per skip
//! mode (ert, nn-octant), on engine and vispy_mri_head at 1024x1024. GPU time per frame from
//! timestamp queries; prints a summary table (median / p90 GPU ms) for docs/BENCHMARKS.md.
//!
//! Data: `$VOLCAST_DATA/volumes` or `../shared/data/volumes` (missing: fails under `CI`, skips
//! otherwise). Under `cargo test` it is a smoke run: neghip at 48x48, one frame per tile.

mod common;

use criterion::{criterion_group, criterion_main, Criterion};
use std::time::Duration;
use volcast::backend::wgpu::{Readback, WgpuBackend};
use volcast::camera::{Camera, Projection};
use volcast::scene::{PixelOrder, SkipMode, Tile};
use volcast::transfer::TransferFunction;
use volcast::Scene;

fn smoke() -> bool {
    !std::env::args().any(|a| a == "--bench")
}

fn bench(c: &mut Criterion) {
    let files: &[&str] =
        if smoke() { &["neghip_66x66x66_uint8"] } else { &["engine_256x256x128_uint8", "vispy_mri_head_256x256x256_uint8"] };
    let Some(dir) = common::volumes_dir(&format!("{}.nhdr", files[files.len() - 1])) else { return };
    let size = if smoke() { 48 } else { 1024 };
    let mut b = WgpuBackend::new().expect("wgpu adapter");
    let adapter = volcast::Backend::device_name(&b);
    let mut rows: Vec<(String, String, Vec<f64>)> = Vec::new();
    for f in files {
        let vol = volcast::volume::nrrd::load(&dir.join(format!("{f}.nhdr"))).expect("volume");
        let mut sc = Scene::new(vol);
        sc.transfer =
            TransferFunction::new(vec![[0.0, 0.0, 0.0, 0.0, 0.0], [0.1, 0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0, 1.0]]).unwrap();
        sc.camera = Camera {
            eye: glam::DVec3::new(1.2, 0.9, 1.4),
            target: glam::DVec3::ZERO,
            up: glam::DVec3::Z,
            projection: Projection::Perspective { fov_deg: 40.0 },
        };
        (sc.width, sc.height) = (size, size);
        let name = f.split('_').next().unwrap_or("volume");
        let mut g = c.benchmark_group(format!("tiles_{name}_{size}x{size}"));
        g.sample_size(10).measurement_time(Duration::from_secs(1)).warm_up_time(Duration::from_millis(200));
        for skip in [SkipMode::Ert, SkipMode::NnOctant] {
            sc.skip = skip;
            for shape in Tile::SHAPES {
                for order in PixelOrder::ALL {
                    sc.tile = Tile { size: shape, order };
                    let config = format!("{}/{}", skip.name(), sc.tile.label());
                    b.render_with(&sc, Readback::CountersOnly).expect("frame");
                    let mut times = Vec::new();
                    g.bench_function(&config, |it| {
                        it.iter_custom(|n| {
                            let mut total = Duration::ZERO;
                            for _ in 0..n {
                                let f = b.render_with(&sc, Readback::CountersOnly).unwrap();
                                let ms = f.gpu_time_ms.expect("the adapter has no timestamp queries");
                                times.push(ms);
                                total += Duration::from_secs_f64(ms * 1e-3);
                            }
                            total
                        })
                    });
                    rows.push((name.to_string(), config, times));
                }
            }
        }
        g.finish();
    }
    println!("\nsummary on {adapter}");
    println!("| volume | skip/tile | median GPU ms | p90 GPU ms |");
    println!("|---|---|---:|---:|");
    for (v, config, t) in &rows {
        let q = |p| volcast::bench::percentile(t, p).unwrap_or(f64::NAN);
        println!("| {v} | {config} | {:.3} | {:.3} |", q(50.0), q(90.0));
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
