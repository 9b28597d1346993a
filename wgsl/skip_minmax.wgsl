//! skip_minmax.wgsl: per cell, the min and max key over its eight corner voxels (indices clamped
//! to the grid, so a one-voxel axis has one cell using voxel 0), as crates/volcast-core/src/skip/classify.rs takes
//! them; once per volume, one z slab of voxel keys at a time. 16-bit keys pack into one word a
//! cell (min | max << 16); 32-bit keys (bp.extra.w = 1) take two (min, max).

@compute @workgroup_size(8, 8, 4)
fn skip_minmax(@builtin(global_invocation_id) id: vec3<u32>) {
    let c = bp.cells.xyz;
    let k = id.z + bp.pass_info.w;
    if id.x >= c.x || id.y >= c.y || k >= c.z {
        return;
    }
    let d = bp.dims.xyz;
    let z0 = bp.dims.w;
    let i1 = min(id.x + 1u, d.x - 1u);
    let j1 = min(id.y + 1u, d.y - 1u);
    let k1 = min(k + 1u, d.z - 1u);
    var mn = 0xffffffffu;
    var mx = 0u;
    for (var n = 0u; n < 8u; n++) {
        let x = select(id.x, i1, (n & 1u) != 0u);
        let y = select(id.y, j1, (n & 2u) != 0u);
        let z = select(k, k1, (n & 4u) != 0u) - z0;
        let v = keys[x + d.x * (y + d.y * z)];
        mn = min(mn, v);
        mx = max(mx, v);
    }
    let cell = id.x + c.x * (id.y + c.y * k);
    if bp.extra.w != 0u {
        minmax[2u * cell] = mn;
        minmax[2u * cell + 1u] = mx;
    } else {
        minmax[cell] = mn | (mx << 16u);
    }
}
