//! shade.h: lighting and iso-surfaces of the OpenCL ray caster (model sections 8 and 9,
//! docs/LIGHTING.md): the frame's `ShadeParams`, the gradient (central differences, or the
//! precomputed per-voxel image), the viewer-facing normal, Blinn-Phong over the frame's lights,
//! the lit composite of one sample, and the bisection of an iso bracket. Needs common.h in front.
//!
//! Twin of `crates/volcast-core/src/backend/cpu/shade.rs` (the f64 reference; same function names, in f32) and of
//! wgsl/shade.wgsl. Compiled in only where the key asks: `-D LIGHTS=n` (n > 0: a lit frame with
//! n lights; 0 compiles none of the functions below) and `-D GRADIENT=<0|1>` (central,
//! precomputed; `Gradient::id`); iso frames (`-D MODE=3`) are always lit. The structs are always
//! declared, for the layout probe (raycast.cl).

#ifndef LIGHTS
#define LIGHTS 0
#endif
#ifndef GRADIENT
#define GRADIENT 0
#endif
#if MODE == MODE_ISO && LIGHTS == 0
#error "iso frames are lit: -D MODE=3 needs -D LIGHTS=n with n >= 1 (FeatureKey::lights)"
#endif
#if MODE == MODE_ISO && GEOMETRY
#error "iso frames march no geometry layers (docs/LIGHTING.md section 1)"
#endif

#define LIT (LIGHTS > 0)

#if LIT

#if GRADIENT == GRADIENT_PRECOMPUTED
// The precomputed gradient (s per index step, per voxel; built by gradient.cl's `gradient`
// kernel). The exact filter reads a float4 buffer (eight loads); the hardware one a CL_RGBA
// image copied from the build's buffer: CL_HALF_FLOAT where the device supports that format
// (GRAD_HALF=1, the build writing halves), else CL_FLOAT (backend::opencl::shade says why the
// exact filter keeps floats).
#ifndef GRAD_HALF
#define GRAD_HALF 0
#endif
#if EXACT_FILTER
#if GRAD_HALF
#error "the exact filter's gradient buffer holds floats: GRAD_HALF=1 is for the hardware filter's image"
#endif
#define GRADIENT_T __global const float4*
#else
#define GRADIENT_T __read_only image3d_t
#endif
// The lighting arguments of a function (SHADE_FN_PARAMS) and of its call (SHADE_FN_ARGS).
#define SHADE_FN_PARAMS , __constant struct ShadeParams* shp, GRADIENT_T grad
#define SHADE_FN_ARGS , shp, grad
#else
#define SHADE_FN_PARAMS , __constant struct ShadeParams* shp
#define SHADE_FN_ARGS , shp
#endif

#else
#define SHADE_FN_PARAMS
#define SHADE_FN_ARGS
#endif

// Iso frames also write their deferred hits (docs/LIGHTING.md section 4): per pixel two float4
// (C, T) and (t, k), the compacted list of those pixels, and two counters (the list's length,
// the surfaces composited). A kernel's lighting and iso arguments come last (SHADE_PARAMS),
// after the layer ones; backend::opencl::program sets them in this order.
#if MODE == MODE_ISO
#define ISO_PARAMS , __global float4* iso_hits, __global uint* iso_list, __global uint* iso_counts
#define ISO_ARGS , iso_hits, iso_list, iso_counts
#else
#define ISO_PARAMS
#define ISO_ARGS
#endif
#define SHADE_PARAMS SHADE_FN_PARAMS ISO_PARAMS
#define SHADE_ARGS SHADE_FN_ARGS ISO_ARGS

// No iso hit on this ray (GeoRay.hit_k).
#define NO_HIT 0xffffffffu

#if LIT

// g(x) of model section 8: (s(x + h_a e_a) - s(x - h_a e_a)) / (2 h_a) per axis, s
// reconstructed with clamp to edge (march_sample), in world units.
float3 gradient_central(const struct Params* params, VOLUME_T volume, float3 h, float3 x) {
    float gx = (march_sample(params, volume, x + (float3)(h.x, 0.0f, 0.0f))
                - march_sample(params, volume, x - (float3)(h.x, 0.0f, 0.0f)))
               / (2.0f * h.x);
    float gy = (march_sample(params, volume, x + (float3)(0.0f, h.y, 0.0f))
                - march_sample(params, volume, x - (float3)(0.0f, h.y, 0.0f)))
               / (2.0f * h.y);
    float gz = (march_sample(params, volume, x + (float3)(0.0f, 0.0f, h.z))
                - march_sample(params, volume, x - (float3)(0.0f, 0.0f, h.z)))
               / (2.0f * h.z);
    return (float3)(gx, gy, gz);
}

#if GRADIENT == GRADIENT_PRECOMPUTED
#if EXACT_FILTER
// Per-voxel gradient i of the buffer (x fastest).
float3 grad_texel(GRADIENT_T grad, size_t i) {
    return grad[i].xyz;
}
#endif

// The precomputed variant at x: the per-voxel gradients interpolated trilinearly like the
// values (clamp to edge: the sampler, or eight loads as texel_exact), divided by the world
// size of an index step per axis.
float3 gradient_precomputed(const struct Params* params, GRADIENT_T grad, float3 h, float3 x) {
    float3 uvw = (x - params->box_min.xyz) / (params->box_max.xyz - params->box_min.xyz);
#if EXACT_FILTER
    int3 n = convert_int3(params->dims.xyz);
    float3 gc = clamp(uvw * convert_float3(n) - 0.5f, (float3)(0.0f), convert_float3(n - 1));
    int3 i0 = clamp(convert_int3(floor(gc)), (int3)(0), max(n - 2, (int3)(0)));
    int3 i1 = min(i0 + 1, n - 1);
    float3 f = gc - convert_float3(i0);
    size_t nx = (size_t)n.x;
    size_t nxy = nx * (size_t)n.y;
    size_t x0 = (size_t)i0.x, x1 = (size_t)i1.x;
    size_t y0 = (size_t)i0.y * nx, y1 = (size_t)i1.y * nx;
    size_t z0 = (size_t)i0.z * nxy, z1 = (size_t)i1.z * nxy;
    float3 x00 = mix(grad_texel(grad, x0 + y0 + z0), grad_texel(grad, x1 + y0 + z0), f.x);
    float3 x10 = mix(grad_texel(grad, x0 + y1 + z0), grad_texel(grad, x1 + y1 + z0), f.x);
    float3 x01 = mix(grad_texel(grad, x0 + y0 + z1), grad_texel(grad, x1 + y0 + z1), f.x);
    float3 x11 = mix(grad_texel(grad, x0 + y1 + z1), grad_texel(grad, x1 + y1 + z1), f.x);
    float3 g = mix(mix(x00, x10, f.y), mix(x01, x11, f.y), f.z);
#else
    float3 g = read_imagef(grad, volume_sampler, (float4)(uvw, 0.0f)).xyz;
#endif
    return g / h;
}
#endif

// The viewer-facing normal: m = -g, flipped to face v, then normalize(m + eps v); v where the
// field is flat, never degenerate (|m + eps v| >= eps).
float3 shade_normal(float3 g, float3 v, float eps) {
    float3 m = -g;
    if (dot(m, v) < 0.0f) {
        m = -m;
    }
    return normalize(m + eps * v);
}

// Blinn-Phong of the thesis's Cg listing over the frame's LIGHTS lights at x, normal n, view
// vector v: rgb (ka + kd sum c max(n.l, 0)) + ks sum w c spec, not clamped. A light's
// specular term is 0 where n.l <= 0; a point light exactly at x lights nothing there.
float3 blinn_phong(__constant struct ShadeParams* shp, float3 rgb, float3 x, float3 n, float3 v) {
    float3 diffuse = (float3)(0.0f);
    float3 specular = (float3)(0.0f);
    for (uint i = 0u; i < (uint)LIGHTS; i += 1u) {
        __constant const struct GpuLight* light = &shp->lights[i];
        float3 l = light->vector.xyz;
        if (GPU_LIGHT_KIND(light) == LIGHT_POINT) {
            float3 to = light->vector.xyz - x;
            float len = length(to);
            if (!(len > 0.0f)) {
                continue;
            }
            l = to / len;
        }
        float nl = dot(n, l);
        if (nl > 0.0f) {
            diffuse += light->color.xyz * nl;
            // l + v is never zero here: n . l > 0 while n . v > 0.
            float3 hv = normalize(l + v);
            specular += GPU_LIGHT_SPECULAR(light) * light->color.xyz * pow(fmax(dot(n, hv), 0.0f), shp->shininess);
        }
    }
    return rgb * ((float3)(shp->ambient) + shp->diffuse * diffuse) + shp->specular * specular;
}

// Lit colour of a sample or surface point of colour rgb at x on a ray of direction d.
// The frame's arguments come first (OpenCL C 1.2 has no images in structs).
float3 shade(const struct Params* params, VOLUME_T volume SHADE_FN_PARAMS, float3 rgb, float3 x, float3 d) {
    float3 h = shp->grad_step.xyz;
#if GRADIENT == GRADIENT_PRECOMPUTED
    float3 g = gradient_precomputed(params, grad, h, x);
#else
    float3 g = gradient_central(params, volume, h, x);
#endif
    float3 v = -d;
    float3 n = shade_normal(g, v, SHADE_PARAMS_GRAD_EPS(shp));
    return blinn_phong(shp, rgb, x, n, v);
}

#if MODE == MODE_COMPOSITE
// composite_sample of a lit composite frame (model section 8): the sample's colour lit at its
// own position before it is folded in; a sample of zero opacity adds nothing, so it is not lit.
// Returns whether the sample was invisible, as composite_sample does.
bool composite_lit(const struct Params* params, VOLUME_T volume, __global const float4* tf SHADE_FN_PARAMS,
                   struct Accum* acc, float s, float seg, float3 x, float3 d) {
    float4 c = transfer(params, tf, s);
    float alpha = slab_alpha(params, c.w, seg);
    float3 rgb = c.xyz;
    if (alpha > 0.0f) {
        rgb = shade(params, volume SHADE_FN_ARGS, rgb, x, d);
    }
    acc->rgb += acc->trans * alpha * rgb;
    acc->trans *= 1.0f - alpha;
    if (1.0f - acc->trans >= PARAMS_TERMINATION(params)) {
        acc->done = true;
    }
    return c.w == 0.0f;
}
#endif

#if MODE == MODE_ISO
// Bisection of the iso bracket [lo, hi] whose ends lie on opposite sides of `value` (side_lo:
// s(lo) >= value): counts.z steps in f32 (GPU_ISO_REFINE_STEPS), stopping early where the
// midpoint no longer splits the bracket; the hit is the final bracket's midpoint. Only the
// sides of the points tried decide, so a bracket whose end a skip jumped to refines as unskipped.
float iso_refine(const struct Params* params, __constant struct ShadeParams* shp, VOLUME_T volume, struct Ray ray,
                 float lo, float hi, bool side_lo, float value) {
    for (uint step = 0u; step < shp->iso_refine; step += 1u) {
        float m = 0.5f * (lo + hi);
        if (m <= lo || m >= hi) {
            break;
        }
        if ((march_sample(params, volume, ray.origin + m * ray.dir) >= value) == side_lo) {
            lo = m;
        } else {
            hi = m;
        }
    }
    return 0.5f * (lo + hi);
}
#endif

#endif
