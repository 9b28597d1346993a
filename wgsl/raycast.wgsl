//! raycast.wgsl: the single-pass compute ray caster: one invocation per pixel runs the whole
//! skeleton (setup, march, composite, finish) and stops at early termination; with
//! layers_tex.wgsl in the composition it marches through the scene's geometry layers (the peel
//! runs first), with layers_none.wgsl it is the plain caster.
//!
//! Needs cast.wgsl (the ray itself, shared with the fragment path) in front. Counters are reduced per workgroup (no global atomics); the host sums them in u64.
//! Workgroup shape and pixel order come from pixel_order.wgsl (WG_X, WG_Y, PIXEL_ORDER).

@group(0) @binding(4) var<storage, read_write> out_rgba: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read_write> wg_counters: array<WgCounters>;

var<workgroup> wg_rays: atomic<u32>;
var<workgroup> wg_hits: atomic<u32>;
var<workgroup> wg_samples: atomic<u32>;
var<workgroup> wg_terminated: atomic<u32>;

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
