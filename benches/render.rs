//! Criterion benchmark of the wgpu compute ray caster: the engine volume at 1024x1024, step
//! 0.5, composite, reporting GPU time (timestamp queries) next to wall time per frame.
//!
//! Data: `$VOLCAST_DATA/volumes` or `../shared/data/volumes`. Missing data fails under `CI`
//! and skips with a message otherwise. Run: `cargo bench --bench render`.

mod common;

use criterion::{criterion_group, criterion_main, Criterion};
use std::time::Duration;
use volcast::backend::wgpu::{Readback, WgpuBackend};
use volcast::camera::{Camera, Projection};
use volcast::transfer::TransferFunction;
use volcast::Scene;

/// The benchmark scene (also used by docs/BENCHMARKS.md): engine, 1024^2, step 0.5, a TF
/// with transparent air, translucent block and opaque-ish dense metal.
pub fn engine_scene(dir: &std::path::Path) -> Scene {
    let vol = volcast::volume::nrrd::load(&dir.join("engine_256x256x128_uint8.nhdr")).expect("engine volume");
    let mut sc = Scene::new(vol);
    sc.transfer = TransferFunction::new(vec![
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [0.3, 0.0, 0.0, 0.0, 0.0],
        [0.4, 0.8, 0.5, 0.3, 0.05],
        [0.7, 1.0, 1.0, 1.0, 0.5],
        [1.0, 1.0, 1.0, 1.0, 0.8],
    ])
    .unwrap();
    sc.camera = Camera {
        eye: glam::DVec3::new(1.1, 0.8, 1.3),
        target: glam::DVec3::ZERO,
        up: glam::DVec3::Z,
        projection: Projection::Perspective { fov_deg: 40.0 },
    };
    // Under `cargo test` (no `--bench`) criterion runs each benchmark once: a small smoke frame.
    let smoke = !std::env::args().any(|a| a == "--bench");
    sc.width = if smoke { 64 } else { 1024 };
    sc.height = sc.width;
    sc.step = 0.5;
    sc
}

fn bench(c: &mut Criterion) {
    let Some(dir) = common::volumes_dir("engine_256x256x128_uint8.nhdr") else { return };
    let mut b = WgpuBackend::new().expect("wgpu adapter");
    eprintln!("adapter: {}", volcast::Backend::device_name(&b));
    let base = engine_scene(&dir);
    let mut g = c.benchmark_group("engine_1024_step0.5_composite");
    g.sample_size(20).measurement_time(Duration::from_secs(8)).warm_up_time(Duration::from_secs(2));
    for filter in [volcast::scene::Filter::Hardware, volcast::scene::Filter::Exact] {
        let mut sc = base.clone();
        sc.filter = filter;
        b.render_with(&sc, Readback::CountersOnly).unwrap();
        let label = format!("{filter:?}").to_lowercase();
        g.bench_function(format!("{label}/wall"), |it| it.iter(|| b.render_with(&sc, Readback::CountersOnly).unwrap()));
        g.bench_function(format!("{label}/gpu"), |it| {
            it.iter_custom(|n| {
                let mut total = Duration::ZERO;
                for _ in 0..n {
                    let f = b.render_with(&sc, Readback::CountersOnly).unwrap();
                    let ms = f.gpu_time_ms.expect("the adapter has no timestamp queries");
                    total += Duration::from_secs_f64(ms * 1e-3);
                }
                total
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
