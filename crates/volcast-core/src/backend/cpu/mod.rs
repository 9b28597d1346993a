//! The float64 CPU reference renderer: the ground truth that tests compare every GPU image to.
//!
//! Written from `../shared/design/rendering-model.md`, not from the shaders: exact TF (no
//! table), trilinear reconstruction of the stored values in f64, rays from the eye. The phases
//! carry the shaders' names (`setup_span`, `march_sample`, `composite`, `finish`, and the march
//! of `march.rs`) so they read side by side. Multi-threaded over rows with rayon; a progress
//! bar shows on a terminal for large images. With meshes or clips, rays composite through the
//! exact layers of `geometry` (the rules of docs/GEOMETRY.md); without, the same march runs
//! over no layers.

mod march;
mod shade;

pub use march::{first_at_or_after, segment_of};
pub use shade::{blinn_phong, shade_normal};

use super::{Backend, Counters, Frame, IsoCounts, LayerCounts, PassCounts};
use crate::error::Result;
use crate::geometry::{Geometry, LayerImage, PixelLayers};
use crate::scene::{Mode, Passes, Scene, SkipMode};
use crate::skip::SkipData;
use glam::DVec3;
use march::GeoRay;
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
        let mut ctx = Context::new(scene);
        if scene.has_geometry() {
            ctx.layers = Some(Geometry::from_scene(scene).layer_image(&scene.camera, w, h, scene.layers));
        }
        // A bar only where a render is slow enough to want one; samples grow as 1 / step (a
        // fine `volcast study` reference at step 0.05 takes 10x those of the default).
        let longest = scene.volume.dims.iter().map(|&d| d as f64).fold(1.0, f64::max);
        let work = w as f64 * h as f64 * longest * (crate::scene::DEFAULT_STEP / scene.step);
        let bar = if work > 5e7 {
            indicatif::ProgressBar::new(h as u64).with_message("cpu reference")
        } else {
            indicatif::ProgressBar::hidden()
        };
        let multi = scene.passes == Passes::Multi;
        let npasses = if multi { scene.pass_count() as usize } else { 0 };
        let nsections = if multi && scene.has_geometry() { scene.layers as usize + 1 } else { 0 };
        type Row = (Vec<([f32; 3], f32)>, Counters, Vec<PassCounts>, Vec<LayerCounts>, IsoCounts);
        let rows: Vec<Row> = (0..h)
            .into_par_iter()
            .map(|py| {
                let mut c = Counters::default();
                let mut pc = vec![PassCounts::default(); npasses];
                let mut lc = vec![LayerCounts::default(); nsections];
                let mut ic = IsoCounts::default();
                let row = (0..w)
                    .map(|px| {
                        let (rgb, t) = ctx.trace(px, py, &mut c, &mut pc, &mut lc, &mut ic);
                        ([rgb.x as f32, rgb.y as f32, rgb.z as f32], t as f32)
                    })
                    .collect();
                bar.inc(1);
                (row, c, pc, lc, ic)
            })
            .collect();
        bar.finish_and_clear();
        let mut counters = Counters::default();
        let mut passes = vec![PassCounts::default(); npasses];
        let mut layers = vec![LayerCounts::default(); nsections];
        let mut rgb = Vec::with_capacity((w * h) as usize);
        let mut iso = IsoCounts::default();
        let mut depth = Vec::new();
        for (row, c, pc, lc, ic) in rows {
            rgb.extend(row.iter().map(|p| p.0));
            depth.extend(row.iter().map(|p| p.1));
            counters += c;
            iso += ic;
            for (a, b) in passes.iter_mut().zip(&pc) {
                *a += b;
            }
            for (a, b) in layers.iter_mut().zip(&lc) {
                *a += b;
            }
        }
        while passes.last().is_some_and(|p| *p == PassCounts::default()) {
            passes.pop();
        }
        Ok(Frame {
            width: w,
            height: h,
            rgb,
            counters,
            passes,
            layers,
            skip_build_ms: ctx.skip.as_ref().and_then(|s| s.structure_build_ms()),
            fragment: None,
            iso: (scene.mode == Mode::Iso).then_some(iso),
            depth: (scene.mode == Mode::Iso).then_some(depth),
            gpu_time_ms: None,
            wall_time_ms: start.elapsed().as_secs_f64() * 1e3,
            // Host memory only: no device resources.
            resources_created: Some(0),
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
    skip: Option<SkipData>,
    /// The scene's geometry layers, when it has meshes or clips.
    layers: Option<LayerImage>,
    /// Lit frames (composite with `[shading]`, iso).
    lit: Option<shade::Lighting>,
}

impl<'a> Context<'a> {
    fn new(scene: &'a Scene) -> Self {
        let (lo, hi) = scene.volume.world_box();
        let needs_skip = !matches!(scene.skip, SkipMode::None | SkipMode::Ert);
        Context {
            scene,
            bmin: DVec3::from_array(lo),
            bmax: DVec3::from_array(hi),
            dt: scene.world_step(),
            dref: scene.volume.reference_length(),
            skip: needs_skip.then(|| SkipData::build(scene)),
            layers: None,
            lit: shade::Lighting::of(scene),
        }
    }

    /// The first sample index >= i that may be visible (i itself without a skip structure);
    /// `u` is the ray's jitter offset (`jitter_of`), `max_s` MIP's running maximum.
    #[allow(clippy::too_many_arguments)]
    fn skip_to(&self, o: DVec3, d: DVec3, t0: f64, t1: f64, i: u64, n: u64, u: f64, max_s: Option<f64>) -> u64 {
        match &self.skip {
            Some(sk) => {
                sk.skip_to(self.scene, self.bmin, self.bmax, d, o + d * self.sample_t(t0, t1, i, u), i, n, self.dt, max_s)
            }
            None => i,
        }
    }

    /// Pre-integration: the first segment >= i that may be visible, asked at segment i's front
    /// boundary (SkipData::skip_to).
    fn skip_to_boundary(&self, o: DVec3, d: DVec3, t0: f64, i: u64, n: u64) -> u64 {
        match &self.skip {
            Some(sk) => {
                sk.skip_to(self.scene, self.bmin, self.bmax, d, o + d * march::seg_boundary(t0, self.dt, i), i, n, self.dt, None)
            }
            None => i,
        }
    }

    /// Sample i of [t0, t1]: where the skip structure is asked, and a plain ray's sample i:
    /// `point_in` segment i.
    fn sample_t(&self, t0: f64, t1: f64, i: u64, u: f64) -> f64 {
        let ta = march::seg_boundary(t0, self.dt, i);
        self.point_in(ta, (ta + self.dt).min(t1), u)
    }

    /// Where the sample of a segment (or geometry piece) [ta, tb] sits: its midpoint, or
    /// `ta + u (tb - ta)` under jitter (docs/ACCURACY.md 3).
    fn point_in(&self, ta: f64, tb: f64, u: f64) -> f64 {
        if self.scene.jitter.on {
            ta + u * (tb - ta)
        } else {
            0.5 * (ta + tb)
        }
    }

    /// Pixel (px, py)'s jitter offset u in [0, 1) (0.5, unused, without jitter).
    fn jitter_of(&self, px: u32, py: u32) -> f64 {
        if self.scene.jitter.on {
            crate::scene::accuracy::jitter_u(px, py, self.scene.jitter.seed)
        } else {
            0.5
        }
    }

    /// One pixel: setup, the march (one `march_window` in a single pass, the pass schedule in
    /// a multi-pass frame), then `finish_layers`. Through geometry (docs/GEOMETRY.md sections 5
    /// and 7) the segments of dt are cut at every layer and clip flip inside them, each piece
    /// sampled at its midpoint over its own length; layers composite between the pieces, pieces
    /// outside the kept clip set are left out, the opaque surface ends the ray. Skips never
    /// cross a layer (the skip counter restarts there, thesis 6.2.3), so every skip mode gives
    /// `none`'s image. A plain ray is a ray with no layers, marched by the same code.
    fn trace(
        &self,
        px: u32,
        py: u32,
        c: &mut Counters,
        passes: &mut [PassCounts],
        sections: &mut [LayerCounts],
        iso: &mut IsoCounts,
    ) -> (DVec3, f64) {
        let s = self.scene;
        c.rays += 1;
        // setup
        let (o, d) = s.camera.ray(px, py, s.width, s.height);
        let pl = self.layers.as_ref().map_or_else(PixelLayers::default, |li| li.pixel(px, py));
        let span = setup_span(o, d, self.bmin, self.bmax);
        let mut ray = GeoRay::new(self, &pl, o, d, span, self.jitter_of(px, py));
        if span.is_some() {
            c.hits += 1;
            // Iso: the sample at t0 that opens the first bracket (model section 9).
            ray.iso_begin(c);
            if s.passes == Passes::Single {
                ray.march_window(0, ray.n, true, c, |_| {});
            } else {
                ray.march_passes(c, passes, sections);
            }
        }
        // A ray that misses the box is finished by setup: its layers and surface, no pass.
        *iso += &ray.iso;
        let t = ray.hit_t;
        (ray.finish_layers(c), t)
    }

    /// s at world point p: trilinear between voxel centres, clamped to the outermost centres,
    /// then the window.
    fn march_sample(&self, p: DVec3) -> f64 {
        let vol = &self.scene.volume;
        let (i0, i1, f) = self.cell_of(p);
        let v = |x: u32, y: u32, z: u32| vol.at(x, y, z);
        // `b - a` overflows only for values spanning more than f64's range (+-1e308 data); then
        // the two-product form, which cannot, is used (the usual form everywhere else, so
        // every other image is unchanged bit for bit).
        let lerp = |a: f64, b: f64, t: f64| {
            let d = b - a;
            if d.is_finite() {
                a + d * t
            } else {
                a * (1.0 - t) + b * t
            }
        };
        let x00 = lerp(v(i0[0], i0[1], i0[2]), v(i1[0], i0[1], i0[2]), f[0]);
        let x10 = lerp(v(i0[0], i1[1], i0[2]), v(i1[0], i1[1], i0[2]), f[0]);
        let x01 = lerp(v(i0[0], i0[1], i1[2]), v(i1[0], i0[1], i1[2]), f[0]);
        let x11 = lerp(v(i0[0], i1[1], i1[2]), v(i1[0], i1[1], i1[2]), f[0]);
        let raw = lerp(lerp(x00, x10, f[1]), lerp(x01, x11, f[1]), f[2]);
        self.scene.window.normalize(raw)
    }

    /// The trilinear cell of world point p: the lower and upper voxel of each axis and the
    /// weights, with coordinates clamped to the outermost centres (clamp to edge).
    fn cell_of(&self, p: DVec3) -> ([u32; 3], [u32; 3], [f64; 3]) {
        let n = self.scene.volume.dims;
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
        (i0, i1, f)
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

    /// composite: folds sample `s` over a segment `rel_len` reference lengths long; returns
    /// (the ray reached the termination threshold, the sample was invisible: the skip
    /// structure is worth a probe). MIP: the sample did not raise the maximum (inside a block
    /// that does, the next sample likely does too).
    fn composite(&mut self, ctx: &Context, s: f64, rel_len: f64, x: DVec3, d: DVec3) -> (bool, bool) {
        let scene = ctx.scene;
        match scene.mode {
            Mode::Mip => {
                let raised = self.max_s.is_none_or(|m| s > m);
                self.max_s = Some(self.max_s.map_or(s, |m| m.max(s)));
                (false, !raised)
            }
            Mode::Xray => {
                let c = scene.transfer.eval(s);
                let tau = -(1.0 - c[3].min(XRAY_ALPHA_MAX)).ln() * rel_len;
                self.trans += tau;
                self.rgb += tau * DVec3::new(c[0], c[1], c[2]);
                (false, c[3] == 0.0)
            }
            Mode::Composite => {
                let c = scene.transfer.eval(s);
                let alpha = if c[3] >= 1.0 { 1.0 } else { 1.0 - (1.0 - c[3]).powf(rel_len) };
                let mut rgb = DVec3::new(c[0], c[1], c[2]);
                // Lit: rgb_i' at the sample's own position (model section 8). A sample of zero
                // opacity adds nothing, lit or not, so it is not lit.
                if let (Some(lit), true) = (&ctx.lit, alpha > 0.0) {
                    rgb = ctx.shade(lit, rgb, x, d);
                }
                self.rgb += self.trans * alpha * rgb;
                self.trans *= 1.0 - alpha;
                (1.0 - self.trans >= scene.termination, c[3] == 0.0)
            }
            // Iso samples are not composited: GeoRay::iso_bracket tests them.
            Mode::Iso => (false, false),
        }
    }

    /// Pre-integrated composite (docs/ACCURACY.md 2): the segment from `s_f` to `s_b` over
    /// `rel_len` reference lengths, integrated in f64; returns (the ray reached the
    /// termination threshold, the segment was invisible).
    fn composite_segment(&mut self, scene: &Scene, s_f: f64, s_b: f64, rel_len: f64) -> (bool, bool) {
        let seg = crate::transfer::preint::segment(&scene.transfer, s_f, s_b, rel_len);
        self.rgb += self.trans * DVec3::from_array(seg.rgb);
        self.trans *= 1.0 - seg.alpha;
        (1.0 - self.trans >= scene.termination, seg.alpha == 0.0)
    }

    /// An iso-surface of colour `rgb` (already lit) and opacity `a` (model section 9):
    /// `C += T a rgb`, `T *= 1 - a`; returns whether it ends the ray (opaque, or the
    /// termination threshold reached).
    fn surface(&mut self, scene: &Scene, rgb: DVec3, a: f64) -> bool {
        self.rgb += self.trans * a * rgb;
        self.trans *= 1.0 - a;
        a >= 1.0 || 1.0 - self.trans >= scene.termination
    }

    /// A geometry layer (composite mode only): `C += T a rgb`, `T *= 1 - a`; returns whether
    /// the ray reached the termination threshold.
    fn layer(&mut self, scene: &Scene, rgba: [f64; 4]) -> bool {
        let a = rgba[3];
        self.rgb += self.trans * a * DVec3::new(rgba[0], rgba[1], rgba[2]);
        self.trans *= 1.0 - a;
        1.0 - self.trans >= scene.termination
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
            Mode::Composite | Mode::Iso => self.rgb + self.trans * bg,
        }
    }
}

/// What `audit_skips` found: how many samples the skip structure let rays jump over, and how
/// many of those had a non-zero opacity (under the exact TF or the GPUs' baked table); in iso
/// mode, how many lay on another side of some iso value than the sample the skip was asked at
/// (so a skipped bracket would have held a sign change).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SkipAudit {
    pub skipped: u64,
    pub visible_skipped: u64,
}

impl SkipAudit {
    fn add(&mut self, o: &SkipAudit) {
        self.skipped += o.skipped;
        self.visible_skipped += o.visible_skipped;
    }
}

impl Context<'_> {
    /// Iso mode's audit of one ray: at every sample i, the skip asked there (as the march asks
    /// it: at the last sample taken) may jump over samples i + 1 .. j - 1; each must lie on
    /// sample i's side of every iso value, and so must the points halfway between consecutive
    /// skipped samples (a crossing and its return inside one skipped bracket).
    #[allow(clippy::too_many_arguments)]
    fn audit_iso_ray(&self, o: DVec3, d: DVec3, t0: f64, t1: f64, n: u64, u: f64) -> SkipAudit {
        let mut a = SkipAudit::default();
        let values: Vec<f64> = self.scene.iso.iter().map(|s| s.value).collect();
        let sides = |s: f64| values.iter().map(|&v| s >= v).collect::<Vec<_>>();
        for i in 0..n {
            let j = self.skip_to(o, d, t0, t1, i, n, u, None);
            if j <= i + 1 {
                continue;
            }
            let here = sides(self.march_sample(o + d * self.sample_t(t0, t1, i, u)));
            for k in i + 1..j {
                let tk = self.sample_t(t0, t1, k, u);
                let mid = 0.5 * (self.sample_t(t0, t1, k - 1, u) + tk);
                a.skipped += 1;
                if sides(self.march_sample(o + d * tk)) != here || sides(self.march_sample(o + d * mid)) != here {
                    a.visible_skipped += 1;
                }
            }
        }
        a
    }
}

impl Context<'_> {
    /// MIP's audit of one ray: at every sample i, with the maximum of samples 0..i as the
    /// march would hold it, the skip may jump over samples that cannot raise it: each must be
    /// at most that maximum.
    #[allow(clippy::too_many_arguments)]
    fn audit_mip_ray(&self, o: DVec3, d: DVec3, t0: f64, t1: f64, n: u64, u: f64) -> SkipAudit {
        let mut a = SkipAudit::default();
        let s = |k: u64| self.march_sample(o + d * self.sample_t(t0, t1, k, u));
        let mut max_s: Option<f64> = None;
        for i in 0..n {
            let j = self.skip_to(o, d, t0, t1, i, n, u, max_s);
            for k in i..j {
                a.skipped += 1;
                if max_s.is_none_or(|m| s(k) > m) {
                    a.visible_skipped += 1;
                }
            }
            let v = s(i);
            max_s = Some(max_s.map_or(v, |m| m.max(v)));
        }
        a
    }
}

impl Context<'_> {
    /// Pre-integration's audit of one ray: every segment a skip asked at a boundary jumps over
    /// must be invisible to the table's lookup, which reads the entries around its two ends
    /// (the rule `classify::VisibleRule::of` gives pre-integrated scenes) and to the exact rule.
    fn audit_preint_ray(
        &self,
        o: DVec3,
        d: DVec3,
        t0: f64,
        t1: f64,
        n: u64,
        rule: &crate::skip::classify::VisibleRule,
    ) -> SkipAudit {
        let mut a = SkipAudit::default();
        let at = |k: u64| self.march_sample(o + d * march::seg_boundary(t0, self.dt, k).min(t1));
        for i in 0..n {
            let j = self.skip_to_boundary(o, d, t0, i, n);
            for k in i..j {
                let (s_f, s_b) = (at(k), at(k + 1));
                let len = (march::seg_boundary(t0, self.dt, k + 1).min(t1) - march::seg_boundary(t0, self.dt, k)) / self.dref;
                a.skipped += 1;
                if rule.can_be_visible(s_f.min(s_b), s_f.max(s_b))
                    || crate::transfer::preint::segment(&self.scene.transfer, s_f, s_b, len).alpha > 0.0
                {
                    a.visible_skipped += 1;
                }
            }
        }
        a
    }
}

/// Brute-force safety check of a scene's skip structure: marches every pixel's ray, asks the
/// structure at *every* sample how far it may skip, and evaluates each sample it would jump
/// over. A correct structure gives `visible_skipped == 0`.
pub fn audit_skips(scene: &Scene) -> SkipAudit {
    audit_skips_with(scene, None)
}

/// `audit_skips` over structures built elsewhere (`skip`: e.g. a GPU build read back; None
/// builds the CPU's own).
pub fn audit_skips_with(scene: &Scene, skip: Option<SkipData>) -> SkipAudit {
    let mut ctx = Context::new(scene);
    if skip.is_some() {
        ctx.skip = skip;
    }
    let preint_rule = crate::skip::classify::VisibleRule::of(scene);
    let table = scene.transfer.bake();
    let baked_alpha = |s: f64| {
        let x = s * (table.len() - 1) as f64;
        let i0 = (x.floor() as usize).min(table.len() - 2);
        let f = x - i0 as f64;
        table[i0][3] as f64 * (1.0 - f) + table[i0 + 1][3] as f64 * f
    };
    (0..scene.height)
        .into_par_iter()
        .map(|py| {
            let mut a = SkipAudit::default();
            for px in 0..scene.width {
                let (o, d) = scene.camera.ray(px, py, scene.width, scene.height);
                let Some((t0, t1)) = setup_span(o, d, ctx.bmin, ctx.bmax) else { continue };
                let n = ((t1 - t0) / ctx.dt).ceil() as u64;
                let u = ctx.jitter_of(px, py);
                if scene.integration == crate::scene::Integration::Preintegrated {
                    a.add(&ctx.audit_preint_ray(o, d, t0, t1, n, &preint_rule));
                    continue;
                }
                if scene.mode == Mode::Iso {
                    a.add(&ctx.audit_iso_ray(o, d, t0, t1, n, u));
                    continue;
                }
                if scene.mode == Mode::Mip {
                    a.add(&ctx.audit_mip_ray(o, d, t0, t1, n, u));
                    continue;
                }
                for i in 0..n {
                    let j = ctx.skip_to(o, d, t0, t1, i, n, u, None);
                    for k in i..j {
                        let v = ctx.march_sample(o + d * ctx.sample_t(t0, t1, k, u));
                        a.skipped += 1;
                        if scene.transfer.eval(v)[3] > 0.0 || baked_alpha(v) > 0.0 {
                            a.visible_skipped += 1;
                        }
                    }
                }
            }
            a
        })
        .reduce(SkipAudit::default, |mut x, y| {
            x.add(&y);
            x
        })
}

/// The reference's gradient of normalised s at world point `x` (model section 8), by
/// `variant`, in world units: for tests and studies of gradient error.
pub fn gradient_at(scene: &Scene, x: DVec3, variant: crate::scene::Gradient) -> DVec3 {
    let mut s = scene.clone();
    s.skip = SkipMode::Ert;
    let ctx = Context::new(&s);
    let h = DVec3::from_array(s.volume.spacing) * s.volume.world_scale();
    match variant {
        crate::scene::Gradient::Central => ctx.gradient_central(h, x),
        crate::scene::Gradient::Precomputed => ctx.gradient_precomputed(h, x),
    }
}

/// The precomputed variant's per-voxel value at voxel `c`, in s per index step (what the GPUs
/// store in their gradient textures).
pub fn voxel_gradient(scene: &Scene, c: [u32; 3]) -> DVec3 {
    let mut s = scene.clone();
    s.skip = SkipMode::Ert;
    Context::new(&s).voxel_gradient_index(c)
}
