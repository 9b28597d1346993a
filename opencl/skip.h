//! skip.h: skip-structure lookups shared by the single-pass ray caster (in-loop skipping) and
//! the multi-pass intermediate stage: where is the ray's next possibly visible sample.
//!
//! Twin of wgsl/skip.wgsl (same names, same f32 operations in the same order, so both paths
//! skip to the same sample) and of `skip::SkipData::skip_to` on the CPU. Needs common.h in
//! front. Every decision is conservative: a sample is skipped only if its cell (or block)
//! cannot give a non-zero opacity, in MIP only if its block cannot raise the ray's maximum (crates/volcast-core/src/skip/mod.rs has the cell convention and the distance
//! semantics). Limits: OpenCL C 1.2 has no dynamic vector indexing, so the WGSL loops over the
//! three axes are written out per axis; min() is exact, so the order of the axes changes nothing.
//!
//! The structures are plain `__global const uchar*` buffers, not images: a u8 lookup needs no
//! filter, and buffers work on devices without image support. Layouts (x fastest, as
//! `skip::BlockGrid::empty` and `skip::DistanceMap::dist`): `block_empty[bx + BX (by + BY bz)]`
//! is 1 where an 8^3 block is empty; `dist` holds one map (nn-omni, nn-view) or the eight
//! octant maps concatenated in `skip::octant_of` order (nn-octant), each `cells.x*y*z` bytes.

// Safety margins: block exits are shortened by this fraction of a step, distances by this many
// cells, so f32 rounding can only make a skip shorter (twins of the WGSL and CPU constants).
#define SKIP_EPS_STEPS 1e-3f
#define SKIP_EPS_CELLS 1e-2f
// MIP probes its block bounds after a sample that did not raise the maximum, at most every
// MIP_PROBE_EVERY segments (abi.h: skip::MIP_PROBE_EVERY says why).

// Edge of a block in cells, a constant (so the block index is a shift; wgsl/skip.wgsl's
// block_edge says why): MIP's bounds or the empty-block grid.
#if MODE == MODE_MIP
#define BLOCK_EDGE MIP_BLOCK_CELLS
#else
#define BLOCK_EDGE BLOCK_CELLS
#endif

// World position of sample i of n on span (point_in its segment: the midpoint, or at the
// ray's jitter offset u).
float sample_t(const struct Params* params, float2 span, uint i, float u) {
    float dt = PARAMS_DT(params);
    float ta = span.x + (float)i * dt;
    float tb = fmin(ta + dt, span.y);
    return point_in(ta, tb, u);
}

// Continuous voxel coordinate of world point p (unclamped).
float3 to_grid(const struct Params* params, float3 p) {
    return (p - params->box_min.xyz) / (params->box_max.xyz - params->box_min.xyz) * convert_float3(params->dims.xyz) - 0.5f;
}

uint3 cell_of(const struct Params* params, const struct SkipParams* skip, float3 g) {
    float3 gc = clamp(g, (float3)(0.0f), convert_float3(params->dims.xyz - 1u));
    return min(convert_uint3(floor(gc)), skip->cells.xyz - 1u);
}

// size_t: a 2048^3 volume has more cells than a u32 counts.
uchar dist_lookup(const struct SkipParams* skip, __global const uchar* dist, uint slot, uint3 c) {
    size_t nx = (size_t)skip->cells.x;
    size_t nxy = nx * (size_t)skip->cells.y;
    size_t map = nxy * (size_t)skip->cells.z;
    return dist[(size_t)slot * map + (size_t)c.x + nx * (size_t)c.y + nxy * (size_t)c.z];
}

uint octant_of(float3 d) {
    return (d.x < 0.0f ? 1u : 0u) | (d.y < 0.0f ? 2u : 0u) | (d.z < 0.0f ? 4u : 0u);
}

// One axis of the block exit: the ray parameter (from the sample) at which it leaves
// [lo, hi] along this axis; BIG when it does not move along it.
float block_exit_axis(float g, float dg, float lo, float hi) {
    if (dg > 0.0f) {
        return (hi - g) / dg;
    } else if (dg < 0.0f) {
        return (lo - g) / dg;
    }
    return BIG;
}

// Samples from grid point g (moving dg grid units per unit of t) to the exit of block b,
// rounded down. The block's cells span [b * B, min((b + 1) * B, cells)] in grid space; a border
// block also owns everything beyond the grid, which clamps into it.
float block_exit_steps(const struct Params* params, const struct SkipParams* skip, float3 g, float3 dg, uint3 b) {
    float3 lo = convert_float3(b * BLOCK_EDGE);
    float3 hi = convert_float3(min((b + 1u) * BLOCK_EDGE, skip->cells.xyz));
    lo.x = b.x == 0u ? -BIG : lo.x;
    lo.y = b.y == 0u ? -BIG : lo.y;
    lo.z = b.z == 0u ? -BIG : lo.z;
    hi.x = b.x + 1u >= skip->blocks.x ? BIG : hi.x;
    hi.y = b.y + 1u >= skip->blocks.y ? BIG : hi.y;
    hi.z = b.z + 1u >= skip->blocks.z ? BIG : hi.z;
    float t_exit = BIG;
    t_exit = fmin(t_exit, block_exit_axis(g.x, dg.x, lo.x, hi.x));
    t_exit = fmin(t_exit, block_exit_axis(g.y, dg.y, lo.y, hi.y));
    t_exit = fmin(t_exit, block_exit_axis(g.z, dg.z, lo.z, hi.z));
    return floor(t_exit / PARAMS_DT(params) - SKIP_EPS_STEPS);
}

// The index (>= i, <= n) of the first sample from i on that may be visible (MIP: that may
// raise the running maximum max_s, -1 before the first sample). Modes without a skip
// structure return i. MIP's `block_empty` holds each block's bound on s as a float
// (skip::BlockMax, 4 bytes a block, little-endian as the host wrote it).
uint skip_to(
    const struct Params* params,
    const struct SkipParams* skip,
    __global const uchar* block_empty,
    __global const uchar* dist,
    struct Ray ray,
    float2 span,
    uint i,
    uint n,
    float max_s
) {
#if SKIP_MODE < SKIP_BLOCK
    return i;
#else
    float dt = PARAMS_DT(params);
    // Pre-integrated segments are asked at their front boundary (cpu: SkipData::skip_to).
#if PREINT
    float t = span.x + (float)i * dt;
#else
    float t = sample_t(params, span, i, ray.jitter_u);
#endif
    float3 g = to_grid(params, ray.origin + t * ray.dir);
    uint3 c = cell_of(params, skip, g);
    // Grid units per unit of the ray parameter.
    float3 dg = ray.dir * convert_float3(params->dims.xyz) / (params->box_max.xyz - params->box_min.xyz);
    float more;
#if MODE == MODE_MIP
    // A block's samples cannot raise a maximum at or above its bound (every skip mode).
    uint3 b = c / BLOCK_EDGE;
    size_t bi = (size_t)b.x + (size_t)skip->blocks.x * ((size_t)b.y + (size_t)skip->blocks.y * (size_t)b.z);
    if (max_s < ((__global const float*)block_empty)[bi]) {
        return i;
    }
    more = block_exit_steps(params, skip, g, dg, b);
#elif SKIP_MODE == SKIP_BLOCK
    uint3 b = c / BLOCK_EDGE;
    size_t bi = (size_t)b.x + (size_t)skip->blocks.x * ((size_t)b.y + (size_t)skip->blocks.y * (size_t)b.z);
    if (block_empty[bi] == 0) {
        return i;
    }
    more = block_exit_steps(params, skip, g, dg, b);
#else
#if SKIP_MODE == SKIP_NN_OCTANT
    uint slot = octant_of(ray.dir);
#else
    uint slot = 0u;
#endif
    float d = (float)dist_lookup(skip, dist, slot, c);
    if (d == 0.0f) {
        return i;
    }
    more = floor((d - SKIP_EPS_CELLS) / (length(dg) * dt));
#endif
    // Sample i itself and `more` samples after it lie in empty space; pre-integrated, the
    // `more` whole segments from the boundary asked at.
    float skipped = (PREINT ? 0.0f : 1.0f) + fmax(more, 0.0f);
    return (uint)fmin((float)i + skipped, (float)n);
#endif
}
