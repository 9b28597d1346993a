//! fragment_march.wgsl: the raster path's main-stage entry point where the adapter cannot force
//! the early depth test: the depth test then runs late, and march_fragment's own `main_pass`
//! check keeps the image the same. Needs fragment.wgsl in front.

@fragment
fn fs_march(@builtin(position) pos: vec4<f32>) {
    march_fragment(pos);
}
