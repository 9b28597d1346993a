//! cull.wgsl: the compute stand-in for the depth-bounds test: appends to the pass's list every
//! ray whose resume pass has come and that still has work; the heavy stages then run over that
//! list only (indirect dispatch), so culled rays cost one 8-byte state read here and nothing
//! else.
//!
//! Needs multipass.wgsl in front. Mode none keeps saturated rays (the
//! thesis's no-culling baseline); every other mode culls them (early ray termination).

// The indirect arguments of every pass's candidate list, 4 words a pass, grown here as
// append_main grows the main lists' (multipass.wgsl); only this stage binds them.
@group(3) @binding(0) var<storage, read_write> list_args: array<atomic<u32>>;

@compute @workgroup_size(64, 1, 1)
fn cull(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let id = linear_id(gid, nwg);
    let pass_index = pass_ctl.x;
    if (id >= skip.rays) {
        return;
    }
    if (eligible_flags(states[id].flags, states[id].resume, pass_index)) {
        let slot = atomicAdd(&pass_counts[PASS_WORDS * pass_index + 3u], 1u);
        lists[slot] = id;
        if (slot % LINEAR_WG == 0u) {
            let a = args_for_slot(slot);
            atomicMax(&list_args[4u * pass_index], a.x);
            atomicMax(&list_args[4u * pass_index + 1u], a.y);
            atomicMax(&list_args[4u * pass_index + 2u], 1u);
        }
    }
}
