//! layers.wgsl: the single-pass compute ray caster through geometry layers and clip flips
//! (docs/GEOMETRY.md sections 5 and 8), twin of `raycast_layers` in opencl/raycast.cl and of
//! `trace_layers` in backend/cpu.rs. Built only for scenes with meshes or clips
//! (Stage::RaycastLayers), so a scene without geometry compiles raycast.wgsl as before.
//!
//! Needs common.wgsl, skip.wgsl, cast.wgsl, raycast.wgsl (pixel_of, the counters) and
//! layer_march.wgsl (the march through the layers) in front. The segments are raycast's (same
//! positions), cut at the opaque depth and at every layer and flip inside them into pieces;
//! skipping as cast_ray's, but a skip never crosses a layer (GeoRay::single in cpu.rs), so the
//! counters are the CPU's in every skip mode.

fn cast_layers(px: u32, py: u32) -> Cast {
    let ray = setup_ray(px, py);
    let span = setup_span(ray);
    let count = march_count(span);
    var acc = composite_init();
    var g = geo_begin(py * params.image.x + px, span, count);
    var taken = 0u;
    var sections = 0u;
    var i = 0u;
    // As cast_ray: probe the skip structure after an invisible sample, and after a layer.
    var probe = true;
    loop {
        if (i >= g.n) {
            break;
        }
        if (geo_pass_to(&g, &acc, seg_boundary(g.t0, i))) {
            probe = true;
        }
        if (geo_stops(acc)) {
            break;
        }
        if (SKIP_MODE >= 2u && probe) {
            let j = geo_skip_from(ray, g, acc, i);
            if (j > i) {
                i = j;
                probe = false;
                continue;
            }
        }
        let o = geo_march_segment(ray, &g, &acc, i, probe, &sections);
        probe = o.probe;
        taken += o.taken;
        if (geo_stops(acc)) {
            break;
        }
        i += 1u;
    }
    // A ray that misses the box (g.n = 0) still meets its layers and surface here.
    geo_finish(g, &acc);
    return Cast(finish(acc), count > 0u, taken, acc.done);
}

@compute @workgroup_size(WG_X, WG_Y, 1)
fn raycast_layers(
    @builtin(local_invocation_index) lid: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let px = pixel_of(wid, lid, nwg);
    if (px.x < params.image.x && px.y < params.image.y) {
        record_cast(px, cast_layers(px.x, px.y));
    }
    workgroupBarrier();
    store_wg_counters(lid, wid, nwg);
}
