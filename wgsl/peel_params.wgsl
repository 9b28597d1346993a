//! peel_params.wgsl: the peel's uniform, declared once for the stages that read it: the compute
//! peel (peel.wgsl), the raster peel's resolve (peel_raster.wgsl) and the layer source of the
//! ray casters (layers_tex.wgsl).
//!
//! Twin of layout::PeelParams (Rust) and of `struct PeelParams` in opencl/peel.cl.

struct PeelParams {
    n_layers: u32,
    any_opaque: u32,
    surface_root: u32,
    n_clips: u32,
    // x: +inf (no infinity literal in WGSL); y: 1 when the raster peel wrote the surfaces.
    inf: vec4<f32>,
}
