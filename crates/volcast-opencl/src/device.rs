//! OpenCL device selection and the device-level helpers every part of the backend uses: the
//! platform and device list (`--cl-device`), the context and profiling queue, the limits checked
//! before allocating, errors in one line, and kernel launches with their profiled time.

use ocl::enums::{DeviceInfo, DeviceInfoResult, ImageChannelDataType, ImageChannelOrder, MemObjectType, ProfilingInfo};
use ocl::flags::{CommandQueueProperties, DeviceType, MemFlags};
use ocl::{Context, Device, Event, Image, Kernel, Platform, Queue};
use volcast_core::error::{Error, Result};

const NO_PLATFORM: &str = "no OpenCL platform found: install an OpenCL implementation, e.g. \
     `apt-get install pocl-opencl-icd` for a CPU one (it brings the ICD loader \
     ocl-icd-libopencl1), or your GPU vendor's OpenCL driver";

/// An ocl error in one line: its API status where it has one (ocl's own text is a banner).
pub(super) fn describe(e: &ocl::OclCoreError) -> String {
    match e.api_status() {
        Some(status) => format!("{status:?}"),
        None => e.to_string().trim().to_string(),
    }
}

pub(super) fn cl_err(what: &str) -> impl FnOnce(ocl::Error) -> Error + '_ {
    move |e| {
        let text = match &e {
            ocl::Error::OclCore(core) => describe(core),
            other => other.to_string().trim().to_string(),
        };
        Error::Device(format!("OpenCL {what}: {text}"))
    }
}

pub(super) fn cl_core_err(what: &str) -> impl FnOnce(ocl::OclCoreError) -> Error + '_ {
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
            let idx =
                s.split_once(':').and_then(|(p, d)| Some((p.trim().parse::<usize>().ok()?, d.trim().parse::<usize>().ok()?)));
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
pub(super) struct Limits {
    pub(super) image_support: bool,
    pub(super) image3d_max: [usize; 3],
    pub(super) max_alloc: u64,
}

fn query_limits(device: &Device) -> Result<Limits> {
    let info = |k: DeviceInfo| device.info(k).map_err(cl_err("device info"));
    let image_support = matches!(info(DeviceInfo::ImageSupport)?, DeviceInfoResult::ImageSupport(true));
    let dim = |k| -> Result<usize> {
        Ok(match info(k)? {
            DeviceInfoResult::Image3dMaxWidth(v)
            | DeviceInfoResult::Image3dMaxHeight(v)
            | DeviceInfoResult::Image3dMaxDepth(v) => v,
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

/// A device with its context and profiling queue, as `OpenClBackend::new` keeps them.
pub(super) struct OpenDevice {
    pub(super) device: Device,
    pub(super) context: Context,
    pub(super) queue: Queue,
    /// `device (platform)`, as `Backend::device_name` says it.
    pub(super) label: String,
    pub(super) limits: Limits,
    /// CL_R image channel types this device can read as a 3-D image.
    pub(super) image_types: Vec<ImageChannelDataType>,
    /// CL_RGBA ones (the precomputed gradient's image).
    pub(super) rgba_types: Vec<ImageChannelDataType>,
}

/// Opens the device `cl_device` names (`"P:D"` or a name substring), else the first GPU, else
/// the first device of any type.
pub(super) fn open(cl_device: Option<&str>) -> Result<OpenDevice> {
    let entry = select(enumerate()?, cl_device)?;
    let context =
        Context::builder().platform(entry.platform).devices(entry.device).build().map_err(cl_err("context creation"))?;
    let queue = Queue::new(&context, entry.device, Some(CommandQueueProperties::new().profiling()))
        .map_err(cl_err("queue creation (with profiling)"))?;
    let limits = query_limits(&entry.device)?;
    let formats = if limits.image_support {
        Image::<u8>::supported_formats(&context, MemFlags::new().read_only(), MemObjectType::Image3d)
            .map_err(cl_err("image format list"))?
            .into_iter()
            .filter_map(|f| f.ok())
            .collect()
    } else {
        Vec::new()
    };
    let types =
        |order: ImageChannelOrder| formats.iter().filter(|f| f.channel_order == order).map(|f| f.channel_data_type).collect();
    let image_types = types(ImageChannelOrder::R);
    let rgba_types = types(ImageChannelOrder::Rgba);
    Ok(OpenDevice {
        device: entry.device,
        context,
        queue,
        label: format!("{} ({})", entry.device_name, entry.platform_name),
        limits,
        image_types,
        rgba_types,
    })
}

/// The frame's GPU time: the sum of its kernels' profiled run times; None where any event has
/// no profiling info.
pub(super) fn kernel_time_ms(events: &[Event]) -> Option<f64> {
    let mut ns = 0u64;
    for e in events {
        let t0 = e.profiling_info(ProfilingInfo::Start).ok()?.time().ok()?;
        let t1 = e.profiling_info(ProfilingInfo::End).ok()?.time().ok()?;
        ns += t1.saturating_sub(t0);
    }
    Some(ns as f64 * 1e-6)
}

/// Enqueues `kernel` over `gws` work-items in work-groups of `lws` and keeps its event for the
/// frame's GPU time.
pub(super) fn launch<D: Into<ocl::SpatialDims>>(
    kernel: &Kernel,
    gws: D,
    lws: D,
    events: &mut Vec<Event>,
    what: &str,
) -> Result<()> {
    let mut event = Event::empty();
    // SAFETY: every buffer a kernel writes is sized for the frame's rays (out, counters,
    // states: one element per ray; lists: two per ray; pass_counts: three per pass), and every
    // kernel bounds-checks its rounded-up global id against the ray count or list length.
    unsafe { kernel.cmd().global_work_size(gws).local_work_size(lws).enew(&mut event).enq() }
        .map_err(cl_err(&format!("kernel launch ({what})")))?;
    events.push(event);
    Ok(())
}
