//! preint.wgsl: pre-integrated segments (docs/ACCURACY.md 2): the table lookup, its rescale
//! to a shorter segment, and the composite of one segment. The table is built per TF and step
//! by preint_build.wgsl; twin of transfer/preint.rs (the rule) and opencl/preint.h.
//!
//! Needs common.wgsl in front. Compiled into every marching stage; only a PREINT pipeline
//! reads the table (others bind a 2x2 placeholder).

// Entry (i, j): the segment from s = i / (P - 1) (front) to j / (P - 1) (back) over one step
// dt: premultiplied rgb and opacity (rgba32float, read by textureLoad: not filterable).
@group(0) @binding(10) var preint_tex: texture_2d<f32>;

// The table at (s_f, s_b), bilinear between its entries.
fn preint_lookup(s_f: f32, s_b: f32) -> vec4<f32> {
    let side = textureDimensions(preint_tex).x;
    let last = f32(side - 1u);
    let x = s_f * last;
    let y = s_b * last;
    let i0 = min(u32(x), side - 2u);
    let j0 = min(u32(y), side - 2u);
    let fx = x - f32(i0);
    let fy = y - f32(j0);
    let a = textureLoad(preint_tex, vec2<u32>(i0, j0), 0);
    let b = textureLoad(preint_tex, vec2<u32>(i0 + 1u, j0), 0);
    let c = textureLoad(preint_tex, vec2<u32>(i0, j0 + 1u), 0);
    let d = textureLoad(preint_tex, vec2<u32>(i0 + 1u, j0 + 1u), 0);
    return mix(mix(a, b, fx), mix(c, d, fx), fy);
}

// An entry for dt rescaled to a segment `ratio` = L / dt of its length: opacity exactly
// (1 - (1 - a)^ratio: a linear ramp's optical depth grows with its length), colour at the
// entry's mean colour rgb / a (transfer/preint.rs rescale).
fn preint_rescale(e: vec4<f32>, ratio: f32) -> vec4<f32> {
    if (e.a <= 0.0) {
        return vec4<f32>(0.0);
    }
    if (e.a >= 1.0) {
        return vec4<f32>(e.rgb, 1.0);
    }
    let alpha = 1.0 - exp2(log2(1.0 - e.a) * ratio);
    return vec4<f32>(e.rgb * (alpha / e.a), alpha);
}

// Folds the segment from s_f to s_b, `seg` long, into the accumulator; returns whether it was
// invisible (opacity 0), which tells the skipping code to probe.
fn composite_preint(acc: ptr<function, Accum>, s_f: f32, s_b: f32, seg: f32) -> bool {
    let e = preint_rescale(preint_lookup(s_f, s_b), seg / params.dt);
    (*acc).rgb += (*acc).trans * e.rgb;
    (*acc).trans *= 1.0 - e.a;
    if (1.0 - (*acc).trans >= params.termination) {
        (*acc).done = true;
    }
    return e.a == 0.0;
}
