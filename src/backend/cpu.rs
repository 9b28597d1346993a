//! The float64 CPU reference renderer: the ground truth that tests compare every GPU image to.
//!
//! Written from `../shared/design/rendering-model.md`, not from the shaders: exact TF (no
//! table), trilinear reconstruction of the stored values in f64, rays from the eye. The phases
//! carry the shaders' names (setup, march, composite, finish) so the two read side by side.
//! Multi-threaded over rows with rayon; a progress bar shows on a terminal for large images.

use super::{Backend, Counters, Frame};
use crate::error::Result;
use crate::scene::{Mode, Scene};
use glam::DVec3;
use rayon::prelude::*;

/// Opacity cap for X-ray's optical depth (twin of XRAY_ALPHA_MAX in the shaders).
pub const XRAY_ALPHA_MAX: f64 = 0.999999;

#[derive(Default)]
pub struct CpuBackend;

impl CpuBackend {
    pub fn new() -> Self {
        CpuBackend
    }
}

impl Backend for CpuBackend {
    fn name(&self) -> &'static str {
        "cpu"
    }
    fn device_name(&self) -> String {
        format!("CPU float64 reference ({} threads)", rayon::current_num_threads())
    }
    fn render(&mut self, scene: &Scene) -> Result<Frame> {
        scene.validate()?;
        let start = std::time::Instant::now();
        let (w, h) = (scene.width, scene.height);
        let ctx = Context::new(scene);
        // A bar only where a render is slow enough to want one.
        let work = w as u64 * h as u64 * scene.volume.dims.iter().map(|&d| d as u64).max().unwrap_or(1);
        let bar = if work > 50_000_000 {
            indicatif::ProgressBar::new(h as u64).with_message("cpu reference")
        } else {
            indicatif::ProgressBar::hidden()
        };
        let rows: Vec<(Vec<[f32; 3]>, Counters)> = (0..h)
            .into_par_iter()
            .map(|py| {
                let mut c = Counters::default();
                let row = (0..w)
                    .map(|px| {
                        let rgb = ctx.trace(px, py, &mut c);
                        [rgb.x as f32, rgb.y as f32, rgb.z as f32]
                    })
                    .collect();
                bar.inc(1);
                (row, c)
            })
            .collect();
        bar.finish_and_clear();
        let mut counters = Counters::default();
        let mut rgb = Vec::with_capacity((w * h) as usize);
        for (row, c) in rows {
            rgb.extend(row);
            counters.add(&c);
        }
        Ok(Frame {
            width: w,
            height: h,
            rgb,
            counters,
            passes: Vec::new(),
            skip_build_ms: None,
            gpu_time_ms: None,
            wall_time_ms: start.elapsed().as_secs_f64() * 1e3,
        })
    }
}

/// Per-frame constants.
struct Context<'a> {
    scene: &'a Scene,
    bmin: DVec3,
    bmax: DVec3,
    dt: f64,
    dref: f64,
}

impl<'a> Context<'a> {
    fn new(scene: &'a Scene) -> Self {
        let (lo, hi) = scene.volume.world_box();
        Context {
            scene,
            bmin: DVec3::from_array(lo),
            bmax: DVec3::from_array(hi),
            dt: scene.world_step(),
            dref: scene.volume.reference_length(),
        }
    }

    fn trace(&self, px: u32, py: u32, c: &mut Counters) -> DVec3 {
        let s = self.scene;
        c.rays += 1;
        // setup
        let (o, d) = s.camera.ray(px, py, s.width, s.height);
        let mut acc = Accum::new(s.mode);
        if let Some((t0, t1)) = setup_span(o, d, self.bmin, self.bmax) {
            c.hits += 1;
            // march: n segments of dt, the last one cut at the exit; a sample at each midpoint.
            let n = ((t1 - t0) / self.dt).ceil() as u64;
            for i in 0..n {
                let ta = t0 + i as f64 * self.dt;
                let tb = (ta + self.dt).min(t1);
                let v = self.march_sample(o + d * (0.5 * (ta + tb)));
                c.samples += 1;
                if acc.composite(s, v, (tb - ta) / self.dref) {
                    c.terminated += 1;
                    break;
                }
            }
        }
        acc.finish(s)
    }

    /// s at world point p: trilinear between voxel centres, clamped to the outermost centres,
    /// then the window.
    fn march_sample(&self, p: DVec3) -> f64 {
        let vol = &self.scene.volume;
        let n = vol.dims;
        let rel = (p - self.bmin) / (self.bmax - self.bmin);
        let mut i0 = [0u32; 3];
        let mut i1 = [0u32; 3];
        let mut f = [0f64; 3];
        for a in 0..3 {
            let g = (rel[a] * n[a] as f64 - 0.5).clamp(0.0, (n[a] - 1) as f64);
            let lo = (g.floor() as u32).min(n[a].saturating_sub(2));
            i0[a] = lo;
            i1[a] = (lo + 1).min(n[a] - 1);
            f[a] = g - lo as f64;
        }
        let v = |x: u32, y: u32, z: u32| vol.at(x, y, z);
        let lerp = |a: f64, b: f64, t: f64| a + (b - a) * t;
        let x00 = lerp(v(i0[0], i0[1], i0[2]), v(i1[0], i0[1], i0[2]), f[0]);
        let x10 = lerp(v(i0[0], i1[1], i0[2]), v(i1[0], i1[1], i0[2]), f[0]);
        let x01 = lerp(v(i0[0], i0[1], i1[2]), v(i1[0], i0[1], i1[2]), f[0]);
        let x11 = lerp(v(i0[0], i1[1], i1[2]), v(i1[0], i1[1], i1[2]), f[0]);
        let raw = lerp(lerp(x00, x10, f[1]), lerp(x01, x11, f[1]), f[2]);
        self.scene.window.normalize(raw)
    }
}

/// The ray's segment in the closed box, clipped to t >= 0; None when it has no length.
pub fn setup_span(o: DVec3, d: DVec3, bmin: DVec3, bmax: DVec3) -> Option<(f64, f64)> {
    let mut t0 = 0.0f64;
    let mut t1 = f64::INFINITY;
    for a in 0..3 {
        if d[a] == 0.0 {
            if o[a] < bmin[a] || o[a] > bmax[a] {
                return None;
            }
        } else {
            let ta = (bmin[a] - o[a]) / d[a];
            let tb = (bmax[a] - o[a]) / d[a];
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
        }
    }
    (t1 > t0).then_some((t0, t1))
}

/// The running result of a ray, per mode.
struct Accum {
    rgb: DVec3,
    /// Composite: transparency T. X-ray: optical depth.
    trans: f64,
    max_s: Option<f64>,
}

impl Accum {
    fn new(mode: Mode) -> Self {
        Accum { rgb: DVec3::ZERO, trans: if mode == Mode::Xray { 0.0 } else { 1.0 }, max_s: None }
    }

    /// composite: folds sample `s` over a segment `rel_len` reference lengths long; true when
    /// the ray has reached the termination threshold.
    fn composite(&mut self, scene: &Scene, s: f64, rel_len: f64) -> bool {
        match scene.mode {
            Mode::Mip => {
                self.max_s = Some(self.max_s.map_or(s, |m| m.max(s)));
                false
            }
            Mode::Xray => {
                let c = scene.transfer.eval(s);
                let tau = -(1.0 - c[3].min(XRAY_ALPHA_MAX)).ln() * rel_len;
                self.trans += tau;
                self.rgb += tau * DVec3::new(c[0], c[1], c[2]);
                false
            }
            Mode::Composite => {
                let c = scene.transfer.eval(s);
                let alpha = if c[3] >= 1.0 { 1.0 } else { 1.0 - (1.0 - c[3]).powf(rel_len) };
                self.rgb += self.trans * alpha * DVec3::new(c[0], c[1], c[2]);
                self.trans *= 1.0 - alpha;
                1.0 - self.trans >= scene.termination
            }
        }
    }

    fn finish(&self, scene: &Scene) -> DVec3 {
        let bg = DVec3::from_array(scene.background);
        match scene.mode {
            Mode::Mip => match self.max_s {
                None => bg,
                Some(m) => {
                    let c = scene.transfer.eval(m);
                    c[3] * DVec3::new(c[0], c[1], c[2]) + (1.0 - c[3]) * bg
                }
            },
            Mode::Xray => {
                let tr = (-self.trans).exp();
                let mean = if self.trans > 0.0 { self.rgb / self.trans } else { DVec3::ZERO };
                tr * bg + (1.0 - tr) * mean
            }
            Mode::Composite => self.rgb + self.trans * bg,
        }
    }
}
