//! peel_params.wgsl: the peel's uniform, declared once for the stages that read it: the compute
//! peel (peel.wgsl), the raster peel's resolve (peel_raster.wgsl) and the layer source of the
//! ray casters (layers_tex.wgsl).
//!
//! PeelParams itself is generated into abi.wgsl (crates/volcast-core/src/abi/); OpenCL passes these as kernel arguments.

