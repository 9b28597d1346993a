//! raycast.cl: the single-pass OpenCL ray caster, twin of wgsl/raycast.wgsl (with geometry
//! layers: its layers_tex.wgsl composition): one work-item per pixel runs the whole skeleton
//! (setup, march, composite, finish), the march being march.h's march_window over all the ray's
//! segments. Needs common.h, skip.h, (for the layout probe) multipass.h and march.h in front;
//! backend::opencl::program concatenates them. With a skip structure (block, nn-*) it skips
//! empty space inside the loop; mode none keeps marching a saturated ray without compositing
//! (the cost early termination saves) and counts those samples; every other mode stops there.
//!
//! Counters: each work-item writes its own uint4 (rays, hits, samples, terminated), the host
//! sums them in u64. No global atomics (one contended address per counter), no work-group
//! barrier (on PoCL a barrier splits the kernel into work-item loops), and no u32 overflow: one
//! ray takes ceil(diagonal / step) samples, 3.5e6 for a 2048^3 volume at MIN_STEP, far below 2^32.
//!
//! Filter paths on PoCL 3.1 (pthread device, 2 shared cores of a Xeon with AVX-512), 256x256
//! image of the 128^3 f32 shepp-logan phantom, composite, step 0.5, kernel time from event
//! profiling, median of 12 frames alternating the two paths, two runs under load from other
//! work (benches/filter_paths.rs):
//!   EXACT_FILTER=1 (f32 buffer, eight loads blended here):          1.2 s, 1.5 s
//!   EXACT_FILTER=0 (image3d_t, read_imagef with CLK_FILTER_LINEAR): 1.6 s, 2.1 s
//! so the buffer path is 1.35-1.4x faster on PoCL. PoCL has no texture unit: its read_imagef is a
//! software routine (lib/kernel/read_image.cl) that, per call, applies the sampler's addressing
//! and filter modes at run time and, for each of the eight texels, reads the image descriptor,
//! branches on channel order, element size and data type and builds a float4 (four channels for
//! one CL_R value). The buffer path is eight plain float loads and seven scalar mixes.
//! The two agree to f32 rounding on PoCL (its filter weights are full f32).
//! `Filter::Hardware`, the default, maps to EXACT_FILTER=0 (the image) on every device, as on
//! the wgpu path: on a GPU the texture unit is the fast one. On PoCL, `filter = "exact"` is both
//! faster and the same image.

// The single-pass kernel, for plain and geometry programs alike (one name, as in WGSL).
// Through geometry (docs/GEOMETRY.md sections 5 and 8, twin of `march_window` and
// `finish_layers` in backend/cpu/march.rs): the segments of a plain ray (same positions), cut at
// every layer and clip flip inside them into pieces, each kept piece sampled at its own
// midpoint over its own length; layers composite when reached, then those behind the march
// and the opaque surface. A skip stops at the next layer's segment. The layer arguments (the
// peel's output, `GpuLayers` layout, see march.h) come after the others, with GEOMETRY only.
__kernel void raycast(
    struct Params params,
    struct SkipParams skip,
    VOLUME_T volume,
    __global const float4* tf,
    __global const uchar* block_empty,
    __global const uchar* dist,
    __global float4* out_rgba,
    __global uint4* counters
    LAYER_PARAMS
    SHADE_PARAMS
) {
    uint gx = (uint)get_global_id(0);
    uint gy = (uint)get_global_id(1);
    uint w = params.image.x;
    uint h = params.image.y;
    // The global size is rounded up to whole work-groups.
    if (gx >= w || gy >= h) {
        return;
    }
    const struct Params* p = &params;
    size_t idx = (size_t)gy * (size_t)w + (size_t)gx;
    struct Ray ray = setup_ray(p, gx, gy);
    float2 span = setup_span(p, ray);
    uint n = march_count(p, span);
    struct GeoRay g = geo_begin(p, ray, span, n, idx LAYER_ARGS);
    uint taken = 0u;
#if MODE == 3
    if (n > 0u) {
        iso_begin(p, volume, &g, &taken);
    }
#endif
    // Single pass counts no sections.
    uint sections = 0u;
    march_window(p, &skip, volume, tf, block_empty, dist SHADE_FN_ARGS, &g, 0u, g.n, true, &taken, &sections);
    finish_layers(p, &g);
    // Iso: a pixel whose ray ended on a surface is written again by iso_shade.
    out_rgba[idx] = (float4)(finish(p, tf, g.acc), 1.0f);
#if MODE == 3
    iso_record(&g, idx ISO_ARGS);
#endif
    counters[idx] = (uint4)(1u, n > 0u ? 1u : 0u, taken, g.acc.done ? 1u : 0u);
}

#if MODE == 3
// The deferred shading dispatch of iso mode (docs/LIGHTING.md section 4; twin of the wgpu
// `iso_shade` stage): over the pixels the march listed (iso_counts[0] of them; the launch is
// rounded up to whole work-groups), lights the surface that ended the ray at its hit and
// writes C + T a rgb' + T (1 - a) background. Takes raycast's arguments (those of a frame
// without geometry), so the host sets them with the same helper, single and multi-pass.
__kernel void iso_shade(
    struct Params params,
    struct SkipParams skip,
    VOLUME_T volume,
    __global const float4* tf,
    __global const uchar* block_empty,
    __global const uchar* dist,
    __global float4* out_rgba,
    __global uint4* counters
    SHADE_PARAMS
) {
    uint k = (uint)get_global_id(0);
    if (k >= iso_counts[0]) {
        return;
    }
    const struct Params* p = &params;
    uint idx = iso_list[k];
    float4 ct = iso_hits[2u * idx];
    float4 hit = iso_hits[2u * idx + 1u];
    float4 c = shp->iso[(uint)hit.y].color;
    struct Ray ray = setup_ray(p, idx % p->image.x, idx / p->image.x);
    float3 x = ray.origin + hit.x * ray.dir;
    float3 rgb = shade(p, volume SHADE_FN_ARGS, c.xyz, x, ray.dir);
    out_rgba[idx] = (float4)(ct.xyz + ct.w * c.w * rgb + ct.w * (1.0f - c.w) * p->background.xyz, 1.0f);
}
#endif

// Writes sizeof and member offsets of the structs shared with Rust, in the order of
// backend::opencl::LAYOUT_PROBE (one line a struct, as there); tests/opencl_backend.rs compares
// them with offset_of!.
#define PROBE_SIZE(type) out[k++] = (uint)sizeof(type);
#define PROBE_OFFSET(var, member) out[k++] = (uint)((__private char*)&var.member - (__private char*)&var);
__kernel void layout_probe(__global uint* out) {
    if (get_global_id(0) != 0) {
        return;
    }
    struct Params q;
    struct WgCounters c;
    struct SkipParams sk;
    struct RayState rs;
    struct PassFrame pf;
    struct ShadeParams sh;
    uint k = 0u;
    PROBE_SIZE(struct Params) PROBE_OFFSET(q, focus) PROBE_OFFSET(q, right) PROBE_OFFSET(q, up)
    PROBE_OFFSET(q, forward) PROBE_OFFSET(q, box_min) PROBE_OFFSET(q, box_max)
    PROBE_OFFSET(q, background) PROBE_OFFSET(q, norm) PROBE_OFFSET(q, dims) PROBE_OFFSET(q, image)
    PROBE_SIZE(struct WgCounters) PROBE_OFFSET(c, rays) PROBE_OFFSET(c, hits)
    PROBE_OFFSET(c, samples) PROBE_OFFSET(c, terminated)
    PROBE_SIZE(uint4)
    PROBE_SIZE(struct SkipParams) PROBE_OFFSET(sk, cells) PROBE_OFFSET(sk, blocks) PROBE_OFFSET(sk, misc)
    PROBE_SIZE(struct RayState) PROBE_OFFSET(rs, rgb) PROBE_OFFSET(rs, trans) PROBE_OFFSET(rs, span)
    PROBE_OFFSET(rs, max_s) PROBE_OFFSET(rs, flags) PROBE_OFFSET(rs, next) PROBE_OFFSET(rs, count)
    PROBE_OFFSET(rs, resume) PROBE_OFFSET(rs, main_pass)
    PROBE_SIZE(struct PassFrame) PROBE_OFFSET(pf, pass_index) PROBE_OFFSET(pf, list_len)
    PROBE_OFFSET(pf, main_len) PROBE_OFFSET(pf, terminated)
    PROBE_SIZE(struct ShadeParams) PROBE_OFFSET(sh, material) PROBE_OFFSET(sh, grad_step) PROBE_OFFSET(sh, counts)
    PROBE_OFFSET(sh, lights) PROBE_OFFSET(sh, iso) PROBE_SIZE(struct GpuLight) PROBE_OFFSET(sh, lights[0].color)
    PROBE_SIZE(struct GpuIso) PROBE_OFFSET(sh, iso[0].value)
}
