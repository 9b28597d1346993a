//! Every integration test in one binary: each file of tests/ is a module here, named as the
//! file was (`cargo test --test suite hard_cases::` runs one file's tests).
//!
//! Why one binary: each test binary links wgpu, naga, ocl, egui and the image crates in full
//! (about 140 MB with line tables). Thirty-odd of them cost CI's two cores about 25 minutes of
//! linking and filled its disk; one binary links once.

// The GPU-backend macros (`for_each_gpu_backend!` and its siblings) are textually in scope in
// every module declared after this one.
#[macro_use]
mod common;

mod abi;
mod accuracy;
mod agreement;
mod auto_scene;
mod cli;
mod cli_support;
mod crosscheck;
mod device_limits;
mod formats;
mod fragment;
mod geometry;
mod geometry_passes;
mod gpu_geometry;
mod gpu_skip_build;
mod hard_cases;
mod hostile_input;
mod hostile_values;
mod iso;
mod known_answers;
mod lighting;
mod long_rays;
mod march_shape;
mod opencl_backend;
mod opencl_geometry;
mod proptest_parsers;
mod refactor_golden;
mod scene_file;
mod shaders;
mod skip_safety;
mod skip_structures;
mod tf_table;
mod tiles;
mod volume_io;
mod wgpu_geometry;
mod wgpu_iso;
