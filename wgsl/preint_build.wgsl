//! preint_build.wgsl: builds the pre-integration table (docs/ACCURACY.md 2) from the baked TF
//! for the scene's step: entry (i, j) integrates the segment from s = i / (P - 1) to
//! j / (P - 1) over one step, with s linear along it, by the midpoint rule over
//! `substeps * (|i - j| + 1)` slabs composited front to back through the baked table.
//! Run by backend::wgpu::preint on every TF or step change; twin of the OpenCL
//! `preint_build` kernel (opencl/preint.cl). Self-contained (its own bind group).

// Twin of layout::PreintParams.
struct PreintParams {
    // x: the step in reference lengths (dt / dref), y: TF table size, zw unused.
    info: vec4<f32>,
    // x: table side P, y: substeps per entry of |i - j| (PREINT_BUILD_SUBSTEPS), zw unused.
    side: vec4<u32>,
}

@group(0) @binding(0) var<uniform> pp: PreintParams;
@group(0) @binding(1) var build_tf: texture_1d<f32>;
@group(0) @binding(2) var table_out: texture_storage_2d<rgba32float, write>;

// TF(s) from the baked table, interpolated between entries (common.wgsl transfer).
fn build_transfer(s: f32) -> vec4<f32> {
    let last = pp.info.y - 1.0;
    let x = clamp(s, 0.0, 1.0) * last;
    let i0 = min(u32(x), u32(last) - 1u);
    let f = x - f32(i0);
    return mix(textureLoad(build_tf, i0, 0), textureLoad(build_tf, i0 + 1u, 0), f);
}

@compute @workgroup_size(8, 8, 1)
fn preint_build(@builtin(global_invocation_id) gid: vec3<u32>) {
    let side = pp.side.x;
    if (gid.x >= side || gid.y >= side) {
        return;
    }
    let last = f32(side - 1u);
    let s_f = f32(gid.x) / last;
    let s_b = f32(gid.y) / last;
    let span = u32(abs(i32(gid.x) - i32(gid.y)));
    let n = pp.side.y * (span + 1u);
    let h = pp.info.x / f32(n);
    var rgb = vec3<f32>(0.0);
    var trans = 1.0;
    for (var k = 0u; k < n; k++) {
        let u = (f32(k) + 0.5) / f32(n);
        let c = build_transfer(mix(s_f, s_b, u));
        var a = 1.0;
        if (c.a < 1.0) {
            a = 1.0 - exp2(log2(1.0 - c.a) * h);
        }
        rgb += trans * a * c.rgb;
        trans *= 1.0 - a;
    }
    textureStore(table_out, vec2<u32>(gid.x, gid.y), vec4<f32>(rgb, 1.0 - trans));
}
