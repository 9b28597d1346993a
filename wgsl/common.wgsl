//! common.wgsl: what every ray-casting stage shares: the frame parameters, and the four phases
//! of the ray-march skeleton (setup, march, composite, finish) that the stage files call.
//!
//! Prepended to each stage file by `backend::wgpu::shaders`. Features are override constants,
//! set from `layout::FeatureKey`, so a pipeline compiles in only the effects its scene uses.
//! Twin of `opencl/common.h` and of the CPU reference `backend::cpu` (same phase names).

// 0 = composite, 1 = mip, 2 = xray (FeatureKey::mode_id).
override MODE: u32 = 0u;
// true: trilinear blend of eight texel loads in f32; false: the texture unit's filter.
override EXACT_FILTER: bool = false;
// true: each pixel's samples sit at ta + u (tb - ta) of their segments (docs/ACCURACY.md 3).
override JITTER: bool = false;
// true: pre-integrated segments (preint.wgsl, docs/ACCURACY.md 2; unlit composite only).
override PREINT: bool = false;

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var volume_tex: texture_3d<f32>;
@group(0) @binding(2) var volume_sampler: sampler;
@group(0) @binding(3) var tf_tex: texture_1d<f32>;

// Opacity cap for X-ray's optical depth, so that an opaque TF entry has a finite sigma.
const XRAY_ALPHA_MAX: f32 = 0.999999;
const BIG: f32 = 3.0e38;

// The jitter offset u of the pixel this invocation marches (set by geo_begin / geo_resume).
var<private> jitter_u: f32 = 0.5;

// The stated hash of (pixel, seed): PCG's RXS-M-XS output permutation of px + 0x9E3779B9 py
// + 0x85EBCA6B seed (scene::accuracy::jitter_hash, word for word).
fn jitter_hash(px: u32, py: u32, seed: u32) -> u32 {
    let x = px + py * 0x9E3779B9u + seed * 0x85EBCA6Bu;
    let state = x * 747796405u + 2891336453u;
    let word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}

// The pixel's u in [0, 1): the hash's top 24 bits over 2^24, exact in f32.
fn set_jitter(pix: vec2<i32>) {
    if (JITTER) {
        jitter_u = f32(jitter_hash(u32(pix.x), u32(pix.y), params.jitter_seed) >> 8u) * (1.0 / 16777216.0);
    }
}

// Where the sample of a segment (or geometry piece) [ta, tb] sits: its midpoint, or
// ta + u (tb - ta) under jitter.
fn point_in(ta: f32, tb: f32) -> f32 {
    if (JITTER) {
        return ta + jitter_u * (tb - ta);
    }
    return 0.5 * (ta + tb);
}

struct Ray {
    origin: vec3<f32>,
    dir: vec3<f32>,
    // The eye's parameter on this ray: the segment is clipped to t >= t_eye.
    t_eye: f32,
}

// ---- setup ---------------------------------------------------------------------------------

// The ray through pixel (px, py), starting near the box (see camera.rs: q + D (x r + y u)).
fn setup_ray(px: u32, py: u32) -> Ray {
    let w = f32(params.image.x);
    let h = f32(params.image.y);
    let x = (2.0 * (f32(px) + 0.5) / w - 1.0) * params.tan_x;
    let y = (1.0 - 2.0 * (f32(py) + 0.5) / h) * params.tan_y;
    let lateral = x * params.right + y * params.up;
    let d = params.focus_dist;
    if (params.ortho > 0.5) {
        return Ray(params.focus + lateral, params.forward, -d);
    }
    let dir = params.forward + lateral;
    let len = length(dir);
    return Ray(params.focus + d * lateral, dir / len, -d * len);
}

// Entry and exit parameters of the ray in the box (exit <= entry: miss). A direction component
// of zero is tested as a slab containment, so 0 * inf never makes a NaN.
fn setup_span(ray: Ray) -> vec2<f32> {
    var t0 = ray.t_eye;
    var t1 = BIG;
    for (var a = 0u; a < 3u; a++) {
        let o = ray.origin[a];
        let dd = ray.dir[a];
        let lo = params.box_min[a];
        let hi = params.box_max[a];
        if (abs(dd) < 1e-30) {
            if (o < lo || o > hi) {
                return vec2<f32>(1.0, 0.0);
            }
        } else {
            let inv = 1.0 / dd;
            let ta = (lo - o) * inv;
            let tb = (hi - o) * inv;
            t0 = max(t0, min(ta, tb));
            t1 = min(t1, max(ta, tb));
        }
    }
    return vec2<f32>(t0, t1);
}

// Number of samples on a span: ceil(length / dt); the last segment may be shorter.
fn march_count(span: vec2<f32>) -> u32 {
    if (!(span.y > span.x)) {
        return 0u;
    }
    return u32(ceil((span.y - span.x) / params.dt));
}

// ---- march ---------------------------------------------------------------------------------

fn texel_exact(uvw: vec3<f32>) -> f32 {
    let n = vec3<i32>(params.dims);
    let g = clamp(uvw * vec3<f32>(n) - 0.5, vec3<f32>(0.0), vec3<f32>(n - 1));
    let i0 = clamp(vec3<i32>(floor(g)), vec3<i32>(0), max(n - 2, vec3<i32>(0)));
    let i1 = min(i0 + 1, n - 1);
    let f = g - vec3<f32>(i0);
    let c000 = textureLoad(volume_tex, vec3<i32>(i0.x, i0.y, i0.z), 0).r;
    let c100 = textureLoad(volume_tex, vec3<i32>(i1.x, i0.y, i0.z), 0).r;
    let c010 = textureLoad(volume_tex, vec3<i32>(i0.x, i1.y, i0.z), 0).r;
    let c110 = textureLoad(volume_tex, vec3<i32>(i1.x, i1.y, i0.z), 0).r;
    let c001 = textureLoad(volume_tex, vec3<i32>(i0.x, i0.y, i1.z), 0).r;
    let c101 = textureLoad(volume_tex, vec3<i32>(i1.x, i0.y, i1.z), 0).r;
    let c011 = textureLoad(volume_tex, vec3<i32>(i0.x, i1.y, i1.z), 0).r;
    let c111 = textureLoad(volume_tex, vec3<i32>(i1.x, i1.y, i1.z), 0).r;
    let x00 = mix(c000, c100, f.x);
    let x10 = mix(c010, c110, f.x);
    let x01 = mix(c001, c101, f.x);
    let x11 = mix(c011, c111, f.x);
    return mix(mix(x00, x10, f.y), mix(x01, x11, f.y), f.z);
}

// Normalised scalar s in [0, 1] at world point p (model section 2).
fn march_sample(p: vec3<f32>) -> f32 {
    let uvw = (p - params.box_min) / (params.box_max - params.box_min);
    var v: f32;
    if (EXACT_FILTER) {
        v = texel_exact(uvw);
    } else {
        v = textureSampleLevel(volume_tex, volume_sampler, uvw, 0.0).r;
    }
    return clamp(v * params.norm_scale + params.norm_offset, 0.0, 1.0);
}

// TF(s) from the baked table, interpolated between entries.
fn transfer(s: f32) -> vec4<f32> {
    let last = params.tf_size - 1.0;
    let x = s * last;
    let i0 = min(u32(x), u32(last) - 1u);
    let f = x - f32(i0);
    return mix(textureLoad(tf_tex, i0, 0), textureLoad(tf_tex, i0 + 1u, 0), f);
}

// ---- composite -----------------------------------------------------------------------------

struct Accum {
    rgb: vec3<f32>,
    // Composite: transparency T. X-ray: optical depth.
    trans: f32,
    // MIP: the largest s seen (-1: no sample yet).
    max_s: f32,
    done: bool,
}

fn composite_init() -> Accum {
    return Accum(vec3<f32>(0.0), select(1.0, 0.0, MODE == MODE_XRAY), -1.0, false);
}

// Opacity of a segment of length seg from a TF opacity per dref (model 4).
fn slab_alpha(a: f32, seg: f32) -> f32 {
    if (a >= 1.0) {
        return 1.0;
    }
    return 1.0 - exp2(log2(1.0 - a) * (seg / params.dref));
}

// Folds one sample (scalar s over a segment of length seg) into the accumulator; returns
// whether the sample was invisible (opacity 0), which tells the skipping code to probe. MIP:
// whether it did not raise the maximum (inside a block that does, the next sample likely does).
fn composite_sample(acc: ptr<function, Accum>, s: f32, seg: f32) -> bool {
    if (MODE == MODE_MIP) {
        let raised = s > (*acc).max_s;
        (*acc).max_s = max((*acc).max_s, s);
        return !raised;
    }
    let c = transfer(s);
    if (MODE == MODE_XRAY) {
        let tau = -log(1.0 - min(c.a, XRAY_ALPHA_MAX)) * (seg / params.dref);
        (*acc).trans += tau;
        (*acc).rgb += tau * c.rgb;
        return c.a == 0.0;
    }
    let alpha = slab_alpha(c.a, seg);
    (*acc).rgb += (*acc).trans * alpha * c.rgb;
    (*acc).trans *= 1.0 - alpha;
    if (1.0 - (*acc).trans >= params.termination) {
        (*acc).done = true;
    }
    return c.a == 0.0;
}

// ---- finish --------------------------------------------------------------------------------

fn finish(acc: Accum) -> vec3<f32> {
    let bg = params.background;
    if (MODE == MODE_MIP) {
        if (acc.max_s < 0.0) {
            return bg;
        }
        let c = transfer(acc.max_s);
        return c.a * c.rgb + (1.0 - c.a) * bg;
    }
    if (MODE == MODE_XRAY) {
        let tr = exp(-acc.trans);
        var mean_rgb = vec3<f32>(0.0);
        if (acc.trans > 0.0) {
            mean_rgb = acc.rgb / acc.trans;
        }
        return tr * bg + (1.0 - tr) * mean_rgb;
    }
    return acc.rgb + acc.trans * bg;
}
