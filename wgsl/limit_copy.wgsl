//! limit_copy.wgsl: the memory-bandwidth figure of `volcast bench --limit`: one invocation
//! copies one 16-byte word from a storage buffer to another (bytes moved = 2 x the size),
//! the dispatch folded into x and y past the per-dimension workgroup limit.

@group(0) @binding(0) var<storage, read> copy_src: array<vec4<u32>>;
@group(0) @binding(1) var<storage, read_write> copy_dst: array<vec4<u32>>;

@compute @workgroup_size(256, 1, 1)
fn limit_copy(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.y * nwg.x * 256u + gid.x;
    if (i < arrayLength(&copy_src)) {
        copy_dst[i] = copy_src[i];
    }
}
