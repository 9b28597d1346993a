//! project.wgsl: the projection of world points to clip space that the raster pipelines share
//! (the fragment path's proxy box, fragment.wgsl, and the raster peel's triangles,
//! peel_raster.wgsl), relative to the focus q as the rays are, so the rasterised coverage
//! lines up with the rays.
//!
//! Needs common.wgsl in front (params).

// Clip position of world point p, with NDC depth z. Relative to q (the focus near the box, as
// the rays use), so a camera far away loses no precision: w = dot(p - q, f) + D.
fn project(p: vec3<f32>, z: f32) -> vec4<f32> {
    let v = p - params.focus;
    let x = dot(v, params.right) / params.tan_x;
    let y = dot(v, params.up) / params.tan_y;
    var w = 1.0;
    if (params.ortho < 0.5) {
        w = dot(v, params.forward) + params.focus_dist;
    }
    // z = depth * w: NDC depth after the divide is `z` on the whole face, and the clipper's
    // 0 <= z <= w becomes w >= 0: the eye plane, where the rays start.
    return vec4<f32>(x, y, z * w, w);
}
