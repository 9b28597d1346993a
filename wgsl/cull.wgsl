//! cull.wgsl: the compute stand-in for the depth-bounds test: appends to the pass's list every
//! ray whose resume pass has come and that still has work; the heavy stages then run over that
//! list only (indirect dispatch), so culled rays cost one 4-byte state read here and nothing
//! else.
//!
//! Needs multipass.wgsl in front. Mode none keeps saturated rays (the
//! thesis's no-culling baseline); every other mode culls them (early ray termination).

@compute @workgroup_size(64, 1, 1)
fn cull(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let id = linear_id(gid, nwg);
    if (id >= skip.misc.y) {
        return;
    }
    if (eligible_flags(states[id].flags, states[id].resume, frame.pass_index)) {
        lists[atomicAdd(&frame.list_len, 1u)] = id;
    }
}
