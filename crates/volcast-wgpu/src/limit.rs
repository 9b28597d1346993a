//! The roofline of `volcast bench --limit` (docs/BENCHMARKS.md section 11): how many trilinear
//! fetches a second this device sustains at the ray caster's access pattern (wgsl/limit.wgsl:
//! its rays, pixel order, tile and sample points, with nothing else in the loop), stage by stage
//! back up to the ray caster's loop, and the memory bandwidth of a plain copy
//! (wgsl/limit_copy.wgsl). Timed by timestamp queries around the one dispatch.

// Benchmark kernels (`volcast bench --limit`), never part of a frame: their resources are not
// counted by `context::Create`.
#![allow(clippy::disallowed_methods)]

use super::bindings as bind;
use super::context::GpuContext;
use super::shaders::compose;
use super::upload::{upload_transfer, upload_volume_for};
use volcast_core::camera::Camera;
use volcast_core::error::{Error, Result};
use volcast_core::layout::RaycastParams;
use volcast_core::scene::Scene;

/// How a sample is fetched: the ray caster's two filters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Fetch {
    /// One `textureSampleLevel` through a linear sampler (`filter = "hardware"`).
    Texture,
    /// Eight `textureLoad`s blended in f32 (`filter = "exact"`).
    Loads,
}

impl Fetch {
    pub const ALL: [Fetch; 2] = [Fetch::Texture, Fetch::Loads];
    pub fn name(self) -> &'static str {
        match self {
            Fetch::Texture => "texture",
            Fetch::Loads => "8 loads",
        }
    }
}

/// How much of the ray caster's loop the kernel keeps (`LIMIT_STAGE` in wgsl/limit.wgsl).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Stage {
    /// The fetches alone (their sum is written, so none is dead code): the limit.
    Fetch = 0,
    /// + the TF table lookup.
    Transfer = 1,
    /// + front-to-back compositing, no termination.
    Composite = 2,
    /// + early ray termination: the march of `skip = "ert"` without counters or skip tests.
    Terminate = 3,
}

impl Stage {
    pub const ALL: [Stage; 4] = [Stage::Fetch, Stage::Transfer, Stage::Composite, Stage::Terminate];
    pub fn name(self) -> &'static str {
        match self {
            Stage::Fetch => "fetch",
            Stage::Transfer => "+tf",
            Stage::Composite => "+composite",
            Stage::Terminate => "+termination",
        }
    }
}

/// One timed kernel: per-frame GPU times and sample counts, and the last frame's output.
#[derive(Debug, Clone)]
pub struct LimitRun {
    pub format: wgpu::TextureFormat,
    pub fetch: Fetch,
    pub stage: Stage,
    pub gpu_ms: Vec<f64>,
    pub samples: Vec<u64>,
    /// Per pixel: xyz the stage's result (stage 0/1: x the sum; 2/3: the pixel's colour), w the
    /// samples the ray took.
    pub out: Vec<[f32; 4]>,
}

impl LimitRun {
    /// Median over frames of samples / GPU time, in 10^9 fetches a second (None without
    /// timestamps).
    pub fn g_per_s(&self) -> Option<f64> {
        let rates: Vec<f64> = self.gpu_ms.iter().zip(&self.samples).map(|(&ms, &n)| n as f64 / (ms * 1e6)).collect();
        volcast_core::summary::percentile(&rates, 50.0)
    }
    pub fn mean_samples(&self) -> f64 {
        self.samples.iter().sum::<u64>() as f64 / self.samples.len().max(1) as f64
    }
}

/// One timed frame of the limit kernel: GPU ms, samples taken, the output pixels.
type TimedFrame = (f64, u64, Vec<[f32; 4]>);

/// Begin/end timestamps of one pass, and where they are read.
struct Timer {
    queries: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    read: wgpu::Buffer,
}

impl Timer {
    fn new(ctx: &GpuContext, label: &str) -> Option<Timer> {
        let d = &ctx.device;
        let buf = |usage, name: &str| {
            d.create_buffer(&wgpu::BufferDescriptor { label: Some(name), size: 16, usage, mapped_at_creation: false })
        };
        ctx.timestamps.then(|| Timer {
            queries: d.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some(&format!("{label}.timestamps")),
                ty: wgpu::QueryType::Timestamp,
                count: 2,
            }),
            resolve: buf(
                wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                &format!("{label}.timestamps.resolve"),
            ),
            read: buf(wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST, &format!("{label}.timestamps.read")),
        })
    }
    fn writes(&self) -> wgpu::ComputePassTimestampWrites<'_> {
        wgpu::ComputePassTimestampWrites {
            query_set: &self.queries,
            beginning_of_pass_write_index: Some(0),
            end_of_pass_write_index: Some(1),
        }
    }
    fn resolve(&self, enc: &mut wgpu::CommandEncoder) {
        enc.resolve_query_set(&self.queries, 0..2, &self.resolve, 0);
        enc.copy_buffer_to_buffer(&self.resolve, 0, &self.read, 0, 16);
    }
}

/// Times `stage` of the limit kernel with `fetch` on `scene` as uploaded for it (the scene's
/// `[render] precision` picks the texture format): one frame per camera of `cameras` after at
/// least `warmup_s` seconds of untimed frames.
pub fn run_limit(
    ctx: &GpuContext,
    scene: &Scene,
    fetch: Fetch,
    stage: Stage,
    cameras: &[Camera],
    warmup_s: f64,
) -> Result<LimitRun> {
    let device = &ctx.device;
    let vol = upload_volume_for(ctx, &scene.volume, scene.window)?;
    let tf = upload_transfer(ctx, &scene.transfer)?;
    if fetch == Fetch::Texture && !vol.filterable {
        return Err(Error::DeviceLimit(format!(
            "--limit: {:?} textures cannot be filtered on {} (no FLOAT32_FILTERABLE)",
            vol.format, ctx.info.name
        )));
    }
    let (w, h) = (scene.width, scene.height);
    let groups = super::dispatch_groups(ctx, w, h, scene.tile)?;
    let out_bytes = 16 * w as u64 * h as u64;
    if out_bytes > ctx.limits.max_storage_buffer_binding_size {
        return Err(Error::DeviceLimit(format!(
            "--limit: a {w}x{h} image needs a {out_bytes}-byte output; {} binds at most {} bytes",
            ctx.info.name, ctx.limits.max_storage_buffer_binding_size
        )));
    }
    let filterable = vol.filterable;
    let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("limit.bgl"),
        entries: &[
            bind::compute(0, bind::uniform()),
            bind::compute(1, bind::float_texture(wgpu::TextureViewDimension::D3, filterable)),
            bind::compute(2, bind::sampler(filterable)),
            bind::compute(3, bind::float_texture(wgpu::TextureViewDimension::D1, false)),
            bind::compute(4, bind::storage(false)),
        ],
    });
    let comp = compose("limit", false);
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(&comp.name()),
        source: wgpu::ShaderSource::Wgsl(comp.source.clone().into()),
    });
    let constants: Vec<(&str, f64)> = [
        ("MODE", 0.0),
        ("EXACT_FILTER", if fetch == Fetch::Loads { 1.0 } else { 0.0 }),
        ("WG_X", scene.tile.size[0] as f64),
        ("WG_Y", scene.tile.size[1] as f64),
        ("PIXEL_ORDER", scene.tile.order.id() as f64),
        ("LIMIT_STAGE", stage as u32 as f64),
    ]
    .into_iter()
    .filter(|(n, _)| comp.declares(n))
    .collect();
    let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("limit.layout"),
        bind_group_layouts: &[Some(&layout)],
        immediate_size: 0,
    });
    let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some(&format!("limit.{}.{}", stage.name(), fetch.name())),
        layout: Some(&pipeline_layout),
        module: &module,
        entry_point: Some("fetch_limit"),
        compilation_options: wgpu::PipelineCompilationOptions { constants: &constants, zero_initialize_workgroup_memory: true },
        cache: None,
    });
    let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
        label: Some("limit.sampler"),
        address_mode_u: wgpu::AddressMode::ClampToEdge,
        address_mode_v: wgpu::AddressMode::ClampToEdge,
        address_mode_w: wgpu::AddressMode::ClampToEdge,
        mag_filter: if filterable { wgpu::FilterMode::Linear } else { wgpu::FilterMode::Nearest },
        min_filter: if filterable { wgpu::FilterMode::Linear } else { wgpu::FilterMode::Nearest },
        ..Default::default()
    });
    let buffer = |label: &str, size: u64, usage| {
        device.create_buffer(&wgpu::BufferDescriptor { label: Some(label), size, usage, mapped_at_creation: false })
    };
    let uniform = buffer(
        "limit.params",
        std::mem::size_of::<RaycastParams>() as u64,
        wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
    );
    let out = buffer("limit.out", out_bytes, wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC);
    let read = buffer("limit.out.read", out_bytes, wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST);
    let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("limit.bind"),
        layout: &layout,
        entries: &[
            wgpu::BindGroupEntry { binding: 0, resource: uniform.as_entire_binding() },
            wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::TextureView(&vol.view) },
            wgpu::BindGroupEntry { binding: 2, resource: wgpu::BindingResource::Sampler(&sampler) },
            wgpu::BindGroupEntry { binding: 3, resource: wgpu::BindingResource::TextureView(&tf.view) },
            wgpu::BindGroupEntry { binding: 4, resource: out.as_entire_binding() },
        ],
    });
    let timer = Timer::new(ctx, "limit");
    let mut sc = scene.clone();
    let own = [scene.camera];
    let cams = if cameras.is_empty() { &own[..] } else { cameras };
    // One frame: the camera's params, the timed dispatch, then (outside the timestamps) the
    // copy of the output that counts the samples.
    let mut frame = |cam: &Camera, timed: bool| -> Result<Option<TimedFrame>> {
        sc.camera = *cam;
        ctx.queue.write_buffer(&uniform, 0, bytemuck::bytes_of(&RaycastParams::new(&sc, vol.texel_affine, tf.size)));
        let mut enc = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("limit.frame") });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("limit.fetch"),
                timestamp_writes: timer.as_ref().map(Timer::writes),
            });
            pass.set_pipeline(&pipeline);
            pass.set_bind_group(0, &bind, &[]);
            pass.dispatch_workgroups(groups[0], groups[1], 1);
        }
        if let Some(t) = &timer {
            t.resolve(&mut enc);
        }
        if timed {
            enc.copy_buffer_to_buffer(&out, 0, &read, 0, out_bytes);
        }
        ctx.queue.submit([enc.finish()]);
        if !timed {
            ctx.wait()?;
            return Ok(None);
        }
        let ms = match &timer {
            Some(t) => ctx.read_timestamp_spans(&t.read, 1)?,
            None => f64::NAN,
        };
        let px: Vec<[f32; 4]> = bytemuck::cast_slice(&ctx.read_buffer(&read)?).to_vec();
        let n = px.iter().map(|p| p[3] as u64).sum();
        Ok(Some((ms, n, px)))
    };
    let start = std::time::Instant::now();
    let mut i = 0;
    while warmup_s > 0.0 && (i == 0 || start.elapsed().as_secs_f64() < warmup_s) {
        frame(&cams[i % cams.len()], false)?;
        i += 1;
    }
    let mut run = LimitRun { format: vol.format, fetch, stage, gpu_ms: Vec::new(), samples: Vec::new(), out: Vec::new() };
    for c in cams {
        if let Some((ms, n, px)) = frame(c, true)? {
            if ms.is_finite() {
                run.gpu_ms.push(ms);
            }
            run.samples.push(n);
            run.out = px;
        }
    }
    Ok(run)
}

/// The copy kernel's result: bytes copied and per-repeat GPU times.
#[derive(Debug, Clone)]
pub struct Bandwidth {
    pub bytes: u64,
    pub gpu_ms: Vec<f64>,
}

impl Bandwidth {
    /// Median GB/s moved (read + write: twice the copy's size), None without timestamps.
    pub fn gb_per_s(&self) -> Option<f64> {
        let rates: Vec<f64> = self.gpu_ms.iter().map(|&ms| 2.0 * self.bytes as f64 / (ms * 1e6)).collect();
        volcast_core::summary::percentile(&rates, 50.0)
    }
}

/// Copies `bytes` (rounded down to whole 4 KiB, capped by the device's binding and buffer
/// limits) from one storage buffer to another `repeats` times after a warm-up; returns the
/// times and, for tests, the destination's contents when `read_back`.
pub fn copy_bandwidth(ctx: &GpuContext, bytes: u64, repeats: usize, read_back: bool) -> Result<(Bandwidth, Option<Vec<u8>>)> {
    let device = &ctx.device;
    let cap = ctx.limits.max_storage_buffer_binding_size.min(ctx.limits.max_buffer_size);
    let bytes = bytes.min(cap) / 4096 * 4096;
    if bytes == 0 {
        return Err(Error::DeviceLimit(format!("--limit: {} binds no storage buffer of 4 KiB", ctx.info.name)));
    }
    let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("limit.copy.bgl"),
        entries: &[bind::compute(0, bind::storage(true)), bind::compute(1, bind::storage(false))],
    });
    let comp = compose("limit_copy", false);
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(&comp.name()),
        source: wgpu::ShaderSource::Wgsl(comp.source.clone().into()),
    });
    let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("limit.copy"),
        layout: Some(&device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("limit.copy.layout"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        })),
        module: &module,
        entry_point: Some("limit_copy"),
        compilation_options: Default::default(),
        cache: None,
    });
    // A pattern that differs word to word, so a copy that drops or repeats words is seen.
    let src_bytes: Vec<u8> = (0..bytes / 4).flat_map(|i| ((i as u32).wrapping_mul(2654435761)).to_le_bytes()).collect();
    let src = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("limit.copy.src"),
        size: bytes,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    ctx.queue.write_buffer(&src, 0, &src_bytes);
    drop(src_bytes);
    let dst = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("limit.copy.dst"),
        size: bytes,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("limit.copy.bind"),
        layout: &layout,
        entries: &[
            wgpu::BindGroupEntry { binding: 0, resource: src.as_entire_binding() },
            wgpu::BindGroupEntry { binding: 1, resource: dst.as_entire_binding() },
        ],
    });
    let groups = (bytes / 16).div_ceil(256);
    let max = ctx.limits.max_compute_workgroups_per_dimension as u64;
    let gx = groups.min(max);
    let gy = groups.div_ceil(gx);
    if gy > max {
        return Err(Error::DeviceLimit(format!("--limit: a {bytes}-byte copy needs {gx}x{gy} workgroups")));
    }
    let timer = Timer::new(ctx, "limit.copy");
    let mut bw = Bandwidth { bytes, gpu_ms: Vec::new() };
    // Two untimed copies first (the first touches the pages), then the timed ones.
    for i in 0..repeats + 2 {
        let mut enc = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("limit.copy") });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("limit.copy"),
                timestamp_writes: timer.as_ref().map(Timer::writes),
            });
            pass.set_pipeline(&pipeline);
            pass.set_bind_group(0, &bind, &[]);
            pass.dispatch_workgroups(gx as u32, gy as u32, 1);
        }
        if let Some(t) = &timer {
            t.resolve(&mut enc);
        }
        ctx.queue.submit([enc.finish()]);
        match &timer {
            Some(t) if i >= 2 => bw.gpu_ms.push(ctx.read_timestamp_spans(&t.read, 1)?),
            _ => ctx.wait()?,
        }
    }
    let contents = if read_back {
        let read = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("limit.copy.read"),
            size: bytes,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("limit.copy.readback") });
        enc.copy_buffer_to_buffer(&dst, 0, &read, 0, bytes);
        ctx.queue.submit([enc.finish()]);
        Some(ctx.read_buffer(&read)?)
    } else {
        None
    };
    Ok((bw, contents))
}

/// The copy kernel's source pattern at byte `i` (tests compare the copy with it).
pub fn copy_pattern_byte(i: u64) -> u8 {
    ((i / 4) as u32).wrapping_mul(2654435761).to_le_bytes()[(i % 4) as usize]
}
