//! gradient.cl: the precomputed gradient's build kernel (`gradient`, named as the wgpu stage),
//! run once at upload when a lit scene asks for `gradient = "precomputed"` and again when the
//! volume or the window changes. Twin of `Context::voxel_gradient_index` in
//! backend/cpu/shade.rs: per voxel, central differences of the normalised values, neighbour
//! indices clamped to the grid, divided by the index distance (1 or 2; 0 on a one-voxel axis,
//! whose gradient is 0), in s per index step. shade.h's gradient_precomputed interpolates them
//! and divides by the world size of an index step. Needs common.h and shade.h in front.

#if LIT && GRADIENT == GRADIENT_PRECOMPUTED

#if GRAD_HALF
#define GRAD_OUT_T __global half*
#else
#define GRAD_OUT_T __global float4*
#endif

#if !EXACT_FILTER
// Voxel centres by integer coordinate, no filter: the stored texel itself.
__constant sampler_t voxel_sampler = CLK_NORMALIZED_COORDS_FALSE | CLK_ADDRESS_CLAMP_TO_EDGE | CLK_FILTER_NEAREST;
#endif

// Normalised s of voxel c (no interpolation).
float voxel_s(const struct Params* params, VOLUME_T volume, int3 c) {
#if EXACT_FILTER
    size_t nx = (size_t)params->dims.x;
    size_t nxy = nx * (size_t)params->dims.y;
    float v = volume[(size_t)c.x + nx * (size_t)c.y + nxy * (size_t)c.z];
#else
    float v = read_imagef(volume, voxel_sampler, (int4)(c, 0)).x;
#endif
    return clamp(v * params->norm_scale + params->norm_offset, 0.0f, 1.0f);
}

// One axis of the gradient at voxel c: (s[hi] - s[lo]) / (hi - lo), lo / hi the clamped
// neighbours along `axis` (e: its unit vector), 0 where they coincide.
float voxel_axis(const struct Params* params, VOLUME_T volume, int3 c, int ci, int n, int3 e) {
    int lo = max(ci - 1, 0);
    int hi = min(ci + 1, n - 1);
    if (hi == lo) {
        return 0.0f;
    }
    float a = voxel_s(params, volume, c + (hi - ci) * e);
    float b = voxel_s(params, volume, c + (lo - ci) * e);
    return (a - b) / (float)(hi - lo);
}

// Over the voxels (one work-item each): the gradient image, x fastest, as float4 (w 0) or as
// halves (GRAD_HALF, stored with round to nearest even).
__kernel void gradient(struct Params params, VOLUME_T volume, GRAD_OUT_T out) {
    int3 n = convert_int3(params.dims.xyz);
    int3 c = (int3)((int)get_global_id(0), (int)get_global_id(1), (int)get_global_id(2));
    if (c.x >= n.x || c.y >= n.y || c.z >= n.z) {
        return;
    }
    const struct Params* p = &params;
    float4 g = (float4)(voxel_axis(p, volume, c, c.x, n.x, (int3)(1, 0, 0)), voxel_axis(p, volume, c, c.y, n.y, (int3)(0, 1, 0)),
                        voxel_axis(p, volume, c, c.z, n.z, (int3)(0, 0, 1)), 0.0f);
    size_t idx = (size_t)c.x + (size_t)n.x * ((size_t)c.y + (size_t)n.y * (size_t)c.z);
#if GRAD_HALF
    vstore_half4_rte(g, idx, out);
#else
    out[idx] = g;
#endif
}

#endif
