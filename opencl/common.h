//! common.h: what the OpenCL ray caster shares with wgsl/common.wgsl: the frame parameters and the
//! phases of the ray-march skeleton (setup, march, composite, finish), named as in the WGSL.
//!
//! Limits: OpenCL C 1.2 (no generic address space, no images in structs), so every phase takes
//! the frame's `params` and, where it reads them, the volume and the TF table as arguments.
//! Features are `-D MODE=<0..3>`, `-D EXACT_FILTER=<0|1>`, `-D SKIP_MODE=<0..5>`, `-D LIGHTS=n`
//! and `-D GRADIENT=<0|1>` from `layout::FeatureKey` (`backend::opencl::build_options`), so a
//! program compiles in only what its scene uses (MODE 3, iso, composites in shade.h and march.h,
//! not here). `backend::opencl::program` concatenates this file, shade.h, skip.h, multipass.h,
//! march.h, raycast.cl, multipass.cl, peel.cl and gradient.cl (`PROGRAM_FILES`, include_str!,
//! one program string), so the binary needs no kernel files at run time; these files are the
//! source.

// Contraction to fma would round differently from the WGSL path and the CPU reference.
#pragma OPENCL FP_CONTRACT OFF

#ifndef MODE
#error "MODE must be given: -D MODE=<0..3> (0 composite, 1 mip, 2 xray, 3 iso; FeatureKey::mode_id)"
#endif
#ifndef EXACT_FILTER
#error "EXACT_FILTER must be given: -D EXACT_FILTER=<0|1> (FeatureKey::filter)"
#endif
#ifndef GEOMETRY
// -D GEOMETRY=1 compiles in the peel (peel.cl) and the layer statements of the march (march.h)
// and of the kernels; scenes without meshes or clips build without it, so their kernels are the
// ones they always were.
#define GEOMETRY 0
#endif
#ifndef SKIP_MODE
#error "SKIP_MODE must be given: -D SKIP_MODE=<0..5> (0 none, 1 ert, 2 block, 3 nn-omni, 4 nn-octant, 5 nn-view; SkipMode::id)"
#endif

#if EXACT_FILTER
// Texel values (the wgpu upload's, as f32), x fastest; blended by texel_exact.
#define VOLUME_T __global const float*
#else
#define VOLUME_T __read_only image3d_t
// The texture unit's trilinear filter with clamp to edge: model section 2 in hardware.
__constant sampler_t volume_sampler = CLK_NORMALIZED_COORDS_TRUE | CLK_ADDRESS_CLAMP_TO_EDGE | CLK_FILTER_LINEAR;
#endif

// Opacity cap for X-ray's optical depth, so that an opaque TF entry has a finite sigma.
#define XRAY_ALPHA_MAX 0.999999f
#define BIG 3.0e38f

#ifndef JITTER
#define JITTER 0
#endif
#ifndef PREINT
#define PREINT 0
#endif

struct Ray {
    float3 origin;
    float3 dir;
    // The eye's parameter on this ray: the segment is clipped to t >= t_eye.
    float t_eye;
    // The pixel's jitter offset u in [0, 1) (0.5 without jitter; docs/ACCURACY.md 3).
    float jitter_u;
};

// The stated hash of (pixel, seed): PCG's RXS-M-XS output permutation of px + 0x9E3779B9 py
// + 0x85EBCA6B seed (scene::accuracy::jitter_hash, word for word).
uint jitter_hash(uint px, uint py, uint seed) {
    uint x = px + py * 0x9E3779B9u + seed * 0x85EBCA6Bu;
    uint state = x * 747796405u + 2891336453u;
    uint word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}

// Where the sample of a segment (or geometry piece) [ta, tb] sits: its midpoint, or
// ta + u (tb - ta) under jitter.
float point_in(float ta, float tb, float u) {
#if JITTER
    return ta + u * (tb - ta);
#else
    return 0.5f * (ta + tb);
#endif
}

// ---- setup ---------------------------------------------------------------------------------

// The ray through pixel (px, py), starting near the box (see camera.rs: q + D (x r + y u)).
struct Ray setup_ray(const struct Params* params, uint px, uint py) {
    float w = (float)params->image.x;
    float h = (float)params->image.y;
    float x = (2.0f * ((float)px + 0.5f) / w - 1.0f) * PARAMS_TAN_X(params);
    float y = (1.0f - 2.0f * ((float)py + 0.5f) / h) * PARAMS_TAN_Y(params);
    float3 lateral = x * params->right.xyz + y * params->up.xyz;
    float d = PARAMS_FOCUS_DIST(params);
    struct Ray ray;
#if JITTER
    ray.jitter_u = (float)(jitter_hash(px, py, params->jitter_seed) >> 8u) * (1.0f / 16777216.0f);
#else
    ray.jitter_u = 0.5f;
#endif
    if (PARAMS_ORTHO(params) > 0.5f) {
        ray.origin = params->focus.xyz + lateral;
        ray.dir = params->forward.xyz;
        ray.t_eye = -d;
        return ray;
    }
    float3 dir = params->forward.xyz + lateral;
    float len = length(dir);
    ray.origin = params->focus.xyz + d * lateral;
    ray.dir = dir / len;
    ray.t_eye = -d * len;
    return ray;
}

// One axis of setup_span; false when the ray runs parallel to this slab outside it. (OpenCL C
// has no portable dynamic vector indexing, so the WGSL loop over axes is three calls.)
bool span_axis(float o, float dd, float lo, float hi, float* t0, float* t1) {
    if (fabs(dd) < 1e-30f) {
        return !(o < lo || o > hi);
    }
    float inv = 1.0f / dd;
    float ta = (lo - o) * inv;
    float tb = (hi - o) * inv;
    *t0 = fmax(*t0, fmin(ta, tb));
    *t1 = fmin(*t1, fmax(ta, tb));
    return true;
}

// Entry and exit parameters of the ray in the box (exit <= entry: miss). A direction component
// of zero is tested as a slab containment, so 0 * inf never makes a NaN.
float2 setup_span(const struct Params* params, struct Ray ray) {
    float t0 = ray.t_eye;
    float t1 = BIG;
    if (!span_axis(ray.origin.x, ray.dir.x, params->box_min.x, params->box_max.x, &t0, &t1)
        || !span_axis(ray.origin.y, ray.dir.y, params->box_min.y, params->box_max.y, &t0, &t1)
        || !span_axis(ray.origin.z, ray.dir.z, params->box_min.z, params->box_max.z, &t0, &t1)) {
        return (float2)(1.0f, 0.0f);
    }
    return (float2)(t0, t1);
}

// Number of samples on a span: ceil(length / dt); the last segment may be shorter.
uint march_count(const struct Params* params, float2 span) {
    if (!(span.y > span.x)) {
        return 0u;
    }
    return (uint)ceil((span.y - span.x) / PARAMS_DT(params));
}

// ---- march ---------------------------------------------------------------------------------

#if EXACT_FILTER
// Trilinear blend of eight texel loads in f32, clamped to the outermost voxel centres (model 2).
float texel_exact(const struct Params* params, VOLUME_T volume, float3 uvw) {
    int3 n = convert_int3(params->dims.xyz);
    float3 g = clamp(uvw * convert_float3(n) - 0.5f, (float3)(0.0f), convert_float3(n - 1));
    int3 i0 = clamp(convert_int3(floor(g)), (int3)(0), max(n - 2, (int3)(0)));
    int3 i1 = min(i0 + 1, n - 1);
    float3 f = g - convert_float3(i0);
    // size_t: a 2048^3 volume has more voxels than a u32 counts.
    size_t nx = (size_t)n.x;
    size_t nxy = nx * (size_t)n.y;
    size_t x0 = (size_t)i0.x, x1 = (size_t)i1.x;
    size_t y0 = (size_t)i0.y * nx, y1 = (size_t)i1.y * nx;
    size_t z0 = (size_t)i0.z * nxy, z1 = (size_t)i1.z * nxy;
    float c000 = volume[x0 + y0 + z0];
    float c100 = volume[x1 + y0 + z0];
    float c010 = volume[x0 + y1 + z0];
    float c110 = volume[x1 + y1 + z0];
    float c001 = volume[x0 + y0 + z1];
    float c101 = volume[x1 + y0 + z1];
    float c011 = volume[x0 + y1 + z1];
    float c111 = volume[x1 + y1 + z1];
    float x00 = mix(c000, c100, f.x);
    float x10 = mix(c010, c110, f.x);
    float x01 = mix(c001, c101, f.x);
    float x11 = mix(c011, c111, f.x);
    return mix(mix(x00, x10, f.y), mix(x01, x11, f.y), f.z);
}
#endif

// Normalised scalar s in [0, 1] at world point p (model section 2).
float march_sample(const struct Params* params, VOLUME_T volume, float3 p) {
    float3 uvw = (p - params->box_min.xyz) / (params->box_max.xyz - params->box_min.xyz);
#if EXACT_FILTER
    float v = texel_exact(params, volume, uvw);
#else
    float v = read_imagef(volume, volume_sampler, (float4)(uvw, 0.0f)).x;
#endif
    return clamp(v * params->norm_scale + params->norm_offset, 0.0f, 1.0f);
}

// TF(s) from the baked table, interpolated between entries.
float4 transfer(const struct Params* params, __global const float4* tf, float s) {
    float last = params->tf_size - 1.0f;
    float x = s * last;
    uint i0 = min((uint)x, (uint)last - 1u);
    float f = x - (float)i0;
    return mix(tf[i0], tf[i0 + 1u], f);
}

// ---- composite -----------------------------------------------------------------------------

struct Accum {
    float3 rgb;
    // Composite: transparency T. X-ray: optical depth.
    float trans;
    // MIP: the largest s seen (-1: no sample yet).
    float max_s;
    bool done;
};

struct Accum composite_init(void) {
    struct Accum acc;
    acc.rgb = (float3)(0.0f);
    acc.trans = MODE == MODE_XRAY ? 0.0f : 1.0f;
    acc.max_s = -1.0f;
    acc.done = false;
    return acc;
}

// Opacity of a segment of length seg from a TF opacity per dref (model 4).
float slab_alpha(const struct Params* params, float a, float seg) {
    if (a >= 1.0f) {
        return 1.0f;
    }
    return 1.0f - exp2(log2(1.0f - a) * (seg / PARAMS_DREF(params)));
}

// Folds one sample (scalar s over a segment of length seg) into the accumulator; returns
// whether the sample was invisible (opacity 0), which tells the skipping code to probe. MIP:
// whether it did not raise the maximum (inside a block that does, the next sample likely does).
bool composite_sample(const struct Params* params, __global const float4* tf, struct Accum* acc, float s, float seg) {
#if MODE == MODE_MIP
    bool raised = s > acc->max_s;
    acc->max_s = fmax(acc->max_s, s);
    return !raised;
#else
    float4 c = transfer(params, tf, s);
#if MODE == MODE_XRAY
    float tau = -log(1.0f - fmin(c.w, XRAY_ALPHA_MAX)) * (seg / PARAMS_DREF(params));
    acc->trans += tau;
    acc->rgb += tau * c.xyz;
#else
    float alpha = slab_alpha(params, c.w, seg);
    acc->rgb += acc->trans * alpha * c.xyz;
    acc->trans *= 1.0f - alpha;
    if (1.0f - acc->trans >= PARAMS_TERMINATION(params)) {
        acc->done = true;
    }
#endif
    return c.w == 0.0f;
#endif
}

// ---- finish --------------------------------------------------------------------------------

float3 finish(const struct Params* params, __global const float4* tf, struct Accum acc) {
    float3 bg = params->background.xyz;
#if MODE == MODE_MIP
    if (acc.max_s < 0.0f) {
        return bg;
    }
    float4 c = transfer(params, tf, acc.max_s);
    return c.w * c.xyz + (1.0f - c.w) * bg;
#elif MODE == MODE_XRAY
    float tr = exp(-acc.trans);
    float3 mean_rgb = (float3)(0.0f);
    if (acc.trans > 0.0f) {
        mean_rgb = acc.rgb / acc.trans;
    }
    return tr * bg + (1.0f - tr) * mean_rgb;
#else
    return acc.rgb + acc.trans * bg;
#endif
}
