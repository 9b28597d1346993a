//! volcast-core: what every volcast renderer shares, with no GPU API in it: the volume (grid,
//! loaders, phantoms), the transfer function, the camera, the scene (the TOML scene file and
//! the automatic scene), skip structures, embedded geometry, the GPU interface (`abi`, from
//! which wgsl/abi.wgsl and opencl/abi.h are generated) and a frame's uniforms (`layout`), the
//! `Backend` trait with the float64 CPU reference (`backend::cpu`), and the atomic output
//! writer. The GPU backends are the crates volcast-wgpu and volcast-opencl; the CLI and the
//! viewer are the crate volcast. Every backend approximates the model in
//! `../shared/design/rendering-model.md`.

pub mod abi;
pub mod backend;
pub mod camera;
pub mod error;
pub mod geometry;
pub mod layout;
pub mod output;
pub mod scene;
pub mod skip;
pub mod summary;
pub mod transfer;
pub mod volume;

pub use backend::{Backend, Counters, Frame};
pub use error::{Error, Result};
pub use scene::Scene;
