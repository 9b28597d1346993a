//! shade.wgsl: lighting and iso refinement (model sections 8 and 9, docs/LIGHTING.md): the
//! gradient (central differences of the reconstructed field, or the precomputed per-voxel
//! texture interpolated), the viewer-facing normal, Blinn-Phong over the frame's lights, the lit
//! composite sample, and the bisection of an iso bracket.
//!
//! Needs common.wgsl in front. Twin of backend/cpu/shade.rs (same function names) and of
//! opencl/shade.h. Every caller is behind `LIGHTS > 0u` or `MODE == MODE_ISO`, so an unlit frame
//! compiles none of it (its bindings are then unused and stripped).

// Lights of a lit frame (FeatureKey::lights); 0: unlit, no gradient or lighting code.
override LIGHTS: u32 = 0u;
// 0 central differences (the model), 1 precomputed texture (Gradient::id).
override GRADIENT: u32 = 0u;

@group(0) @binding(6) var<uniform> shade_params: ShadeParams;
// Per-voxel gradients in s per index step (wgsl/gradient.wgsl builds it; a 1x1x1 dummy unless
// the scene asks for the precomputed variant).
@group(0) @binding(7) var gradient_tex: texture_3d<f32>;

// Model section 8: g_a(p) = (s(p + h_a e_a) - s(p - h_a e_a)) / (2 h_a).
fn gradient_central(p: vec3<f32>) -> vec3<f32> {
    let h = shade_params.grad_step;
    let ex = vec3<f32>(h.x, 0.0, 0.0);
    let ey = vec3<f32>(0.0, h.y, 0.0);
    let ez = vec3<f32>(0.0, 0.0, h.z);
    return vec3<f32>(
        (march_sample(p + ex) - march_sample(p - ex)) / (2.0 * h.x),
        (march_sample(p + ey) - march_sample(p - ey)) / (2.0 * h.y),
        (march_sample(p + ez) - march_sample(p - ez)) / (2.0 * h.z),
    );
}

// The precomputed texture trilinearly interpolated (the texture unit, or eight loads blended
// in f32 under EXACT_FILTER, as texel_exact does the values), then divided by the world size
// of an index step (h per axis).
fn gradient_precomputed(p: vec3<f32>) -> vec3<f32> {
    let uvw = (p - params.box_min) / (params.box_max - params.box_min);
    var g: vec3<f32>;
    if (EXACT_FILTER) {
        let n = vec3<i32>(params.dims);
        let gc = clamp(uvw * vec3<f32>(n) - 0.5, vec3<f32>(0.0), vec3<f32>(n - 1));
        let i0 = clamp(vec3<i32>(floor(gc)), vec3<i32>(0), max(n - 2, vec3<i32>(0)));
        let i1 = min(i0 + 1, n - 1);
        let f = gc - vec3<f32>(i0);
        let c000 = textureLoad(gradient_tex, vec3<i32>(i0.x, i0.y, i0.z), 0).xyz;
        let c100 = textureLoad(gradient_tex, vec3<i32>(i1.x, i0.y, i0.z), 0).xyz;
        let c010 = textureLoad(gradient_tex, vec3<i32>(i0.x, i1.y, i0.z), 0).xyz;
        let c110 = textureLoad(gradient_tex, vec3<i32>(i1.x, i1.y, i0.z), 0).xyz;
        let c001 = textureLoad(gradient_tex, vec3<i32>(i0.x, i0.y, i1.z), 0).xyz;
        let c101 = textureLoad(gradient_tex, vec3<i32>(i1.x, i0.y, i1.z), 0).xyz;
        let c011 = textureLoad(gradient_tex, vec3<i32>(i0.x, i1.y, i1.z), 0).xyz;
        let c111 = textureLoad(gradient_tex, vec3<i32>(i1.x, i1.y, i1.z), 0).xyz;
        let x00 = mix(c000, c100, f.x);
        let x10 = mix(c010, c110, f.x);
        let x01 = mix(c001, c101, f.x);
        let x11 = mix(c011, c111, f.x);
        g = mix(mix(x00, x10, f.y), mix(x01, x11, f.y), f.z);
    } else {
        g = textureSampleLevel(gradient_tex, volume_sampler, uvw, 0.0).xyz;
    }
    return g / shade_params.grad_step;
}

// The viewer-facing normal: m = -g, flipped to face v, then normalize(m + eps v).
fn shade_normal(g: vec3<f32>, v: vec3<f32>) -> vec3<f32> {
    var m = -g;
    if (dot(m, v) < 0.0) {
        m = -m;
    }
    return normalize(m + shade_params.grad_eps * v);
}

// Blinn-Phong of the thesis's Cg listing over the LIGHTS lights at x (normal n, view v): a
// light's specular term only where n . l > 0; a point light at x lights nothing.
fn blinn_phong(rgb: vec3<f32>, x: vec3<f32>, n: vec3<f32>, v: vec3<f32>) -> vec3<f32> {
    var diffuse = vec3<f32>(0.0);
    var specular = vec3<f32>(0.0);
    for (var k = 0u; k < LIGHTS; k++) {
        let light = shade_params.lights[k];
        var l = light.vector;
        if (light.kind == LIGHT_POINT) {
            let to = light.vector - x;
            let len = length(to);
            if (!(len > 0.0)) {
                continue;
            }
            l = to / len;
        }
        let nl = dot(n, l);
        if (nl > 0.0) {
            diffuse += light.color * nl;
            // l + v is never zero here: n . l > 0 while n . v > 0.
            let hv = normalize(l + v);
            specular += light.specular * light.color * pow(max(dot(n, hv), 0.0), shade_params.shininess);
        }
    }
    return rgb * (shade_params.ambient + shade_params.diffuse * diffuse) + shade_params.specular * specular;
}

// Lit colour of a sample or surface point of colour rgb at x on a ray of direction dir.
fn shade(rgb: vec3<f32>, x: vec3<f32>, dir: vec3<f32>) -> vec3<f32> {
    var g: vec3<f32>;
    if (GRADIENT == GRADIENT_PRECOMPUTED) {
        g = gradient_precomputed(x);
    } else {
        g = gradient_central(x);
    }
    let v = -dir;
    return blinn_phong(rgb, x, shade_normal(g, v), v);
}

// composite_sample at world point x on a ray of direction dir: in a lit composite frame a
// sample of non-zero opacity composites its lit colour (model section 8); otherwise (unlit
// frames: the branch is constant) it is composite_sample itself.
fn composite_sample_at(acc: ptr<function, Accum>, s: f32, seg: f32, x: vec3<f32>, dir: vec3<f32>) -> bool {
    if (LIGHTS == 0u || MODE != MODE_COMPOSITE) {
        return composite_sample(acc, s, seg);
    }
    let c = transfer(s);
    let alpha = slab_alpha(c.a, seg);
    var rgb = c.rgb;
    if (alpha > 0.0) {
        rgb = shade(c.rgb, x, dir);
    }
    (*acc).rgb += (*acc).trans * alpha * rgb;
    (*acc).trans *= 1.0 - alpha;
    if (1.0 - (*acc).trans >= params.termination) {
        (*acc).done = true;
    }
    return c.a == 0.0;
}

// Bisection of the iso bracket [lo, hi] whose ends lie on opposite sides of `value` (side_lo:
// s(lo) >= value), shade_params.iso_refine steps (GPU_ISO_REFINE_STEPS); the hit is the final
// bracket's midpoint. Only the sides of the points tried decide.
fn iso_refine(ray: Ray, lo_in: f32, hi_in: f32, side_lo: bool, value: f32) -> f32 {
    var lo = lo_in;
    var hi = hi_in;
    for (var k = 0u; k < shade_params.iso_refine; k++) {
        let m = 0.5 * (lo + hi);
        if (m <= lo || m >= hi) {
            break;
        }
        if ((march_sample(ray.origin + m * ray.dir) >= value) == side_lo) {
            lo = m;
        } else {
            hi = m;
        }
    }
    return 0.5 * (lo + hi);
}
