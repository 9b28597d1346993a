//! multipass.cl: the thesis's multi-pass ray caster in OpenCL, twin of wgsl/ray_setup.wgsl,
//! wgsl/cull.wgsl, wgsl/intermediate.wgsl and wgsl/march_pass.wgsl (same kernel names, same
//! per-ray decisions): setup once, then per pass cull (candidate list), intermediate (skip,
//! resume pass, main list) and march_pass (the M-sample window). Each kernel picks its ray and
//! runs that stage's one per-ray body (stage_setup, stage_intermediate, stage_march); the main
//! stage's march is march.h's march_window over the pass's window. Needs common.h, skip.h,
//! multipass.h and march.h in front.
//!
//! How this differs from the wgpu path, and why: OpenCL 1.2 has no indirect dispatch, so the
//! appends cannot size the next launch as wgpu's do (its per-pass arguments, grown by
//! atomicMax in multipass.wgsl). The host writes the pass index and the two
//! list lengths into `frame` at the start of a pass and, with compaction, reads back list_len
//! after cull and main_len after intermediate (small blocking reads) to size the next launch;
//! an empty list launches nothing. Launches are rounded up to whole work-groups of
//! LINEAR_WORKGROUP (64) and each work-item checks its index against the list length, which is
//! what wgpu's indirect dispatch of ceil(len / 64) groups does too (a launch of exactly `len`
//! work-items would leave the work-group size to the runtime, which picks tiny groups for an
//! awkward length). OpenCL global sizes are size_t, so there is no 65535-group fold into y.
//! Counts: one global atomic per work-item instead of the WGSL's per-work-group reduction (a
//! work-group barrier splits a PoCL kernel into work-item loops, see raycast.cl); the sums are
//! the same. ray_setup writes its rays / hits as one uint4 per ray, like raycast.
//!
//! With -D GEOMETRY=1 every stage runs through the peel's layers (the stage bodies' lines under
//! `#if GEOMETRY`), twin of GeoRay::march_passes in backend/cpu/march.rs: setup cuts the ray's count at the
//! opaque surface and finishes a ray that misses the box through its layers and surface; the
//! intermediate stage first passes the layers at the ray's boundary (so the skip is read, and
//! counted, in the ray's section), then skips no further than the next layer's segment; the
//! main stage marches the window's segments piece by piece (march.h's march_segment). Each
//! stage also counts per layer section (`section_counts`, two words a section: intermediate,
//! main), and every termination, wherever it happens, counts in frame->terminated.
//!
//! Lit and iso frames (shade.h) take its arguments last. Iso: setup takes the sample at t0
//! (kept in RayState.max_s, the last sample's s), the intermediate stage asks the skip
//! structure at the ray's last sample (march.h's skip_from), and the main stage records the
//! hit of a surface that ended the ray for iso_shade, which the host runs after the last pass.

// Every multi-pass kernel takes raycast's eight arguments, in raycast's order, then these four
// (with GEOMETRY, then raycast's layer arguments and the per-section counts);
// backend::opencl::program sets them through one helper, so a kernel may ignore some (cull
// samples nothing). The stage bodies take the same list (MULTIPASS_ARGS) and are called with
// the kernel's own arguments (MULTIPASS_NAMES). Twins: the bindings of wgsl/multipass.wgsl.
#define MULTIPASS_BASE_ARGS                                                                     \
    struct Params params, struct SkipParams skip, VOLUME_T volume, __global const float4* tf,   \
        __global const uchar* block_empty, __global const uchar* dist, __global float4* out_rgba, \
        __global uint4* counters, __global struct RayState* states, __global uint* lists,       \
        __global struct PassFrame* frame, __global uint* pass_counts
#define MULTIPASS_BASE_NAMES                                                                    \
    params, skip, volume, tf, block_empty, dist, out_rgba, counters, states, lists, frame, pass_counts
// Lit and iso frames add shade.h's arguments last (SHADE_PARAMS; empty for an unlit one).
#if GEOMETRY
#define MULTIPASS_ARGS MULTIPASS_BASE_ARGS LAYER_PARAMS, __global uint* section_counts SHADE_PARAMS
#define MULTIPASS_NAMES MULTIPASS_BASE_NAMES LAYER_ARGS, section_counts SHADE_ARGS
#else
#define MULTIPASS_ARGS MULTIPASS_BASE_ARGS SHADE_PARAMS
#define MULTIPASS_NAMES MULTIPASS_BASE_NAMES SHADE_ARGS
#endif

// ---- a ray's state between kernels ---------------------------------------------------------

// With geometry RayState.flags also holds the march state, above multipass.h's bits 0..2: bit
// 4 is set while the clip state is "not kept" (so a fresh state of 0 is kept), bits 8..15 are
// the layers passed (the ray's section, <= N <= 16) and bits 16..23 the flips applied (<= N).
// The same bits as wgsl/stages.wgsl (whose bit 3 is the fragment path's), so the
// state stays layout::RayState's 48 bytes on both.
#define INDEX_MASK 0xffu

// The ray `id` of a multi-pass frame from its stored state (accumulator, span, count; with
// geometry section, flips and clip state); n is the stored count, already cut at the opaque
// surface.
struct GeoRay geo_resume(const struct Params* params, uint id, const struct RayState* st LAYER_PARAMS) {
    struct GeoRay g = geo_begin(params, ray_of(params, id), st->span, 0u, (size_t)id LAYER_ARGS);
    g.n = st->count;
    g.acc = state_accum(st);
#if GEOMETRY
    g.layer = (st->flags >> LAYER_SHIFT) & INDEX_MASK;
    g.flip = (st->flags >> FLIP_SHIFT) & INDEX_MASK;
    g.kept = (st->flags & FLAG_UNKEPT) == 0u;
    g.next_l = layer_at(&g, g.layer);
    g.next_f = flip_at(&g, g.flip);
#endif
    return g;
}

// Stores the ray's march state into st; a ray that reached the threshold since it was loaded
// counts one termination of the frame (wherever it happened: a sample, a layer, the surface).
void geo_store(const struct GeoRay* g, struct RayState* st, __global struct PassFrame* frame) {
    st->rgb.xyz = g->acc.rgb;
    RAY_STATE_TRANS(st) = g->acc.trans;
    st->max_s = g->acc.max_s;
#if GEOMETRY
    st->flags = (st->flags & (FLAG_HIT | FLAG_TERMINATED | FLAG_FINISHED)) | (g->kept ? 0u : FLAG_UNKEPT)
                | ((g->layer & INDEX_MASK) << LAYER_SHIFT) | ((g->flip & INDEX_MASK) << FLIP_SHIFT);
#endif
    if (g->acc.done && (st->flags & FLAG_TERMINATED) == 0u) {
        st->flags |= FLAG_TERMINATED;
        atomic_inc(&frame->terminated);
    }
}

// The end of a multi-pass ray: its remaining layers and surface, its state, its pixel.
void finish_ray(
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
    out_rgba[id] = (float4)(finish(params, tf, g->acc), 1.0f);
    st->flags |= FLAG_FINISHED;
}

// ---- the stages, per ray -------------------------------------------------------------------

// Setup stage: the ray's span and sample count (with geometry cut at the opaque surface), its
// initial state, and the pixel of a ray that misses the box (with geometry through its layers
// and surface), which takes no pass. One that hits the box with nothing to march in front of
// the surface is finished by its first intermediate visit (and counted there), as on the CPU.
void stage_setup(uint id, MULTIPASS_ARGS) {
    const struct Params* p = &params;
    struct Ray ray = ray_of(p, id);
    float2 span = setup_span(p, ray);
    uint n = march_count(p, span);
    struct GeoRay g = geo_begin(p, ray, span, n, (size_t)id LAYER_ARGS);
    struct RayState st;
    st.span = span;
    st.flags = 0u;
    st.next = 0u;
    st.count = g.n;
    st.resume = 0u;
    st.main_pass = NO_RAY;
    // Iso: the sample at t0 (it counts in the frame's samples, not in a pass's).
    uint taken = 0u;
    if (n > 0u) {
#if MODE == MODE_ISO
        iso_begin(p, volume, &g, &taken);
#endif
        st.flags = FLAG_HIT;
        geo_store(&g, &st, frame);
    } else {
        finish_ray(p, tf, out_rgba, frame, id, &g, &st);
    }
    states[id] = st;
    counters[id] = (uint4)(1u, n > 0u ? 1u : 0u, taken, 0u);
}

// The thesis's intermediate stage: read the skip structure at the ray's position and compute
// the pass in which its next possibly visible sample falls. A ray due in this pass goes to the
// main list; the others store their resume pass and are culled until then. A ray whose skip
// leaves the box (with geometry: reaches its opaque surface) is finished here.
void stage_intermediate(uint id, uint pass_index, MULTIPASS_ARGS) {
    const struct Params* p = &params;
    struct RayState st = states[id];
    struct GeoRay g = geo_resume(p, id, &st LAYER_ARGS);
    bool ends = false;
#if GEOMETRY
    // The layers at the ray's boundary pass first, so the skip is read (and counted) in the
    // section the ray is in; a ray they saturate is finished uncounted.
    pass_to(p, &g, seg_boundary(g.span.x, PARAMS_DT(p), st.next));
    ends = stops(&g);
#endif
    if (!ends) {
        atomic_inc(&pass_counts[3u * pass_index]);
#if GEOMETRY
        atomic_inc(&section_counts[2u * g.layer]);
#endif
        // A saturated ray is a candidate only in mode none, which skips nothing (skip_to): it
        // is marched as it is.
        st.next = skip_from(p, &skip, block_empty, dist, &g, st.next);
        ends = st.next >= g.n;
    }
    if (ends) {
        finish_ray(p, tf, out_rgba, frame, id, &g, &st);
    } else {
#if GEOMETRY
        // The layers and flips passed above (a plain ray's state is as it was loaded).
        geo_store(&g, &st, frame);
#endif
        st.resume = st.next / SKIP_PARAMS_PASS_SAMPLES(&skip);
        if (st.resume == pass_index) {
            st.main_pass = pass_index;
            lists[skip.rays + atomic_inc(&frame->main_len)] = id;
        }
    }
    states[id] = st;
}

// The thesis's main stage: the ray takes its samples up to the end of this pass's M-sample
// window, at exactly the positions of single-pass rendering, and composites them front to
// back into its state. The skip is read by the next intermediate stage: no probe here.
void stage_march(uint id, uint pass_index, MULTIPASS_ARGS) {
    const struct Params* p = &params;
    struct RayState st = states[id];
    struct GeoRay g = geo_resume(p, id, &st LAYER_ARGS);
    uint sections = 0u;
#if GEOMETRY
    // The section the ray starts the pass in; march_window marks those it enters.
    sections = section_bit(g.layer);
#endif
    uint end = min((pass_index + 1u) * SKIP_PARAMS_PASS_SAMPLES(&skip), g.n);
    uint taken = 0u;
    uint i = march_window(p, &skip, volume, tf, block_empty, dist SHADE_FN_ARGS, &g, st.next, end, false, &taken, &sections);
#if MODE == MODE_ISO
    // A surface that ended the ray in this window (found once: a saturated ray composites no
    // more), and the surfaces composited; iso_shade runs after the last pass.
    iso_record(&g, (size_t)id ISO_ARGS);
#endif
    st.next = i;
    st.resume = pass_index + 1u;
    if (stops(&g) || i >= g.n) {
        finish_ray(p, tf, out_rgba, frame, id, &g, &st);
    } else {
        geo_store(&g, &st, frame);
    }
    states[id] = st;
    atomic_inc(&pass_counts[3u * pass_index + 1u]);
    atomic_add(&pass_counts[3u * pass_index + 2u], taken);
#if GEOMETRY
    // One main visit in each section the window entered (a ray enters each at most once).
    for (uint k = 0u; sections != 0u; k += 1u, sections >>= 1) {
        if ((sections & 1u) != 0u) {
            atomic_inc(&section_counts[2u * k + 1u]);
        }
    }
#endif
}

// ---- kernels -------------------------------------------------------------------------------

// The ray work-item k of a list stage takes: with naive dispatch (skip.naive = 1) ray k
// itself, if it is due (main_list: its main pass is this one; else a candidate of this pass), each
// ray checking for itself; else entry k of the pass's candidate list (lists[0, list_len)) or
// main list (lists[rays, rays + main_len)). NO_RAY for none.
uint stage_ray(uint k, bool main_list, uint pass_index, const struct SkipParams* skip, __global const struct RayState* states,
               __global const uint* lists, __global const struct PassFrame* frame) {
    uint rays = skip->rays;
    if (skip->naive == 1u) {
        if (k >= rays) {
            return NO_RAY;
        }
        struct RayState cand = states[k];
        bool due = main_list ? cand.main_pass == pass_index && (cand.flags & FLAG_FINISHED) == 0u : eligible(&cand, pass_index);
        return due ? k : NO_RAY;
    }
    if (main_list) {
        return k < frame->main_len ? lists[rays + k] : NO_RAY;
    }
    return k < frame->list_len ? lists[k] : NO_RAY;
}

// Over every ray.
__kernel void ray_setup(MULTIPASS_ARGS) {
    uint id = (uint)get_global_id(0);
    if (id < skip.rays) {
        stage_setup(id, MULTIPASS_NAMES);
    }
}

// The compute stand-in for the depth-bounds test: appends to the pass's candidate list every
// ray whose resume pass has come and that still has work. Mode none keeps saturated rays (the
// no-culling baseline); every other mode culls them (early ray termination). Over every ray,
// compaction only.
__kernel void cull(MULTIPASS_ARGS) {
    uint id = (uint)get_global_id(0);
    if (id >= skip.rays) {
        return;
    }
    struct RayState st = states[id];
    if (eligible(&st, frame->pass_index)) {
        lists[atomic_inc(&frame->list_len)] = id;
    }
}

// Over the candidate list, or with naive dispatch over every ray (stage_ray).
__kernel void intermediate(MULTIPASS_ARGS) {
    uint pass_index = frame->pass_index;
    uint id = stage_ray((uint)get_global_id(0), false, pass_index, &skip, states, lists, frame);
    if (id != NO_RAY) {
        stage_intermediate(id, pass_index, MULTIPASS_NAMES);
    }
}

// Over the main list, or with naive dispatch over every ray (stage_ray).
__kernel void march_pass(MULTIPASS_ARGS) {
    uint pass_index = frame->pass_index;
    uint id = stage_ray((uint)get_global_id(0), true, pass_index, &skip, states, lists, frame);
    if (id != NO_RAY) {
        stage_march(id, pass_index, MULTIPASS_NAMES);
    }
}
