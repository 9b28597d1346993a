//! Every renderer under one path: the `Backend` trait, frames, counters and the CPU reference
//! from volcast-core, the GPU backends from their crates (`backend::wgpu` is volcast-wgpu,
//! `backend::opencl` volcast-opencl), and `create`, which builds any of them by name.

pub use volcast_core::backend::*;
pub use volcast_opencl as opencl;
pub use volcast_wgpu as wgpu;

/// The backend `kind`, on the device `opts` picks.
pub fn create(kind: BackendKind, opts: &BackendOptions) -> crate::Result<Box<dyn Backend>> {
    Ok(match kind {
        BackendKind::Cpu => Box::new(cpu::CpuBackend::new()),
        BackendKind::Wgpu => Box::new(wgpu::WgpuBackend::new()?),
        BackendKind::Fragment => Box::new(wgpu::fragment::FragmentBackend::new()?),
        BackendKind::Opencl => Box::new(opencl::OpenClBackend::new(opts.cl_device.as_deref())?),
    })
}
