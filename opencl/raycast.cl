//! raycast.cl: the single-pass OpenCL ray caster, twin of wgsl/raycast.wgsl: one work-item per
//! pixel runs the whole skeleton (setup, march, composite, finish) and stops at early
//! termination. Needs common.h in front (backend::opencl concatenates the two).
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
    VOLUME_T volume,
    __global const float4* tf,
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
    for (uint i = 0u; i < n; i++) {
        float ta = span.x + (float)i * dt;
        float tb = fmin(ta + dt, span.y);
        float s = march_sample(p, volume, ray.origin + (0.5f * (ta + tb)) * ray.dir);
        composite_sample(p, tf, &acc, s, tb - ta);
        taken += 1u;
        if (acc.done) {
            break;
        }
    }
    size_t idx = (size_t)gy * (size_t)w + (size_t)gx;
    out_rgba[idx] = (float4)(finish(p, tf, acc), 1.0f);
    counters[idx] = (uint4)(1u, n > 0u ? 1u : 0u, taken, acc.done ? 1u : 0u);
}

// Writes sizeof and member offsets of the structs shared with Rust, in the order of
// backend::opencl::LAYOUT_PROBE; tests/opencl_backend.rs compares them with offset_of!.
__kernel void layout_probe(__global uint* out) {
    if (get_global_id(0) != 0) {
        return;
    }
    struct Params q;
    struct WgCounters c;
    __private char* b = (__private char*)&q;
    __private char* cb = (__private char*)&c;
    out[0] = (uint)sizeof(struct Params);
    out[1] = (uint)((__private char*)&q.focus - b);
    out[2] = (uint)((__private char*)&q.right - b);
    out[3] = (uint)((__private char*)&q.up - b);
    out[4] = (uint)((__private char*)&q.forward - b);
    out[5] = (uint)((__private char*)&q.box_min - b);
    out[6] = (uint)((__private char*)&q.box_max - b);
    out[7] = (uint)((__private char*)&q.background - b);
    out[8] = (uint)((__private char*)&q.norm - b);
    out[9] = (uint)((__private char*)&q.dims - b);
    out[10] = (uint)((__private char*)&q.image - b);
    out[11] = (uint)sizeof(struct WgCounters);
    out[12] = (uint)((__private char*)&c.rays - cb);
    out[13] = (uint)((__private char*)&c.hits - cb);
    out[14] = (uint)((__private char*)&c.samples - cb);
    out[15] = (uint)((__private char*)&c.terminated - cb);
    out[16] = (uint)sizeof(uint4);
}
