//! One pixel's ray march, plain or through geometry layers: one window of segments (`march_window`), run
//! by the single-pass trace and by each multi-pass main stage, and one multi-pass schedule.
//!
//! A plain ray is a `GeoRay` with no layers, no flips and no opaque surface: nothing to pass or cut at,
//! so its march is the plain loop's, sample for sample. Twins: `wgsl/march.wgsl` and `opencl/march.h`,
//! function by function and in the same order of events (docs/GEOMETRY.md sections 5 and 7).

use super::{Accum, Context};
use crate::backend::{Counters, IsoCounts, LayerCounts, PassCounts};
use crate::geometry::PixelLayers;
use crate::scene::{Mode, SkipMode};
use glam::DVec3;

/// Boundary `i` of a ray's segments: `t0 + i dt` (the start of segment `i`).
pub(super) fn seg_boundary(t0: f64, dt: f64, i: u64) -> f64 {
    t0 + i as f64 * dt
}

/// The first segment index `k <= n` whose start `t0 + k dt` is at or behind `t` (n if none):
/// where the march stops in front of an opaque surface at `t`.
pub fn first_at_or_after(t0: f64, dt: f64, n: u64, t: f64) -> u64 {
    if t <= t0 {
        return 0;
    }
    if !t.is_finite() {
        return n;
    }
    let mut k = (((t - t0) / dt).ceil().max(0.0) as u64).min(n);
    // The division rounds: settle k on the boundaries the march itself computes.
    while k > 0 && seg_boundary(t0, dt, k - 1) >= t {
        k -= 1;
    }
    while k < n && seg_boundary(t0, dt, k) < t {
        k += 1;
    }
    k
}

/// The segment a depth `t >= t0` falls in: the last `k <= n` with `t0 + k dt <= t`. A skip
/// may land there and no further, so it never crosses the layer at `t`.
pub fn segment_of(t0: f64, dt: f64, n: u64, t: f64) -> u64 {
    if !t.is_finite() {
        return n;
    }
    let k = first_at_or_after(t0, dt, n, t);
    if seg_boundary(t0, dt, k) <= t {
        k
    } else {
        k.saturating_sub(1)
    }
}

/// A pixel's ray: the march state the GPUs keep in `RayState` (layer and flip index, clip
/// state, the accumulator), with the piece loop of docs/GEOMETRY.md 5. A plain ray is one over
/// an empty `PixelLayers`.
pub(super) struct GeoRay<'a, 'c> {
    ctx: &'c Context<'a>,
    /// Empty for a plain ray.
    pl: &'c PixelLayers,
    /// The scene has meshes or clips. Not the same as `pl` being empty: a geometry ray that
    /// meets nothing still marches by the geometry rules (pieces need a length), as on the GPUs.
    geometry: bool,
    o: DVec3,
    d: DVec3,
    t0: f64,
    t1: f64,
    /// The opaque surface's depth (+inf without one): the march ends there.
    t_end: f64,
    /// Segments to march: the span's, cut at the opaque surface.
    pub(super) n: u64,
    acc: Accum,
    /// The ray reached the termination threshold.
    done: bool,
    /// Layers passed (the ray's section) and flips applied.
    layer: usize,
    flip: usize,
    kept: bool,
    /// Iso mode: s of the last sample taken (the left end of the next bracket: after a skip its
    /// side is that of every skipped sample), and what the surfaces cost.
    iso_prev: f64,
    pub(super) iso: IsoCounts,
    /// Iso mode: t of the surface that ended the ray (+inf: none did).
    pub(super) hit_t: f64,
    /// The pixel's jitter offset (`Context::jitter_of`).
    u: f64,
}

impl<'a, 'c> GeoRay<'a, 'c> {
    /// The ray `o + t d` over the box span `span` (None: it misses the box, and marches nothing).
    pub(super) fn new(ctx: &'c Context<'a>, pl: &'c PixelLayers, o: DVec3, d: DVec3, span: Option<(f64, f64)>, u: f64) -> Self {
        let t_end = pl.opaque.map_or(f64::INFINITY, |l| l.t);
        let (t0, t1) = span.unwrap_or((0.0, 0.0));
        // n segments of dt, the last one cut at the exit; segments that start at or behind the
        // opaque surface are never marched.
        let n = if span.is_some() { ((t1 - t0) / ctx.dt).ceil() as u64 } else { 0 };
        let n = n.min(first_at_or_after(t0, ctx.dt, n, t_end));
        let geometry = ctx.layers.is_some();
        let acc = Accum::new(ctx.scene.mode);
        GeoRay {
            ctx,
            pl,
            geometry,
            o,
            d,
            t0,
            t1,
            t_end,
            n,
            acc,
            done: false,
            layer: 0,
            flip: 0,
            kept: true,
            iso_prev: 0.0,
            iso: IsoCounts::default(),
            hit_t: f64::INFINITY,
            u,
        }
    }

    /// Iso mode: the sample at t0 that opens the first bracket (model section 9), taken by
    /// setup; nothing in other modes.
    pub(super) fn iso_begin(&mut self, c: &mut Counters) {
        if self.ctx.scene.mode == Mode::Iso {
            self.iso_prev = self.ctx.march_sample(self.o + self.d * self.t0);
            c.samples += 1;
        }
    }

    /// Iso mode, segment i sampled at `t` (value `s`): the bracket from the previous sample
    /// (t0 for segment 0) to it holds a surface for every `v_k` whose sides differ. Each is
    /// refined, and they are composited in order of t (then k), lit at their points, until one
    /// ends the ray.
    fn iso_bracket(&mut self, i: u64, t: f64, s: f64, c: &mut Counters) {
        let ctx = self.ctx;
        let left = if i == 0 { self.t0 } else { ctx.sample_t(self.t0, self.t1, i - 1, self.u) };
        let prev = self.iso_prev;
        self.iso_prev = s;
        let mut hits: Vec<(f64, usize)> = Vec::new();
        for (k, iso) in ctx.scene.iso.iter().enumerate() {
            let side_lo = prev >= iso.value;
            if side_lo != (s >= iso.value) {
                hits.push((ctx.iso_refine(self.o, self.d, left, t, side_lo, iso.value), k));
            }
        }
        hits.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let Some(lit) = &ctx.lit else { return };
        for (th, k) in hits {
            let iso = &ctx.scene.iso[k];
            let x = self.o + self.d * th;
            let rgb = ctx.shade(lit, glam::DVec3::from_array(iso.color), x, self.d);
            self.iso.surfaces += 1;
            if self.acc.surface(ctx.scene, rgb, iso.opacity) {
                // The GPUs shade this last surface in their deferred pass.
                self.iso.shaded += 1;
                self.hit_t = th;
                self.done = true;
                c.terminated += 1;
                return;
            }
        }
    }

    /// Depth of transparent layer `k`, +inf past the end.
    fn layer_at(&self, k: usize) -> f64 {
        self.pl.layers.get(k).map_or(f64::INFINITY, |l| l.t)
    }
    /// Depth of clip flip `k`, +inf past the end.
    fn flip_at(&self, k: usize) -> f64 {
        self.pl.clip.get(k).copied().unwrap_or(f64::INFINITY)
    }
    /// Mode none keeps marching a saturated ray (the cost early termination saves).
    fn stops(&self) -> bool {
        self.done && self.ctx.scene.skip != SkipMode::None
    }

    /// Passes every layer at or before `p` (compositing it unless saturated) and applies the
    /// flips there; returns whether a layer was passed.
    fn pass_to(&mut self, p: f64, c: &mut Counters) -> bool {
        let mut passed = false;
        while self.layer_at(self.layer) <= p {
            if !self.done && self.acc.layer(self.ctx.scene, self.pl.layers[self.layer].rgba) {
                self.done = true;
                c.terminated += 1;
            }
            self.layer += 1;
            passed = true;
        }
        while self.flip_at(self.flip) <= p {
            self.kept = !self.kept;
            self.flip += 1;
        }
        passed
    }

    /// The first segment >= i that may hold a visible sample, but never past the segment of
    /// the next layer: the skip counter restarts at every layer. For a plain ray this is
    /// `Context::skip_to` itself (it returns a j in [i, n]; a saturated ray has no structure
    /// to ask or has stopped).
    fn skip_from(&self, i: u64) -> u64 {
        if self.done {
            return i;
        }
        if self.ctx.scene.integration == crate::scene::Integration::Preintegrated {
            // Asked at segment i's front boundary (a plain ray: no layer to cap at).
            return self.ctx.skip_to_boundary(self.o, self.d, self.t0, i, self.n).max(i);
        }
        if self.ctx.scene.mode == Mode::Iso {
            // Asked at the last sample taken (i - 1): the samples it lets the ray jump over lie,
            // with it, in cells holding no iso value, so on its side of every v_k, and the
            // bracket that ends at segment j starts on that side, as without skipping.
            if i == 0 {
                return 0;
            }
            return self.ctx.skip_to(self.o, self.d, self.t0, self.t1, i - 1, self.n, self.u, None).max(i);
        }
        let j = self.ctx.skip_to(self.o, self.d, self.t0, self.t1, i, self.n, self.u, self.acc.max_s);
        // A layer behind the span's end is passed after the march, whatever the skip.
        let l = self.layer_at(self.layer);
        let cap = if l < self.t1 { segment_of(self.t0, self.ctx.dt, self.n, l) } else { self.n };
        j.min(cap).max(i)
    }

    /// The pieces of segment `i`; `entered(k)` is told of each section the march enters.
    /// Returns (whether to probe the skip structure next: `probe` as it came in, then set by a
    /// layer passed (true) and by each sample (its invisibility); samples taken).
    fn march_segment(&mut self, i: u64, c: &mut Counters, mut probe: bool, mut entered: impl FnMut(usize)) -> (bool, u64) {
        let dt = self.ctx.dt;
        let ta = seg_boundary(self.t0, dt, i);
        let tb = (ta + dt).min(self.t1).min(self.t_end);
        let mut pa = ta;
        let mut taken = 0;
        loop {
            if self.pass_to(pa, c) {
                probe = true;
                if !self.stops() {
                    entered(self.layer);
                }
            }
            if self.stops() {
                break;
            }
            let pb = tb.min(self.layer_at(self.layer)).min(self.flip_at(self.flip));
            // A plain ray samples every segment, also one that rounding left empty (ta >= t1 in
            // the last): n samples, as cast_ray's loop takes. Geometry pieces need a length.
            if (pb > pa || !self.geometry) && self.kept {
                let tm = self.ctx.point_in(pa, pb, self.u);
                let v = self.ctx.march_sample(self.o + self.d * tm);
                taken += 1;
                c.samples += 1;
                if !self.done {
                    let x = self.o + self.d * tm;
                    if self.ctx.scene.mode == Mode::Iso {
                        // Every sample may be followed by empty cells: probe after each.
                        self.iso_bracket(i, tm, v, c);
                        probe = true;
                    } else {
                        let (term, invisible) = self.acc.composite(self.ctx, v, (pb - pa) / self.ctx.dref, x, self.d);
                        probe = invisible;
                        if self.ctx.scene.mode == Mode::Mip {
                            probe &= i % crate::skip::MIP_PROBE_EVERY == crate::skip::MIP_PROBE_EVERY - 1;
                        }
                        if term {
                            self.done = true;
                            c.terminated += 1;
                        }
                    }
                }
                if self.stops() {
                    break;
                }
            }
            if pb >= tb {
                break;
            }
            pa = pb;
        }
        (probe, taken)
    }

    /// Marches segments `[i, end)`, through the layers and flips at their starts and inside
    /// them, until `end` or the ray stops; `entered(k)` is told of each section entered.
    /// `in_loop_skip`: probe the skip structure after an invisible sample or a layer, as
    /// `cast_ray` does (single pass; a multi-pass main stage leaves skips to the intermediate
    /// stage). Layers at a segment's start pass before the probe, so a skip is read in the
    /// section the ray is in. Returns (the segment to go on from, samples taken).
    pub(super) fn march_window(
        &mut self,
        mut i: u64,
        end: u64,
        in_loop_skip: bool,
        c: &mut Counters,
        mut entered: impl FnMut(usize),
    ) -> (u64, u64) {
        if self.ctx.scene.integration == crate::scene::Integration::Preintegrated {
            return self.march_window_preint(i, end, in_loop_skip, c);
        }
        let mut probe = true;
        let mut taken = 0;
        while i < end {
            // A plain ray has nothing to pass, and a stopped one has already left the loop.
            if self.geometry {
                if self.pass_to(seg_boundary(self.t0, self.ctx.dt, i), c) {
                    probe = true;
                    if !self.stops() {
                        entered(self.layer);
                    }
                }
                if self.stops() {
                    break;
                }
            }
            if in_loop_skip && probe {
                let j = self.skip_from(i);
                if j > i {
                    i = j;
                    probe = false;
                    continue;
                }
            }
            let (p, t) = self.march_segment(i, c, probe, &mut entered);
            probe = p;
            taken += t;
            i += 1;
            if self.stops() {
                break;
            }
        }
        (i, taken)
    }

    /// `march_window` for pre-integrated segments (docs/ACCURACY.md 2; plain composite rays
    /// only, Scene::validate says): segment k runs from boundary `t0 + k dt` to the next (the
    /// last to t1) with s sampled at both ends; a window, and a skip's landing segment, begin
    /// with a sample at their front boundary, every segment then takes one at its back. A
    /// skip is asked at a front boundary after an invisible segment.
    fn march_window_preint(&mut self, mut i: u64, end: u64, in_loop_skip: bool, c: &mut Counters) -> (u64, u64) {
        let ctx = self.ctx;
        let mut front: Option<f64> = None;
        let mut probe = true;
        let mut taken = 0;
        while i < end {
            if in_loop_skip && probe {
                let j = self.skip_from(i);
                if j > i {
                    i = j;
                    front = None;
                    probe = false;
                    continue;
                }
            }
            let ta = seg_boundary(self.t0, ctx.dt, i);
            let tb = (ta + ctx.dt).min(self.t1);
            let s_f = match front {
                Some(s) => s,
                None => {
                    taken += 1;
                    c.samples += 1;
                    ctx.march_sample(self.o + self.d * ta)
                }
            };
            let s_b = ctx.march_sample(self.o + self.d * tb);
            taken += 1;
            c.samples += 1;
            front = Some(s_b);
            if !self.done {
                let (term, invisible) = self.acc.composite_segment(ctx.scene, s_f, s_b, (tb - ta) / ctx.dref);
                probe = invisible;
                if term {
                    self.done = true;
                    c.terminated += 1;
                }
            }
            i += 1;
            if self.stops() {
                break;
            }
        }
        (i, taken)
    }

    /// The multi-pass schedule of the GPUs' stage kernels, for this ray: per pass, an
    /// intermediate stage (the skip read, capped at the next layer) and a main stage, the
    /// `march_window` over the pass's window of M segments. Plain and geometry rays alike;
    /// per-section counts only with geometry (`sections` is empty without).
    pub(super) fn march_passes(&mut self, c: &mut Counters, passes: &mut [PassCounts], sections: &mut [LayerCounts]) {
        let m = self.ctx.scene.samples_per_pass as u64;
        let (mut next, mut resume) = (0u64, 0u64);
        for (p, pc) in passes.iter_mut().enumerate() {
            let p = p as u64;
            if resume > p {
                continue;
            }
            // intermediate: the layers at the ray's boundary pass first, so the skip is read
            // (and counted) in the section the ray is in.
            if self.geometry {
                self.pass_to(seg_boundary(self.t0, self.ctx.dt, next), c);
                if self.stops() {
                    return;
                }
                sections[self.layer].intermediate += 1;
            }
            pc.intermediate += 1;
            next = self.skip_from(next);
            if next >= self.n {
                return;
            }
            resume = next / m;
            if resume != p {
                continue;
            }
            // main
            pc.main += 1;
            if self.geometry {
                sections[self.layer].main += 1;
            }
            let end = ((p + 1) * m).min(self.n);
            let (i, taken) = self.march_window(next, end, false, c, |k| sections[k].main += 1);
            pc.samples += taken;
            if self.stops() {
                return;
            }
            next = i;
            resume = p + 1;
            if next >= self.n {
                return;
            }
        }
    }

    /// Layers behind the march, then the opaque surface (alpha 1), then the pixel (`finish`).
    pub(super) fn finish_layers(mut self, c: &mut Counters) -> DVec3 {
        let s = self.ctx.scene;
        if !self.done {
            let rest = self.pl.layers[self.layer.min(self.pl.layers.len())..].iter().chain(&self.pl.opaque);
            if rest.into_iter().any(|l| self.acc.layer(s, l.rgba)) {
                self.done = true;
                c.terminated += 1;
            }
        }
        self.acc.finish(s)
    }
}
