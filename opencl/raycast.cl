//! raycast.cl: the single-pass OpenCL ray caster, twin of wgsl/raycast.wgsl: one work-item per
//! pixel runs the whole skeleton (setup, march, composite, finish). Needs common.h, skip.h,
//! (for the layout probe) multipass.h and (for raycast_layers) layers.h in front;
//! backend::opencl concatenates them. With a skip structure (block, nn-*) it skips empty space
//! inside the loop; mode none keeps marching a saturated ray without compositing (the cost
//! early termination saves) and counts those samples; every other mode stops there.
//!
//! Counters: each work-item writes its own uint4 (rays, hits, samples, terminated), the host
//! sums them in u64. No global atomics (one contended address per counter), no work-group
//! barrier (on PoCL a barrier splits the kernel into work-item loops), and no u32 overflow: one
//! ray takes ceil(diagonal / step) samples, 3.5e6 for a 2048^3 volume at MIN_STEP, far below 2^32.
//!
//! Filter paths on PoCL 3.1 (pthread device, 2 shared cores of a Xeon with AVX-512), 256x256
//! image of the 128^3 f32 shepp-logan phantom, composite, step 0.5, kernel time from event
//! profiling, median of 12 frames alternating the two paths, two runs under load from other
//! work (tests/opencl_backend.rs::filter_paths_timing):
//!   EXACT_FILTER=1 (f32 buffer, eight loads blended here):          1.2 s, 1.5 s
//!   EXACT_FILTER=0 (image3d_t, read_imagef with CLK_FILTER_LINEAR): 1.6 s, 2.1 s
//! so the buffer path is 1.35-1.4x faster on PoCL. PoCL has no texture unit: its read_imagef is a
//! software routine (lib/kernel/read_image.cl) that, per call, applies the sampler's addressing
//! and filter modes at run time and, for each of the eight texels, reads the image descriptor,
//! branches on channel order, element size and data type and builds a float4 (four channels for
//! one CL_R value). The buffer path is eight plain float loads and seven scalar mixes.
//! The two agree to f32 rounding on PoCL (its filter weights are full f32).
//! `Filter::Hardware`, the default, maps to EXACT_FILTER=0 (the image) on every device, as on
//! the wgpu path: on a GPU the texture unit is the fast one. On PoCL, `filter = "exact"` is both
//! faster and the same image.

__kernel void raycast(
    struct Params params,
    struct SkipParams skip,
    VOLUME_T volume,
    __global const float4* tf,
    __global const uchar* block_empty,
    __global const uchar* dist,
    __global float4* out_rgba,
    __global uint4* counters
) {
    uint gx = (uint)get_global_id(0);
    uint gy = (uint)get_global_id(1);
    uint w = params.image.x;
    uint h = params.image.y;
    // The global size is rounded up to whole work-groups.
    if (gx >= w || gy >= h) {
        return;
    }
    const struct Params* p = &params;
    struct Ray ray = setup_ray(p, gx, gy);
    float2 span = setup_span(p, ray);
    uint n = march_count(p, span);
    struct Accum acc = composite_init();
    uint taken = 0u;
    float dt = p->box_min.w;
    uint i = 0u;
    // Probe the skip structure only after an invisible sample: inside visible matter the next
    // cell is almost always visible too, and a probe costs a load.
    bool probe = true;
    while (i < n) {
#if SKIP_MODE >= 2
        if (probe) {
            uint j = skip_to(p, &skip, block_empty, dist, ray, span, i, n);
            if (j > i) {
                i = j;
                probe = false;
                continue;
            }
        }
#endif
        float ta = span.x + (float)i * dt;
        float tb = fmin(ta + dt, span.y);
        float s = march_sample(p, volume, ray.origin + (0.5f * (ta + tb)) * ray.dir);
        taken += 1u;
        // Mode none keeps marching a saturated ray (the cost ERT saves) but composites no more.
        if (!acc.done) {
            probe = composite_sample(p, tf, &acc, s, tb - ta);
        }
        if (acc.done && SKIP_MODE != 0) {
            break;
        }
        i += 1u;
    }
    size_t idx = (size_t)gy * (size_t)w + (size_t)gx;
    out_rgba[idx] = (float4)(finish(p, tf, acc), 1.0f);
    counters[idx] = (uint4)(1u, n > 0u ? 1u : 0u, taken, acc.done ? 1u : 0u);
}

#if GEOMETRY
// The single-pass ray caster through geometry layers (docs/GEOMETRY.md sections 5 and 8), twin
// of GeoRay::single and GeoRay::finish in backend/cpu.rs (the helpers are layers.h's): the
// segments of `raycast` (same positions), cut at every layer and clip flip inside them into
// pieces, each kept piece sampled at its own midpoint over its own length; layers composite
// when reached, then those behind the march and the opaque surface. Layers at a segment's start
// pass before the skip probe, and a probe follows a layer as it follows an invisible sample; a
// skip stops at the next layer's segment. The arguments are raycast's, then the peel's output
// (`GpuLayers` layout, see layers.h).
__kernel void raycast_layers(
    struct Params params,
    struct SkipParams skip,
    VOLUME_T volume,
    __global const float4* tf,
    __global const uchar* block_empty,
    __global const uchar* dist,
    __global float4* out_rgba,
    __global uint4* counters,
    uint n_layers,
    __global const float* layer_depth,
    __global const float4* layer_rgba,
    __global const float* layer_clip
) {
    uint gx = (uint)get_global_id(0);
    uint gy = (uint)get_global_id(1);
    uint w = params.image.x;
    uint h = params.image.y;
    if (gx >= w || gy >= h) {
        return;
    }
    const struct Params* p = &params;
    size_t plane = (size_t)w * (size_t)h;
    size_t idx = (size_t)gy * (size_t)w + (size_t)gx;
    struct Ray ray = setup_ray(p, gx, gy);
    float2 span = setup_span(p, ray);
    uint n = march_count(p, span);
    struct GeoRay g = geo_ray(p, ray, span, n, n_layers, plane, idx, layer_depth, layer_rgba, layer_clip);
    uint taken = 0u;
    float dt = p->box_min.w;
    uint i = 0u;
    bool probe = true;
    while (i < g.n) {
        if (pass_to(p, &g, boundary(span.x, dt, i))) {
            probe = true;
        }
        if (stops(&g)) {
            break;
        }
#if SKIP_MODE >= 2
        // (Without a skip structure skip_from returns i: nothing to probe.)
        if (probe) {
            uint j = skip_from(p, &skip, block_empty, dist, &g, i);
            if (j > i) {
                i = j;
                probe = false;
                continue;
            }
        }
#endif
        probe = march_segment(p, volume, tf, &g, i, probe, &taken, (__global uint*)0);
        if (stops(&g)) {
            break;
        }
        i += 1u;
    }
    finish_layers(p, &g);
    out_rgba[idx] = (float4)(finish(p, tf, g.acc), 1.0f);
    counters[idx] = (uint4)(1u, n > 0u ? 1u : 0u, taken, g.acc.done ? 1u : 0u);
}
#endif

// Writes sizeof and member offsets of the structs shared with Rust, in the order of
// backend::opencl::LAYOUT_PROBE; tests/opencl_backend.rs compares them with offset_of!.
#define PROBE_OFFSET(var, member) ((uint)((__private char*)&var.member - (__private char*)&var))
__kernel void layout_probe(__global uint* out) {
    if (get_global_id(0) != 0) {
        return;
    }
    struct Params q;
    struct WgCounters c;
    struct SkipParams sk;
    struct RayState rs;
    struct PassFrame pf;
    out[0] = (uint)sizeof(struct Params);
    out[1] = PROBE_OFFSET(q, focus);
    out[2] = PROBE_OFFSET(q, right);
    out[3] = PROBE_OFFSET(q, up);
    out[4] = PROBE_OFFSET(q, forward);
    out[5] = PROBE_OFFSET(q, box_min);
    out[6] = PROBE_OFFSET(q, box_max);
    out[7] = PROBE_OFFSET(q, background);
    out[8] = PROBE_OFFSET(q, norm);
    out[9] = PROBE_OFFSET(q, dims);
    out[10] = PROBE_OFFSET(q, image);
    out[11] = (uint)sizeof(struct WgCounters);
    out[12] = PROBE_OFFSET(c, rays);
    out[13] = PROBE_OFFSET(c, hits);
    out[14] = PROBE_OFFSET(c, samples);
    out[15] = PROBE_OFFSET(c, terminated);
    out[16] = (uint)sizeof(uint4);
    out[17] = (uint)sizeof(struct SkipParams);
    out[18] = PROBE_OFFSET(sk, cells);
    out[19] = PROBE_OFFSET(sk, blocks);
    out[20] = PROBE_OFFSET(sk, misc);
    out[21] = (uint)sizeof(struct RayState);
    out[22] = PROBE_OFFSET(rs, rgb);
    out[23] = PROBE_OFFSET(rs, trans);
    out[24] = PROBE_OFFSET(rs, span);
    out[25] = PROBE_OFFSET(rs, max_s);
    out[26] = PROBE_OFFSET(rs, flags);
    out[27] = PROBE_OFFSET(rs, next);
    out[28] = PROBE_OFFSET(rs, count);
    out[29] = PROBE_OFFSET(rs, resume);
    out[30] = PROBE_OFFSET(rs, main_pass);
    out[31] = (uint)sizeof(struct PassFrame);
    out[32] = PROBE_OFFSET(pf, pass_index);
    out[33] = PROBE_OFFSET(pf, list_len);
    out[34] = PROBE_OFFSET(pf, main_len);
    out[35] = PROBE_OFFSET(pf, terminated);
}
