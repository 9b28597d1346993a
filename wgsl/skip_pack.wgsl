//! skip_pack.wgsl: a grid of u32 values (cells or blocks) to bytes, four to a word, rows padded
//! to 256 bytes, for the copy into the renderer's R8Uint textures: squared box distances become
//! floor(sqrt(d2)) clamped to 255 (`d2_to_u8`, skip_build.wgsl), block flags go as they are.

@compute @workgroup_size(64)
fn skip_pack(@builtin(global_invocation_id) id: vec3<u32>) {
    let g = bp.pack.xyz;
    let words = bp.extra.z;
    if id.x >= words || id.y >= g.y || id.z >= g.z {
        return;
    }
    let row = g.x * (id.y + g.y * id.z);
    var word = 0u;
    for (var b = 0u; b < 4u; b++) {
        let x = id.x * 4u + b;
        if x < g.x {
            let v = src[row + x];
            let byte = select(d2_to_u8(v), v, bp.pack.w != 0u);
            word |= (byte & 0xffu) << (8u * b);
        }
    }
    packed[id.x + words * (id.y + g.y * id.z)] = word;
}
