//! fragment_march_early.wgsl: the raster path's main-stage entry point with the early depth
//! test forced (`Features::SHADER_EARLY_DEPTH_TEST`), so rays not due in a pass cost no
//! invocation: the depth-bounds test the thesis used. Needs fragment.wgsl in front.

@fragment @early_depth_test(force)
fn fs_march(@builtin(position) pos: vec4<f32>) {
    march_fragment(pos);
}
