//! raycast.cl: the single-pass OpenCL ray caster, twin of wgsl/raycast.wgsl: one work-item per
//! pixel runs the whole skeleton (setup, march, composite, finish) and stops at early
//! termination. Needs common.h in front (backend::opencl concatenates the two).
//!
//! Counters: each work-item writes its own uint4 (rays, hits, samples, terminated), the host
//! sums them in u64. No global atomics (one contended address per counter), no work-group
//! barrier (on PoCL a barrier splits the kernel into work-item loops), and no u32 overflow: one
//! ray takes at most ceil(sqrt(3) * 2048 / MIN_STEP) ~ 3.5e6 samples.
//!
//! Filter paths, measured on PoCL 3.1 (pthread, 2 cores of a Xeon, AVX-512), 256x256 image of
//! the 128^3 f32 shepp-logan phantom, composite, step 0.5, debug host build (kernel code is
//! compiled by PoCL at -O3 either way), median of 5 frames of kernel time:
//!   EXACT_FILTER=1 (f32 buffer, eight loads blended in the kernel): ~MEASURED_EXACT ms
//!   EXACT_FILTER=0 (image3d_t, read_imagef with CLK_FILTER_LINEAR):    ~MEASURED_HW ms
//! PoCL has no texture unit: read_imagef is a software routine that decodes the channel format
//! and the sampler's addressing and filter mode at run time on every call, and it is an opaque
//! call that stops PoCL's work-group vectoriser; the buffer path is eight plain loads and seven
//! mixes that inline and vectorise. `Filter::Hardware` (the default) maps to EXACT_FILTER=0
//! (the image) on every device, as the wgpu path does, since on a GPU the texture unit is the
//! fast one; on PoCL choose `filter = "exact"` for speed.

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
