//! layer_march.wgsl: one ray's march through geometry layers and clip flips (docs/GEOMETRY.md
//! sections 5 and 7), shared by the single-pass ray caster (layers.wgsl) and the multi-pass
//! geometry stages (multipass_layers.wgsl). Line-for-line twin of `GeoRay` in backend/cpu.rs
//! (pass_to, skip_from, march_segment, finish) and of opencl/raycast.cl's geometry code.
//!
//! Needs common.wgsl and skip.wgsl in front. Reads the peel's output, 2-D array textures with
//! one layer per slice (`GpuLayers`' slices: depth and rgba N + 1, slice N the opaque surface,
//! clip N), by textureLoad at the ray's pixel. The bindings say group 2 (the single-pass
//! layout); `shaders.rs` moves them to group 3 for the multi-pass stages, whose group 2 is the
//! ray state (WGSL has no way to parametrise a group number).

// false: the scene has no clips, every flip list is empty and the flip test is compiled out.
override CLIPS: bool = true;

// Twin of backend::wgpu::peel::PeelParams (peel.wgsl).
struct LayerParams {
    n_layers: u32,
    any_opaque: u32,
    surface_root: u32,
    n_clips: u32,
    inf: vec4<f32>,
}

// The peel's storage textures, bound here as sampled (unfilterable) textures.
@group(2) @binding(0) var layer_depth: texture_2d_array<f32>;
@group(2) @binding(1) var layer_rgba: texture_2d_array<f32>;
@group(2) @binding(2) var layer_clip: texture_2d_array<f32>;
@group(2) @binding(3) var<uniform> layer_params: LayerParams;

// Where a ray stands among its layers: GeoRay's fields. `n` is the span's segment count cut at
// the opaque surface; `layer` (layers passed: the ray's section) and `flip` index the lists,
// `next_l` / `next_f` are their next depths (+inf past the end).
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

fn layer_inf() -> f32 {
    return layer_params.inf.x;
}

fn layer_at(g: GeoRay, k: u32) -> f32 {
    if (k >= layer_params.n_layers) {
        return layer_inf();
    }
    return textureLoad(layer_depth, g.pix, i32(k), 0).x;
}

fn layer_color(g: GeoRay, k: u32) -> vec4<f32> {
    return textureLoad(layer_rgba, g.pix, i32(k), 0);
}

fn flip_at(g: GeoRay, k: u32) -> f32 {
    if (!CLIPS || k >= layer_params.n_layers) {
        return layer_inf();
    }
    return textureLoad(layer_clip, g.pix, i32(k), 0).x;
}

fn pixel_of_id(idx: u32) -> vec2<i32> {
    return vec2<i32>(i32(idx % params.image.x), i32(idx / params.image.x));
}

// Start of segment i: the expression every march uses for `ta`.
fn seg_boundary(t0: f32, i: u32) -> f32 {
    return t0 + f32(i) * params.box_min.w;
}

// The first k <= n whose boundary is at or behind t (cpu.rs first_at_or_after).
fn first_at_or_after(t0: f32, n: u32, t: f32) -> u32 {
    if (t <= t0) {
        return 0u;
    }
    if (t >= layer_inf()) {
        return n;
    }
    var k = u32(min(max(ceil((t - t0) / params.box_min.w), 0.0), f32(n)));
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

// The last k <= n with boundary <= t: the segment holding depth t (cpu.rs segment_of).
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
// state. (`count` is cut at the opaque depth here.)
fn geo_begin(idx: u32, span: vec2<f32>, count: u32) -> GeoRay {
    var g = GeoRay(pixel_of_id(idx), span.x, span.y, 0.0, 0u, 0u, 0u, true, 0.0, 0.0);
    g.t_end = textureLoad(layer_depth, g.pix, i32(layer_params.n_layers), 0).x;
    g.n = first_at_or_after(span.x, count, g.t_end);
    g.next_l = layer_at(g, 0u);
    g.next_f = flip_at(g, 0u);
    return g;
}

// The same ray resumed at its stored layer and flip indices and clip state.
fn geo_resume(idx: u32, span: vec2<f32>, n: u32, layer: u32, flip: u32, kept: bool) -> GeoRay {
    var g = GeoRay(pixel_of_id(idx), span.x, span.y, 0.0, n, layer, flip, kept, 0.0, 0.0);
    g.t_end = textureLoad(layer_depth, g.pix, i32(layer_params.n_layers), 0).x;
    g.next_l = layer_at(g, layer);
    g.next_f = flip_at(g, flip);
    return g;
}

// A geometry layer (docs/GEOMETRY.md 5.3, composite mode): C += T a rgb, T *= 1 - a; done
// once the ray reaches the termination threshold.
fn composite_layer(acc: ptr<function, Accum>, c: vec4<f32>) {
    (*acc).rgb += (*acc).trans * c.w * c.xyz;
    (*acc).trans *= 1.0 - c.w;
    if (1.0 - (*acc).trans >= params.background.w) {
        (*acc).done = true;
    }
}

// Mode none keeps marching a saturated ray (the cost early termination saves).
fn geo_stops(acc: Accum) -> bool {
    return acc.done && SKIP_MODE != 0u;
}

// Passes every layer at or before p (compositing it unless saturated), then applies the flips
// there; returns whether a layer was passed.
fn geo_pass_to(g: ptr<function, GeoRay>, acc: ptr<function, Accum>, p: f32) -> bool {
    var passed = false;
    loop {
        if ((*g).next_l > p) {
            break;
        }
        if (!(*acc).done) {
            composite_layer(acc, layer_color(*g, (*g).layer));
        }
        (*g).layer += 1u;
        (*g).next_l = layer_at(*g, (*g).layer);
        passed = true;
    }
    if (CLIPS) {
        loop {
            if ((*g).next_f > p) {
                break;
            }
            (*g).kept = !(*g).kept;
            (*g).flip += 1u;
            (*g).next_f = flip_at(*g, (*g).flip);
        }
    }
    return passed;
}

// The first segment >= i that may hold a visible sample, never past the segment of the next
// layer: the skip counter restarts at every layer (thesis 6.2.3).
fn geo_skip_from(ray: Ray, g: GeoRay, acc: Accum, i: u32) -> u32 {
    if (acc.done || SKIP_MODE < 2u) {
        return i;
    }
    let j = skip_to(ray, vec2<f32>(g.t0, g.t1), i, g.n);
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

struct SegmentOutcome {
    // Whether to probe the skip structure next (single pass).
    probe: bool,
    taken: u32,
}

// The pieces of segment i: cut at every layer and flip inside it, each sampled at its own
// midpoint over its own length where the clip state keeps it. `sections` gets bit k for every
// section the march enters (multi-pass counts).
fn geo_march_segment(ray: Ray, g: ptr<function, GeoRay>, acc: ptr<function, Accum>, i: u32, probe_in: bool, sections: ptr<function, u32>) -> SegmentOutcome {
    let ta = seg_boundary((*g).t0, i);
    let tb = min(min(ta + params.box_min.w, (*g).t1), (*g).t_end);
    var pa = ta;
    var probe = probe_in;
    var taken = 0u;
    loop {
        if (geo_pass_to(g, acc, pa)) {
            probe = true;
            if (!geo_stops(*acc)) {
                *sections |= 1u << min((*g).layer, 31u);
            }
        }
        if (geo_stops(*acc)) {
            break;
        }
        let pb = min(tb, min((*g).next_l, (*g).next_f));
        if (pb > pa && (*g).kept) {
            let s = march_sample(ray.origin + (0.5 * (pa + pb)) * ray.dir);
            taken += 1u;
            if (!(*acc).done) {
                probe = composite_sample(acc, s, pb - pa);
            }
            if (geo_stops(*acc)) {
                break;
            }
        }
        if (pb >= tb) {
            break;
        }
        pa = pb;
    }
    return SegmentOutcome(probe, taken);
}

// Layers behind the march, then the opaque surface (alpha 1).
fn geo_finish(g: GeoRay, acc: ptr<function, Accum>) {
    var k = g.layer;
    loop {
        if ((*acc).done || k >= layer_params.n_layers || layer_at(g, k) >= layer_inf()) {
            break;
        }
        composite_layer(acc, layer_color(g, k));
        k += 1u;
    }
    if (!(*acc).done && g.t_end < layer_inf()) {
        composite_layer(acc, layer_color(g, layer_params.n_layers));
    }
}
