//! intermediate.wgsl: the thesis's intermediate pass: for each candidate ray, read the skip
//! structure at its position and compute the pass in which its next possibly visible sample
//! falls. A ray due in this pass goes to the main stage's list; the others store their resume
//! pass (the per-ray skip counter) and are culled until then. A ray whose skip leaves the box is
//! finished here.
//!
//! Needs stages.wgsl (the per-ray body) and finished_rays.wgsl in front. Over
//! the pass's candidate list (`lists[0, len)`), or with naive dispatch (skip.naive = 1) over every ray, each checking for itself.

// The workgroup's counts, added to the pass's (pass_counts), to the frame's terminations and
// to the finished rays once per workgroup, not once per ray.
var<workgroup> wg_taken: atomic<u32>;
var<workgroup> wg_finished: atomic<u32>;
var<workgroup> wg_terminated: atomic<u32>;
// Geometry: rays taken per layer section (entry 2 k of section_counts).
var<workgroup> wg_sections: array<atomic<u32>, MAX_SECTIONS>;

@compute @workgroup_size(64, 1, 1)
fn intermediate(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let k = linear_id(gid, nwg);
    let pass_index = pass_ctl.x;
    var id = 0xffffffffu;
    if (skip.naive == 1u) {
        if (k < skip.rays && eligible_flags(states[k].flags, states[k].resume, pass_index)) {
            id = k;
        }
    } else if (k < atomicLoad(&pass_counts[PASS_WORDS * pass_index + 3u])) {
        id = lists[k];
    }
    if (id != 0xffffffffu) {
        let o = stage_intermediate(id, pass_index);
        if (o.counted) {
            atomicAdd(&wg_taken, 1u);
            if (SECTIONS) {
                atomicAdd(&wg_sections[min(o.section, MAX_SECTIONS - 1u)], 1u);
            }
        }
        if (o.terminated) {
            atomicAdd(&wg_terminated, 1u);
        }
        if (o.resume == pass_index) {
            append_main(id, pass_index);
        } else if (o.resume == RESUME_FINISHED) {
            atomicAdd(&wg_finished, 1u);
        }
    }
    workgroupBarrier();
    if (SECTIONS && lid < MAX_SECTIONS) {
        let c = atomicLoad(&wg_sections[lid]);
        if (c > 0u) {
            atomicAdd(&section_counts[2u * lid], c);
        }
    }
    if (lid == 0u) {
        let t = atomicLoad(&wg_terminated);
        if (t > 0u) {
            atomicAdd(&frame.terminated, t);
        }
        let taken = atomicLoad(&wg_taken);
        if (taken > 0u) {
            atomicAdd(&pass_counts[PASS_WORDS * pass_index], taken);
        }
        let f = atomicLoad(&wg_finished);
        if (f > 0u) {
            atomicAdd(&finished_rays, f);
        }
    }
}
