//! skip.wgsl: skip-structure lookups shared by the single-pass ray caster (in-loop skipping)
//! and the multi-pass intermediate stage: where is the ray's next possibly visible sample.
//!
//! Needs common.wgsl in front. Twin of `skip::SkipLookup` on the CPU and opencl/skip.h. All
//! decisions are conservative: a sample is skipped only if its cell (or block) cannot give a
//! non-zero opacity, in MIP only if its block cannot raise the ray's maximum (see crates/volcast-core/src/skip/mod.rs for the cell convention and distance semantics).

// 0 none, 1 ert, 2 block, 3 nn-omni, 4 nn-octant, 5 nn-view (layout::SkipMode ids).
override SKIP_MODE: u32 = 1u;
// How nn-octant reads its maps (layout::OctantLookup): 0 one of the 8 slots per probe, 1 the
// frame's map bound in slot 0 (every ray has its octant), 2 the atlas in slot 0 (octant o's
// map at z offset o x cells.z).
override OCTANT_LOOKUP: u32 = 0u;

@group(1) @binding(0) var<uniform> skip: SkipParams;
// 1 where an 8^3 block is empty; MIP: the block's bound on s as f32 bits (skip::BlockMax).
@group(1) @binding(1) var block_tex: texture_3d<u32>;
// Distance maps (u8 cell units): slot 0 holds omni / view (nn-octant: the frame's map or the
// atlas, by OCTANT_LOOKUP); else octant o uses slot o.
@group(1) @binding(2) var dist0: texture_3d<u32>;
@group(1) @binding(3) var dist1: texture_3d<u32>;
@group(1) @binding(4) var dist2: texture_3d<u32>;
@group(1) @binding(5) var dist3: texture_3d<u32>;
@group(1) @binding(6) var dist4: texture_3d<u32>;
@group(1) @binding(7) var dist5: texture_3d<u32>;
@group(1) @binding(8) var dist6: texture_3d<u32>;
@group(1) @binding(9) var dist7: texture_3d<u32>;

// Safety margins: block exits are shortened by this fraction of a step, distances by this
// many cells, so f32 rounding can only make a skip shorter.
const SKIP_EPS_STEPS: f32 = 1e-3;
const SKIP_EPS_CELLS: f32 = 1e-2;
// MIP probes its block bounds after a sample that did not raise the maximum, at most every
// MIP_PROBE_EVERY segments (abi.wgsl: skip::MIP_PROBE_EVERY says why).

// Edge of a block in cells: MIP's bounds or the empty-block grid. A constant (MODE is an
// override), so the block index is a shift: a division per probe, by the uniform's value, was
// the most of a failed probe's cost on lavapipe, where a SIMD group pays every lane's probe.
fn block_edge() -> u32 {
    return select(BLOCK_CELLS, MIP_BLOCK_CELLS, MODE == MODE_MIP);
}

// World position of sample i of n on span (the midpoint of its segment).
fn sample_t(span: vec2<f32>, i: u32) -> f32 {
    let dt = params.dt;
    let ta = span.x + f32(i) * dt;
    let tb = min(ta + dt, span.y);
    return point_in(ta, tb);
}

// Continuous voxel coordinate of world point p (unclamped).
fn to_grid(p: vec3<f32>) -> vec3<f32> {
    return (p - params.box_min) / (params.box_max - params.box_min) * vec3<f32>(params.dims) - 0.5;
}

fn cell_of(g: vec3<f32>) -> vec3<u32> {
    let gc = clamp(g, vec3<f32>(0.0), vec3<f32>(params.dims - 1u));
    return min(vec3<u32>(floor(gc)), skip.cells - 1u);
}

fn dist_lookup(slot: u32, c: vec3<u32>) -> u32 {
    switch slot {
        case 1u: { return textureLoad(dist1, c, 0).r; }
        case 2u: { return textureLoad(dist2, c, 0).r; }
        case 3u: { return textureLoad(dist3, c, 0).r; }
        case 4u: { return textureLoad(dist4, c, 0).r; }
        case 5u: { return textureLoad(dist5, c, 0).r; }
        case 6u: { return textureLoad(dist6, c, 0).r; }
        case 7u: { return textureLoad(dist7, c, 0).r; }
        default: { return textureLoad(dist0, c, 0).r; }
    }
}

fn octant_of(d: vec3<f32>) -> u32 {
    return select(0u, 1u, d.x < 0.0) | select(0u, 2u, d.y < 0.0) | select(0u, 4u, d.z < 0.0);
}

// Samples from grid point g (moving dg grid units per unit of t) to the exit of block b,
// rounded down. The block's cells span [b * B, min((b + 1) * B, cells)] in grid space; a border
// block also owns everything beyond the grid, which clamps into it.
fn block_exit_steps(g: vec3<f32>, dg: vec3<f32>, b: vec3<u32>) -> f32 {
    var lo = vec3<f32>(b * block_edge());
    var hi = vec3<f32>(min((b + 1u) * block_edge(), skip.cells));
    lo = select(lo, vec3<f32>(-BIG), b == vec3<u32>(0u));
    hi = select(hi, vec3<f32>(BIG), b + 1u >= skip.blocks);
    var t_exit = BIG;
    for (var a = 0u; a < 3u; a++) {
        if (dg[a] > 0.0) {
            t_exit = min(t_exit, (hi[a] - g[a]) / dg[a]);
        } else if (dg[a] < 0.0) {
            t_exit = min(t_exit, (lo[a] - g[a]) / dg[a]);
        }
    }
    return floor(t_exit / params.dt - SKIP_EPS_STEPS);
}

// The index (>= i, <= n) of the first sample from i on that may be visible (MIP: that may
// raise the running maximum max_s, -1 before the first sample). Modes without a skip
// structure return i.
fn skip_to(ray: Ray, span: vec2<f32>, i: u32, n: u32, max_s: f32) -> u32 {
    if (SKIP_MODE < SKIP_BLOCK) {
        return i;
    }
    let dt = params.dt;
    // Pre-integrated segments are asked at their front boundary (cpu: SkipData::skip_to).
    var t = sample_t(span, i);
    if (PREINT) {
        t = span.x + f32(i) * dt;
    }
    let g = to_grid(ray.origin + t * ray.dir);
    let c = cell_of(g);
    // Grid units per unit of the ray parameter.
    let dg = ray.dir * vec3<f32>(params.dims) / (params.box_max - params.box_min);
    var more: f32;
    if (MODE == MODE_MIP) {
        // A block's samples cannot raise a maximum at or above its bound (every skip mode).
        let b = c / block_edge();
        if (max_s < bitcast<f32>(textureLoad(block_tex, b, 0).r)) {
            return i;
        }
        more = block_exit_steps(g, dg, b);
    } else if (SKIP_MODE == SKIP_BLOCK) {
        let b = c / block_edge();
        if (textureLoad(block_tex, b, 0).r == 0u) {
            return i;
        }
        more = block_exit_steps(g, dg, b);
    } else {
        var d: f32;
        if (SKIP_MODE != SKIP_NN_OCTANT || OCTANT_LOOKUP == OCTANT_BOUND) {
            d = f32(textureLoad(dist0, c, 0).r);
        } else if (OCTANT_LOOKUP == OCTANT_ATLAS) {
            d = f32(textureLoad(dist0, vec3<u32>(c.xy, c.z + octant_of(ray.dir) * skip.cells.z), 0).r);
        } else {
            d = f32(dist_lookup(octant_of(ray.dir), c));
        }
        if (d == 0.0) {
            return i;
        }
        more = floor((d - SKIP_EPS_CELLS) / (length(dg) * dt));
    }
    // Sample i itself and `more` samples after it lie in empty space; pre-integrated, the
    // `more` whole segments from the boundary asked at.
    let skipped = select(1.0, 0.0, PREINT) + max(more, 0.0);
    return u32(min(f32(i) + skipped, f32(n)));
}
