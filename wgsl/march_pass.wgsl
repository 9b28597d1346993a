//! march_pass.wgsl: the thesis's main pass: each ray of the pass's main list takes its samples
//! up to the end of this pass's M-sample window, at exactly the positions of single-pass
//! rendering, and composites them front to back into its state.
//!
//! Needs stages.wgsl (the per-ray body) and finished_rays.wgsl in front. Over
//! the pass's main list (`lists[rays, rays + len)`), or with naive dispatch over every ray, each checking
//! `main_pass` for itself.

// Rays and samples of the workgroup, added to the pass's (pass_counts) once per workgroup;
// terminations and finished rays likewise to the frame's.
var<workgroup> wg_rays: atomic<u32>;
var<workgroup> wg_samples: atomic<u32>;
var<workgroup> wg_terminated: atomic<u32>;
var<workgroup> wg_finished: atomic<u32>;
// Geometry: rays taken per layer section (entry 2 k + 1 of section_counts).
var<workgroup> wg_sections: array<atomic<u32>, MAX_SECTIONS>;

@compute @workgroup_size(64, 1, 1)
fn march_pass(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let k = linear_id(gid, nwg);
    let pass_index = pass_ctl.x;
    var id = 0xffffffffu;
    if (skip.naive == 1u) {
        if (k < skip.rays && states[k].main_pass == pass_index && (states[k].flags & FLAG_FINISHED) == 0u) {
            id = k;
        }
    } else if (k < atomicLoad(&pass_counts[PASS_WORDS * pass_index + 4u])) {
        id = lists[skip.rays + k];
    }
    if (id != 0xffffffffu) {
        let o = stage_march(id, pass_index);
        if (SECTIONS) {
            var m = o.sections;
            loop {
                if (m == 0u) {
                    break;
                }
                let k = firstTrailingBit(m);
                atomicAdd(&wg_sections[min(k, MAX_SECTIONS - 1u)], 1u);
                m &= m - 1u;
            }
        }
        if (o.terminated) {
            atomicAdd(&wg_terminated, 1u);
        }
        if (o.finished) {
            atomicAdd(&wg_finished, 1u);
        }
        atomicAdd(&wg_rays, 1u);
        atomicAdd(&wg_samples, o.taken);
    }
    workgroupBarrier();
    if (SECTIONS && lid < MAX_SECTIONS) {
        let c = atomicLoad(&wg_sections[lid]);
        if (c > 0u) {
            atomicAdd(&section_counts[2u * lid + 1u], c);
        }
    }
    if (lid == 0u) {
        let r = atomicLoad(&wg_rays);
        if (r > 0u) {
            atomicAdd(&pass_counts[PASS_WORDS * pass_index + 1u], r);
            atomicAdd(&pass_counts[PASS_WORDS * pass_index + 2u], atomicLoad(&wg_samples));
        }
        let t = atomicLoad(&wg_terminated);
        if (t > 0u) {
            atomicAdd(&frame.terminated, t);
        }
        let f = atomicLoad(&wg_finished);
        if (f > 0u) {
            atomicAdd(&finished_rays, f);
        }
    }
}
