//! Kernel time of OpenCL's two filter paths (the exact filter's f32 buffer, the hardware
//! filter's image3d_t) on the shepp-logan phantom, for the note at the top of
//! opencl/raycast.cl; rounds alternate the filters so that load from other processes hits both.
//! A measurement, not a check (it was an ignored test of tests/opencl_backend.rs).
//!
//! `cargo bench --bench filter_paths`: 256x256 of 128^3; `VOLCAST_TIMING=<pixels>,<voxels>`
//! changes the sizes (e.g. `1024,256` for a GPU). Under `cargo test` it is a smoke run: 32x32
//! of 16^3, one round.

use volcast::backend::opencl::OpenClBackend;
use volcast::backend::Backend;
use volcast::scene::Filter;
use volcast::transfer::TransferFunction;
use volcast::volume::procedural;
use volcast::Scene;

fn smoke() -> bool {
    !std::env::args().any(|a| a == "--bench")
}

/// (pixels, voxels) a side, from `VOLCAST_TIMING` or the defaults; a malformed value is said and
/// the defaults are used.
fn sizes() -> (u32, u32) {
    let default = if smoke() { (32, 16) } else { (256, 128) };
    let Ok(v) = std::env::var("VOLCAST_TIMING") else { return default };
    let parsed = v.split_once(',').and_then(|(p, x)| Some((p.trim().parse().ok()?, x.trim().parse().ok()?)));
    parsed.unwrap_or_else(|| {
        eprintln!("VOLCAST_TIMING={v} is not <pixels>,<voxels>: using {},{}", default.0, default.1);
        default
    })
}

fn main() {
    let rounds = if smoke() { 1 } else { 4 };
    const FRAMES: usize = 3;
    let (px, vx) = sizes();
    let mut cl = match OpenClBackend::new(None) {
        Ok(cl) => cl,
        Err(e) if std::env::var_os("CI").is_none() => {
            eprintln!("skipping benchmark: no OpenCL device: {e}");
            return;
        }
        Err(e) => panic!("CI is set but there is no OpenCL device: {e}"),
    };
    let mut sc = Scene::new(procedural::phantom("shepp-logan", [vx; 3]).expect("phantom"));
    sc.width = px;
    sc.height = px;
    sc.transfer = TransferFunction::new(vec![
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [0.3, 0.9, 0.4, 0.1, 0.02],
        [0.7, 0.2, 0.8, 0.3, 0.2],
        [1.0, 1.0, 1.0, 1.0, 0.6],
    ])
    .expect("transfer function");
    let mut render = |sc: &Scene| cl.render(sc).unwrap_or_else(|e| panic!("opencl render: {e}"));
    let mut times: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    for round in 0..rounds {
        for (i, filter) in [Filter::Exact, Filter::Hardware].into_iter().enumerate() {
            sc.filter = filter;
            if round == 0 {
                render(&sc); // program build and upload
            }
            for _ in 0..FRAMES {
                let f = render(&sc);
                times[i].push(f.gpu_time_ms.unwrap_or(f64::NAN));
            }
        }
    }
    for (i, name) in ["exact (buffer)", "hardware (image)"].into_iter().enumerate() {
        let t = &mut times[i];
        t.sort_by(f64::total_cmp);
        eprintln!(
            "{name}, {px}x{px} of {vx}^3 on {}: kernel ms median {:.3} (min {:.3}, max {:.3}, {} frames)",
            cl.device_name(),
            t[t.len() / 2],
            t[0],
            t[t.len() - 1],
            t.len()
        );
    }
}
