//! march.wgsl: the one ray march: a window of segments `[i, end)` of a ray, through its
//! geometry layers and clip flips (docs/GEOMETRY.md sections 5 and 7), with skipping and early
//! termination. Single pass (cast.wgsl), the multi-pass main stage (stages.wgsl) and the
//! fragment entry points (fragment.wgsl) all call `march_window`.
//!
//! Needs common.wgsl, skip.wgsl, shade.wgsl, iso.wgsl and a layer source in front: layers_tex.wgsl (GEOMETRY true)
//! or layers_none.wgsl (GEOMETRY false, a plain ray: no layers). Every geometry-only statement
//! is behind the `GEOMETRY` constant, so a plain scene compiles to the plain loop: sample at
//! each segment's midpoint, composite, stop at the termination threshold, probe the skip
//! structure after an invisible sample. Line-for-line twin of `GeoRay` in backend/cpu/march.rs and
//! of opencl/march.h (same names).
//!
//! Cost of the one form through geometry: the layer test at each segment's start runs in the
//! multi-pass main stage too (before, only single pass had it): one comparison of the next
//! layer's depth per segment, no texture load.

// Where a ray stands among its layers: GeoRay's fields. `n` is the span's segment count cut at
// the opaque surface; `layer` (layers passed: the ray's section) and `flip` index the lists,
// `next_l` / `next_f` are their next depths (+inf past the end). A plain ray: no layers,
// `n` the span's count.
struct GeoRay {
    pix: vec2<i32>,
    t0: f32,
    t1: f32,
    t_end: f32,
    n: u32,
    layer: u32,
    flip: u32,
    kept: bool,
    next_l: f32,
    next_f: f32,
}

fn pixel_of_id(idx: u32) -> vec2<i32> {
    return vec2<i32>(i32(idx % params.image.x), i32(idx / params.image.x));
}

// Start of segment i: the expression every march uses for `ta`.
fn seg_boundary(t0: f32, i: u32) -> f32 {
    return t0 + f32(i) * params.dt;
}

// The first k <= n whose boundary is at or behind t (cpu/march.rs first_at_or_after).
fn first_at_or_after(t0: f32, n: u32, t: f32) -> u32 {
    if (t <= t0) {
        return 0u;
    }
    if (t >= layer_inf()) {
        return n;
    }
    var k = u32(min(max(ceil((t - t0) / params.dt), 0.0), f32(n)));
    // The division rounds: settle k on the boundaries the march itself computes.
    loop {
        if (k == 0u || seg_boundary(t0, k - 1u) < t) {
            break;
        }
        k -= 1u;
    }
    loop {
        if (k >= n || seg_boundary(t0, k) >= t) {
            break;
        }
        k += 1u;
    }
    return k;
}

// The last k <= n with boundary <= t: the segment holding depth t (cpu/march.rs segment_of).
fn segment_of(t0: f32, n: u32, t: f32) -> u32 {
    if (t >= layer_inf()) {
        return n;
    }
    let k = first_at_or_after(t0, n, t);
    if (seg_boundary(t0, k) <= t) {
        return k;
    }
    return max(k, 1u) - 1u;
}

// A ray of pixel `idx` with span `span` and `count` segments, before any layer: the section 0
// state (`n` is cut at the opaque depth).
fn geo_begin(idx: u32, span: vec2<f32>, count: u32) -> GeoRay {
    var g = GeoRay(pixel_of_id(idx), span.x, span.y, BIG, count, 0u, 0u, true, BIG, BIG);
    set_jitter(g.pix);
    if (GEOMETRY) {
        g.t_end = opaque_depth(g.pix);
        g.n = first_at_or_after(span.x, count, g.t_end);
        g.next_l = layer_at(g.pix, 0u);
        g.next_f = flip_at(g.pix, 0u);
    }
    return g;
}

// The same ray resumed at its stored layer and flip indices and clip state (multi-pass).
fn geo_resume(idx: u32, span: vec2<f32>, n: u32, layer: u32, flip: u32, kept: bool) -> GeoRay {
    var g = GeoRay(pixel_of_id(idx), span.x, span.y, BIG, n, layer, flip, kept, BIG, BIG);
    set_jitter(g.pix);
    if (GEOMETRY) {
        g.t_end = opaque_depth(g.pix);
        g.next_l = layer_at(g.pix, layer);
        g.next_f = flip_at(g.pix, flip);
    }
    return g;
}

// A geometry layer (docs/GEOMETRY.md 5.3, composite mode): C += T a rgb, T *= 1 - a; done
// once the ray reaches the termination threshold.
fn composite_layer(acc: ptr<function, Accum>, c: vec4<f32>) {
    (*acc).rgb += (*acc).trans * c.w * c.xyz;
    (*acc).trans *= 1.0 - c.w;
    if (1.0 - (*acc).trans >= params.termination) {
        (*acc).done = true;
    }
}

// The ray stops marching. Mode none keeps marching a saturated ray (the cost early termination
// saves) but composites no more.
fn stops(acc: Accum) -> bool {
    return acc.done && SKIP_MODE != SKIP_NONE;
}

// Passes every layer at or before p (compositing it unless saturated), then applies the flips
// there; returns whether a layer was passed. A plain ray has none.
fn pass_to(g: ptr<function, GeoRay>, acc: ptr<function, Accum>, p: f32) -> bool {
    if (!GEOMETRY) {
        return false;
    }
    var passed = false;
    loop {
        if ((*g).next_l > p) {
            break;
        }
        if (!(*acc).done) {
            composite_layer(acc, layer_color((*g).pix, (*g).layer));
        }
        (*g).layer += 1u;
        (*g).next_l = layer_at((*g).pix, (*g).layer);
        passed = true;
    }
    if (CLIPS) {
        loop {
            if ((*g).next_f > p) {
                break;
            }
            (*g).kept = !(*g).kept;
            (*g).flip += 1u;
            (*g).next_f = flip_at((*g).pix, (*g).flip);
        }
    }
    return passed;
}

// The first segment >= i that may hold a visible sample. Through geometry it never lands past
// the segment of the next layer: the skip counter restarts at every layer (thesis 6.2.3).
fn skip_from(ray: Ray, g: GeoRay, acc: Accum, i: u32) -> u32 {
    if (!GEOMETRY) {
        if (MODE == MODE_ISO) {
            // Iso (docs/LIGHTING.md 3): asked at the last sample taken (i - 1): the samples it
            // lets the ray jump over lie, with it, in cells holding no iso value, so on its
            // side of every v_k, and the bracket that ends where the ray lands starts on that
            // side, as without skipping. The first segment is never skipped to.
            if (i == 0u) {
                return 0u;
            }
            return max(skip_to(ray, vec2<f32>(g.t0, g.t1), i - 1u, g.n, acc.max_s), i);
        }
        return skip_to(ray, vec2<f32>(g.t0, g.t1), i, g.n, acc.max_s);
    }
    if (acc.done || SKIP_MODE < SKIP_BLOCK) {
        return i;
    }
    let j = skip_to(ray, vec2<f32>(g.t0, g.t1), i, g.n, acc.max_s);
    // Most probes find no skip: leave before the cap's segment search.
    if (j <= i) {
        return i;
    }
    // A layer behind the span's end is passed after the march, whatever the skip.
    var cap = g.n;
    if (g.next_l < g.t1) {
        cap = segment_of(g.t0, g.n, g.next_l);
    }
    return max(min(j, cap), i);
}

// Iso mode: the setup's sample at t0, which opens the first bracket (model section 9); the
// accumulator's max_s holds the last sample's s.
fn iso_begin(ray: Ray, g: GeoRay, acc: ptr<function, Accum>) {
    (*acc).max_s = march_sample(ray.origin + g.t0 * ray.dir);
}

// Iso mode, segment i sampled at t (value s): the bracket from the previous sample (t0 for
// segment 0) to it holds a surface for every v_k whose sides differ. Each is refined, and they
// are composited in order of t (ties in order of k), the transparent ones lit where they are
// found, until one ends the ray: that one is recorded for the deferred shading pass (its hit
// and the state in front of it) and the ray is done (cpu/march.rs iso_bracket).
fn iso_bracket(ray: Ray, g: GeoRay, acc: ptr<function, Accum>, i: u32, t: f32, s: f32) {
    var left = g.t0;
    if (i > 0u) {
        left = sample_t(vec2<f32>(g.t0, g.t1), i - 1u);
    }
    let prev = (*acc).max_s;
    (*acc).max_s = s;
    var th: array<f32, 8>;
    var ks: array<u32, 8>;
    var n = 0u;
    for (var k = 0u; k < shade_params.n_iso; k++) {
        let v = shade_params.iso[k].value;
        let side_lo = prev >= v;
        if (side_lo != (s >= v)) {
            let h = iso_refine(ray, left, t, side_lo, v);
            // Insert behind every hit at or before h, so ties keep the order of k.
            var j = n;
            loop {
                if (j == 0u || th[j - 1u] <= h) {
                    break;
                }
                th[j] = th[j - 1u];
                ks[j] = ks[j - 1u];
                j -= 1u;
            }
            th[j] = h;
            ks[j] = k;
            n += 1u;
        }
    }
    for (var j = 0u; j < n; j++) {
        let iso = shade_params.iso[ks[j]];
        let a = iso.opacity;
        iso_found += 1u;
        if (a >= 1.0 || 1.0 - (*acc).trans * (1.0 - a) >= params.termination) {
            let id = u32(g.pix.y) * params.image.x + u32(g.pix.x);
            iso_hits[id] = IsoHit((*acc).rgb, (*acc).trans, th[j], ks[j], 0u, 0u);
            (*acc).done = true;
            return;
        }
        let rgb = shade(iso.color, ray.origin + th[j] * ray.dir, ray.dir);
        (*acc).rgb += (*acc).trans * a * rgb;
        (*acc).trans *= 1.0 - a;
    }
}

struct SegmentOutcome {
    // Whether to probe the skip structure next (single pass).
    probe: bool,
    taken: u32,
}

// Segment i. Plain: one sample at its midpoint over its length. Through geometry: the pieces
// of the segment, cut at every layer and flip inside it (and at the opaque depth), each
// sampled at its own midpoint over its own length where the clip state keeps it; `sections`
// gets bit k for every section the march enters (multi-pass counts).
fn march_segment(ray: Ray, g: ptr<function, GeoRay>, acc: ptr<function, Accum>, i: u32, probe_in: bool, sections: ptr<function, u32>) -> SegmentOutcome {
    let ta = seg_boundary((*g).t0, i);
    var tb = min(ta + params.dt, (*g).t1);
    if (GEOMETRY) {
        tb = min(tb, (*g).t_end);
    }
    var pa = ta;
    var probe = probe_in;
    var taken = 0u;
    loop {
        var pb = tb;
        if (GEOMETRY) {
            if (pass_to(g, acc, pa)) {
                probe = true;
                if (!stops(*acc)) {
                    *sections |= 1u << min((*g).layer, 31u);
                }
            }
            if (stops(*acc)) {
                break;
            }
            pb = min(tb, min((*g).next_l, (*g).next_f));
        }
        if (!GEOMETRY || (pb > pa && (*g).kept)) {
            let tm = point_in(pa, pb);
            let x = ray.origin + tm * ray.dir;
            let s = march_sample(x);
            taken += 1u;
            if (!(*acc).done) {
                if (MODE == MODE_ISO) {
                    iso_bracket(ray, *g, acc, i, tm, s);
                    // Every sample may be followed by empty cells: probe after each.
                    probe = true;
                } else {
                    probe = composite_sample_at(acc, s, pb - pa, x, ray.dir);
                    if (MODE == MODE_MIP) {
                        probe = probe && (i & (MIP_PROBE_EVERY - 1u)) == MIP_PROBE_EVERY - 1u;
                    }
                }
            }
            if (stops(*acc)) {
                break;
            }
        }
        // A plain segment is one piece (and a NaN depth can never keep the loop going).
        if (!GEOMETRY || pb >= tb) {
            break;
        }
        pa = pb;
    }
    return SegmentOutcome(probe, taken);
}

struct WindowOutcome {
    // The segment the ray goes on from.
    next: u32,
    taken: u32,
    // Bit k for every layer section entered (geometry, multi-pass counts).
    sections: u32,
}

// The one march: segments [start, end) through the layers and flips. `in_loop_skip` (single
// pass) probes the skip structure after an invisible sample and after a layer: inside
// visible matter the next cell is almost always visible too, and a probe costs a texture
// load. The multi-pass main stage passes false: its intermediate stage reads the structure.
fn march_window(ray: Ray, g: ptr<function, GeoRay>, acc: ptr<function, Accum>, start: u32, end: u32, in_loop_skip: bool) -> WindowOutcome {
    if (PREINT) {
        return march_window_preint(ray, g, acc, start, end, in_loop_skip);
    }
    var i = start;
    var taken = 0u;
    var sections = 0u;
    var probe = true;
    loop {
        if (i >= end) {
            break;
        }
        if (GEOMETRY) {
            // Layers at the segment's start pass before the probe, so a skip starts behind them.
            if (pass_to(g, acc, seg_boundary((*g).t0, i))) {
                probe = true;
                if (!stops(*acc)) {
                    sections |= 1u << min((*g).layer, 31u);
                }
            }
            if (stops(*acc)) {
                break;
            }
        }
        if (in_loop_skip && SKIP_MODE >= SKIP_BLOCK && probe) {
            let j = skip_from(ray, *g, *acc, i);
            if (j > i) {
                i = j;
                probe = false;
                continue;
            }
        }
        let o = march_segment(ray, g, acc, i, probe, &sections);
        probe = o.probe;
        taken += o.taken;
        i += 1u;
        if (stops(*acc)) {
            break;
        }
    }
    return WindowOutcome(i, taken, sections);
}

// march_window for pre-integrated segments (docs/ACCURACY.md 2; plain composite rays only):
// segment k runs from boundary t0 + k dt to the next (the last to t1) with s sampled at both
// ends; a window, and a skip's landing segment, begin with a sample at their front boundary,
// every segment then takes one at its back. skip_to asks at the front boundary
// (cpu/march.rs march_window_preint).
fn march_window_preint(ray: Ray, g: ptr<function, GeoRay>, acc: ptr<function, Accum>, start: u32, end: u32, in_loop_skip: bool) -> WindowOutcome {
    var i = start;
    var taken = 0u;
    var probe = true;
    var have_front = false;
    var s_f = 0.0;
    loop {
        if (i >= end) {
            break;
        }
        if (in_loop_skip && SKIP_MODE >= SKIP_BLOCK && probe && !(*acc).done) {
            let j = skip_from(ray, *g, *acc, i);
            if (j > i) {
                i = j;
                have_front = false;
                probe = false;
                continue;
            }
        }
        let ta = seg_boundary((*g).t0, i);
        let tb = min(ta + params.dt, (*g).t1);
        if (!have_front) {
            s_f = march_sample(ray.origin + ta * ray.dir);
            taken += 1u;
            have_front = true;
        }
        let s_b = march_sample(ray.origin + tb * ray.dir);
        taken += 1u;
        if (!(*acc).done) {
            probe = composite_preint(acc, s_f, s_b, tb - ta);
        }
        s_f = s_b;
        i += 1u;
        if (stops(*acc)) {
            break;
        }
    }
    return WindowOutcome(i, taken, 0u);
}

// Layers behind the march, then the opaque surface (alpha 1). Nothing on a plain ray.
fn finish_layers(g: GeoRay, acc: ptr<function, Accum>) {
    if (!GEOMETRY) {
        return;
    }
    var k = g.layer;
    loop {
        if ((*acc).done || k >= layer_count() || layer_at(g.pix, k) >= layer_inf()) {
            break;
        }
        composite_layer(acc, layer_color(g.pix, k));
        k += 1u;
    }
    if (!(*acc).done && g.t_end < layer_inf()) {
        composite_layer(acc, layer_color(g.pix, layer_count()));
    }
}
