//! pixel_order.wgsl: which pixel each invocation of a single-pass dispatch takes (the tile's
//! shape and `scene::PixelOrder`), shared by the ray caster (raycast.wgsl) and the fetch-rate
//! microbenchmark (limit.wgsl), so the limit is measured at the ray caster's access pattern.
//!
//! Needs common.wgsl (params.image) in front.

override WG_X: u32 = 8u;
override WG_Y: u32 = 8u;
// How pixels map to invocations (scene::PixelOrder::id): 0 linear, 1 tile, 2 morton.
override PIXEL_ORDER: u32 = 1u;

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
    if (PIXEL_ORDER == ORDER_LINEAR) {
        // 1-D strips, the dispatch folded into x and y like the multi-pass stages.
        let i = (wid.y * nwg.x + wid.x) * (WG_X * WG_Y) + lid;
        if (i >= w * params.image.y) {
            return vec2<u32>(0xffffffffu, 0xffffffffu);
        }
        return vec2<u32>(i % w, i / w);
    }
    var local = vec2<u32>(lid % WG_X, lid / WG_X);
    if (PIXEL_ORDER == ORDER_MORTON) {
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

