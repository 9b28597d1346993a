//! raycast.wgsl: the single-pass compute ray caster: one invocation per pixel runs the whole
//! skeleton (setup, march, composite, finish) and stops at early termination; with
//! layers_tex.wgsl in the composition it marches through the scene's geometry layers (the peel
//! runs first), with layers_none.wgsl it is the plain caster.
//!
//! Needs cast.wgsl (the ray itself, shared with the fragment path) in front. Counters are reduced per workgroup (no global atomics); the host sums them in u64.
//! Workgroup shape comes from layout::WORKGROUP via WG_X / WG_Y.

override WG_X: u32 = 8u;
override WG_Y: u32 = 8u;
// How pixels map to invocations (scene::PixelOrder::id): 0 linear, 1 tile, 2 morton.
override PIXEL_ORDER: u32 = 1u;

@group(0) @binding(4) var<storage, read_write> out_rgba: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read_write> wg_counters: array<WgCounters>;

var<workgroup> wg_rays: atomic<u32>;
var<workgroup> wg_hits: atomic<u32>;
var<workgroup> wg_samples: atomic<u32>;
var<workgroup> wg_terminated: atomic<u32>;

// Morton (Z-order) index k -> (x, y): the even bits are x, the odd bits y.
fn demorton(k: u32) -> vec2<u32> {
    var x = 0u;
    var y = 0u;
    for (var b = 0u; b < 16u; b++) {
        x |= ((k >> (2u * b)) & 1u) << b;
        y |= ((k >> (2u * b + 1u)) & 1u) << b;
    }
    return vec2<u32>(x, y);
}

// The pixel of invocation `lid` of workgroup `wid` (the host sizes the dispatch to match).
fn pixel_of(wid: vec3<u32>, lid: u32, nwg: vec3<u32>) -> vec2<u32> {
    let w = params.image.x;
    if (PIXEL_ORDER == 0u) {
        // 1-D strips, the dispatch folded into x and y like the multi-pass stages.
        let i = (wid.y * nwg.x + wid.x) * (WG_X * WG_Y) + lid;
        if (i >= w * params.image.y) {
            return vec2<u32>(0xffffffffu, 0xffffffffu);
        }
        return vec2<u32>(i % w, i / w);
    }
    var local = vec2<u32>(lid % WG_X, lid / WG_X);
    if (PIXEL_ORDER == 2u) {
        // Z-order within squares of side s; the squares line up along the longer side.
        let s = min(WG_X, WG_Y);
        let m = demorton(lid % (s * s));
        let square = lid / (s * s);
        if (WG_X >= WG_Y) {
            local = vec2<u32>(square * s + m.x, m.y);
        } else {
            local = vec2<u32>(m.x, square * s + m.y);
        }
    }
    return wid.xy * vec2<u32>(WG_X, WG_Y) + local;
}

// Writes a cast's pixel and adds it to the workgroup's counters.
fn record_cast(px: vec2<u32>, c: Cast) {
    out_rgba[px.y * params.image.x + px.x] = vec4<f32>(c.rgb, 1.0);
    atomicAdd(&wg_rays, 1u);
    if (c.hit) {
        atomicAdd(&wg_hits, 1u);
    }
    atomicAdd(&wg_samples, c.taken);
    if (c.done) {
        atomicAdd(&wg_terminated, 1u);
    }
}

// After the workgroup's barrier: its counters into its slot (one invocation writes them).
fn store_wg_counters(lid: u32, wid: vec3<u32>, nwg: vec3<u32>) {
    if (lid == 0u) {
        let slot = wid.y * nwg.x + wid.x;
        wg_counters[slot] = WgCounters(
            atomicLoad(&wg_rays),
            atomicLoad(&wg_hits),
            atomicLoad(&wg_samples),
            atomicLoad(&wg_terminated),
        );
    }
}

@compute @workgroup_size(WG_X, WG_Y, 1)
fn raycast(
    @builtin(local_invocation_index) lid: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let px = pixel_of(wid, lid, nwg);
    if (px.x < params.image.x && px.y < params.image.y) {
        record_cast(px, cast_ray(px.x, px.y));
    }
    workgroupBarrier();
    store_wg_counters(lid, wid, nwg);
}
