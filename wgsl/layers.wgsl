//! layers.wgsl: the single-pass compute ray caster through geometry layers and clip flips
//! (docs/GEOMETRY.md sections 5 and 8), twin of `raycast_layers` in opencl/raycast.cl and of
//! `trace_layers` in backend/cpu.rs. Built only for scenes with meshes or clips
//! (Stage::RaycastLayers), so a scene without geometry compiles raycast.wgsl as before.
//!
//! Needs common.wgsl, skip.wgsl, cast.wgsl and raycast.wgsl in front (pixel_of, the counters).
//! Reads the peel's output (wgsl/peel.wgsl, `GpuLayers` layout: depth and rgba N + 1 slices,
//! clip N slices, slice-major). The segments are raycast's (same positions), each cut at the
//! opaque depth and at every layer and flip inside it into pieces, each piece sampled at its
//! own midpoint over its own length; termination after every sample and layer. No skip
//! structure (the frame is keyed `ert`), so the counters are the CPU's.

// false: the scene has no clips, every flip list is empty and the flip test is compiled out.
override CLIPS: bool = true;

// Twin of backend::wgpu::peel::PeelParams (peel.wgsl).
struct LayerParams {
    n_layers: u32,
    any_opaque: u32,
    surface_root: u32,
    n_clips: u32,
    inf: vec4<f32>,
}

// read_write as in peel.wgsl: one bind-group layout serves both (wgpu wants the access equal).
@group(2) @binding(0) var<storage, read_write> layer_depth: array<f32>;
@group(2) @binding(1) var<storage, read_write> layer_rgba: array<vec4<f32>>;
@group(2) @binding(2) var<storage, read_write> layer_clip: array<f32>;
@group(2) @binding(3) var<uniform> layer_params: LayerParams;

// A geometry layer (docs/GEOMETRY.md 5.3, composite mode): C += T a rgb, T *= 1 - a; done
// once the ray reaches the termination threshold.
fn composite_layer(acc: ptr<function, Accum>, c: vec4<f32>) {
    (*acc).rgb += (*acc).trans * c.w * c.xyz;
    (*acc).trans *= 1.0 - c.w;
    if (1.0 - (*acc).trans >= params.background.w) {
        (*acc).done = true;
    }
}

fn cast_layers(px: u32, py: u32) -> Cast {
    let w = params.image.x;
    let plane = w * params.image.y;
    let idx = py * w + px;
    let nl = layer_params.n_layers;
    let inf = layer_params.inf.x;
    let ray = setup_ray(px, py);
    let span = setup_span(ray);
    let n = march_count(span);
    var acc = composite_init();
    var taken = 0u;
    let dt = params.box_min.w;
    let t_end = layer_depth[nl * plane + idx];
    // The next layer and flip (+inf past the list: a missing entry is +inf).
    var layer = 0u;
    var flip = 0u;
    var kept = true;
    var next_l = select(inf, layer_depth[idx], nl > 0u);
    var next_f = inf;
    if (CLIPS && nl > 0u) {
        next_f = layer_clip[idx];
    }
    for (var i = 0u; i < n && !acc.done; i++) {
        let ta = span.x + f32(i) * dt;
        if (ta >= t_end) {
            break;
        }
        let tb = min(min(ta + dt, span.y), t_end);
        var pa = ta;
        loop {
            // Layers at or before the piece's start come first, then the flips there.
            while (next_l <= pa && !acc.done) {
                composite_layer(&acc, layer_rgba[layer * plane + idx]);
                layer += 1u;
                next_l = select(inf, layer_depth[min(layer, nl) * plane + idx], layer < nl);
            }
            if (acc.done) {
                break;
            }
            if (CLIPS) {
                while (next_f <= pa) {
                    kept = !kept;
                    flip += 1u;
                    next_f = select(inf, layer_clip[min(flip, nl - 1u) * plane + idx], flip < nl);
                }
            }
            let pb = min(tb, min(next_l, next_f));
            if (pb > pa && kept) {
                let s = march_sample(ray.origin + (0.5 * (pa + pb)) * ray.dir);
                taken += 1u;
                composite_sample(&acc, s, pb - pa);
                if (acc.done) {
                    break;
                }
            }
            if (pb >= tb) {
                break;
            }
            pa = pb;
        }
    }
    // Layers behind the volume, then the opaque surface (alpha 1).
    while (!acc.done && layer < nl && next_l < inf) {
        composite_layer(&acc, layer_rgba[layer * plane + idx]);
        layer += 1u;
        next_l = select(inf, layer_depth[min(layer, nl) * plane + idx], layer < nl);
    }
    if (!acc.done && t_end < inf) {
        composite_layer(&acc, layer_rgba[nl * plane + idx]);
    }
    return Cast(finish(acc), n > 0u, taken, acc.done);
}

@compute @workgroup_size(WG_X, WG_Y, 1)
fn raycast_layers(
    @builtin(local_invocation_index) lid: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let w = params.image.x;
    let h = params.image.y;
    let px = pixel_of(wid, lid, nwg);
    if (px.x < w && px.y < h) {
        let c = cast_layers(px.x, px.y);
        out_rgba[px.y * w + px.x] = vec4<f32>(c.rgb, 1.0);
        atomicAdd(&wg_rays, 1u);
        if (c.hit) {
            atomicAdd(&wg_hits, 1u);
        }
        atomicAdd(&wg_samples, c.taken);
        if (c.done) {
            atomicAdd(&wg_terminated, 1u);
        }
    }
    workgroupBarrier();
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
