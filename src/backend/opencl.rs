//! The OpenCL backend: `opencl/raycast.cl` after `opencl/common.h`, twin of the wgpu compute path
//! (same phases, sample positions and counters), on any OpenCL 1.2 device, PoCL on a CPU included.
//!
//! The `.cl`/`.h` files are the kernel source; they are compiled into the binary with
//! `include_str!` and concatenated into one program string, so the binary runs from any
//! directory. One program per `FeatureKey` (`-D MODE`, `-D EXACT_FILTER`), built on first use
//! and cached. Volume and TF are uploaded once and again only when the scene's `Arc<Volume>` or
//! `TransferFunction` changes. GPU time is the kernel's event profiling interval.
//!
//! Limits: `Filter::Hardware` needs image support and a `CL_R` 3-D image format for the volume's
//! texel type; without them the frame runs with the exact filter instead (`last_key` says
//! which ran), as the wgpu backend does. Errors are `Error::Device` / `Error::DeviceLimit`, never
//! panics; with no OpenCL platform at all the message names the packages to install.

use super::{Backend, Counters, Frame};
use crate::error::{Error, Result};
use crate::layout::{FeatureKey, RaycastParams, WgCounters, WORKGROUP};
use crate::scene::{Filter, Scene};
use crate::transfer::TransferFunction;
use crate::volume::{Volume, VoxelData};
use ocl::enums::{DeviceInfo, DeviceInfoResult, ImageChannelDataType, ImageChannelOrder, MemObjectType, ProfilingInfo};
use ocl::flags::{CommandQueueProperties, DeviceType, MemFlags};
use ocl::{Buffer, Context, Device, Event, Image, Kernel, Platform, Program, Queue};
use std::collections::HashMap;
use std::ffi::CString;
use std::sync::Arc;

/// Shared declarations and phases (twin of `wgsl/common.wgsl`).
pub const COMMON_H: &str = include_str!("../../opencl/common.h");
/// The kernels (twin of `wgsl/raycast.wgsl`), plus the layout probe.
pub const RAYCAST_CL: &str = include_str!("../../opencl/raycast.cl");

/// What `OpenClBackend::layout_probe` returns, in order: sizes and member offsets in bytes of
/// the structs shared with Rust, as the OpenCL compiler lays them out.
pub const LAYOUT_PROBE: [&str; 17] = [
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
];

const NO_PLATFORM: &str = "no OpenCL platform found: install an OpenCL implementation, e.g. \
     `apt-get install pocl-opencl-icd` for a CPU one (it brings the ICD loader \
     ocl-icd-libopencl1), or your GPU vendor's OpenCL driver";

/// The program text: common.h then raycast.cl, with `#line` marks so build logs name the file.
pub fn program_source() -> String {
    format!("#line 1 \"opencl/common.h\"\n{COMMON_H}\n#line 1 \"opencl/raycast.cl\"\n{RAYCAST_CL}\n")
}

/// The compiler options that specialise the program on `key`: the same features, under the same
/// names, as the WGSL override constants of `FeatureKey::constants`.
pub fn build_options(key: &FeatureKey) -> String {
    format!("-D MODE={} -D EXACT_FILTER={}", key.mode_id(), u32::from(key.filter == Filter::Exact))
}

/// An ocl error in one line: its API status where it has one (ocl's own text is a banner).
fn describe(e: &ocl::OclCoreError) -> String {
    match e.api_status() {
        Some(status) => format!("{status:?}"),
        None => e.to_string().trim().to_string(),
    }
}

fn cl_err(what: &str) -> impl FnOnce(ocl::Error) -> Error + '_ {
    move |e| {
        let text = match &e {
            ocl::Error::OclCore(core) => describe(core),
            other => other.to_string().trim().to_string(),
        };
        Error::Device(format!("OpenCL {what}: {text}"))
    }
}

fn cl_core_err(what: &str) -> impl FnOnce(ocl::OclCoreError) -> Error + '_ {
    move |e| Error::Device(format!("OpenCL {what}: {}", describe(&e)))
}

/// Held while enumerating: PoCL 3.1 initialises its devices on the first clGetDeviceIDs and
/// answers CL_DEVICE_NOT_FOUND to a second thread that asks meanwhile (seen with parallel tests).
static ENUMERATE: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// One device of one platform, as `list_devices` shows it.
struct DeviceEntry {
    platform_idx: usize,
    device_idx: usize,
    platform: Platform,
    device: Device,
    platform_name: String,
    device_name: String,
    /// CL_DEVICE_TYPE in a word: GPU, CPU, accelerator or other.
    kind: &'static str,
}

impl DeviceEntry {
    fn label(&self) -> String {
        format!("{}:{} {} [{}] ({})", self.platform_idx, self.device_idx, self.device_name, self.kind, self.platform_name)
    }
}

/// Every device of every platform, or the install hint when there is no platform.
fn enumerate() -> Result<Vec<DeviceEntry>> {
    let _serial = ENUMERATE.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    // Ask the ICD loader directly first: ocl-core retries a missing platform list for ten
    // seconds before it gives up, which is only a delay for a machine that has no OpenCL.
    let mut count: ocl::ffi::cl_uint = 0;
    // SAFETY: a count-only query (no output array), the documented first call of the pair.
    let status = unsafe { ocl::ffi::clGetPlatformIDs(0, std::ptr::null_mut(), &mut count) };
    if status != 0 || count == 0 {
        return Err(Error::Device(format!("{NO_PLATFORM} (clGetPlatformIDs returned {status}, {count} platforms)")));
    }
    let ids = ocl::core::get_platform_ids().map_err(cl_core_err("platform list"))?;
    let mut out = Vec::new();
    for (pi, id) in ids.into_iter().enumerate() {
        let platform = Platform::new(id);
        let platform_name = platform.name().unwrap_or_else(|e| format!("<platform name: {e}>"));
        // Not Device::list_all: it turns an error into an empty list.
        let devices: Vec<Device> = ocl::core::get_device_ids(platform, None, None)
            .map_err(|e| Error::Device(format!("OpenCL device list of platform {pi} ({platform_name}): {}", describe(&e))))?
            .into_iter()
            .map(Device::from)
            .collect();
        for (di, device) in devices.into_iter().enumerate() {
            let device_name = device.name().unwrap_or_else(|e| format!("<device name: {e}>"));
            let kind = match device.info(DeviceInfo::Type) {
                Ok(DeviceInfoResult::Type(t)) if t.contains(DeviceType::GPU) => "GPU",
                Ok(DeviceInfoResult::Type(t)) if t.contains(DeviceType::CPU) => "CPU",
                Ok(DeviceInfoResult::Type(t)) if t.contains(DeviceType::ACCELERATOR) => "accelerator",
                _ => "other",
            };
            out.push(DeviceEntry {
                platform_idx: pi,
                device_idx: di,
                platform,
                device,
                platform_name: platform_name.clone(),
                device_name,
                kind,
            });
        }
    }
    Ok(out)
}

/// One line per OpenCL device: `P:D name [GPU|CPU|accelerator|other] (platform)`; `P:D` is what
/// `--cl-device` takes.
pub fn list_devices() -> Result<Vec<String>> {
    Ok(enumerate()?.iter().map(DeviceEntry::label).collect())
}

/// `spec`: `"P:D"` indices, or a case-insensitive substring of the device or platform name
/// (first match); none: the first GPU, else the first device.
fn select(entries: Vec<DeviceEntry>, spec: Option<&str>) -> Result<DeviceEntry> {
    let listing = |entries: &[DeviceEntry]| {
        if entries.is_empty() {
            "  (none: the OpenCL platforms report no devices)".to_string()
        } else {
            entries.iter().map(|e| format!("  {}", e.label())).collect::<Vec<_>>().join("\n")
        }
    };
    let pos = match spec {
        None => entries.iter().position(|e| e.kind == "GPU").or((!entries.is_empty()).then_some(0)),
        Some(s) => {
            let idx = s.split_once(':').and_then(|(p, d)| Some((p.trim().parse::<usize>().ok()?, d.trim().parse::<usize>().ok()?)));
            match idx {
                Some((p, d)) => entries.iter().position(|e| e.platform_idx == p && e.device_idx == d),
                None => {
                    let needle = s.to_lowercase();
                    entries.iter().position(|e| {
                        e.device_name.to_lowercase().contains(&needle) || e.platform_name.to_lowercase().contains(&needle)
                    })
                }
            }
        }
    };
    match pos {
        Some(i) => Ok(entries.into_iter().nth(i).expect("position came from this list")),
        None => Err(Error::Device(match spec {
            Some(s) => format!(
                "--cl-device {s:?} matches no OpenCL device (give P:D indices or part of a device or platform name); available devices:\n{}",
                listing(&entries)
            ),
            None => format!("no OpenCL device found; platforms and devices:\n{}", listing(&entries)),
        })),
    }
}

/// The limits checked before any allocation.
#[derive(Debug, Clone, Copy)]
struct Limits {
    image_support: bool,
    image3d_max: [usize; 3],
    max_alloc: u64,
}

fn query_limits(device: &Device) -> Result<Limits> {
    let info = |k: DeviceInfo| device.info(k).map_err(cl_err("device info"));
    let image_support = matches!(info(DeviceInfo::ImageSupport)?, DeviceInfoResult::ImageSupport(true));
    let dim = |k| -> Result<usize> {
        Ok(match info(k)? {
            DeviceInfoResult::Image3dMaxWidth(v) | DeviceInfoResult::Image3dMaxHeight(v) | DeviceInfoResult::Image3dMaxDepth(v) => v,
            _ => 0,
        })
    };
    let image3d_max = if image_support {
        [dim(DeviceInfo::Image3dMaxWidth)?, dim(DeviceInfo::Image3dMaxHeight)?, dim(DeviceInfo::Image3dMaxDepth)?]
    } else {
        [0; 3]
    };
    let max_alloc = match info(DeviceInfo::MaxMemAllocSize)? {
        DeviceInfoResult::MaxMemAllocSize(v) => v,
        _ => 0,
    };
    Ok(Limits { image_support, image3d_max, max_alloc })
}

/// `RaycastParams` as a by-value kernel argument (`struct Params params`).
#[repr(transparent)]
#[derive(Debug, Clone, Copy, PartialEq)]
struct ClParams(RaycastParams);

impl Default for ClParams {
    fn default() -> Self {
        ClParams(bytemuck::Zeroable::zeroed())
    }
}

// SAFETY: plain #[repr(C)] data of ten 16-byte vectors (Pod), laid out as `struct Params`
// (checked by tests/opencl_backend.rs::opencl_layout_matches_rust).
unsafe impl ocl::traits::OclPrm for ClParams {}

/// The volume as the kernel reads it.
enum VolumeMem {
    /// EXACT_FILTER=1: texel values as f32.
    Buffer(Buffer<f32>),
    /// EXACT_FILTER=0: CL_R images, read through the linear sampler.
    Unorm8(Image<u8>),
    Unorm16(Image<u16>),
    Float(Image<f32>),
}

struct VolumeUpload {
    /// Held so that `Arc::ptr_eq` identifies the uploaded volume safely.
    source: Arc<Volume>,
    mem: VolumeMem,
    /// `raw = texel * a + b`, as in the wgpu upload.
    texel_affine: (f64, f64),
}

struct TfUpload {
    source: TransferFunction,
    table: Buffer<f32>,
    size: usize,
}

/// Buffers that depend only on the image size, with their host copies.
struct FrameBuffers {
    width: u32,
    height: u32,
    out: Buffer<f32>,
    counters: Buffer<u32>,
    host_out: Vec<f32>,
    host_counters: Vec<u32>,
}

/// `(texels, affine)` exactly as `backend::wgpu::upload` stores them, as f32: u8 / 255,
/// u16 / 65535, anything else `(v - min) / (max - min)` of the data range.
fn texels_f32(vol: &Volume) -> (Vec<f32>, (f64, f64)) {
    match &vol.data {
        VoxelData::U8(v) => (v.iter().map(|&x| (x as f64 / 255.0) as f32).collect(), (255.0, 0.0)),
        VoxelData::U16(v) => (v.iter().map(|&x| (x as f64 / 65535.0) as f32).collect(), (65535.0, 0.0)),
        data => {
            let [lo, hi] = vol.range;
            let span = hi - lo;
            let inv = if span > 0.0 { 1.0 / span } else { 0.0 };
            ((0..data.len()).map(|i| ((data.get(i) - lo) * inv) as f32).collect(), (span, lo))
        }
    }
}

/// The image channel type the hardware path uses for this volume.
fn image_type(vol: &Volume) -> ImageChannelDataType {
    match vol.data {
        VoxelData::U8(_) => ImageChannelDataType::UnormInt8,
        VoxelData::U16(_) => ImageChannelDataType::UnormInt16,
        _ => ImageChannelDataType::Float,
    }
}

/// The OpenCL renderer: one device with its context and profiling queue, the programs built so
/// far, and the uploads of the scenes it last rendered.
pub struct OpenClBackend {
    device: Device,
    context: Context,
    queue: Queue,
    label: String,
    limits: Limits,
    /// CL_R image channel types this device can read as a 3-D image.
    image_types: Vec<ImageChannelDataType>,
    programs: HashMap<FeatureKey, Program>,
    volume_buffer: Option<VolumeUpload>,
    volume_image: Option<VolumeUpload>,
    tf: Option<TfUpload>,
    frame: Option<FrameBuffers>,
    /// The key the last frame actually ran with (hardware filter can fall back to exact).
    pub last_key: Option<FeatureKey>,
}

impl OpenClBackend {
    /// A backend on the device `cl_device` names (`"P:D"` or a name substring), else on the
    /// first GPU, else on the first device of any type.
    pub fn new(cl_device: Option<&str>) -> Result<OpenClBackend> {
        let entry = select(enumerate()?, cl_device)?;
        let context = Context::builder()
            .platform(entry.platform)
            .devices(entry.device)
            .build()
            .map_err(cl_err("context creation"))?;
        let queue = Queue::new(&context, entry.device, Some(CommandQueueProperties::new().profiling()))
            .map_err(cl_err("queue creation (with profiling)"))?;
        let limits = query_limits(&entry.device)?;
        let image_types = if limits.image_support {
            Image::<u8>::supported_formats(&context, MemFlags::new().read_only(), MemObjectType::Image3d)
                .map_err(cl_err("image format list"))?
                .into_iter()
                .filter_map(|f| f.ok())
                .filter(|f| f.channel_order == ImageChannelOrder::R)
                .map(|f| f.channel_data_type)
                .collect()
        } else {
            Vec::new()
        };
        Ok(OpenClBackend {
            device: entry.device,
            context,
            queue,
            label: format!("{} ({})", entry.device_name, entry.platform_name),
            limits,
            image_types,
            programs: HashMap::new(),
            volume_buffer: None,
            volume_image: None,
            tf: None,
            frame: None,
            last_key: None,
        })
    }

    /// Number of programs built so far (each feature key compiles once).
    pub fn program_count(&self) -> usize {
        self.programs.len()
    }

    /// The key a scene runs with here: its own, except that the hardware filter falls back to
    /// exact where the device has no 3-D images of the volume's format.
    pub fn effective_key(&self, scene: &Scene) -> FeatureKey {
        let mut key = FeatureKey::of(scene);
        if key.filter == Filter::Hardware && !self.image_types.contains(&image_type(&scene.volume)) {
            key.filter = Filter::Exact;
        }
        key
    }

    fn program(&mut self, key: FeatureKey) -> Result<&Program> {
        if !self.programs.contains_key(&key) {
            let program = self.build_source(&program_source(), &build_options(&key), &format!("raycast.{}", key.label()))?;
            self.programs.insert(key, program);
        }
        Ok(&self.programs[&key])
    }

    fn ensure_volume(&mut self, scene: &Scene, filter: Filter) -> Result<()> {
        let stale = |u: &Option<VolumeUpload>| matches!(u, Some(v) if !Arc::ptr_eq(&v.source, &scene.volume));
        if stale(&self.volume_buffer) || stale(&self.volume_image) {
            // A new volume: free the old one's device memory before allocating.
            self.volume_buffer = None;
            self.volume_image = None;
        }
        let vol = &scene.volume;
        let [nx, ny, nz] = vol.dims;
        let voxels = nx as u64 * ny as u64 * nz as u64;
        match filter {
            Filter::Exact if self.volume_buffer.is_none() => {
                let bytes = voxels * 4;
                if bytes > self.limits.max_alloc {
                    return Err(Error::DeviceLimit(format!(
                        "volume {} is {nx}x{ny}x{nz} voxels, a {bytes}-byte f32 buffer for the exact filter; \
                         {} allows {} bytes in one allocation (CL_DEVICE_MAX_MEM_ALLOC_SIZE)",
                        vol.name, self.label, self.limits.max_alloc
                    )));
                }
                let (texels, texel_affine) = texels_f32(vol);
                let buf = Buffer::<f32>::builder()
                    .context(&self.context)
                    .flags(MemFlags::new().read_only())
                    .len(texels.len())
                    .copy_host_slice(&texels)
                    .build()
                    .map_err(cl_err("volume buffer upload"))?;
                self.volume_buffer = Some(VolumeUpload { source: vol.clone(), mem: VolumeMem::Buffer(buf), texel_affine });
            }
            Filter::Hardware if self.volume_image.is_none() => {
                let m = self.limits.image3d_max;
                if nx as usize > m[0] || ny as usize > m[1] || nz as usize > m[2] {
                    return Err(Error::DeviceLimit(format!(
                        "volume {} is {nx}x{ny}x{nz} voxels; {} allows at most {}x{}x{} for a 3-D image \
                         (CL_DEVICE_IMAGE3D_MAX_WIDTH/HEIGHT/DEPTH); filter = \"exact\" uses a buffer instead",
                        vol.name, self.label, m[0], m[1], m[2]
                    )));
                }
                let ty = image_type(vol);
                let bpp: u64 = match ty {
                    ImageChannelDataType::UnormInt8 => 1,
                    ImageChannelDataType::UnormInt16 => 2,
                    _ => 4,
                };
                if voxels * bpp > self.limits.max_alloc {
                    return Err(Error::DeviceLimit(format!(
                        "volume {} is {nx}x{ny}x{nz} voxels, a {}-byte 3-D image; {} allows {} bytes in one \
                         allocation (CL_DEVICE_MAX_MEM_ALLOC_SIZE)",
                        vol.name,
                        voxels * bpp,
                        self.label,
                        self.limits.max_alloc
                    )));
                }
                let dims = [nx as usize, ny as usize, nz as usize];
                let (mem, texel_affine) = match &vol.data {
                    VoxelData::U8(v) => (VolumeMem::Unorm8(self.image(dims, ty, v)?), (255.0, 0.0)),
                    VoxelData::U16(v) => (VolumeMem::Unorm16(self.image(dims, ty, v)?), (65535.0, 0.0)),
                    _ => {
                        let (texels, affine) = texels_f32(vol);
                        (VolumeMem::Float(self.image(dims, ty, &texels)?), affine)
                    }
                };
                self.volume_image = Some(VolumeUpload { source: vol.clone(), mem, texel_affine });
            }
            _ => {}
        }
        if !matches!(&self.tf, Some(t) if t.source == scene.transfer) {
            let table: Vec<f32> = scene.transfer.bake().into_iter().flatten().collect();
            let buf = Buffer::<f32>::builder()
                .context(&self.context)
                .flags(MemFlags::new().read_only())
                .len(table.len())
                .copy_host_slice(&table)
                .build()
                .map_err(cl_err("transfer-function upload"))?;
            self.tf = Some(TfUpload { source: scene.transfer.clone(), table: buf, size: table.len() / 4 });
        }
        Ok(())
    }

    fn image<T: ocl::traits::OclPrm>(&self, dims: [usize; 3], ty: ImageChannelDataType, data: &[T]) -> Result<Image<T>> {
        Image::<T>::builder()
            .context(&self.context)
            .channel_order(ImageChannelOrder::R)
            .channel_data_type(ty)
            .image_type(MemObjectType::Image3d)
            .dims(dims)
            .flags(MemFlags::new().read_only())
            .copy_host_slice(data)
            .build()
            .map_err(cl_err("volume image upload"))
    }

    fn ensure_frame(&mut self, w: u32, h: u32) -> Result<()> {
        if matches!(&self.frame, Some(f) if f.width == w && f.height == h) {
            return Ok(());
        }
        self.frame = None;
        let pixels = w as usize * h as usize;
        let bytes = pixels as u64 * 16;
        if bytes > self.limits.max_alloc {
            return Err(Error::DeviceLimit(format!(
                "image {w}x{h} needs a {bytes}-byte output buffer; {} allows {} bytes in one allocation \
                 (CL_DEVICE_MAX_MEM_ALLOC_SIZE)",
                self.label, self.limits.max_alloc
            )));
        }
        let buf = |what| {
            Buffer::<f32>::builder()
                .context(&self.context)
                .flags(MemFlags::new().write_only())
                .len(pixels * 4)
                .build()
                .map_err(cl_err(what))
        };
        let out = buf("output buffer")?;
        let counters = Buffer::<u32>::builder()
            .context(&self.context)
            .flags(MemFlags::new().write_only())
            .len(pixels * 4)
            .build()
            .map_err(cl_err("counter buffer"))?;
        self.frame = Some(FrameBuffers {
            width: w,
            height: h,
            out,
            counters,
            host_out: vec![0.0; pixels * 4],
            host_counters: vec![0; pixels * 4],
        });
        Ok(())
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
        let key = FeatureKey { mode: crate::scene::Mode::Composite, filter: Filter::Exact, skip: crate::scene::SkipMode::Ert };
        let program = self.program(key)?.clone();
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

impl Backend for OpenClBackend {
    fn name(&self) -> &'static str {
        "opencl"
    }

    fn device_name(&self) -> String {
        self.label.clone()
    }

    /// One kernel launch per frame. `wall_time_ms` runs from the launch to the end of the
    /// readback: uploads and program builds are cached, so they stay out of frame timings.
    fn render(&mut self, scene: &Scene) -> Result<Frame> {
        scene.validate()?;
        let key = self.effective_key(scene);
        self.last_key = Some(key);
        self.ensure_volume(scene, key.filter)?;
        self.ensure_frame(scene.width, scene.height)?;
        let program = self.program(key)?.clone();
        let vol = match key.filter {
            Filter::Exact => self.volume_buffer.as_ref(),
            Filter::Hardware => self.volume_image.as_ref(),
        }
        .expect("volume uploaded above");
        let tf = self.tf.as_ref().expect("tf uploaded above");
        let params = ClParams(RaycastParams::new(scene, vol.texel_affine, tf.size));
        let frame = self.frame.as_mut().expect("frame buffers made above");

        let start = std::time::Instant::now();
        let (w, h) = (scene.width, scene.height);
        let gws = [w.div_ceil(WORKGROUP[0]) * WORKGROUP[0], h.div_ceil(WORKGROUP[1]) * WORKGROUP[1]];
        let mut kb = Kernel::builder();
        kb.program(&program)
            .name("raycast")
            .queue(self.queue.clone())
            .global_work_size([gws[0] as usize, gws[1] as usize])
            .local_work_size([WORKGROUP[0] as usize, WORKGROUP[1] as usize])
            .arg(params);
        match &vol.mem {
            VolumeMem::Buffer(b) => kb.arg(b),
            VolumeMem::Unorm8(i) => kb.arg(i),
            VolumeMem::Unorm16(i) => kb.arg(i),
            VolumeMem::Float(i) => kb.arg(i),
        };
        kb.arg(&tf.table).arg(&frame.out).arg(&frame.counters);
        // SAFETY: argument types are fixed by raycast.cl and set here in its order; ocl's check
        // cannot parse a by-value struct argument.
        unsafe { kb.disable_arg_type_check() };
        let kernel = kb.build().map_err(cl_err("kernel creation"))?;
        let mut event = Event::empty();
        // SAFETY: every buffer the kernel writes holds w*h elements and the kernel bounds-checks
        // the rounded-up global size against the image size.
        unsafe { kernel.cmd().enew(&mut event).enq() }.map_err(cl_err("kernel launch"))?;
        // Blocking reads on the in-order queue: the kernel has finished when they return.
        frame.out.read(&mut frame.host_out).queue(&self.queue).enq().map_err(cl_err("image readback"))?;
        frame.counters.read(&mut frame.host_counters).queue(&self.queue).enq().map_err(cl_err("counter readback"))?;
        let gpu_time_ms = match (
            event.profiling_info(ProfilingInfo::Start).and_then(|r| Ok(r.time()?)),
            event.profiling_info(ProfilingInfo::End).and_then(|r| Ok(r.time()?)),
        ) {
            (Ok(t0), Ok(t1)) => Some(t1.saturating_sub(t0) as f64 * 1e-6),
            _ => None,
        };
        let mut counters = Counters::default();
        for c in bytemuck::cast_slice::<u32, WgCounters>(&frame.host_counters) {
            counters.rays += c.rays as u64;
            counters.hits += c.hits as u64;
            counters.samples += c.samples as u64;
            counters.terminated += c.terminated as u64;
        }
        let rgb = frame.host_out.chunks_exact(4).map(|p| [p[0], p[1], p[2]]).collect();
        Ok(Frame { width: w, height: h, rgb, counters, passes: Vec::new(), skip_build_ms: None, gpu_time_ms, wall_time_ms: start.elapsed().as_secs_f64() * 1e3 })
    }
}
