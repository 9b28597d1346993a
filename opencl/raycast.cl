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
#if MODE == MODE_ISO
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
#if MODE == MODE_ISO
    iso_record(&g, idx ISO_ARGS);
#endif
    counters[idx] = (uint4)(1u, n > 0u ? 1u : 0u, taken, g.acc.done ? 1u : 0u);
}

#if MODE == MODE_ISO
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
    __constant const struct GpuIso* iso = &shp->iso[(uint)hit.y];
    float a = GPU_ISO_OPACITY(iso);
    struct Ray ray = setup_ray(p, idx % p->image.x, idx / p->image.x);
    float3 x = ray.origin + hit.x * ray.dir;
    float3 rgb = shade(p, volume SHADE_FN_ARGS, iso->color.xyz, x, ray.dir);
    out_rgba[idx] = (float4)(ct.xyz + ct.w * a * rgb + ct.w * (1.0f - a) * p->background.xyz, 1.0f);
}
#endif
