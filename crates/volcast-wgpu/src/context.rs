//! The wgpu device context: instance, adapter, device and queue, built once and shared.
//!
//! Requests the optional features the ray caster benefits from (timestamp queries, 16-bit
//! unorm textures, filterable f32 textures) only where the adapter has them, and the adapter's
//! own limits, so the 3-D texture limit checked at upload is the real one.

use std::cell::Cell;
use std::sync::{Arc, Mutex, OnceLock};
use volcast_core::error::{Error, Result};

thread_local! {
    /// Buffers, textures and pipelines this thread has created through `Create`. Per thread, not
    /// per device: a backend issues every wgpu call of its frame on the thread that renders it
    /// (rayon runs only CPU-side skip computations), so the difference around a frame is that
    /// frame's own creations, whatever other threads render meanwhile.
    static CREATED: Cell<u64> = const { Cell::new(0) };
}

/// Resources (buffers, textures, compute and render pipelines) created on this thread so far;
/// `Frame::resources_created` is its difference across a frame. Bind groups, views and
/// samplers are not counted: a bind group is a few descriptors, made per frame by design.
pub fn resources_created() -> u64 {
    CREATED.with(|c| c.get())
}

fn count() {
    CREATED.with(|c| c.set(c.get() + 1));
}

/// The device's creation calls the backends make, counted (`resources_created`): every buffer,
/// texture and pipeline of the wgpu backends is made through these, so a frame that makes none
/// is seen to make none (the Python module's `Renderer` loop test). Clippy's
/// `disallowed-methods` (clippy.toml) keeps the uncounted calls out of src/backend/wgpu.
pub trait Create {
    fn make_buffer(&self, desc: &wgpu::BufferDescriptor) -> wgpu::Buffer;
    fn make_buffer_init(&self, desc: &wgpu::util::BufferInitDescriptor) -> wgpu::Buffer;
    fn make_texture(&self, desc: &wgpu::TextureDescriptor) -> wgpu::Texture;
    fn make_compute_pipeline(&self, desc: &wgpu::ComputePipelineDescriptor) -> wgpu::ComputePipeline;
    fn make_render_pipeline(&self, desc: &wgpu::RenderPipelineDescriptor) -> wgpu::RenderPipeline;
}

#[allow(clippy::disallowed_methods)]
impl Create for wgpu::Device {
    fn make_buffer(&self, desc: &wgpu::BufferDescriptor) -> wgpu::Buffer {
        count();
        self.create_buffer(desc)
    }
    fn make_buffer_init(&self, desc: &wgpu::util::BufferInitDescriptor) -> wgpu::Buffer {
        use wgpu::util::DeviceExt;
        count();
        self.create_buffer_init(desc)
    }
    fn make_texture(&self, desc: &wgpu::TextureDescriptor) -> wgpu::Texture {
        count();
        self.create_texture(desc)
    }
    fn make_compute_pipeline(&self, desc: &wgpu::ComputePipelineDescriptor) -> wgpu::ComputePipeline {
        count();
        self.create_compute_pipeline(desc)
    }
    fn make_render_pipeline(&self, desc: &wgpu::RenderPipelineDescriptor) -> wgpu::RenderPipeline {
        count();
        self.create_render_pipeline(desc)
    }
}

pub struct GpuContext {
    pub adapter: wgpu::Adapter,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pub limits: wgpu::Limits,
    /// Timestamp queries inside compute passes.
    pub timestamps: bool,
    /// R16Unorm textures (else u16 volumes upload as R32Float).
    pub unorm16: bool,
    /// Linear filtering of R32Float (else f32 volumes use the exact filter).
    pub float32_filterable: bool,
    /// `@early_depth_test(force)` in fragment shaders (the raster path's main pass).
    pub early_depth_test: bool,
}

impl GpuContext {
    pub fn new() -> Result<GpuContext> {
        quiet_wsi_runtime_dir();
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        Self::with_instance(&instance, None)
    }

    /// The context on an adapter of `instance` that can present to `surface` (`volcast view`:
    /// the window's surface and the ray caster share one device).
    pub fn with_instance(instance: &wgpu::Instance, surface: Option<&wgpu::Surface<'_>>) -> Result<GpuContext> {
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: surface,
            apply_limit_buckets: false,
        }))
        .map_err(|e| {
            Error::Device(format!(
                "no wgpu adapter found ({e}). On Debian/Ubuntu without a GPU install Mesa's lavapipe: \
                 apt-get install mesa-vulkan-drivers; on NVIDIA set VK_DRIVER_FILES to the driver's ICD json"
            ))
        })?;
        let have = adapter.features();
        let wanted = wgpu::Features::TIMESTAMP_QUERY
            | wgpu::Features::TEXTURE_FORMAT_16BIT_NORM
            | wgpu::Features::FLOAT32_FILTERABLE
            | wgpu::Features::SHADER_EARLY_DEPTH_TEST;
        let required_features = have & wanted;
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("volcast.device"),
            required_features,
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| Error::Device(format!("request_device failed: {e}")))?;
        let info = adapter.get_info();
        Ok(GpuContext {
            timestamps: required_features.contains(wgpu::Features::TIMESTAMP_QUERY),
            unorm16: required_features.contains(wgpu::Features::TEXTURE_FORMAT_16BIT_NORM),
            float32_filterable: required_features.contains(wgpu::Features::FLOAT32_FILTERABLE),
            early_depth_test: required_features.contains(wgpu::Features::SHADER_EARLY_DEPTH_TEST),
            adapter,
            device,
            queue,
            info,
            limits,
        })
    }

    /// The process-wide context: tests and benches build it once and reuse it (device creation
    /// on lavapipe takes far longer than a small frame).
    pub fn shared() -> Result<Arc<GpuContext>> {
        static CTX: OnceLock<Mutex<Option<Arc<GpuContext>>>> = OnceLock::new();
        let cell = CTX.get_or_init(|| Mutex::new(None));
        let mut guard = cell.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(c) = guard.as_ref() {
            return Ok(c.clone());
        }
        let c = Arc::new(GpuContext::new()?);
        *guard = Some(c.clone());
        Ok(c)
    }

    pub fn adapter_name(&self) -> String {
        format!("{} ({:?}, driver {} {})", self.info.name, self.info.backend, self.info.driver, self.info.driver_info)
    }

    /// Blocks until the queue is idle.
    pub fn wait(&self) -> Result<()> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map(|_| ())
            .map_err(|e| Error::Device(format!("device poll failed: {e}")))
    }

    /// GPU milliseconds of `spans` begin/end timestamp pairs resolved into `read`: the sum of
    /// their spans (a frame split into several passes or submits; host waits between them are
    /// not GPU time).
    pub fn read_timestamp_spans(&self, read: &wgpu::Buffer, spans: u32) -> Result<f64> {
        let b = self.read_buffer(read)?;
        let ts: &[u64] = bytemuck::cast_slice(&b);
        let ticks: u64 = (0..spans as usize).map(|i| ts[2 * i + 1].saturating_sub(ts[2 * i])).sum();
        Ok(ticks as f64 * self.queue.get_timestamp_period() as f64 * 1e-6)
    }

    /// The linear RGB of an image stored as tightly packed vec4<f32> pixels.
    pub fn read_rgb(&self, buffer: &wgpu::Buffer) -> Result<Vec<[f32; 3]>> {
        let bytes = self.read_buffer(buffer)?;
        Ok(bytemuck::cast_slice::<u8, [f32; 4]>(&bytes).iter().map(|p| [p[0], p[1], p[2]]).collect())
    }

    /// Maps `buffer` for reading, waits, and copies out its bytes.
    pub fn read_buffer(&self, buffer: &wgpu::Buffer) -> Result<Vec<u8>> {
        let (tx, rx) = std::sync::mpsc::channel();
        buffer.map_async(wgpu::MapMode::Read, .., move |r| {
            let _ = tx.send(r);
        });
        self.wait()?;
        rx.recv()
            .map_err(|_| Error::Device("buffer map callback never ran".into()))?
            .map_err(|e| Error::Device(format!("buffer map failed: {e}")))?;
        let bytes = buffer.get_mapped_range(..).map_err(|e| Error::Device(format!("mapped range: {e}")))?.to_vec();
        buffer.unmap();
        Ok(bytes)
    }
}

/// Mesa's Vulkan WSI layer prints `error: XDG_RUNTIME_DIR is invalid or not set` on stderr at
/// instance creation when the variable is unset, even for a run that never presents and
/// succeeds, which users read as a failure. The ray caster opens no window, so where the
/// variable is unset (or names no directory) point it at a private directory of our own.
fn quiet_wsi_runtime_dir() {
    let ok = std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| std::path::Path::new(&d).is_dir());
    if ok {
        return;
    }
    // One per user, reused by every run (not one per process left behind in the temp dir).
    let user = std::env::var("USER").unwrap_or_else(|_| "user".into());
    let dir = std::env::temp_dir().join(format!("volcast-runtime-{user}"));
    if std::fs::create_dir_all(&dir).is_ok() {
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
        }
        std::env::set_var("XDG_RUNTIME_DIR", &dir);
    }
}
