//! march.h: the one ray march of the OpenCL ray caster, a ray through its geometry layers and
//! clip flips (docs/GEOMETRY.md sections 5, 7 and 9); a plain ray is a ray with no layers. Run
//! by the single-pass `raycast` (raycast.cl, with in-loop skipping) and the multi-pass main
//! stage `stage_march` (multipass.cl, one pass's window). Needs common.h and skip.h in front.
//!
//! Twin of `GeoRay` in backend/cpu/march.rs and of wgsl/march.wgsl, function by function and
//! in the same order of events (seg_boundary, first_at_or_after, segment_of, layer_at, flip_at,
//! layer_color, pass_to, stops, skip_from, march_segment, march_window, finish_layers), in f32:
//! the CPU code is the spec, so a change there is mirrored here. Skips are capped at the next
//! layer's segment (the skip counter restarts at every layer), so every skip mode gives the
//! image of `none`.
//!
//! Geometry is a compile-time choice, like the skip mode and the render mode: every statement
//! that only a ray with layers needs stands under `#if GEOMETRY`, so a scene without meshes or
//! clips (GEOMETRY 0) compiles to the plain loop it always had, with no layer test in it.
//!
//! The layers are the peel's output in the `GpuLayers` layout (slice-major, element k of the
//! pixel at k * W * H + idx): depth and rgba N + 1 slices (slice N the opaque surface), clip N
//! flip depths; a missing entry is +inf, and depths are from the GPU ray's origin, so they
//! compare with the ray parameters of setup_ray directly.

#if GEOMETRY
// The peel's output as the last parameters of a function or kernel (LAYER_PARAMS) and as the
// matching arguments of a call (LAYER_ARGS); both are empty in a plain program.
#define LAYER_PARAMS                                                                            \
    , uint n_layers, __global const float* layer_depth, __global const float4* layer_rgba,      \
        __global const float* layer_clip
#define LAYER_ARGS , n_layers, layer_depth, layer_rgba, layer_clip
#else
#define LAYER_PARAMS
#define LAYER_ARGS
#endif

// Boundary i of a ray's segments: the start of segment i, the expression every march uses
// for `ta`, so the comparisons with layer depths see the boundaries the march samples between.
float seg_boundary(float t0, float dt, uint i) {
    return t0 + (float)i * dt;
}

#if GEOMETRY

// A geometry layer (docs/GEOMETRY.md 5.3, composite mode): C += T a rgb, T *= 1 - a; sets
// done once the ray reaches the termination threshold.
void composite_layer(const struct Params* params, struct Accum* acc, float4 c) {
    acc->rgb += acc->trans * c.w * c.xyz;
    acc->trans *= 1.0f - c.w;
    if (1.0f - acc->trans >= PARAMS_TERMINATION(params)) {
        acc->done = true;
    }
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
    while (k > 0u && seg_boundary(t0, dt, k - 1u) >= t) {
        k -= 1u;
    }
    while (k < n && seg_boundary(t0, dt, k) < t) {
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
    if (seg_boundary(t0, dt, k) <= t) {
        return k;
    }
    return k > 0u ? k - 1u : 0u;
}

#endif

// A pixel's ray through its layers (GeoRay on the CPU). A plain program keeps only the ray,
// its span, its segment count and the accumulator; next_l / next_f cache the next layer and
// flip depth (+inf past the list), which every piece compares against.
struct GeoRay {
    struct Ray ray;
    float2 span;
    // Segments to march: the span's, cut at the opaque surface.
    uint n;
    // Iso mode keeps s of the last sample taken in acc.max_s (unused there): the left end of
    // the next bracket, whose side after a skip is that of every skipped sample.
    struct Accum acc;
#if MODE == MODE_ISO
    // The surface that ends the ray (hit_k = NO_HIT: none yet), lit by iso_shade, and the
    // surfaces this march composited (that one included).
    float hit_t;
    uint hit_k;
    uint surfaces;
#endif
#if GEOMETRY
    // The opaque surface's depth (+inf without one): the march ends there.
    float t_end;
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
#endif
};

#if GEOMETRY

// Depth of transparent layer k (+inf past the end).
float layer_at(const struct GeoRay* g, uint k) {
    return k < g->n_layers ? g->depth[(size_t)k * g->plane + g->idx] : INFINITY;
}

// Depth of clip flip k (+inf past the end).
float flip_at(const struct GeoRay* g, uint k) {
    return k < g->n_layers ? g->clip[(size_t)k * g->plane + g->idx] : INFINITY;
}

// Colour of layer k; k = n_layers is the opaque surface.
float4 layer_color(const struct GeoRay* g, uint k) {
    return g->rgba[(size_t)k * g->plane + g->idx];
}

// The bit of `section` in a march's sections mask (the section counts have <= 17 sections).
uint section_bit(uint section) {
    return 1u << min(section, 31u);
}

#endif

// A fresh ray of pixel idx: nothing passed, kept, the accumulator empty; n is the span's
// segment count, with geometry cut at the opaque surface (0 for a ray that misses the box).
struct GeoRay geo_begin(const struct Params* params, struct Ray ray, float2 span, uint n, size_t idx LAYER_PARAMS) {
    struct GeoRay g;
    g.ray = ray;
    g.span = span;
    g.n = n;
    g.acc = composite_init();
#if MODE == MODE_ISO
    g.hit_t = 0.0f;
    g.hit_k = NO_HIT;
    g.surfaces = 0u;
#endif
#if GEOMETRY
    g.layer = 0u;
    g.flip = 0u;
    g.kept = true;
    g.n_layers = n_layers;
    g.plane = (size_t)params->image.x * (size_t)params->image.y;
    g.idx = idx;
    g.depth = layer_depth;
    g.rgba = layer_rgba;
    g.clip = layer_clip;
    g.next_l = layer_at(&g, 0u);
    g.next_f = flip_at(&g, 0u);
    g.t_end = g.depth[(size_t)n_layers * g.plane + idx];
    g.n = n > 0u ? first_at_or_after(span.x, PARAMS_DT(params), n, g.t_end) : 0u;
#endif
    return g;
}

// Mode none keeps marching a saturated ray (the cost early termination saves).
bool stops(const struct GeoRay* g) {
    return g->acc.done && SKIP_MODE != SKIP_NONE;
}

#if GEOMETRY

// Passes every layer at or before p (compositing it unless saturated) and applies the flips
// there; returns whether a layer was passed.
bool pass_to(const struct Params* params, struct GeoRay* g, float p) {
    bool passed = false;
    while (g->next_l <= p) {
        if (!g->acc.done) {
            composite_layer(params, &g->acc, layer_color(g, g->layer));
        }
        g->layer += 1u;
        g->next_l = layer_at(g, g->layer);
        passed = true;
    }
    while (g->next_f <= p) {
        g->kept = !g->kept;
        g->flip += 1u;
        g->next_f = flip_at(g, g->flip);
    }
    return passed;
}

// pass_to in a march: a layer passed asks for a skip probe, and the section it enters, unless
// the ray stops there, is marked in *sections. Returns whether to probe.
bool pass_marking(const struct Params* params, struct GeoRay* g, float p, bool probe, uint* sections) {
    if (pass_to(params, g, p)) {
        probe = true;
        if (!stops(g)) {
            *sections |= section_bit(g->layer);
        }
    }
    return probe;
}

#endif

// The first segment >= i that may hold a visible sample; with geometry never past the segment
// of the next layer (the skip counter restarts at every layer). Plain, exactly skip_to.
uint skip_from(
    const struct Params* params,
    const struct SkipParams* skip,
    __global const uchar* block_empty,
    __global const uchar* dist,
    const struct GeoRay* g,
    uint i
) {
#if GEOMETRY
    if (g->acc.done) {
        return i;
    }
#endif
#if MODE == MODE_ISO
    // Asked at the last sample taken (i - 1; docs/LIGHTING.md section 3): the samples it lets
    // the ray jump over lie, with it, in cells holding no iso value, so on its side of every
    // v_k, and the bracket ending at the segment it lands on starts on that side. Segment 0 is
    // never skipped to.
    if (i == 0u) {
        return 0u;
    }
    return max(skip_to(params, skip, block_empty, dist, g->ray, g->span, i - 1u, g->n, g->acc.max_s), i);
#endif
    uint j = skip_to(params, skip, block_empty, dist, g->ray, g->span, i, g->n, g->acc.max_s);
#if GEOMETRY
    // Most probes find no skip: leave before the cap's segment search.
    if (j <= i) {
        return i;
    }
    // A layer behind the span's end is passed after the march, whatever the skip.
    float l = g->next_l;
    uint cap = l < g->span.y ? segment_of(g->span.x, PARAMS_DT(params), g->n, l) : g->n;
    return max(min(j, cap), i);
#else
    return j;
#endif
}

#if MODE == MODE_ISO

// Iso mode: the sample at t0 that opens the first bracket (model section 9), taken by setup
// for a ray that hits the box; it counts as a sample.
void iso_begin(const struct Params* params, VOLUME_T volume, struct GeoRay* g, uint* taken) {
    g->acc.max_s = march_sample(params, volume, g->ray.origin + g->span.x * g->ray.dir);
    *taken += 1u;
}

// Iso mode, segment i sampled at t (value s): the bracket from the previous sample (t0 for
// segment 0) to it holds a surface for every v_k whose sides (s >= v_k) differ. Each is
// refined; they are composited in order of t (ties in the order of k), transparent ones lit
// here, until one ends the ray (opaque, or T reaching the threshold): that one is not lit
// here but deferred to iso_shade (hit_t, hit_k), with (C, T) as they stand before it.
void iso_bracket(const struct Params* params, VOLUME_T volume SHADE_FN_PARAMS, struct GeoRay* g, uint i, float t, float s) {
    float left = i == 0u ? g->span.x : sample_t(params, g->span, i - 1u, g->ray.jitter_u);
    float prev = g->acc.max_s;
    g->acc.max_s = s;
    float ht[8];
    uint hk[8];
    uint nh = 0u;
    uint count = min(shp->n_iso, 8u);
    for (uint k = 0u; k < count; k += 1u) {
        float v = shp->iso[k].value;
        bool side_lo = prev >= v;
        if (side_lo != (s >= v)) {
            float th = iso_refine(params, shp, volume, g->ray, left, t, side_lo, v);
            // Insertion behind every hit at t <= th: ties keep the order of k.
            uint j = nh;
            while (j > 0u && ht[j - 1u] > th) {
                ht[j] = ht[j - 1u];
                hk[j] = hk[j - 1u];
                j -= 1u;
            }
            ht[j] = th;
            hk[j] = k;
            nh += 1u;
        }
    }
    for (uint j = 0u; j < nh; j += 1u) {
        __constant const struct GpuIso* iso = &shp->iso[hk[j]];
        float a = GPU_ISO_OPACITY(iso);
        g->surfaces += 1u;
        float trans = g->acc.trans * (1.0f - a);
        if (a >= 1.0f || 1.0f - trans >= PARAMS_TERMINATION(params)) {
            g->hit_t = ht[j];
            g->hit_k = hk[j];
            g->acc.done = true;
            return;
        }
        float3 x = g->ray.origin + ht[j] * g->ray.dir;
        float3 rgb = shade(params, volume SHADE_FN_ARGS, iso->color.xyz, x, g->ray.dir);
        g->acc.rgb += g->acc.trans * a * rgb;
        g->acc.trans = trans;
    }
}

// What a march of ray idx found for iso_shade: its deferred hit, if it found one, as (C, T)
// and (t, k) with the pixel appended to the compacted list; and its surfaces composited.
void iso_record(const struct GeoRay* g, size_t idx ISO_PARAMS) {
    if (g->hit_k != NO_HIT) {
        iso_hits[2u * idx] = (float4)(g->acc.rgb, g->acc.trans);
        iso_hits[2u * idx + 1u] = (float4)(g->hit_t, (float)g->hit_k, 0.0f, 0.0f);
        iso_list[atomic_inc(&iso_counts[0])] = (uint)idx;
    }
    if (g->surfaces > 0u) {
        atomic_add(&iso_counts[1], g->surfaces);
    }
}

#endif

// One sample at the midpoint of [pa, pb] over its length, into the accumulator; returns
// whether to probe the skip structure next (the sample's invisibility, or `probe` as it came
// for a saturated ray). Mode none keeps marching a saturated ray (the cost ERT saves) but
// composites no more.
bool march_piece(
    const struct Params* params,
    VOLUME_T volume,
    __global const float4* tf SHADE_FN_PARAMS,
    struct GeoRay* g,
    uint i,
    float pa,
    float pb,
    bool probe,
    uint* taken
) {
    float tm = point_in(pa, pb, g->ray.jitter_u);
    float s = march_sample(params, volume, g->ray.origin + tm * g->ray.dir);
    *taken += 1u;
    if (!g->acc.done) {
#if MODE == MODE_ISO
        // Every sample may be followed by empty cells: probe after each.
        iso_bracket(params, volume SHADE_FN_ARGS, g, i, tm, s);
        probe = true;
#elif LIT
        float3 x = g->ray.origin + tm * g->ray.dir;
        probe = composite_lit(params, volume, tf SHADE_FN_ARGS, &g->acc, s, pb - pa, x, g->ray.dir);
#else
        probe = composite_sample(params, tf, &g->acc, s, pb - pa);
#endif
#if MODE == MODE_MIP
        probe = probe && (i & (MIP_PROBE_EVERY - 1u)) == MIP_PROBE_EVERY - 1u;
#endif
    }
    return probe;
}

// Segment i. Plain: one sample at its midpoint. With geometry its pieces (the last segment
// ends at the opaque surface): cut at every layer and flip inside it, each kept piece sampled
// at its own midpoint over its own length; the layers at each piece's start pass first, and
// the sections entered are marked in *sections. `probe` comes in as the caller's, is set by a
// layer passed (true) and by each sample (its invisibility), and is returned: whether to probe
// the skip structure next. Samples add to *taken.
bool march_segment(
    const struct Params* params,
    VOLUME_T volume,
    __global const float4* tf SHADE_FN_PARAMS,
    struct GeoRay* g,
    uint i,
    bool probe,
    uint* taken,
    uint* sections
) {
    float dt = PARAMS_DT(params);
    float ta = seg_boundary(g->span.x, dt, i);
    float tb = fmin(ta + dt, g->span.y);
#if GEOMETRY
    tb = fmin(tb, g->t_end);
    float pa = ta;
    while (true) {
        probe = pass_marking(params, g, pa, probe, sections);
        if (stops(g)) {
            break;
        }
        float pb = fmin(tb, fmin(g->next_l, g->next_f));
        if (pb > pa && g->kept) {
            probe = march_piece(params, volume, tf SHADE_FN_ARGS, g, i, pa, pb, probe, taken);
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
#else
    return march_piece(params, volume, tf SHADE_FN_ARGS, g, i, ta, tb, probe, taken);
#endif
}

// The one march: segments [i, end) of the ray, through its layers and clip flips, with
// skipping (in_loop_skip: single pass probes the skip structure after an invisible sample or
// a layer; the multi-pass main stage leaves skipping to its intermediate stage) and
// termination. Returns the next segment; samples add to *taken, and with geometry each section
// the march enters is marked in *sections (bit k: section k, see section_bit).
//
// What the one form costs: nothing in a plain program, where every layer statement is
// compiled out and in_loop_skip is a literal at each call, folded once march_window is inlined
// into its kernel, so the loop is the plain loop of old. With geometry, every segment starts
// with pass_to at its boundary and a stop test, and march_segment's first piece passes that
// boundary again (two float comparisons, against the next layer and flip depths, passing
// nothing). Single pass always did both; the multi-pass main stage, which left the boundary to
// march_segment, now pays the first pass_to and stop test on top: two comparisons and a flag
// test per segment. Its section counts cost no more: the sections entered go into a private
// mask and stage_march counts them at its end, one atomic per section as before.
uint march_window(
    const struct Params* params,
    const struct SkipParams* skip,
    VOLUME_T volume,
    __global const float4* tf,
    __global const uchar* block_empty,
    __global const uchar* dist SHADE_FN_PARAMS,
    struct GeoRay* g,
    uint i,
    uint end,
    bool in_loop_skip,
    uint* taken,
    uint* sections
) {
    // Probe the skip structure only after an invisible sample: inside visible matter the next
    // cell is almost always visible too, and a probe costs a load.
    bool probe = true;
#if PREINT
    // Pre-integrated segments (docs/ACCURACY.md 2; plain composite rays only): segment k runs
    // from boundary t0 + k dt to the next (the last to t1) with s sampled at both ends; a
    // window, and a skip's landing segment, begin with a sample at their front boundary
    // (cpu/march.rs march_window_preint). skip_to asks at the front boundary.
    bool have_front = false;
    float s_f = 0.0f;
    while (i < end) {
#if SKIP_MODE >= SKIP_BLOCK
        if (in_loop_skip && probe && !g->acc.done) {
            uint j = skip_from(params, skip, block_empty, dist, g, i);
            if (j > i) {
                i = j;
                have_front = false;
                probe = false;
                continue;
            }
        }
#endif
        float ta = seg_boundary(g->span.x, PARAMS_DT(params), i);
        float tb = fmin(ta + PARAMS_DT(params), g->span.y);
        if (!have_front) {
            s_f = march_sample(params, volume, g->ray.origin + ta * g->ray.dir);
            *taken += 1u;
            have_front = true;
        }
        float s_b = march_sample(params, volume, g->ray.origin + tb * g->ray.dir);
        *taken += 1u;
        if (!g->acc.done) {
            probe = composite_preint(params, tf, &g->acc, s_f, s_b, tb - ta);
        }
        s_f = s_b;
        i += 1u;
        if (stops(g)) {
            break;
        }
    }
    return i;
#endif
    while (i < end) {
#if GEOMETRY
        // Layers at a segment's start pass before the skip probe, and a probe follows a layer
        // as it follows an invisible sample.
        probe = pass_marking(params, g, seg_boundary(g->span.x, PARAMS_DT(params), i), probe, sections);
        if (stops(g)) {
            break;
        }
#endif
#if SKIP_MODE >= SKIP_BLOCK
        if (in_loop_skip && probe) {
            uint j = skip_from(params, skip, block_empty, dist, g, i);
            if (j > i) {
                i = j;
                probe = false;
                continue;
            }
        }
#endif
        probe = march_segment(params, volume, tf SHADE_FN_ARGS, g, i, probe, taken, sections);
        i += 1u;
        if (stops(g)) {
            break;
        }
    }
    return i;
}

// Layers behind the march, then the opaque surface (alpha 1): the CPU's `finish` before the
// pixel. The first that reaches the threshold ends it. Plain: nothing.
void finish_layers(const struct Params* params, struct GeoRay* g) {
#if GEOMETRY
    if (g->acc.done) {
        return;
    }
    while (g->layer < g->n_layers && g->next_l < INFINITY) {
        composite_layer(params, &g->acc, layer_color(g, g->layer));
        g->layer += 1u;
        g->next_l = layer_at(g, g->layer);
        if (g->acc.done) {
            return;
        }
    }
    if (g->t_end < INFINITY) {
        composite_layer(params, &g->acc, layer_color(g, g->n_layers));
    }
#endif
}
