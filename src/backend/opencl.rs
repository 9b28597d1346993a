//! The OpenCL backend: twin of the wgpu compute path (same phases, sample positions, skip
//! decisions and counters, per pass too), on any OpenCL 1.2 device, PoCL on a CPU included.
//! Single pass is one `raycast` launch (`opencl/raycast.cl`, in-loop skipping); multi-pass is
//! the thesis's structure, `ray_setup` then per pass `cull` / `intermediate` / `march_pass`
//! (`opencl/multipass.cl`), driven from the host because OpenCL 1.2 has no indirect dispatch
//! (`render_multipass` says how that differs from wgpu).
//!
//! The `.cl`/`.h` files are the kernel source; they are compiled into the binary with
//! `include_str!` and concatenated into one program string, so the binary runs from any
//! directory. One program per `FeatureKey` (`-D MODE`, `-D EXACT_FILTER`, `-D SKIP_MODE`),
//! holding every kernel, built on first use and cached. Volume and TF are uploaded once and
//! again only when the scene's `Arc<Volume>` or `TransferFunction` changes; skip structures
//! (`skip::SkipData`, built on the CPU) are cached under the key `backend::wgpu::skip_res` uses.
//! GPU time is the sum of the frame's kernel event profiling intervals (not the gaps between).
//! Scenes with meshes or clips build with `-D GEOMETRY=1` and run `peel` (`opencl/peel.cl`, the
//! layers from the device's own ray/triangle crossings) then `raycast_layers` or the multi-pass
//! kernels through those layers (`opencl/layers.h`, twin of the CPU's `GeoRay`; docs/GEOMETRY.md
//! section 9), in every skip mode; multi-pass frames also count per layer section
//! (`Frame::layers`).
//!
//! Limits: `Filter::Hardware` needs image support and a `CL_R` 3-D image format for the volume's
//! texel type; without them the frame runs with the exact filter instead (`last_key` says
//! which ran), as the wgpu backend does. Errors are `Error::Device` / `Error::DeviceLimit`, never
//! panics; with no OpenCL platform at all the message names the packages to install.

use super::{Backend, Counters, Frame, LayerCounts, PassCounts};
use crate::error::{Error, Result};
use crate::geometry::flat::FlatGeometry;
use crate::geometry::{Geometry, GpuLayers};
use crate::layout::{FeatureKey, PassFrame, RayState, RaycastParams, SkipParams, WgCounters, LINEAR_WORKGROUP, WORKGROUP};
use crate::scene::{Filter, Passes, Scene};
use crate::skip::{SkipData, BLOCK_SIZE};
use crate::transfer::TransferFunction;
use crate::volume::{Volume, VoxelData};
use ocl::enums::{DeviceInfo, DeviceInfoResult, ImageChannelDataType, ImageChannelOrder, MemObjectType, ProfilingInfo};
use ocl::flags::{CommandQueueProperties, DeviceType, MemFlags};
use ocl::{Buffer, Context, Device, Event, Image, Kernel, Platform, Program, Queue};
use std::collections::HashMap;
use std::ffi::CString;
use crate::skip::SkipKey;
use std::sync::Arc;

/// Shared declarations and phases (twin of `wgsl/common.wgsl`).
pub const COMMON_H: &str = include_str!("../../opencl/common.h");
/// Skip-structure lookups (twin of `wgsl/skip.wgsl`).
pub const SKIP_H: &str = include_str!("../../opencl/skip.h");
/// Multi-pass state and helpers (twin of `wgsl/multipass.wgsl`).
pub const MULTIPASS_H: &str = include_str!("../../opencl/multipass.h");
/// The single-pass kernel (twin of `wgsl/raycast.wgsl`), plus the layout probe.
pub const RAYCAST_CL: &str = include_str!("../../opencl/raycast.cl");
/// The multi-pass kernels (twins of `wgsl/{ray_setup,cull,intermediate,march_pass}.wgsl`).
pub const MULTIPASS_CL: &str = include_str!("../../opencl/multipass.cl");
/// The depth-peeling kernel (`-D GEOMETRY=1` only): layers and clip flips per pixel.
pub const PEEL_CL: &str = include_str!("../../opencl/peel.cl");
/// A ray through the peel's layers (`-D GEOMETRY=1` only; twin of the CPU's `GeoRay`).
pub const LAYERS_H: &str = include_str!("../../opencl/layers.h");

/// The program's files in concatenation order (each needs the ones before it).
pub const PROGRAM_FILES: [(&str, &str); 7] = [
    ("opencl/common.h", COMMON_H),
    ("opencl/skip.h", SKIP_H),
    ("opencl/multipass.h", MULTIPASS_H),
    ("opencl/layers.h", LAYERS_H),
    ("opencl/raycast.cl", RAYCAST_CL),
    ("opencl/multipass.cl", MULTIPASS_CL),
    ("opencl/peel.cl", PEEL_CL),
];

/// What `OpenClBackend::layout_probe` returns, in order: sizes and member offsets in bytes of
/// the structs shared with Rust, as the OpenCL compiler lays them out.
pub const LAYOUT_PROBE: [&str; 36] = [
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
];

const NO_PLATFORM: &str = "no OpenCL platform found: install an OpenCL implementation, e.g. \
     `apt-get install pocl-opencl-icd` for a CPU one (it brings the ICD loader \
     ocl-icd-libopencl1), or your GPU vendor's OpenCL driver";

/// The program text: `PROGRAM_FILES` in order, with `#line` marks so build logs name the file.
pub fn program_source() -> String {
    PROGRAM_FILES.iter().map(|(name, text)| format!("#line 1 \"{name}\"\n{text}\n")).collect()
}

/// The compiler options that specialise the program on `key`: the same features, under the same
/// names, as the WGSL override constants of `FeatureKey::constants`.
pub fn build_options(key: &FeatureKey) -> String {
    format!(
        "-D MODE={} -D EXACT_FILTER={} -D SKIP_MODE={}",
        key.mode_id(),
        u32::from(key.filter == Filter::Exact),
        key.skip.id()
    )
}

/// The options of a program for a scene with meshes or clips: `build_options` plus
/// `-D GEOMETRY=1`, which compiles in `peel`, `raycast_layers` and the multi-pass kernels'
/// layer arguments. Scenes without geometry get `build_options` alone, so their program is the
/// one it always was.
pub fn geometry_build_options(key: &FeatureKey) -> String {
    format!("{} -D GEOMETRY=1", build_options(key))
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

/// `SkipParams` as a by-value kernel argument (`struct SkipParams skip`).
#[repr(transparent)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct ClSkipParams(SkipParams);

// SAFETY: plain #[repr(C)] data of three uint4 (Pod), laid out as `struct SkipParams` in
// opencl/skip.h (checked by the same layout test).
unsafe impl ocl::traits::OclPrm for ClSkipParams {}


/// The skip structures on the device, as opencl/skip.h reads them.
struct SkipUpload {
    key: SkipKey,
    cells: [u32; 3],
    blocks: [u32; 3],
    /// 1 per empty 8^3 block, x fastest; one 0 byte when the mode has no block grid (OpenCL
    /// has no zero-sized buffers, and every kernel takes the argument).
    block_empty: Buffer<u8>,
    /// The mode's distance maps concatenated (octant: eight, in `skip::octant_of` order); one 0
    /// byte when it has none.
    dist: Buffer<u8>,
}

/// A scene's flattened geometry on the device: nodes, triangles, colours, clip records and
/// planes, and the flattening itself (its counts are kernel arguments).
type GeometryUpload = (Buffer<f32>, Buffer<f32>, Buffer<f32>, Buffer<u32>, Buffer<f32>, FlatGeometry);

/// Multi-pass state for one image size and pass count.
struct MultiPassBuffers {
    rays: u32,
    passes: u32,
    /// `RayState` per ray, as u32 words.
    states: Buffer<u32>,
    /// [0, rays) the pass's candidates, [rays, 2 rays) its main-stage rays.
    lists: Buffer<u32>,
    /// One `PassFrame`.
    frame: Buffer<u32>,
    /// Per pass: rays of the intermediate stage, rays of the main stage, samples.
    pass_counts: Buffer<u32>,
}

/// Work-items of a 1-D launch over `n` items: whole work-groups of LINEAR_WORKGROUP, each
/// work-item checking its index against `n` (as wgpu's dispatch of ceil(n / 64) groups).
fn linear_size(n: u32) -> usize {
    (n.div_ceil(LINEAR_WORKGROUP) * LINEAR_WORKGROUP) as usize
}

/// The frame's GPU time: the sum of its kernels' profiled run times; None where any event has
/// no profiling info.
fn kernel_time_ms(events: &[Event]) -> Option<f64> {
    let mut ns = 0u64;
    for e in events {
        let t0 = e.profiling_info(ProfilingInfo::Start).ok()?.time().ok()?;
        let t1 = e.profiling_info(ProfilingInfo::End).ok()?.time().ok()?;
        ns += t1.saturating_sub(t0);
    }
    Some(ns as f64 * 1e-6)
}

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

/// A geometry frame's peel: the flattened geometry it read and the layers it wrote, in the
/// `GpuLayers` layout (slice-major: depth and rgba `n + 1` slices, clip `n`).
struct PeelBuffers {
    width: u32,
    height: u32,
    n: u32,
    /// "peel.depth", "peel.rgba" (4 floats an entry), "peel.clip".
    depth: Buffer<f32>,
    rgba: Buffer<f32>,
    clip: Buffer<f32>,
    /// Multi-pass counts per layer section `k` (the layers a ray has passed): words `2 k`
    /// (intermediate) and `2 k + 1` (main), `n + 1` sections.
    sections: Buffer<u32>,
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
    /// Keyed by the feature key and whether it has geometry (`-D GEOMETRY=1`).
    programs: HashMap<(FeatureKey, bool), Program>,
    volume_buffer: Option<VolumeUpload>,
    volume_image: Option<VolumeUpload>,
    tf: Option<TfUpload>,
    frame: Option<FrameBuffers>,
    skip: Option<SkipUpload>,
    /// Build time of the skip structures when the last frame rebuilt them.
    skip_build_ms: Option<f64>,
    mp: Option<MultiPassBuffers>,
    /// The flattened geometry last uploaded, by `FlatGeometry::fingerprint`: frames that move
    /// only the camera reuse it instead of rebuilding the hierarchies.
    geometry_upload: Option<(u64, std::sync::Arc<GeometryUpload>)>,
    /// The key the last frame actually ran with (hardware filter can fall back to exact).
    pub last_key: Option<FeatureKey>,
    /// The last geometry frame's peel output (None until one ran; cleared by other frames).
    peel: Option<PeelBuffers>,
    /// Kernel time of the last geometry frame's peel, from event profiling.
    pub last_peel_ms: Option<f64>,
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
            skip: None,
            skip_build_ms: None,
            mp: None,
            geometry_upload: None,
            last_key: None,
            peel: None,
            last_peel_ms: None,
        })
    }

    /// Number of programs built so far (each feature key compiles once).
    pub fn program_count(&self) -> usize {
        self.programs.len()
    }

    /// The key a scene runs with here: its own, except that the hardware filter falls back to
    /// exact where the device has no 3-D images of the volume's format.
    pub fn effective_key(&self, scene: &Scene) -> FeatureKey {
        // The tile is the compute ray caster's launch shape; OpenCL keeps its own.
        let mut key = FeatureKey::of(scene).untiled();
        // Geometry picks the program here (`programs` is keyed by it), not the key.
        key.geometry = false;
        key.clip = false;
        if key.filter == Filter::Hardware && !self.image_types.contains(&image_type(&scene.volume)) {
            key.filter = Filter::Exact;
        }
        key
    }

    fn program(&mut self, key: FeatureKey, geometry: bool) -> Result<&Program> {
        if !self.programs.contains_key(&(key, geometry)) {
            let (options, label) = if geometry {
                (geometry_build_options(&key), format!("raycast.{}+geometry", key.label()))
            } else {
                (build_options(&key), format!("raycast.{}", key.label()))
            };
            let program = self.build_source(&program_source(), &options, &label)?;
            self.programs.insert((key, geometry), program);
        }
        Ok(&self.programs[&(key, geometry)])
    }

    /// The layers the last frame's peel found (`GpuLayers`: depths from the GPU rays' origins,
    /// the layout of `LayerImage::to_gpu`), read back from the device; None when the last frame
    /// had no geometry.
    pub fn last_layers(&self) -> Result<Option<GpuLayers>> {
        let Some(pb) = &self.peel else { return Ok(None) };
        let plane = pb.width as usize * pb.height as usize;
        let n = pb.n as usize;
        let mut depth = vec![0f32; (n + 1) * plane];
        let mut rgba = vec![0f32; 4 * (n + 1) * plane];
        let mut clip = vec![0f32; n * plane];
        pb.depth.read(&mut depth).queue(&self.queue).enq().map_err(cl_err("peel.depth readback"))?;
        pb.rgba.read(&mut rgba).queue(&self.queue).enq().map_err(cl_err("peel.rgba readback"))?;
        pb.clip.read(&mut clip).queue(&self.queue).enq().map_err(cl_err("peel.clip readback"))?;
        Ok(Some(GpuLayers {
            width: pb.width,
            height: pb.height,
            n_layers: pb.n,
            depth,
            rgba: rgba.chunks_exact(4).map(|c| [c[0], c[1], c[2], c[3]]).collect(),
            clip,
        }))
    }

    /// A read-only device copy of `data` named `what` ("peel.triangles"), checked against the
    /// allocation limit.
    fn upload<T: ocl::traits::OclPrm>(&self, what: &str, data: &[T]) -> Result<Buffer<T>> {
        let bytes = std::mem::size_of_val(data) as u64;
        if bytes > self.limits.max_alloc {
            return Err(Error::DeviceLimit(format!(
                "{what} needs {bytes} bytes; {} allows {} bytes in one allocation (CL_DEVICE_MAX_MEM_ALLOC_SIZE)",
                self.label, self.limits.max_alloc
            )));
        }
        Buffer::<T>::builder()
            .context(&self.context)
            .flags(MemFlags::new().read_only())
            .len(data.len())
            .copy_host_slice(data)
            .build()
            .map_err(cl_err(&format!("{what} upload")))
    }

    /// The peel's output buffers for this image size and layer count (kept between frames).
    fn ensure_peel(&mut self, w: u32, h: u32, n: u32) -> Result<()> {
        if matches!(&self.peel, Some(p) if p.width == w && p.height == h && p.n == n) {
            return Ok(());
        }
        self.peel = None;
        let plane = w as u64 * h as u64;
        let words = |what: &str, len: u64| -> Result<Buffer<f32>> {
            if len * 4 > self.limits.max_alloc {
                return Err(Error::DeviceLimit(format!(
                    "{what} for {w}x{h} pixels and {n} layers needs {} bytes; {} allows {} bytes in one \
                     allocation (CL_DEVICE_MAX_MEM_ALLOC_SIZE)",
                    len * 4,
                    self.label,
                    self.limits.max_alloc
                )));
            }
            Buffer::<f32>::builder()
                .context(&self.context)
                .flags(MemFlags::new().read_write())
                .len(len as usize)
                .build()
                .map_err(cl_err(what))
        };
        let nl = n as u64;
        self.peel = Some(PeelBuffers {
            width: w,
            height: h,
            n,
            depth: words("peel.depth", (nl + 1) * plane)?,
            rgba: words("peel.rgba", 4 * (nl + 1) * plane)?,
            clip: words("peel.clip", nl * plane)?,
            sections: Buffer::<u32>::builder()
                .context(&self.context)
                .flags(MemFlags::new().read_write())
                .len(2 * (n as usize + 1))
                .build()
                .map_err(cl_err("section counts"))?,
        });
        Ok(())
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

    /// A read-only device copy of `bytes`, checked against the allocation limit.
    fn byte_buffer(&self, what: &str, bytes: &[u8]) -> Result<Buffer<u8>> {
        if bytes.len() as u64 > self.limits.max_alloc {
            return Err(Error::DeviceLimit(format!(
                "{what} needs {} bytes; {} allows {} bytes in one allocation (CL_DEVICE_MAX_MEM_ALLOC_SIZE)",
                bytes.len(),
                self.label,
                self.limits.max_alloc
            )));
        }
        Buffer::<u8>::builder()
            .context(&self.context)
            .flags(MemFlags::new().read_only())
            .len(bytes.len())
            .copy_host_slice(bytes)
            .build()
            .map_err(cl_err(what))
    }

    /// Builds (or reuses) the skip structures of `scene`; `skip_build_ms` is their build time
    /// when this call rebuilt them, else None (as on the wgpu path).
    fn ensure_skip(&mut self, scene: &Scene) -> Result<()> {
        let key = SkipKey::of(scene);
        if self.skip.as_ref().is_some_and(|s| s.key.same(&key)) {
            self.skip_build_ms = None;
            return Ok(());
        }
        self.skip = None;
        let data = SkipData::build(scene);
        let mut blocks = data.cells.map(|c| c.div_ceil(BLOCK_SIZE));
        let block_bytes: Vec<u8> = match &data.block {
            Some(bg) => {
                blocks = bg.blocks;
                bg.empty.iter().map(|&e| e as u8).collect()
            }
            None => vec![0],
        };
        let mut dist_bytes = Vec::new();
        for (i, m) in data.maps.iter().enumerate() {
            // skip.h indexes every map with the volume's cell dims.
            if m.cells != data.cells {
                return Err(Error::Device(format!(
                    "skip structure: distance map {i} is {:?} cells, the volume has {:?}",
                    m.cells, data.cells
                )));
            }
            dist_bytes.extend_from_slice(&m.dist);
        }
        if dist_bytes.is_empty() {
            dist_bytes.push(0);
        }
        let block_empty = self.byte_buffer("skip block grid upload", &block_bytes)?;
        let dist = self.byte_buffer(&format!("skip distance maps upload ({} maps)", data.maps.len()), &dist_bytes)?;
        self.skip = Some(SkipUpload { key, cells: data.cells, blocks, block_empty, dist });
        self.skip_build_ms = data.structure_build_ms();
        Ok(())
    }

    fn ensure_multipass(&mut self, rays: u32, passes: u32) -> Result<()> {
        if matches!(&self.mp, Some(m) if m.rays == rays && m.passes == passes) {
            return Ok(());
        }
        self.mp = None;
        let words = |what: &str, n: u64| -> Result<Buffer<u32>> {
            if n * 4 > self.limits.max_alloc {
                return Err(Error::DeviceLimit(format!(
                    "multi-pass {what} for {rays} rays needs {} bytes; {} allows {} bytes in one allocation \
                     (CL_DEVICE_MAX_MEM_ALLOC_SIZE)",
                    n * 4,
                    self.label,
                    self.limits.max_alloc
                )));
            }
            Buffer::<u32>::builder()
                .context(&self.context)
                .flags(MemFlags::new().read_write())
                .len(n as usize)
                .build()
                .map_err(cl_err(what))
        };
        let state_words = (std::mem::size_of::<RayState>() / 4) as u64;
        self.mp = Some(MultiPassBuffers {
            rays,
            passes,
            states: words("ray states", rays as u64 * state_words)?,
            lists: words("work lists", 2 * rays as u64)?,
            frame: words("pass frame", (std::mem::size_of::<PassFrame>() / 4) as u64)?,
            pass_counts: words("pass counts", 3 * passes as u64)?,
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
struct FrameArgs<'a> {
    program: &'a Program,
    queue: &'a Queue,
    params: ClParams,
    skip_params: ClSkipParams,
    volume: &'a VolumeMem,
    tf: &'a Buffer<f32>,
    skip: &'a SkipUpload,
    out: &'a Buffer<f32>,
    counters: &'a Buffer<u32>,
    /// The peel's output, which `raycast_layers` and (with the section counts) the multi-pass
    /// kernels of a geometry program read after their other arguments.
    layers: Option<&'a PeelBuffers>,
}

impl FrameArgs<'_> {
    fn kernel(&self, name: &str, mp: Option<&MultiPassBuffers>) -> Result<Kernel> {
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
        // SAFETY: argument types are fixed by raycast.cl / MULTIPASS_ARGS and set here in their
        // order; ocl's check cannot parse a by-value struct argument.
        unsafe { kb.disable_arg_type_check() };
        kb.build().map_err(cl_err(&format!("kernel creation ({name})")))
    }
}

/// Enqueues `kernel` over `gws` work-items in work-groups of `lws` and keeps its event for the
/// frame's GPU time.
fn launch<D: Into<ocl::SpatialDims>>(kernel: &Kernel, gws: D, lws: D, events: &mut Vec<Event>, what: &str) -> Result<()> {
    let mut event = Event::empty();
    // SAFETY: every buffer a kernel writes is sized for the frame's rays (out, counters,
    // states: one element per ray; lists: two per ray; pass_counts: three per pass), and every
    // kernel bounds-checks its rounded-up global id against the ray count or list length.
    unsafe { kernel.cmd().global_work_size(gws).local_work_size(lws).enew(&mut event).enq() }
        .map_err(cl_err(&format!("kernel launch ({what})")))?;
    events.push(event);
    Ok(())
}

/// A multi-pass frame: `ray_setup`, then per pass `cull`, `intermediate`, `march_pass`, with
/// the same per-ray decisions as `backend::wgpu::multipass` (and the same pass count).
/// Returns the per-pass counts (trailing all-zero passes dropped, as wgpu and the CPU do), the
/// rays that terminated and, with geometry, the counts of every layer section (`n + 1`, none
/// dropped, as on the CPU).
///
/// How this differs from wgpu's indirect dispatch: OpenCL 1.2 cannot size a launch from a
/// device buffer, so the host runs the pass loop. At the start of each pass it writes
/// `PassFrame { pass_index, list_len: 0, main_len: 0 }` (non-blocking, from `headers`, which
/// outlives the queue's work) in place of wgpu's `begin_pass` kernel. With compaction it reads
/// back `list_len` after `cull` and `main_len` after `intermediate` (one-word blocking reads:
/// two host round trips per pass, which wgpu avoids) and launches `intermediate` /
/// `march_pass` over exactly those lists, rounded up to whole work-groups, or not at all when a
/// list is empty (wgpu dispatches zero groups). Without compaction (naive) nothing is read back
/// between passes: `intermediate` and `march_pass` run over every ray each pass and check
/// eligibility themselves (`skip.misc.z == 1`), as on wgpu.
fn render_multipass(
    args: &FrameArgs,
    mp: &MultiPassBuffers,
    compaction: bool,
    events: &mut Vec<Event>,
) -> Result<(Vec<PassCounts>, u64, Vec<LayerCounts>)> {
    let q = args.queue;
    let (rays, passes) = (mp.rays, mp.passes);
    let setup = args.kernel("ray_setup", Some(mp))?;
    let cull = args.kernel("cull", Some(mp))?;
    let intermediate = args.kernel("intermediate", Some(mp))?;
    let march = args.kernel("march_pass", Some(mp))?;
    let lws = LINEAR_WORKGROUP as usize;
    mp.frame.write(&[0u32; 4][..]).queue(q).enq().map_err(cl_err("pass frame reset"))?;
    mp.pass_counts.write(&vec![0u32; 3 * passes as usize][..]).queue(q).enq().map_err(cl_err("pass counts reset"))?;
    let section_words = args.layers.map_or(0, |l| 2 * (l.n as usize + 1));
    if let Some(l) = args.layers {
        l.sections.write(&vec![0u32; section_words][..]).queue(q).enq().map_err(cl_err("section counts reset"))?;
    }
    launch(&setup, linear_size(rays), lws, events, "ray_setup")?;
    let headers: Vec<[u32; 3]> = (0..passes).map(|p| [p, 0, 0]).collect();
    let looped = (|| -> Result<()> {
        for header in &headers {
            // SAFETY: `headers` lives until queue.finish() below has returned, on every path.
            unsafe { mp.frame.write(&header[..]).queue(q).block(false).enq() }.map_err(cl_err("pass start"))?;
            if !compaction {
                launch(&intermediate, linear_size(rays), lws, events, "intermediate (naive)")?;
                launch(&march, linear_size(rays), lws, events, "march_pass (naive)")?;
                continue;
            }
            launch(&cull, linear_size(rays), lws, events, "cull")?;
            let mut len = [0u32];
            mp.frame.read(&mut len[..]).offset(1).queue(q).enq().map_err(cl_err("list length readback"))?;
            if len[0] == 0 {
                continue;
            }
            launch(&intermediate, linear_size(len[0]), lws, events, "intermediate")?;
            mp.frame.read(&mut len[..]).offset(2).queue(q).enq().map_err(cl_err("main list length readback"))?;
            if len[0] > 0 {
                launch(&march, linear_size(len[0]), lws, events, "march_pass")?;
            }
        }
        Ok(())
    })();
    // The non-blocking header writes read `headers`: let them finish before it can drop.
    let finished = q.finish().map_err(cl_err("multi-pass queue finish"));
    looped?;
    finished?;
    drop(headers);
    let mut words = vec![0u32; 3 * passes as usize];
    mp.pass_counts.read(&mut words).queue(q).enq().map_err(cl_err("pass counts readback"))?;
    let mut frame = [0u32; 4];
    mp.frame.read(&mut frame[..]).queue(q).enq().map_err(cl_err("pass frame readback"))?;
    let mut out: Vec<PassCounts> = words
        .chunks_exact(3)
        .map(|c| PassCounts { intermediate: c[0] as u64, main: c[1] as u64, samples: c[2] as u64 })
        .collect();
    while out.last().is_some_and(|p| *p == PassCounts::default()) {
        out.pop();
    }
    let mut sections = Vec::new();
    if let Some(l) = args.layers {
        let mut words = vec![0u32; section_words];
        l.sections.read(&mut words).queue(q).enq().map_err(cl_err("section counts readback"))?;
        sections = words.chunks_exact(2).map(|c| LayerCounts { intermediate: c[0] as u64, main: c[1] as u64 }).collect();
    }
    Ok((out, frame[3] as u64, sections))
}

impl Backend for OpenClBackend {
    fn name(&self) -> &'static str {
        "opencl"
    }

    fn device_name(&self) -> String {
        self.label.clone()
    }

    fn last_layers(&self) -> Result<Option<GpuLayers>> {
        OpenClBackend::last_layers(self)
    }

    /// Single pass: one kernel launch. Multi-pass: see `render_multipass`. With geometry the
    /// peel runs first and the frame's kernels read its layers. `wall_time_ms` runs
    /// from the first launch to the end of the readback: uploads, skip-structure builds and
    /// program builds are cached, so they stay out of frame timings.
    fn render(&mut self, scene: &Scene) -> Result<Frame> {
        scene.validate()?;
        let geometry = scene.has_geometry();
        if !geometry {
            self.peel = None;
            self.last_peel_ms = None;
        }
        let key = self.effective_key(scene);
        self.last_key = Some(key);
        self.ensure_volume(scene, key.filter)?;
        self.ensure_frame(scene.width, scene.height)?;
        self.ensure_skip(scene)?;
        let (w, h) = (scene.width, scene.height);
        let multi = scene.passes == Passes::Multi;
        let passes = if multi { scene.pass_count() } else { 0 };
        let rays = w.checked_mul(h).ok_or_else(|| Error::DeviceLimit(format!("image {w}x{h} has more than 2^32 rays")))?;
        if multi {
            self.ensure_multipass(rays, passes)?;
        }
        let program = self.program(key, geometry)?.clone();
        // The geometry, flattened and uploaded when it changed (flattening a 6k-triangle mesh
        // takes milliseconds; a camera move keeps the fingerprint).
        let flat = if geometry {
            self.ensure_peel(w, h, scene.layers)?;
            let fingerprint = FlatGeometry::fingerprint(scene);
            let cached = self.geometry_upload.as_ref().filter(|(f, _)| *f == fingerprint).map(|(_, u)| u.clone());
            let upload = match cached {
                Some(u) => u,
                None => {
                    self.geometry_upload = None;
                    let flat = FlatGeometry::new(&Geometry::from_scene(scene))
                        .map_err(|m| Error::Scene(format!("[[mesh]] / [[clip]] geometry on opencl: {m}")))?;
                    let flat_f32 = |v: &[[f32; 4]]| v.iter().flatten().copied().collect::<Vec<f32>>();
                    let u = std::sync::Arc::new((
                        self.upload("peel.nodes", &flat_f32(&flat.nodes))?,
                        self.upload("peel.triangles", &flat_f32(&flat.tris))?,
                        self.upload("peel.colors", &flat_f32(&flat.colors))?,
                        self.upload("peel.clip_meta", &flat.clip_meta.iter().flatten().copied().collect::<Vec<u32>>())?,
                        self.upload("peel.clip_planes", &flat_f32(&flat.clip_plane))?,
                        flat,
                    ));
                    self.geometry_upload = Some((fingerprint, u.clone()));
                    u
                }
            };
            Some(upload)
        } else {
            None
        };
        let vol = match key.filter {
            Filter::Exact => self.volume_buffer.as_ref(),
            Filter::Hardware => self.volume_image.as_ref(),
        }
        .expect("volume uploaded above");
        let tf = self.tf.as_ref().expect("tf uploaded above");
        let skip = self.skip.as_ref().expect("skip structures made above");
        let frame = self.frame.as_mut().expect("frame buffers made above");
        let skip_params = SkipParams {
            cells: [skip.cells[0], skip.cells[1], skip.cells[2], BLOCK_SIZE],
            blocks: [skip.blocks[0], skip.blocks[1], skip.blocks[2], scene.samples_per_pass],
            misc: [passes, rays, u32::from(multi && !scene.compaction), 0],
        };
        let args = FrameArgs {
            program: &program,
            queue: &self.queue,
            params: ClParams(RaycastParams::new(scene, vol.texel_affine, tf.size)),
            skip_params: ClSkipParams(skip_params),
            volume: &vol.mem,
            tf: &tf.table,
            skip,
            out: &frame.out,
            counters: &frame.counters,
            layers: self.peel.as_ref().filter(|_| geometry),
        };

        let start = std::time::Instant::now();
        let mut events = Vec::new();
        let mut multi_result = None;
        let gws = [(w.div_ceil(WORKGROUP[0]) * WORKGROUP[0]) as usize, (h.div_ceil(WORKGROUP[1]) * WORKGROUP[1]) as usize];
        let lws = [WORKGROUP[0] as usize, WORKGROUP[1] as usize];
        if let (Some(upload), Some(pb)) = (&flat, args.layers) {
            let (nodes, tris, colors, meta, planes, flat) = &**upload;
            let mut kb = Kernel::builder();
            kb.program(&program)
                .name("peel")
                .queue(self.queue.clone())
                .arg(args.params)
                .arg(pb.n)
                .arg(u32::from(flat.any_opaque))
                .arg(flat.surface_root)
                .arg(flat.clip_count)
                .arg(nodes)
                .arg(tris)
                .arg(colors)
                .arg(meta)
                .arg(planes)
                .arg(&pb.depth)
                .arg(&pb.rgba)
                .arg(&pb.clip);
            // SAFETY: the argument types and order are peel.cl's; ocl's check cannot parse the
            // by-value struct argument.
            unsafe { kb.disable_arg_type_check() };
            let peel = kb.build().map_err(cl_err("kernel creation (peel)"))?;
            launch(&peel, gws, lws, &mut events, "peel")?;
        }
        if multi {
            // With geometry the multi-pass kernels read the peel's layers (FrameArgs::layers).
            let mp = self.mp.as_ref().expect("multi-pass buffers made above");
            multi_result = Some(render_multipass(&args, mp, scene.compaction, &mut events)?);
        } else if geometry {
            let kernel = args.kernel("raycast_layers", None)?;
            launch(&kernel, gws, lws, &mut events, "raycast_layers")?;
        } else {
            let kernel = args.kernel("raycast", None)?;
            launch(&kernel, gws, lws, &mut events, "raycast")?;
        }
        // Blocking reads on the in-order queue: every kernel has finished when they return.
        frame.out.read(&mut frame.host_out).queue(&self.queue).enq().map_err(cl_err("image readback"))?;
        frame.counters.read(&mut frame.host_counters).queue(&self.queue).enq().map_err(cl_err("counter readback"))?;
        let gpu_time_ms = kernel_time_ms(&events);
        // The peel, when there is one, is the frame's first kernel.
        self.last_peel_ms = if geometry { kernel_time_ms(&events[..1]) } else { None };
        let mut counters = Counters::default();
        for c in bytemuck::cast_slice::<u32, WgCounters>(&frame.host_counters) {
            counters.rays += c.rays as u64;
            counters.hits += c.hits as u64;
            counters.samples += c.samples as u64;
            counters.terminated += c.terminated as u64;
        }
        let mut pass_counts = Vec::new();
        let mut layer_counts = Vec::new();
        if let Some((pc, terminated, sections)) = multi_result {
            // ray_setup counts rays and hits; samples and terminations come from the passes.
            counters.samples = pc.iter().map(|p| p.samples).sum();
            counters.terminated = terminated;
            pass_counts = pc;
            layer_counts = sections;
        }
        let rgb = frame.host_out.chunks_exact(4).map(|p| [p[0], p[1], p[2]]).collect();
        Ok(Frame {
            width: w,
            height: h,
            rgb,
            counters,
            passes: pass_counts,
            layers: layer_counts,
            skip_build_ms: self.skip_build_ms,
            fragment: None,
            gpu_time_ms,
            wall_time_ms: start.elapsed().as_secs_f64() * 1e3,
        })
    }
}
