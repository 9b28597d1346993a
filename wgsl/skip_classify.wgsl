//! skip_classify.wgsl: per cell, visible iff its max key reaches the threshold of its min key.
//! The table is the CPU's own rule (`VisibleRule::can_be_visible` on the window's f64 map of
//! the keys' raw values) tabulated per TF; the rule is monotone in the range, so one threshold
//! per min key captures it, and the GPU's answer is the CPU's bit for bit. 32-bit keys
//! (bp.extra.w = 1): the table is `H`'s steps, (start, threshold) pairs with starts increasing
//! from the volume's min key, and a cell takes the last step starting at or below its min.

@compute @workgroup_size(256)
fn skip_classify(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let c = folded_index(gid, groups, 256u);
    if c >= bp.cells.w {
        return;
    }
    var t: u32;
    var b: u32;
    if bp.extra.w != 0u {
        let a = minmax[2u * c];
        b = minmax[2u * c + 1u];
        // Binary search: the last of bp.extra.y steps whose start is <= a (step 0 starts at
        // the volume's min key, so one always is).
        var lo = 0u;
        var hi = bp.extra.y;
        while hi - lo > 1u {
            let mid = (lo + hi) / 2u;
            if threshold[2u * mid] <= a {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        t = threshold[2u * lo + 1u];
    } else {
        let mm = minmax[c];
        let a = mm & 0xffffu;
        b = mm >> 16u;
        t = threshold[min(a - bp.extra.x, bp.extra.y - 1u)];
    }
    vis[c] = select(CAP, 0u, t != NEVER && b >= t);
}
