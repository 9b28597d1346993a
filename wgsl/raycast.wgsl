//! raycast.wgsl: the single-pass compute ray caster: one invocation per pixel runs the whole
//! skeleton (setup, march, composite, finish) and stops at early termination.
//!
//! Needs common.wgsl and skip.wgsl in front. With a skip structure (block, nn-*) it skips
//! empty space inside the loop, the way modern single-pass ray casters do. Counters are reduced per workgroup (no global atomics), the
//! host sums them in u64. Workgroup shape comes from layout::WORKGROUP via WG_X / WG_Y.

override WG_X: u32 = 8u;
override WG_Y: u32 = 8u;

@group(0) @binding(4) var<storage, read_write> out_rgba: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read_write> wg_counters: array<WgCounters>;

var<workgroup> wg_rays: atomic<u32>;
var<workgroup> wg_hits: atomic<u32>;
var<workgroup> wg_samples: atomic<u32>;
var<workgroup> wg_terminated: atomic<u32>;

@compute @workgroup_size(WG_X, WG_Y, 1)
fn raycast(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let w = params.image.x;
    let h = params.image.y;
    if (gid.x < w && gid.y < h) {
        let ray = setup_ray(gid.x, gid.y);
        let span = setup_span(ray);
        let n = march_count(span);
        var acc = composite_init();
        var taken = 0u;
        var i = 0u;
        // Probe the skip structure only after an invisible sample: inside visible matter the
        // next cell is almost always visible too, and a probe costs a texture load.
        var probe = true;
        loop {
            if (i >= n) {
                break;
            }
            if (SKIP_MODE >= 2u && probe) {
                let j = skip_to(ray, span, i, n);
                if (j > i) {
                    i = j;
                    probe = false;
                    continue;
                }
            }
            let ta = span.x + f32(i) * params.box_min.w;
            let tb = min(ta + params.box_min.w, span.y);
            let s = march_sample(ray.origin + (0.5 * (ta + tb)) * ray.dir);
            taken += 1u;
            // Mode none keeps marching a saturated ray (the cost ERT saves) but composites no more.
            if (!acc.done) {
                probe = composite_sample(&acc, s, tb - ta);
            }
            if (acc.done && SKIP_MODE != 0u) {
                break;
            }
            i += 1u;
        }
        out_rgba[gid.y * w + gid.x] = vec4<f32>(finish(acc), 1.0);
        atomicAdd(&wg_rays, 1u);
        if (n > 0u) {
            atomicAdd(&wg_hits, 1u);
        }
        atomicAdd(&wg_samples, taken);
        if (acc.done) {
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
