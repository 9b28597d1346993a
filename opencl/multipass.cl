//! multipass.cl: the thesis's multi-pass ray caster in OpenCL, twin of wgsl/ray_setup.wgsl,
//! wgsl/cull.wgsl, wgsl/intermediate.wgsl and wgsl/march_pass.wgsl (same kernel names, same
//! per-ray decisions): setup once, then per pass cull (candidate list), intermediate (skip,
//! resume pass, main list) and march_pass (the M-sample window). Needs common.h, skip.h and
//! multipass.h in front.
//!
//! How this differs from the wgpu path, and why: OpenCL 1.2 has no indirect dispatch, so there
//! are no begin_pass / list_args / main_args kernels. The host writes the pass index and the two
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
//! With -D GEOMETRY=1 (needs layers.h in front) every stage runs through the peel's layers,
//! twin of GeoRay::multi in backend/cpu.rs: setup cuts the ray's count at the opaque surface and
//! finishes a ray that misses the box through its layers and surface; the intermediate stage
//! first passes the layers at the ray's boundary (so the skip is read, and counted, in the
//! ray's section), then skips no further than the next layer's segment; the main stage marches
//! the window's segments piece by piece (layers.h's march_segment). Each stage also counts per
//! layer section (`section_counts`, two words a section: intermediate, main), and every
//! termination, wherever it happens, counts in frame->terminated.

// Every multi-pass kernel takes raycast's eight arguments, in raycast's order, then these four
// (with GEOMETRY, then raycast_layers' four and the per-section counts); backend::opencl sets
// them through one helper, so a kernel may ignore some (cull samples nothing). Twins: the
// bindings of wgsl/multipass.wgsl.
#define MULTIPASS_BASE_ARGS                                                                     \
    struct Params params, struct SkipParams skip, VOLUME_T volume, __global const float4* tf,   \
        __global const uchar* block_empty, __global const uchar* dist, __global float4* out_rgba, \
        __global uint4* counters, __global struct RayState* states, __global uint* lists,       \
        __global struct PassFrame* frame, __global uint* pass_counts
#if GEOMETRY
#define MULTIPASS_ARGS                                                                          \
    MULTIPASS_BASE_ARGS, uint n_layers, __global const float* layer_depth,                      \
        __global const float4* layer_rgba, __global const float* layer_clip,                    \
        __global uint* section_counts
#else
#define MULTIPASS_ARGS MULTIPASS_BASE_ARGS
#endif

// Setup stage: each ray's span and sample count, its initial state, and the pixel of rays that
// miss the box. Over every ray.
__kernel void ray_setup(MULTIPASS_ARGS) {
    uint id = (uint)get_global_id(0);
    if (id >= skip.misc.y) {
        return;
    }
    const struct Params* p = &params;
    struct Ray ray = ray_of(p, id);
    float2 span = setup_span(p, ray);
    uint n = march_count(p, span);
    struct Accum a = composite_init();
    struct RayState st;
    st.rgb[0] = a.rgb.x;
    st.rgb[1] = a.rgb.y;
    st.rgb[2] = a.rgb.z;
    st.trans = a.trans;
    st.span = span;
    st.max_s = a.max_s;
    st.flags = 0u;
    st.next = 0u;
    st.count = n;
    st.resume = 0u;
    st.main_pass = NO_RAY;
#if GEOMETRY
    // A ray that misses the box is finished here: its layers and surface, no pass. One that
    // hits it with nothing to march in front of the surface is finished by its first
    // intermediate visit (and counted there), as on the CPU.
    size_t plane = (size_t)p->image.x * (size_t)p->image.y;
    struct GeoRay g = geo_ray(p, ray, span, n, n_layers, plane, (size_t)id, layer_depth, layer_rgba, layer_clip);
    st.count = g.n;
    if (n > 0u) {
        st.flags = FLAG_HIT;
        geo_store(&g, &st, frame);
    } else {
        geo_finish_ray(p, tf, out_rgba, frame, id, &g, &st);
    }
#else
    if (n > 0u) {
        st.flags = FLAG_HIT;
    } else {
        finish_ray(p, tf, out_rgba, id, &st);
    }
#endif
    states[id] = st;
    counters[id] = (uint4)(1u, n > 0u ? 1u : 0u, 0u, 0u);
}

// The compute stand-in for the depth-bounds test: appends to the pass's candidate list every
// ray whose resume pass has come and that still has work. Mode none keeps saturated rays (the
// no-culling baseline); every other mode culls them (early ray termination). Over every ray,
// compaction only.
__kernel void cull(MULTIPASS_ARGS) {
    uint id = (uint)get_global_id(0);
    if (id >= skip.misc.y) {
        return;
    }
    struct RayState st = states[id];
    if (eligible(&st, frame->pass_index)) {
        lists[atomic_inc(&frame->list_len)] = id;
    }
}

// The thesis's intermediate pass: for each candidate, read the skip structure at its position
// and compute the pass in which its next possibly visible sample falls. A ray due in this pass
// goes to the main list; the others store their resume pass and are culled until then. A ray
// whose skip leaves the box is finished here. Over lists[0, list_len), or with naive dispatch
// (skip.misc.z = 1) over every ray, each checking for itself.
__kernel void intermediate(MULTIPASS_ARGS) {
    uint k = (uint)get_global_id(0);
    uint pass_index = frame->pass_index;
    uint rays = skip.misc.y;
    uint id = NO_RAY;
    if (skip.misc.z == 1u) {
        if (k < rays) {
            struct RayState cand = states[k];
            if (eligible(&cand, pass_index)) {
                id = k;
            }
        }
    } else if (k < frame->list_len) {
        id = lists[k];
    }
    if (id == NO_RAY) {
        return;
    }
    const struct Params* p = &params;
    struct RayState st = states[id];
    uint m = skip.blocks.w;
#if GEOMETRY
    struct GeoRay g = geo_load(p, id, &st, n_layers, layer_depth, layer_rgba, layer_clip);
    // The layers at the ray's boundary pass first, so the skip is read (and counted) in the
    // section the ray is in; a ray they saturate is finished uncounted. A saturated ray of mode
    // none skips nothing (skip_from).
    pass_to(p, &g, boundary(st.span.x, p->box_min.w, st.next));
    bool ends = stops(&g);
    if (!ends) {
        atomic_inc(&pass_counts[3u * pass_index]);
        atomic_inc(&section_counts[2u * g.layer]);
        st.next = skip_from(p, &skip, block_empty, dist, &g, st.next);
        ends = st.next >= g.n;
    }
    if (ends) {
        geo_finish_ray(p, tf, out_rgba, frame, id, &g, &st);
    } else {
        geo_store(&g, &st, frame);
        st.resume = st.next / m;
        if (st.resume == pass_index) {
            st.main_pass = pass_index;
            lists[rays + atomic_inc(&frame->main_len)] = id;
        }
    }
    states[id] = st;
#else
    atomic_inc(&pass_counts[3u * pass_index]);
    // Saturated rays (mode none only) skip nothing: they are marched as they are.
    uint next = st.next;
    if ((st.flags & FLAG_TERMINATED) == 0u) {
        next = skip_to(p, &skip, block_empty, dist, ray_of(p, id), st.span, st.next, st.count);
    }
    st.next = next;
    if (next >= st.count) {
        finish_ray(p, tf, out_rgba, id, &st);
    } else {
        st.resume = next / m;
        if (st.resume == pass_index) {
            st.main_pass = pass_index;
            lists[rays + atomic_inc(&frame->main_len)] = id;
        }
    }
    states[id] = st;
#endif
}

// The thesis's main pass: each ray of the main list takes its samples up to the end of this
// pass's M-sample window, at exactly the positions of single-pass rendering, and composites
// them front to back into its state. Over lists[rays, rays + main_len), or with naive dispatch
// over every ray, each checking main_pass for itself.
__kernel void march_pass(MULTIPASS_ARGS) {
    uint k = (uint)get_global_id(0);
    uint pass_index = frame->pass_index;
    uint rays = skip.misc.y;
    uint id = NO_RAY;
    if (skip.misc.z == 1u) {
        if (k < rays) {
            struct RayState cand = states[k];
            if (cand.main_pass == pass_index && (cand.flags & FLAG_FINISHED) == 0u) {
                id = k;
            }
        }
    } else if (k < frame->main_len) {
        id = lists[rays + k];
    }
    if (id == NO_RAY) {
        return;
    }
    const struct Params* p = &params;
    struct RayState st = states[id];
#if GEOMETRY
    struct GeoRay g = geo_load(p, id, &st, n_layers, layer_depth, layer_rgba, layer_clip);
    // The section the ray starts the pass in; march_segment counts those it enters.
    atomic_inc(&section_counts[2u * g.layer + 1u]);
    uint end = min((pass_index + 1u) * skip.blocks.w, g.n);
    uint i = st.next;
    uint taken = 0u;
    // The skip is read by the next intermediate stage, so the probe state is not kept.
    while (i < end) {
        march_segment(p, volume, tf, &g, i, false, &taken, section_counts);
        i += 1u;
        if (stops(&g)) {
            break;
        }
    }
    st.next = i;
    st.resume = pass_index + 1u;
    if (stops(&g) || i >= g.n) {
        geo_finish_ray(p, tf, out_rgba, frame, id, &g, &st);
    } else {
        geo_store(&g, &st, frame);
    }
    states[id] = st;
    atomic_inc(&pass_counts[3u * pass_index + 1u]);
    atomic_add(&pass_counts[3u * pass_index + 2u], taken);
#else
    struct Ray ray = ray_of(p, id);
    struct Accum acc = state_accum(&st);
    bool was_done = acc.done;
    uint end = min((pass_index + 1u) * skip.blocks.w, st.count);
    uint i = st.next;
    uint taken = 0u;
    float dt = p->box_min.w;
    while (i < end) {
        float ta = st.span.x + (float)i * dt;
        float tb = fmin(ta + dt, st.span.y);
        float s = march_sample(p, volume, ray.origin + (0.5f * (ta + tb)) * ray.dir);
        taken += 1u;
        if (!acc.done) {
            composite_sample(p, tf, &acc, s, tb - ta);
        }
        i += 1u;
        if (acc.done && SKIP_MODE != 0) {
            break;
        }
    }
    st.rgb[0] = acc.rgb.x;
    st.rgb[1] = acc.rgb.y;
    st.rgb[2] = acc.rgb.z;
    st.trans = acc.trans;
    st.max_s = acc.max_s;
    st.next = i;
    st.resume = pass_index + 1u;
    if (acc.done && !was_done) {
        st.flags |= FLAG_TERMINATED;
        atomic_inc(&frame->terminated);
    }
    if (i >= st.count || (acc.done && SKIP_MODE != 0)) {
        finish_ray(p, tf, out_rgba, id, &st);
    }
    states[id] = st;
    atomic_inc(&pass_counts[3u * pass_index + 1u]);
    atomic_add(&pass_counts[3u * pass_index + 2u], taken);
#endif
}
