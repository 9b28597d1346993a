//! skip_blocks.wgsl: the empty-block grid of crates/volcast-core/src/skip/block.rs: a block of 8^3 cells (fewer at
//! the far faces) is empty iff none of its cells is visible. One invocation per block.

@compute @workgroup_size(4, 4, 4)
fn skip_blocks(@builtin(global_invocation_id) id: vec3<u32>) {
    let nb = bp.pack.xyz;
    if id.x >= nb.x || id.y >= nb.y || id.z >= nb.z {
        return;
    }
    let c = bp.cells.xyz;
    let lo = id * 8u;
    let hi = min(lo + vec3<u32>(8u), c);
    var empty = 1u;
    for (var z = lo.z; z < hi.z && empty == 1u; z++) {
        for (var y = lo.y; y < hi.y; y++) {
            let row = c.x * (y + c.y * z);
            for (var x = lo.x; x < hi.x; x++) {
                if vis[row + x] == 0u {
                    empty = 0u;
                }
            }
        }
    }
    dst[id.x + nb.x * (id.y + nb.y * id.z)] = empty;
}
