//! volcast: a GPU volume ray caster (wgpu compute, OpenCL, float64 CPU reference) that
//! reimplements the techniques of "Use of GPU Functionality in Volume Rendering" (2005).
//!
//! This crate is the CLI and the viewer over the workspace's libraries: volcast-core (the
//! volume, scene, TF, camera, skip structures, geometry, the GPU interface and the CPU
//! reference), volcast-wgpu and volcast-opencl, re-exported here under one path.
//!
//! The stages are laid out as the system is: `volume` (grid, loaders, phantoms), `transfer`
//! (the TF), `camera`, `scene` (the TOML scene file), `geometry` (embedded meshes, clip
//! geometry and their per-pixel layers), `layout` (structs shared with WGSL and OpenCL),
//! `backend::{cpu, wgpu, opencl}` (the renderers; `wgpu::fragment` is the raster path),
//! `compare` (image statistics), `bench` (frame timing and the benchmark camera path), `plot`
//! (PNG charts), `output` (atomic file writes), `study` (what accuracy costs in time), `stats`
//! (a frame's statistics as JSON: `render --stats`, the Python module), and `cli`. Every
//! backend approximates the model in `../shared/design/rendering-model.md`.

// The library crates, under the paths they had before the workspace split (`volcast::scene`,
// `volcast::backend::wgpu`, ...), so that users, the tests and the Python module see one API.
pub use volcast_core::{abi, camera, error, geometry, layout, output, scene, skip, summary, transfer, volume};

pub mod backend;
pub mod bench;
pub mod cli;
pub mod compare;
pub mod plot;
pub mod stats;
pub mod study;
pub mod view;

pub use backend::{Backend, Counters, Frame};
pub use error::{Error, Result};
pub use scene::Scene;
