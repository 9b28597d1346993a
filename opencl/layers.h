//! layers.h: a ray through geometry layers (docs/GEOMETRY.md sections 5, 7 and 9), shared by
//! the single-pass `raycast_layers` (raycast.cl) and the multi-pass kernels (multipass.cl) when
//! built with -D GEOMETRY=1; empty otherwise. Needs common.h, skip.h and multipass.h in front.
//!
//! Twin of `GeoRay` in backend/cpu.rs, function by function and in the same order of events
//! (pass_to, stops, skip_from, march_segment, finish, first_at_or_after, segment_of), in f32:
//! the CPU code is the spec, so a change there is mirrored here. Skips are capped at the next
//! layer's segment (the skip counter restarts at every layer), so every skip mode gives the
//! image of `none`.
//!
//! The layers are the peel's output in the `GpuLayers` layout (slice-major, element k of the
//! pixel at k * W * H + idx): depth and rgba N + 1 slices (slice N the opaque surface), clip N
//! flip depths; a missing entry is +inf, and depths are from the GPU ray's origin, so they
//! compare with the ray parameters of setup_ray directly.
//!
//! Multi-pass keeps the march state between kernels in RayState.flags, whose bits 0..2 are
//! multipass.h's: bit 4 is set while the clip state is "not kept" (so a fresh state of 0 is
//! kept), bits 8..15 are the layers passed (the ray's section, <= N <= 16) and bits 16..23 the
//! flips applied (<= N). The same bits as wgsl/multipass_layers.wgsl (whose bit 3 is the
//! fragment path's), so the state stays layout::RayState's 48 bytes on both.

#if GEOMETRY

#define FLAG_NOT_KEPT 16u
#define LAYER_SHIFT 8u
#define FLIP_SHIFT 16u
#define INDEX_MASK 0xffu

// A geometry layer (docs/GEOMETRY.md 5.3, composite mode): C += T a rgb, T *= 1 - a; sets
// done once the ray reaches the termination threshold.
void composite_layer(const struct Params* params, struct Accum* acc, float4 c) {
    acc->rgb += acc->trans * c.w * c.xyz;
    acc->trans *= 1.0f - c.w;
    if (1.0f - acc->trans >= params->background.w) {
        acc->done = true;
    }
}

// Boundary i of a ray's segments: the start of segment i, the expression every march uses
// for `ta`, so the comparisons below see the boundaries the march samples between.
float boundary(float t0, float dt, uint i) {
    return t0 + (float)i * dt;
}

// The first segment index k <= n whose start is at or behind t (n if none): where the march
// stops in front of an opaque surface at t.
uint first_at_or_after(float t0, float dt, uint n, float t) {
    if (t <= t0) {
        return 0u;
    }
    if (!isfinite(t)) {
        return n;
    }
    // Clamped in float first: a far depth's quotient does not fit a uint.
    float q = fmin(fmax(ceil((t - t0) / dt), 0.0f), (float)n);
    uint k = min((uint)q, n);
    // The division rounds: settle k on the boundaries the march itself computes.
    while (k > 0u && boundary(t0, dt, k - 1u) >= t) {
        k -= 1u;
    }
    while (k < n && boundary(t0, dt, k) < t) {
        k += 1u;
    }
    return k;
}

// The segment a depth t >= t0 falls in: the last k <= n whose start is <= t. A skip may land
// there and no further, so it never crosses the layer at t.
uint segment_of(float t0, float dt, uint n, float t) {
    if (!isfinite(t)) {
        return n;
    }
    uint k = first_at_or_after(t0, dt, n, t);
    if (boundary(t0, dt, k) <= t) {
        return k;
    }
    return k > 0u ? k - 1u : 0u;
}

// A pixel's ray through its layers (GeoRay on the CPU). next_l / next_f cache the next layer
// and flip depth (+inf past the list), which every piece compares against.
struct GeoRay {
    struct Ray ray;
    float2 span;
    // The opaque surface's depth (+inf without one): the march ends there.
    float t_end;
    // Segments to march: the span's, cut at the opaque surface.
    uint n;
    struct Accum acc;
    // Layers passed (the ray's section) and flips applied.
    uint layer;
    uint flip;
    bool kept;
    float next_l;
    float next_f;
    uint n_layers;
    size_t plane;
    size_t idx;
    __global const float* depth;
    __global const float4* rgba;
    __global const float* clip;
};

float layer_depth_at(const struct GeoRay* g, uint k) {
    return k < g->n_layers ? g->depth[(size_t)k * g->plane + g->idx] : INFINITY;
}

float flip_depth_at(const struct GeoRay* g, uint k) {
    return k < g->n_layers ? g->clip[(size_t)k * g->plane + g->idx] : INFINITY;
}

// The opaque surface's depth (+inf: none).
float opaque_depth(const struct GeoRay* g) {
    return g->depth[(size_t)g->n_layers * g->plane + g->idx];
}

// A fresh ray of pixel idx: nothing passed, kept, the accumulator empty; n is the span's
// segment count cut at the opaque surface (0 for a ray that misses the box).
struct GeoRay geo_ray(
    const struct Params* params,
    struct Ray ray,
    float2 span,
    uint n_span,
    uint n_layers,
    size_t plane,
    size_t idx,
    __global const float* depth,
    __global const float4* rgba,
    __global const float* clip
) {
    struct GeoRay g;
    g.ray = ray;
    g.span = span;
    g.acc = composite_init();
    g.layer = 0u;
    g.flip = 0u;
    g.kept = true;
    g.n_layers = n_layers;
    g.plane = plane;
    g.idx = idx;
    g.depth = depth;
    g.rgba = rgba;
    g.clip = clip;
    g.next_l = layer_depth_at(&g, 0u);
    g.next_f = flip_depth_at(&g, 0u);
    g.t_end = opaque_depth(&g);
    g.n = n_span > 0u ? first_at_or_after(span.x, params->box_min.w, n_span, g.t_end) : 0u;
    return g;
}

// Mode none keeps marching a saturated ray (the cost early termination saves).
bool stops(const struct GeoRay* g) {
    return g->acc.done && SKIP_MODE != 0;
}

// Passes every layer at or before p (compositing it unless saturated) and applies the flips
// there; returns whether a layer was passed.
bool pass_to(const struct Params* params, struct GeoRay* g, float p) {
    bool passed = false;
    while (g->next_l <= p) {
        if (!g->acc.done) {
            composite_layer(params, &g->acc, g->rgba[(size_t)g->layer * g->plane + g->idx]);
        }
        g->layer += 1u;
        g->next_l = layer_depth_at(g, g->layer);
        passed = true;
    }
    while (g->next_f <= p) {
        g->kept = !g->kept;
        g->flip += 1u;
        g->next_f = flip_depth_at(g, g->flip);
    }
    return passed;
}

// The first segment >= i that may hold a visible sample, but never past the segment of the
// next layer: the skip counter restarts at every layer.
uint skip_from(
    const struct Params* params,
    const struct SkipParams* skip,
    __global const uchar* block_empty,
    __global const uchar* dist,
    const struct GeoRay* g,
    uint i
) {
    if (g->acc.done) {
        return i;
    }
    uint j = skip_to(params, skip, block_empty, dist, g->ray, g->span, i, g->n);
    // Most probes find no skip: leave before the cap's segment search.
    if (j <= i) {
        return i;
    }
    // A layer behind the span's end is passed after the march, whatever the skip.
    float l = g->next_l;
    uint cap = l < g->span.y ? segment_of(g->span.x, params->box_min.w, g->n, l) : g->n;
    return max(min(j, cap), i);
}

// The pieces of segment i (the last one ends at the opaque surface): cut at every layer and
// flip inside it, each kept piece sampled at its own midpoint over its own length. `probe` comes in as the caller's, is set by a layer
// passed (true) and by each sample (its invisibility), and is returned: whether to probe the
// skip structure next. Samples add to *taken; with `sections` (multi-pass), each section the
// march enters counts a main visit there.
bool march_segment(
    const struct Params* params,
    VOLUME_T volume,
    __global const float4* tf,
    struct GeoRay* g,
    uint i,
    bool probe,
    uint* taken,
    __global uint* sections
) {
    float dt = params->box_min.w;
    float ta = boundary(g->span.x, dt, i);
    float tb = fmin(fmin(ta + dt, g->span.y), g->t_end);
    float pa = ta;
    while (true) {
        if (pass_to(params, g, pa)) {
            probe = true;
            if (!stops(g) && sections != 0) {
                atomic_inc(&sections[2u * g->layer + 1u]);
            }
        }
        if (stops(g)) {
            break;
        }
        float pb = fmin(tb, fmin(g->next_l, g->next_f));
        if (pb > pa && g->kept) {
            float s = march_sample(params, volume, g->ray.origin + (0.5f * (pa + pb)) * g->ray.dir);
            *taken += 1u;
            if (!g->acc.done) {
                probe = composite_sample(params, tf, &g->acc, s, pb - pa);
            }
            if (stops(g)) {
                break;
            }
        }
        if (pb >= tb) {
            break;
        }
        pa = pb;
    }
    return probe;
}

// Layers behind the march, then the opaque surface (alpha 1): the CPU's `finish` before the
// pixel. The first that reaches the threshold ends it.
void finish_layers(const struct Params* params, struct GeoRay* g) {
    if (g->acc.done) {
        return;
    }
    while (g->layer < g->n_layers && g->next_l < INFINITY) {
        composite_layer(params, &g->acc, g->rgba[(size_t)g->layer * g->plane + g->idx]);
        g->layer += 1u;
        g->next_l = layer_depth_at(g, g->layer);
        if (g->acc.done) {
            return;
        }
    }
    if (g->t_end < INFINITY) {
        composite_layer(params, &g->acc, g->rgba[(size_t)g->n_layers * g->plane + g->idx]);
    }
}

// ---- multi-pass state ----------------------------------------------------------------------

// The ray `id` of a multi-pass frame from its stored state (accumulator, span, section, flips,
// clip state); n is the stored count, already cut at the opaque surface.
struct GeoRay geo_load(
    const struct Params* params,
    uint id,
    const struct RayState* st,
    uint n_layers,
    __global const float* depth,
    __global const float4* rgba,
    __global const float* clip
) {
    size_t plane = (size_t)params->image.x * (size_t)params->image.y;
    struct GeoRay g = geo_ray(params, ray_of(params, id), st->span, 0u, n_layers, plane, (size_t)id, depth, rgba, clip);
    g.n = st->count;
    g.acc = state_accum(st);
    g.layer = (st->flags >> LAYER_SHIFT) & INDEX_MASK;
    g.flip = (st->flags >> FLIP_SHIFT) & INDEX_MASK;
    g.kept = (st->flags & FLAG_NOT_KEPT) == 0u;
    g.next_l = layer_depth_at(&g, g.layer);
    g.next_f = flip_depth_at(&g, g.flip);
    return g;
}

// Stores the ray's march state into st; a ray that reached the threshold since it was loaded
// counts one termination of the frame (wherever it happened: a sample, a layer, the surface).
void geo_store(const struct GeoRay* g, struct RayState* st, __global struct PassFrame* frame) {
    st->rgb[0] = g->acc.rgb.x;
    st->rgb[1] = g->acc.rgb.y;
    st->rgb[2] = g->acc.rgb.z;
    st->trans = g->acc.trans;
    st->max_s = g->acc.max_s;
    uint keep = st->flags & (FLAG_HIT | FLAG_TERMINATED | FLAG_FINISHED);
    st->flags = keep | (g->kept ? 0u : FLAG_NOT_KEPT) | ((g->layer & INDEX_MASK) << LAYER_SHIFT)
                | ((g->flip & INDEX_MASK) << FLIP_SHIFT);
    if (g->acc.done && (keep & FLAG_TERMINATED) == 0u) {
        st->flags |= FLAG_TERMINATED;
        atomic_inc(&frame->terminated);
    }
}

// The end of a multi-pass ray: its remaining layers and surface, its state, its pixel.
void geo_finish_ray(
    const struct Params* params,
    __global const float4* tf,
    __global float4* out_rgba,
    __global struct PassFrame* frame,
    uint id,
    struct GeoRay* g,
    struct RayState* st
) {
    finish_layers(params, g);
    geo_store(g, st, frame);
    finish_ray(params, tf, out_rgba, id, st);
}

#endif
