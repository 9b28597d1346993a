//! The OpenCL backend: twin of the wgpu compute path (same phases, sample positions, skip
//! decisions and counters, per pass too), on any OpenCL 1.2 device, PoCL on a CPU included.
//! Single pass is one `raycast` launch (`opencl/raycast.cl`, in-loop skipping); multi-pass is
//! the thesis's structure, `ray_setup` then per pass `cull` / `intermediate` / `march_pass`
//! (`opencl/multipass.cl`), driven from the host because OpenCL 1.2 has no indirect dispatch
//! (`multipass::render_multipass` says how that differs from wgpu). Both march a ray with the
//! one `march_window` of `opencl/march.h`.
//!
//! The `.cl`/`.h` files are the kernel source; they are compiled into the binary with
//! `include_str!` and concatenated into one program string, so the binary runs from any
//! directory. One program per `FeatureKey` (`-D MODE`, `-D EXACT_FILTER`, `-D SKIP_MODE`),
//! holding every kernel, built on first use and cached. Volume and TF are uploaded once and
//! again only when the scene's `Arc<Volume>` or `TransferFunction` changes; skip structures
//! are built on the device (`skip_build`, `nn_build = "gpu"`: block, nn-omni, nn-octant,
//! nn-view) or on the CPU (`skip::SkipData`: the other builds and modes, fallbacks) and cached
//! under the key `backend::wgpu::skip_res` uses (a device-built nn-view map is kept while the
//! view's cone stays inside the cone it was built for, `skip::VIEW_CONE_MARGIN` wider).
//! GPU time is the sum of the frame's kernel event profiling intervals (not the gaps between).
//! Scenes with meshes or clips build with `-D GEOMETRY=1` and run `peel` (`opencl/peel.cl`, the
//! layers from the device's own ray/triangle crossings) then the single-pass kernel or the
//! multi-pass kernels through those layers (`opencl/march.h`, twin of the CPU's `GeoRay`;
//! docs/GEOMETRY.md section 9), in every skip mode; multi-pass frames also count per layer
//! section (`Frame::layers`). Lit frames (`-D LIGHTS=n`, `opencl/shade.h`) read the frame's
//! `ShadeParams` buffer and, with `gradient = "precomputed"`, a gradient built at upload
//! (`opencl/gradient.cl`); iso frames (`-D MODE=3`, no meshes or clips) defer the surface that
//! ends a ray to `iso_shade` over a compacted list (docs/LIGHTING.md section 4; `shade`).
//!
//! The parts, as in `backend::wgpu`: `device` (device and context selection, errors, launches),
//! `upload` (volume, TF, skip structures, frame buffers), `program` (source, `-D` options,
//! program cache, kernel arguments), `multipass` (the pass schedule), `peel` (the device
//! peel and its layers), `shade` (lighting and iso buffers, the gradient, `iso_shade`) and
//! `skip_build` (the skip structures built on the device).
//!
//! Limits: `Filter::Hardware` needs image support and a `CL_R` 3-D image format for the volume's
//! texel type; without them the frame runs with the exact filter instead (`last_key` says
//! which ran), as the wgpu backend does. Errors are `Error::Device` / `Error::DeviceLimit`, never
//! panics; with no OpenCL platform at all the message names the packages to install.

mod device;
mod multipass;
mod peel;
mod program;
mod shade;
pub mod skip_build;
mod upload;

pub use device::list_devices;
pub use program::{
    build_options, geometry_build_options, program_source, ABI_H, COMMON_H, MARCH_H, MULTIPASS_CL, MULTIPASS_H, PEEL_CL,
    PROGRAM_FILES, RAYCAST_CL, SKIP_H,
};

use device::{cl_err, kernel_time_ms, launch, Limits};
use multipass::{render_multipass, MultiPassBuffers};
use ocl::enums::ImageChannelDataType;
use ocl::{Context, Device, Program, Queue};
use peel::{run_peel, GeometryUpload, PeelBuffers};
use program::{ClParams, ClSkipParams, FrameArgs};
use shade::{run_iso_shade, GradientUpload, IsoBuffers};
use std::collections::HashMap;
use std::sync::Arc;
use upload::{image_type, FrameBuffers, SkipUpload, TfUpload, VolumeUpload};
use volcast_core::backend::{Backend, Counters, Frame, SkipBuiltOn};
use volcast_core::error::{Error, Result};
use volcast_core::geometry::GpuLayers;
use volcast_core::layout::{FeatureKey, RaycastParams, SkipParams, WgCounters, WORKGROUP};
use volcast_core::scene::{Filter, Gradient, Mode, Passes, Scene, SkipMode};

/// The OpenCL renderer: one device with its context and profiling queue, the programs built so
/// far, and the uploads of the scenes it last rendered.
pub struct OpenClBackend {
    /// A CPU device (PoCL): the default compaction follows it (`Scene::compaction_on`).
    cpu: bool,
    device: Device,
    context: Context,
    queue: Queue,
    label: String,
    limits: Limits,
    /// CL_R image channel types this device can read as a 3-D image.
    image_types: Vec<ImageChannelDataType>,
    /// CL_RGBA ones (the precomputed gradient's storage).
    rgba_types: Vec<ImageChannelDataType>,
    /// Lit and iso frames: the `ShadeParams` buffer, iso mode's hit buffers, the precomputed
    /// gradient.
    shade: Option<ocl::Buffer<u32>>,
    iso: Option<IsoBuffers>,
    gradient: Option<GradientUpload>,
    /// Keyed by the feature key and whether it has geometry (`-D GEOMETRY=1`).
    programs: HashMap<(FeatureKey, bool), Program>,
    volume_buffer: Option<VolumeUpload>,
    volume_image: Option<VolumeUpload>,
    tf: Option<TfUpload>,
    frame: Option<FrameBuffers>,
    skip: Option<SkipUpload>,
    /// Build time of the skip structures when the last frame rebuilt them.
    skip_build_ms: Option<f64>,
    /// The device build of the skip structures (`nn_build = "gpu"`, opencl/skip_build.cl).
    skip_builder: skip_build::ClSkipBuilder,
    /// nn-view: half-angle (radians) by which a device-built map's cone exceeds the view's
    /// (`skip::VIEW_CONE_MARGIN` unless set).
    view_margin: f64,
    /// Where the cached skip structures were built, for `--stats` (as on wgpu): "gpu",
    /// "gpu (CPU classification)", or "cpu" with why the device build was refused.
    skip_built_on: Option<SkipBuiltOn>,
    mp: Option<MultiPassBuffers>,
    /// The flattened geometry last uploaded, by `FlatGeometry::fingerprint`: frames that move
    /// only the camera reuse it instead of rebuilding the hierarchies.
    geometry_upload: Option<(u64, Arc<GeometryUpload>)>,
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
        let d = device::open(cl_device)?;
        let cpu = matches!(d.device.info(ocl::enums::DeviceInfo::Type), Ok(ocl::enums::DeviceInfoResult::Type(t)) if t.contains(ocl::flags::DeviceType::CPU));
        Ok(OpenClBackend {
            cpu,
            device: d.device,
            context: d.context,
            queue: d.queue,
            label: d.label,
            limits: d.limits,
            image_types: d.image_types,
            rgba_types: d.rgba_types,
            shade: None,
            iso: None,
            gradient: None,
            programs: HashMap::new(),
            volume_buffer: None,
            volume_image: None,
            tf: None,
            frame: None,
            skip: None,
            skip_build_ms: None,
            skip_builder: Default::default(),
            view_margin: volcast_core::skip::VIEW_CONE_MARGIN,
            skip_built_on: None,
            mp: None,
            geometry_upload: None,
            last_key: None,
            peel: None,
            last_peel_ms: None,
        })
    }

    /// How this device stores the precomputed gradient for `filter`: `"half"` (the hardware
    /// filter's image, where CL_RGBA / CL_HALF_FLOAT 3-D images are supported) or `"float"`.
    pub fn gradient_format(&self, filter: Filter) -> &'static str {
        if self.gradient_half(filter) {
            "half"
        } else {
            "float"
        }
    }

    /// nn-view: build device maps for the view's cone widened by `radians` of half-angle
    /// (default `skip::VIEW_CONE_MARGIN`); a map is kept while the view's cone stays inside its
    /// cone. 0 rebuilds on every view change. Takes effect at the next rebuild (as on wgpu).
    pub fn set_view_cone_margin(&mut self, radians: f64) {
        self.view_margin = radians.max(0.0);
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
        // OpenCL picks nn-octant's map per ray (one buffer holds all 8): one program for all.
        key.octant = volcast_core::layout::OctantLookup::Switch;
        if key.filter == Filter::Hardware && !self.image_types.contains(&image_type(&scene.volume)) {
            key.filter = Filter::Exact;
        }
        key
    }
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

    fn skip_built_on(&self) -> Option<SkipBuiltOn> {
        self.skip_built_on.clone()
    }
    fn skip_gpu_build_bytes(&self, dims: [u32; 3], mode: SkipMode, wide: bool) -> Option<Vec<(String, u64)>> {
        Some(skip_build::memory(dims, mode, wide))
    }

    /// Single pass: one kernel launch. Multi-pass: see `render_multipass`. With geometry the
    /// peel runs first and the frame's kernels read its layers. `wall_time_ms` runs
    /// from the first launch to the end of the readback: uploads, skip-structure builds and
    /// program builds are cached, so they stay out of frame timings.
    fn render(&mut self, scene: &Scene) -> Result<Frame> {
        scene.validate()?;
        let geometry = scene.has_geometry();
        let iso_mode = scene.mode == Mode::Iso;
        // Scene::validate refuses these today; the check keeps an iso program from ever being
        // built with -D GEOMETRY=1 (shade.h stops it with #error) should that change.
        if iso_mode && geometry {
            return Err(Error::Scene(
                "[[mesh]] / [[clip]] with [render] mode = \"iso\": the OpenCL backend renders iso-surfaces without geometry only"
                    .into(),
            ));
        }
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
        if key.preint {
            self.ensure_preint(scene, &program)?;
        }
        let lit = key.lights > 0;
        if lit {
            self.ensure_shade(scene)?;
        }
        if lit && key.gradient == Gradient::Precomputed {
            self.ensure_gradient(scene, &key)?;
        } else {
            self.gradient = None;
        }
        if iso_mode {
            self.ensure_iso(rays as usize)?;
        }
        let flat = if geometry {
            self.ensure_peel(w, h, scene.layers)?;
            Some(self.ensure_geometry(scene)?)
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
        let compaction = scene.compaction_on(self.cpu);
        let skip_params = SkipParams {
            cells: [skip.cells[0], skip.cells[1], skip.cells[2]],
            block_cells: skip.block_cells,
            blocks: [skip.blocks[0], skip.blocks[1], skip.blocks[2]],
            pass_samples: scene.samples_per_pass,
            passes,
            rays,
            naive: u32::from(multi && !compaction),
            _pad0: 0,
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
            shade: self.shade.as_ref().filter(|_| lit),
            gradient: self.gradient.as_ref().map(|g| &g.mem),
            iso: self.iso.as_ref().filter(|_| iso_mode),
        };

        let start = std::time::Instant::now();
        let mut events = Vec::new();
        let mut multi_result = None;
        let gws = [(w.div_ceil(WORKGROUP[0]) * WORKGROUP[0]) as usize, (h.div_ceil(WORKGROUP[1]) * WORKGROUP[1]) as usize];
        let lws = [WORKGROUP[0] as usize, WORKGROUP[1] as usize];
        if let (Some(upload), Some(pb)) = (&flat, args.layers) {
            run_peel(&program, &self.queue, args.params, upload, pb, (gws, lws), &mut events)?;
        }
        if multi {
            // With geometry the multi-pass kernels read the peel's layers (FrameArgs::layers).
            let mp = self.mp.as_ref().expect("multi-pass buffers made above");
            multi_result = Some(render_multipass(&args, mp, compaction, &mut events)?);
        } else {
            let kernel = args.kernel("raycast", None)?;
            launch(&kernel, gws, lws, &mut events, "raycast")?;
        }
        // Iso: the deferred shading dispatch over the pixels whose ray ended on a surface.
        let iso = match args.iso {
            Some(ib) => Some(run_iso_shade(&args, ib, &mut events)?),
            None => None,
        };
        // Blocking reads on the in-order queue: every kernel has finished when they return.
        frame.out.read(&mut frame.host_out).queue(&self.queue).enq().map_err(cl_err("image readback"))?;
        let depth = match (args.iso, &iso) {
            (Some(ib), Some(c)) => Some(shade::read_hit_depths(&self.queue, ib, c.shaded, scene)?),
            _ => None,
        };
        frame.counters.read(&mut frame.host_counters).queue(&self.queue).enq().map_err(cl_err("counter readback"))?;
        let gpu_time_ms = kernel_time_ms(&events);
        // The peel, when there is one, is the frame's first kernel.
        self.last_peel_ms = if geometry { kernel_time_ms(&events[..1]) } else { None };
        let mut counters: Counters =
            bytemuck::cast_slice::<u32, WgCounters>(&frame.host_counters).iter().map(Counters::from).sum();
        let mut pass_counts = Vec::new();
        let mut layer_counts = Vec::new();
        if let Some((pc, terminated, sections)) = multi_result {
            // ray_setup counts rays, hits and (iso) the samples at t0; the other samples and
            // terminations come from the passes.
            counters.samples += pc.iter().map(|p| p.samples).sum::<u64>();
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
            iso,
            depth,
            gpu_time_ms,
            wall_time_ms: start.elapsed().as_secs_f64() * 1e3,
            // Not counted here (OpenCL buffers, images and kernels).
            resources_created: None,
        })
    }
}
