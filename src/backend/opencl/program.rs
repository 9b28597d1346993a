//! The OpenCL program: the kernel source (the `.cl`/`.h` files, compiled into the binary and
//! concatenated), the `-D` options that specialise it on a `FeatureKey` and on geometry, the
//! cache of built programs, and the kernels of a frame with their arguments in the order the
//! kernels declare them.

use super::device::{cl_core_err, cl_err, describe};
use super::multipass::MultiPassBuffers;
use super::peel::PeelBuffers;
use super::shade::{GradientMem, IsoBuffers};
use super::upload::{SkipUpload, VolumeMem};
use super::OpenClBackend;
use crate::error::{Error, Result};
use crate::layout::{FeatureKey, RaycastParams, SkipParams};
use crate::scene::Filter;
use ocl::{Buffer, Kernel, Program, Queue};
use std::ffi::CString;

/// Shared declarations and phases (twin of `wgsl/common.wgsl`).
pub const COMMON_H: &str = include_str!("../../../opencl/common.h");
/// Skip-structure lookups (twin of `wgsl/skip.wgsl`).
pub const SKIP_H: &str = include_str!("../../../opencl/skip.h");
/// Multi-pass state and helpers (twin of `wgsl/multipass.wgsl`).
pub const MULTIPASS_H: &str = include_str!("../../../opencl/multipass.h");
/// The single-pass kernel (twin of `wgsl/raycast.wgsl`), plus the layout probe.
pub const RAYCAST_CL: &str = include_str!("../../../opencl/raycast.cl");
/// The multi-pass kernels (twins of `wgsl/{ray_setup,cull,intermediate,march_pass}.wgsl`).
pub const MULTIPASS_CL: &str = include_str!("../../../opencl/multipass.cl");
/// The depth-peeling kernel (`-D GEOMETRY=1` only): layers and clip flips per pixel.
pub const PEEL_CL: &str = include_str!("../../../opencl/peel.cl");
/// A ray through the peel's layers (`-D GEOMETRY=1` only; twin of the CPU's `GeoRay`).
pub const MARCH_H: &str = include_str!("../../../opencl/march.h");
/// Lighting and iso-surfaces (`-D LIGHTS=n`, `-D MODE=3`; twin of `wgsl/shade.wgsl` and of
/// `backend/cpu/shade.rs`).
pub const SHADE_H: &str = include_str!("../../../opencl/shade.h");
/// The precomputed-gradient kernel (`gradient`, built at upload for `gradient = "precomputed"`).
pub const GRADIENT_CL: &str = include_str!("../../../opencl/gradient.cl");

/// Pre-integrated segments (`-D PREINT=1`; twin of `wgsl/preint.wgsl`).
pub const PREINT_H: &str = include_str!("../../../opencl/preint.h");
/// The pre-integration table's build kernel (twin of `wgsl/preint_build.wgsl`).
pub const PREINT_CL: &str = include_str!("../../../opencl/preint.cl");

/// The program's files in concatenation order (each needs the ones before it).
pub const PROGRAM_FILES: [(&str, &str); 11] = [
    ("opencl/common.h", COMMON_H),
    ("opencl/preint.h", PREINT_H),
    ("opencl/shade.h", SHADE_H),
    ("opencl/skip.h", SKIP_H),
    ("opencl/multipass.h", MULTIPASS_H),
    ("opencl/march.h", MARCH_H),
    ("opencl/raycast.cl", RAYCAST_CL),
    ("opencl/multipass.cl", MULTIPASS_CL),
    ("opencl/peel.cl", PEEL_CL),
    ("opencl/gradient.cl", GRADIENT_CL),
    ("opencl/preint.cl", PREINT_CL),
];

/// What `OpenClBackend::layout_probe` returns, in order: sizes and member offsets in bytes of
/// the structs shared with Rust, as the OpenCL compiler lays them out.
pub const LAYOUT_PROBE: [&str; 46] = [
    "sizeof(Params)",
    "Params.focus",
    "Params.right",
    "Params.up",
    "Params.forward",
    "Params.box_min",
    "Params.box_max",
    "Params.background",
    "Params.norm",
    "Params.dims",
    "Params.image",
    "sizeof(WgCounters)",
    "WgCounters.rays",
    "WgCounters.hits",
    "WgCounters.samples",
    "WgCounters.terminated",
    "sizeof(uint4)",
    "sizeof(SkipParams)",
    "SkipParams.cells",
    "SkipParams.blocks",
    "SkipParams.misc",
    "sizeof(RayState)",
    "RayState.rgb",
    "RayState.trans",
    "RayState.span",
    "RayState.max_s",
    "RayState.flags",
    "RayState.next",
    "RayState.count",
    "RayState.resume",
    "RayState.main_pass",
    "sizeof(PassFrame)",
    "PassFrame.pass_index",
    "PassFrame.list_len",
    "PassFrame.main_len",
    "PassFrame.terminated",
    "sizeof(ShadeParams)",
    "ShadeParams.material",
    "ShadeParams.grad_step",
    "ShadeParams.counts",
    "ShadeParams.lights",
    "ShadeParams.iso",
    "sizeof(GpuLight)",
    "ShadeParams.lights[0].color",
    "sizeof(GpuIso)",
    "ShadeParams.iso[0].value",
];

/// The program text: `PROGRAM_FILES` in order, with `#line` marks so build logs name the file.
pub fn program_source() -> String {
    PROGRAM_FILES.iter().map(|(name, text)| format!("#line 1 \"{name}\"\n{text}\n")).collect()
}

/// The compiler options that specialise the program on `key`: the same features, under the same
/// names, as the WGSL override constants of `FeatureKey::constants`.
pub fn build_options(key: &FeatureKey) -> String {
    format!(
        "-D MODE={} -D EXACT_FILTER={} -D SKIP_MODE={} -D LIGHTS={} -D GRADIENT={}{}{}",
        key.mode_id(),
        u32::from(key.filter == Filter::Exact),
        key.skip.id(),
        key.lights,
        key.gradient.id(),
        // Only when on, so every program without them keeps its old options (and cache key).
        if key.jitter { " -D JITTER=1" } else { "" },
        if key.preint { format!(" -D PREINT=1 -D PREINT_SIDE={}", crate::transfer::preint::PREINT_SIDE) } else { String::new() },
    )
}

/// The options of a program for a scene with meshes or clips: `build_options` plus
/// `-D GEOMETRY=1`, which compiles in `peel`, the march's layer statements (opencl/march.h)
/// and the kernels' layer arguments. Scenes without geometry get `build_options` alone, so their program is the
/// one it always was.
pub fn geometry_build_options(key: &FeatureKey) -> String {
    format!("{} -D GEOMETRY=1", build_options(key))
}

/// `RaycastParams` as a by-value kernel argument (`struct Params params`).
#[repr(transparent)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct ClParams(pub(super) RaycastParams);

impl Default for ClParams {
    fn default() -> Self {
        ClParams(bytemuck::Zeroable::zeroed())
    }
}

// SAFETY: plain #[repr(C)] data of ten 16-byte vectors (Pod), laid out as `struct Params`
// (checked by tests/opencl_backend.rs::opencl_layout_matches_rust).
unsafe impl ocl::traits::OclPrm for ClParams {}

/// `SkipParams` as a by-value kernel argument (`struct SkipParams skip`).
#[repr(transparent)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(super) struct ClSkipParams(pub(super) SkipParams);

// SAFETY: plain #[repr(C)] data of three uint4 (Pod), laid out as `struct SkipParams` in
// opencl/skip.h (checked by the same layout test).
unsafe impl ocl::traits::OclPrm for ClSkipParams {}

impl OpenClBackend {
    /// The program of `key`, with or without geometry: built on first use (a PoCL build takes
    /// seconds), then cached for the backend's life.
    pub(super) fn program(&mut self, key: FeatureKey, geometry: bool) -> Result<&Program> {
        if !self.programs.contains_key(&(key, geometry)) {
            let (options, label) = if geometry {
                (geometry_build_options(&key), format!("raycast.{}+geometry", key.label()))
            } else {
                (build_options(&key), format!("raycast.{}", key.label()))
            };
            let options = format!("{options}{}", self.device_options(&key));
            let program = self.build_source(&program_source(), &options, &label)?;
            self.programs.insert((key, geometry), program);
        }
        Ok(&self.programs[&(key, geometry)])
    }

    /// Builds OpenCL C `source` with `options` for this backend's device (`label` names it in
    /// errors). A failure is an `Error::Device` holding the compiler's build log.
    pub fn build_source(&self, source: &str, options: &str, label: &str) -> Result<Program> {
        let src = CString::new(source).map_err(|_| Error::Device(format!("OpenCL program {label}: source holds a NUL byte")))?;
        let opts =
            CString::new(options).map_err(|_| Error::Device(format!("OpenCL program {label}: options hold a NUL byte")))?;
        let core = ocl::core::create_program_with_source(&self.context, &[src]).map_err(cl_core_err("program creation"))?;
        let device = &self.device;
        let built = ocl::core::build_program(&core, Some(&[device]), &opts, None, None);
        // Read the status as well: ocl-core reports a failed build with an empty log as success.
        let status = ocl::core::get_program_build_info(&core, device, ocl::enums::ProgramBuildInfo::BuildStatus);
        let ok = built.is_ok()
            && matches!(status, Ok(ocl::enums::ProgramBuildInfoResult::BuildStatus(ocl::enums::ProgramBuildStatus::Success)));
        if !ok {
            let log = match ocl::core::get_program_build_info(&core, device, ocl::enums::ProgramBuildInfo::BuildLog) {
                Ok(ocl::enums::ProgramBuildInfoResult::BuildLog(l)) => l,
                Ok(other) => format!("{other:?}"),
                Err(e) => format!("<no build log: {}>", describe(&e)),
            };
            let why = match (built, status) {
                // ocl-core wraps CL_BUILD_PROGRAM_FAILURE with the log, which is printed below.
                (Err(e), _) => e.api_status().map_or("CL_BUILD_PROGRAM_FAILURE".to_string(), |s| format!("{s:?}")),
                (Ok(()), s) => format!("build status {s:?}"),
            };
            return Err(Error::Device(format!(
                "OpenCL program {label} ({options}) failed to build on {}: {why}\nbuild log:\n{}",
                self.label,
                log.trim_end()
            )));
        }
        Ok(Program::from(core))
    }

    /// Sizes and member offsets of the shared structs as this device's compiler lays them out,
    /// named by `LAYOUT_PROBE`.
    pub fn layout_probe(&mut self) -> Result<Vec<(&'static str, usize)>> {
        let key = FeatureKey::plain(crate::scene::Mode::Composite, Filter::Exact, crate::scene::SkipMode::Ert);
        let program = self.program(key, false)?.clone();
        let out = Buffer::<u32>::builder()
            .context(&self.context)
            .len(LAYOUT_PROBE.len())
            .copy_host_slice(&[u32::MAX; LAYOUT_PROBE.len()])
            .build()
            .map_err(cl_err("layout probe buffer"))?;
        let kernel = Kernel::builder()
            .program(&program)
            .name("layout_probe")
            .queue(self.queue.clone())
            .global_work_size(1)
            .arg(&out)
            .build()
            .map_err(cl_err("layout probe kernel"))?;
        // SAFETY: the kernel writes LAYOUT_PROBE.len() u32s into `out`, which holds that many.
        unsafe { kernel.enq() }.map_err(cl_err("layout probe launch"))?;
        let mut host = vec![0u32; LAYOUT_PROBE.len()];
        out.read(&mut host).queue(&self.queue).enq().map_err(cl_err("layout probe readback"))?;
        Ok(LAYOUT_PROBE.iter().zip(host).map(|(n, v)| (*n, v as usize)).collect())
    }
}

/// The arguments every kernel of a frame shares, in raycast.cl's order; multipass.cl's
/// MULTIPASS_ARGS starts with the same eight and adds the multi-pass buffers.
pub(super) struct FrameArgs<'a> {
    pub(super) program: &'a Program,
    pub(super) queue: &'a Queue,
    pub(super) params: ClParams,
    pub(super) skip_params: ClSkipParams,
    pub(super) volume: &'a VolumeMem,
    pub(super) tf: &'a Buffer<f32>,
    pub(super) skip: &'a SkipUpload,
    pub(super) out: &'a Buffer<f32>,
    pub(super) counters: &'a Buffer<u32>,
    /// The peel's output, which the single-pass kernel and (with the section counts) the
    /// multi-pass kernels of a geometry program read after their other arguments.
    pub(super) layers: Option<&'a PeelBuffers>,
    /// Lit and iso frames: the `ShadeParams` buffer, the precomputed gradient (with
    /// `gradient = "precomputed"`), iso mode's hit buffers; after every other argument.
    pub(super) shade: Option<&'a Buffer<u32>>,
    pub(super) gradient: Option<&'a GradientMem>,
    pub(super) iso: Option<&'a IsoBuffers>,
}

impl FrameArgs<'_> {
    /// Kernel `name` of the frame's program with the frame's arguments: raycast.cl's eight,
    /// with `mp` the multi-pass buffers, with geometry the layers (and, multi-pass, the
    /// section counts), in the order the kernels declare them.
    pub(super) fn kernel(&self, name: &str, mp: Option<&MultiPassBuffers>) -> Result<Kernel> {
        let mut kb = Kernel::builder();
        kb.program(self.program).name(name).queue(self.queue.clone()).arg(self.params).arg(self.skip_params);
        match self.volume {
            VolumeMem::Buffer(b) => kb.arg(b),
            VolumeMem::Unorm8(i) => kb.arg(i),
            VolumeMem::Unorm16(i) => kb.arg(i),
            VolumeMem::Float(i) => kb.arg(i),
        };
        kb.arg(self.tf).arg(&self.skip.block_empty).arg(&self.skip.dist).arg(self.out).arg(self.counters);
        if let Some(m) = mp {
            kb.arg(&m.states).arg(&m.lists).arg(&m.frame).arg(&m.pass_counts);
        }
        if let Some(l) = self.layers {
            kb.arg(l.n).arg(&l.depth).arg(&l.rgba).arg(&l.clip);
            if mp.is_some() {
                kb.arg(&l.sections);
            }
        }
        // shade.h's SHADE_PARAMS, in its order.
        if let Some(s) = self.shade {
            kb.arg(s);
        }
        match self.gradient {
            Some(GradientMem::Buffer(b)) => kb.arg(b),
            Some(GradientMem::Half(i)) => kb.arg(i),
            Some(GradientMem::Float(i)) => kb.arg(i),
            None => &mut kb,
        };
        if let Some(i) = self.iso {
            kb.arg(&i.hits).arg(&i.list).arg(&i.counts);
        }
        // SAFETY: argument types are fixed by raycast.cl / MULTIPASS_ARGS and set here in their
        // order; ocl's check cannot parse a by-value struct argument.
        unsafe { kb.disable_arg_type_check() };
        kb.build().map_err(cl_err(&format!("kernel creation ({name})")))
    }
}
