//! gradient.wgsl: builds the precomputed gradient texture at load (model section 8's
//! approximation, docs/LIGHTING.md): per voxel, central differences of the normalised values,
//! neighbour indices clamped to the grid, each difference divided by its index distance (2
//! inside, 1 at a border, 0 on a one-voxel axis, whose gradient is 0). Twin of
//! `Context::voxel_gradient_index` in backend/cpu/shade.rs. shade.wgsl interpolates it and
//! divides by the world size of an index step.
//!
//! Stands alone (its own bindings, not the frame's group 0).
//!
//! Why rgba16float: the values are s per index step in [-1, 1]; half floats resolve them to a
//! relative 2^-11 and keep the small gradients of smooth regions (where an 8-bit snorm's
//! absolute step of 1/127 rounds whole slopes to 0 or to one step, and turns normals), are
//! filterable everywhere and storage-writable in core WebGPU. rgba32float would be exact to f32
//! but is not filterable on every adapter and costs twice the memory. Measured on the engine
//! (tests/wgpu_iso.rs): mean normal error 0.004 deg on strong edges for rgba16float against
//! 1.4 deg for rgba8snorm, and over all non-flat voxels 0.0008 deg against 52 deg (rgba8snorm
//! rounds half of them to a zero gradient).

// Twin of backend::wgpu::gradient::GradientParams.
struct GradientParams {
    dims: vec4<u32>,
    // s = clamp(texel * x + y, 0, 1), as Params' norm_scale and norm_offset (wgsl/abi.wgsl).
    norm: vec4<f32>,
}

@group(0) @binding(0) var<uniform> gp: GradientParams;
@group(0) @binding(1) var grad_volume: texture_3d<f32>;
@group(0) @binding(2) var grad_out: texture_storage_3d<rgba16float, write>;

fn voxel_s(c: vec3<u32>) -> f32 {
    return clamp(textureLoad(grad_volume, c, 0).r * gp.norm.x + gp.norm.y, 0.0, 1.0);
}

@compute @workgroup_size(4, 4, 4)
fn gradient(@builtin(global_invocation_id) gid: vec3<u32>) {
    let n = gp.dims.xyz;
    if (any(gid >= n)) {
        return;
    }
    var g = vec3<f32>(0.0);
    for (var a = 0u; a < 3u; a++) {
        let lo_i = select(gid[a] - 1u, 0u, gid[a] == 0u);
        let hi_i = min(gid[a] + 1u, n[a] - 1u);
        if (hi_i == lo_i) {
            continue;
        }
        var p = gid;
        var q = gid;
        p[a] = hi_i;
        q[a] = lo_i;
        g[a] = (voxel_s(p) - voxel_s(q)) / f32(hi_i - lo_i);
    }
    textureStore(grad_out, gid, vec4<f32>(g, 0.0));
}
