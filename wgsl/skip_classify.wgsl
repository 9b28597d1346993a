//! skip_classify.wgsl: per cell, visible iff its max key reaches the threshold of its min key.
//! The table is the CPU's own rule (`VisibleRule::can_be_visible` on the window's f64 map of
//! the keys' raw values) tabulated per TF; the rule is monotone in the range, so one threshold
//! per min key captures it, and the GPU's answer is the CPU's bit for bit.

@compute @workgroup_size(256)
fn skip_classify(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let c = folded_index(gid, groups, 256u);
    if c >= bp.cells.w {
        return;
    }
    let mm = minmax[c];
    let a = mm & 0xffffu;
    let b = mm >> 16u;
    let t = threshold[min(a - bp.extra.x, bp.extra.y - 1u)];
    vis[c] = select(CAP, 0u, t != NEVER && b >= t);
}
