//! volcast: a GPU volume ray caster (wgpu compute, OpenCL, float64 CPU reference) that
//! reimplements the techniques of "Use of GPU Functionality in Volume Rendering" (2005).
//!
//! The stages are laid out as the system is: `volume` (grid, loaders, phantoms), `transfer`
//! (the TF), `camera`, `scene` (the TOML scene file), `geometry` (embedded meshes, clip
//! geometry and their per-pixel layers), `layout` (structs shared with WGSL and OpenCL),
//! `backend::{cpu, wgpu, opencl}` (the renderers; `wgpu::fragment` is the raster path),
//! `compare` (image statistics), `bench` (frame timing and the benchmark camera path), `plot`
//! (PNG charts), `output` (atomic file writes), `study` (what accuracy costs in time), `stats`
//! (a frame's statistics as JSON: `render --stats`, the Python module), and `cli`. Every
//! backend approximates the model in `../shared/design/rendering-model.md`.

pub mod abi;
pub mod backend;
pub mod bench;
pub mod camera;
pub mod cli;
pub mod compare;
pub mod error;
pub mod geometry;
pub mod layout;
pub mod output;
pub mod plot;
pub mod scene;
pub mod skip;
pub mod stats;
pub mod study;
pub mod transfer;
pub mod view;
pub mod volume;

pub use backend::{Backend, Counters, Frame};
pub use error::{Error, Result};
pub use scene::Scene;
