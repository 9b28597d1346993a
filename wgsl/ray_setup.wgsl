//! ray_setup.wgsl: the multi-pass setup stage: each ray's span and sample count, its initial
//! state, and the pixel of rays that miss the box. Counts rays and hits per workgroup.
//!
//! Needs stages.wgsl (the per-ray body) and finished_rays.wgsl in front.

@group(0) @binding(5) var<storage, read_write> wg_counters: array<WgCounters>;

var<workgroup> wg_rays: atomic<u32>;
var<workgroup> wg_hits: atomic<u32>;

var<workgroup> wg_finished: atomic<u32>;

@compute @workgroup_size(64, 1, 1)
fn ray_setup(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let id = linear_id(gid, nwg);
    if (id < skip.rays) {
        atomicAdd(&wg_rays, 1u);
        let o = stage_setup(id);
        if (o.hit) {
            atomicAdd(&wg_hits, 1u);
        } else {
            atomicAdd(&wg_finished, 1u);
        }
        if (o.terminated) {
            atomicAdd(&frame.terminated, 1u);
        }
    }
    workgroupBarrier();
    if (lid == 0u) {
        wg_counters[wid.y * nwg.x + wid.x] = WgCounters(atomicLoad(&wg_rays), atomicLoad(&wg_hits), 0u, 0u);
        let f = atomicLoad(&wg_finished);
        if (f > 0u) {
            atomicAdd(&finished_rays, f);
        }
    }
}
