//! iso_shade.wgsl: the deferred shading pass of iso mode (docs/LIGHTING.md section 4) over only
//! the listed pixels: the gradient at each hit, lit, composited over the state in front of it
//! and the background; and the single-thread stage that turns the list's length into the
//! indirect dispatch arguments; and the naive variant over every pixel (`compaction = false`).
//!
//! Needs iso.wgsl in front. The arguments live in group 1 (a dispatch may not read a buffer as
//! INDIRECT that it also binds as writable storage).

@group(0) @binding(4) var<storage, read_write> out_rgba: array<vec4<f32>>;
// Twin of the x, y, z of wgpu's DispatchIndirectArgs (w unused).
@group(1) @binding(0) var<storage, read_write> shade_args: vec4<u32>;

const ISO_WG: u32 = 64u;

@compute @workgroup_size(1, 1, 1)
fn iso_args() {
    let g = (atomicLoad(&iso_list.len) + ISO_WG - 1u) / ISO_WG;
    // Folded into y beyond the per-dimension limit, as iso_shade unfolds it.
    let x = min(g, 65535u);
    let y = (g + x - 1u) / max(x, 1u);
    shade_args = vec4<u32>(x, select(y, 0u, g == 0u), 1u, 0u);
}

@compute @workgroup_size(64, 1, 1)
fn iso_shade(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = gid.x + gid.y * nwg.x * ISO_WG;
    if (k >= atomicLoad(&iso_list.len)) {
        return;
    }
    let id = iso_list.ids[k];
    out_rgba[id] = vec4<f32>(iso_shade_pixel(id), 1.0);
}

// The naive variant (`[render] compaction = false`): one invocation per pixel, each shading its
// pixel if the march listed it (the hit records were cleared before the march), as a full-screen
// pass does; the compacted list's saving is measured against it (docs/BENCHMARKS.md).
@compute @workgroup_size(64, 1, 1)
fn iso_shade_all(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let id = gid.x + gid.y * nwg.x * ISO_WG;
    if (id >= params.image.x * params.image.y) {
        return;
    }
    if (iso_hits[id].listed == 0u) {
        return;
    }
    out_rgba[id] = vec4<f32>(iso_shade_pixel(id), 1.0);
}
