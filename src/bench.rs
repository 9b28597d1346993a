//! Frame timing shared by `volcast compare` and `volcast bench`: the VTK GPU ray-cast benchmark's
//! camera path, warm-up, per-frame GPU time (timestamp queries) and wall time, and percentiles.
//!
//! Timing is never asserted in tests: numbers come from these loops on a real GPU and are
//! recorded in docs/BENCHMARKS.md.

use crate::backend::wgpu::{Readback, WgpuBackend};
use crate::backend::Frame;
use crate::camera::Camera;
use crate::error::Result;
use crate::scene::Scene;
use crate::transfer::TransferFunction;

/// Which wgpu pipeline renders: the compute ray caster or the raster (fragment) one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, strum::IntoStaticStr)]
#[strum(serialize_all = "kebab-case")]
#[serde(rename_all = "lowercase")]
pub enum Path {
    Compute,
    Fragment,
}

impl Path {
    pub fn name(self) -> &'static str {
        self.into()
    }
}

/// Renders one frame on `path` of `b`.
pub fn render(b: &mut WgpuBackend, path: Path, scene: &Scene, readback: Readback) -> Result<Frame> {
    match path {
        Path::Compute => b.render_with(scene, readback),
        Path::Fragment => b.render_fragment(scene, readback),
    }
}

/// The VTK benchmark's camera path: each frame turns the camera 1 degree in azimuth and 1 in
/// elevation about the focal point, then re-orthogonalises the view-up vector (as VTK's
/// `OrthogonalizeViewUp` does), so the path never reaches the degenerate view along `up`.
pub fn protocol_cameras(start: &Camera, frames: usize) -> Vec<Camera> {
    let mut cams = Vec::with_capacity(frames);
    let mut c = *start;
    for _ in 0..frames {
        cams.push(c);
        let next = c.orbit(1.0, 1.0);
        let basis = Camera { up: c.up, ..next }.basis();
        c = Camera { up: basis.u, ..next };
    }
    cams
}

/// Per-frame times of a run.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Timing {
    /// GPU time per frame from timestamp queries (empty when the adapter has none).
    pub gpu_ms: Vec<f64>,
    /// Host wall time per frame, submit to results read back (includes skip-structure
    /// rebuilds, which nn-view needs on every new view).
    pub wall_ms: Vec<f64>,
    /// Samples taken per frame.
    pub samples: Vec<u64>,
    /// Skip-structure build time of frames that rebuilt one.
    pub build_ms: Vec<f64>,
}

impl Timing {
    pub fn gpu_median(&self) -> Option<f64> {
        percentile(&self.gpu_ms, 50.0)
    }
    pub fn gpu_p90(&self) -> Option<f64> {
        percentile(&self.gpu_ms, 90.0)
    }
    pub fn wall_median(&self) -> Option<f64> {
        percentile(&self.wall_ms, 50.0)
    }
    pub fn wall_p90(&self) -> Option<f64> {
        percentile(&self.wall_ms, 90.0)
    }
    pub fn mean_samples(&self) -> f64 {
        self.samples.iter().sum::<u64>() as f64 / self.samples.len().max(1) as f64
    }
}

pub use crate::summary::percentile;

/// The shortest warm-up, seconds, whatever `warmup` says (unless it is 0): long enough for the
/// GPU's clock to rise again after host work (docs/BENCHMARKS.md section 9).
pub const MIN_WARMUP_S: f64 = 0.3;

/// The warm-up before the first timed frame of a run, seconds: after seconds of host work
/// (loading, skip builds, CPU references) the GPU's clock has to rise from its idle state.
pub const FIRST_WARMUP_S: f64 = 1.0;

/// Renders `scene` on `path` for `seconds`, untimed.
pub fn warm_up(b: &mut WgpuBackend, path: Path, scene: &Scene, seconds: f64) -> Result<()> {
    warm_up_with(&mut |s, r| render(b, path, s, r), scene, seconds)
}

/// `warm_up` through any renderer (`volcast study` times OpenCL too).
pub fn warm_up_with(render: &mut dyn FnMut(&Scene, Readback) -> Result<Frame>, scene: &Scene, seconds: f64) -> Result<()> {
    let start = std::time::Instant::now();
    while start.elapsed().as_secs_f64() < seconds {
        render(scene, Readback::CountersOnly)?;
    }
    Ok(())
}

/// `--tf-sweep`'s transfer functions, one per frame: `tf` with every control point strictly
/// inside (0, 1) moved by `0.03 sin(2 pi i / 24)` in s (a user dragging the opacity ramp back
/// and forth, by up to about 120 table entries), so every frame's TF differs from the last and
/// every skip structure keyed on it is rebuilt. A shift that would reorder points keeps `tf`.
pub fn tf_sweep(tf: &TransferFunction, frames: usize) -> Vec<TransferFunction> {
    (0..frames)
        .map(|i| {
            let d = 0.03 * (2.0 * std::f64::consts::PI * i as f64 / 24.0).sin();
            let pts: Vec<[f64; 5]> = tf
                .points()
                .iter()
                .map(|p| if p[0] > 0.0 && p[0] < 1.0 { [(p[0] + d).clamp(1e-6, 1.0 - 1e-6), p[1], p[2], p[3], p[4]] } else { *p })
                .collect();
            TransferFunction::new(pts).and_then(|t| t.with_table_size(tf.table_size())).unwrap_or_else(|_| tf.clone())
        })
        .collect()
}

/// Renders `warmup` frames (for at least MIN_WARMUP_S), then one frame per camera of `cameras` (the scene's own camera
/// when empty, `frames` times), reading back counters only; returns the last frame and the
/// times. `on_frame` is called after each timed frame (progress bars).
pub fn time_frames(
    b: &mut WgpuBackend,
    path: Path,
    scene: &Scene,
    warmup: usize,
    cameras: &[Camera],
    frames: usize,
    on_frame: impl FnMut(),
) -> Result<(Frame, Timing)> {
    time_frames_with(&mut |s, r| render(b, path, s, r), scene, warmup, cameras, &[], frames, on_frame)
}

/// `time_frames` through any renderer (`render(scene, readback)` renders one frame: `volcast
/// study` times OpenCL as well as the two wgpu pipelines), with a transfer function per frame
/// (`tfs`, cycled; empty: the scene's), as `--tf-sweep` times it: each frame's wall time then
/// includes the rebuild of its structures.
pub fn time_frames_with(
    render: &mut dyn FnMut(&Scene, Readback) -> Result<Frame>,
    scene: &Scene,
    warmup: usize,
    cameras: &[Camera],
    tfs: &[TransferFunction],
    frames: usize,
    mut on_frame: impl FnMut(),
) -> Result<(Frame, Timing)> {
    let mut sc = scene.clone();
    let n = if cameras.is_empty() { frames.max(1) } else { cameras.len() };
    // At least `warmup` frames and MIN_WARMUP_S of them: after a second of host work the GPU's
    // clock has dropped (an H100 went from 1980 to 345 MHz while a CPU reference ran), and a
    // few light frames do not bring it back.
    let start = std::time::Instant::now();
    let mut i = 0;
    while i < warmup || (warmup > 0 && start.elapsed().as_secs_f64() < MIN_WARMUP_S) {
        if let Some(c) = cameras.get(i % cameras.len().max(1)) {
            sc.camera = *c;
        }
        if let Some(t) = tfs.get(i % tfs.len().max(1)) {
            sc.transfer = t.clone();
        }
        render(&sc, Readback::CountersOnly)?;
        i += 1;
    }
    // The TF cycle runs on from the warm-up's, so the first timed frame changes the TF too.
    let warmed = i;
    let mut t = Timing::default();
    let mut last = None;
    for i in 0..n {
        if let Some(c) = cameras.get(i) {
            sc.camera = *c;
        }
        if let Some(t) = tfs.get((warmed + i) % tfs.len().max(1)) {
            sc.transfer = t.clone();
        }
        let f = render(&sc, Readback::CountersOnly)?;
        if let Some(g) = f.gpu_time_ms {
            t.gpu_ms.push(g);
        }
        t.wall_ms.push(f.wall_time_ms);
        t.samples.push(f.counters.samples);
        if let Some(ms) = f.skip_build_ms {
            t.build_ms.push(ms);
        }
        last = Some(f);
        on_frame();
    }
    Ok((last.expect("at least one frame"), t))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentile_interpolates_between_ranks() {
        let v = [4.0, 1.0, 3.0, 2.0];
        assert_eq!(percentile(&v, 0.0), Some(1.0));
        assert_eq!(percentile(&v, 100.0), Some(4.0));
        assert_eq!(percentile(&v, 50.0), Some(2.5));
        assert!((percentile(&v, 90.0).unwrap() - 3.7).abs() < 1e-12);
        assert_eq!(percentile(&[], 50.0), None);
    }

    #[test]
    fn protocol_path_turns_one_degree_per_frame_and_stays_valid() {
        let start = Camera {
            eye: glam::DVec3::new(0.0, -2.0, 0.0),
            target: glam::DVec3::ZERO,
            up: glam::DVec3::Z,
            projection: crate::camera::Projection::Perspective { fov_deg: 30.0 },
        };
        let cams = protocol_cameras(&start, 400);
        for w in cams.windows(2) {
            let (a, b) = ((w[0].eye - w[0].target).normalize(), (w[1].eye - w[1].target).normalize());
            let angle = a.dot(b).clamp(-1.0, 1.0).acos().to_degrees();
            // 1 degree about each of two orthogonal axes: sqrt(2) degrees of arc, to first order.
            assert!((angle - 2f64.sqrt()).abs() < 1e-3, "step of {angle} degrees");
            assert!((w[1].eye.length() - 2.0).abs() < 1e-9, "distance to the target drifts");
            assert!(w[1].validate().is_ok(), "degenerate camera on the path");
            assert!(w[1].up.dot(b).abs() < 1e-9, "up not orthogonal to the view");
        }
    }
}
