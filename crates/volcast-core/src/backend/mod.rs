//! The `Backend` trait every renderer implements, and what a frame returns: linear RGB pixels,
//! counters and timings.
//!
//! Backends: `cpu` (float64 reference, here), and the GPU ones in their own crates:
//! volcast-wgpu (compute, the main path, and the fragment path) and volcast-opencl.
//! `volcast::backend::create` builds any of them by `BackendKind`.

pub mod cpu;

use crate::error::{Error, Result};
use crate::scene::Scene;
use std::path::Path;

/// Work counted by every backend in the same way, so backends can be compared number by number.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Counters {
    /// Primary rays cast (one per pixel).
    pub rays: u64,
    /// Rays whose segment inside the box has positive length.
    pub hits: u64,
    /// Volume samples evaluated (each is one reconstruction + TF lookup).
    pub samples: u64,
    /// Rays whose accumulated opacity reached the termination threshold.
    pub terminated: u64,
}

/// The one sum of each count struct, field by field: `a += &b`, `a += b` and `.sum()` over
/// values or references, so no caller adds the fields by hand (and a new field is summed
/// everywhere once it is listed here).
macro_rules! fieldwise_sum {
    ($($t:ident { $($f:ident),* })*) => {$(
        impl std::ops::AddAssign<&$t> for $t {
            fn add_assign(&mut self, o: &$t) {
                $(self.$f += o.$f;)*
            }
        }
        impl std::ops::AddAssign for $t {
            fn add_assign(&mut self, o: $t) {
                *self += &o;
            }
        }
        impl<'a> std::iter::Sum<&'a $t> for $t {
            fn sum<I: Iterator<Item = &'a $t>>(it: I) -> $t {
                it.fold($t::default(), |mut a, b| {
                    a += b;
                    a
                })
            }
        }
        impl std::iter::Sum for $t {
            fn sum<I: Iterator<Item = $t>>(it: I) -> $t {
                it.fold($t::default(), |mut a, b| {
                    a += &b;
                    a
                })
            }
        }
    )*};
}

fieldwise_sum! {
    Counters { rays, hits, samples, terminated }
    PassCounts { intermediate, main, samples }
    LayerCounts { intermediate, main }
    IsoCounts { surfaces, shaded }
}

/// A work-group's u32 counters as the GPUs write them (`WgCounters`, wgpu and OpenCL alike).
impl From<&crate::layout::WgCounters> for Counters {
    fn from(c: &crate::layout::WgCounters) -> Counters {
        Counters { rays: c.rays.into(), hits: c.hits.into(), samples: c.samples.into(), terminated: c.terminated.into() }
    }
}

impl Counters {
    /// `(name, value)` pairs, in a fixed order, for tables.
    pub fn fields(&self) -> [(&'static str, u64); 4] {
        [("rays", self.rays), ("hits", self.hits), ("samples", self.samples), ("terminated", self.terminated)]
    }
}

/// Work of one multi-pass pass: the compute analogue of the thesis's fragment counts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct PassCounts {
    /// Rays processed by the intermediate stage.
    pub intermediate: u64,
    /// Rays processed by the main stage.
    pub main: u64,
    /// Samples the main stage took.
    pub samples: u64,
}

/// Work of one layer section of a multi-pass frame with geometry, the compute analogue of the
/// thesis's chapter 6 Tables 1 and 2: section `k` is the stretch of a ray between its `k`-th
/// and `k + 1`-th transparent layer (section 0 from the eye to the first layer), the part the
/// thesis ray cast in its `k`-th rendering of the volume.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct LayerCounts {
    /// Rays the intermediate stage processed in this section (summed over passes).
    pub intermediate: u64,
    /// Rays the main stage processed in this section: a ray whose march crosses a layer in a
    /// pass counts in both sections of that pass.
    pub main: u64,
}

/// What an iso frame's surfaces cost (model section 9): counted apart from `Counters` so that
/// every other frame's counts stay as they were.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct IsoCounts {
    /// Surfaces found, refined and composited (every ray, every surface).
    pub surfaces: u64,
    /// Pixels whose ray ended on a surface: the GPUs' deferred shading pass shades these.
    pub shaded: u64,
}

/// What only the raster (fragment) path counts: fragment-shader invocations of each stage, as
/// the thesis counted fragments with occlusion queries, and how many passes ran before the
/// occlusion query found no ray left.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct FragmentStats {
    /// Passes actually run (the rest were skipped once no ray was left).
    pub passes_run: u32,
    /// Fragment invocations of the intermediate stage, per pass (every covered pixel: it writes
    /// depth, so the depth test cannot cull it).
    pub intermediate_invocations: Vec<u64>,
    /// Fragment invocations of the main stage, per pass (only rays due, with an early depth test).
    pub main_invocations: Vec<u64>,
    /// Occlusion-query result of each main pass (samples passing the depth test; exact on
    /// most drivers, but only zero / non-zero is guaranteed).
    pub main_occlusion: Vec<u64>,
    /// Whether the main pass forced the early depth test (`@early_depth_test(force)`).
    pub early_depth_test: bool,
    /// Fragment invocations of the single-pass ray caster (covered pixels of the proxy box).
    pub single_invocations: u64,
}

/// One rendered image with what it cost.
#[derive(Debug, Clone)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    /// Linear RGB, row-major from the top row.
    pub rgb: Vec<[f32; 3]>,
    pub counters: Counters,
    /// Per-pass counts of a multi-pass frame (empty for single pass).
    pub passes: Vec<PassCounts>,
    /// Per-layer-section counts of a multi-pass frame with geometry, `[render] layers + 1`
    /// sections (empty otherwise).
    pub layers: Vec<LayerCounts>,
    /// Build time of the skip structures when this frame had to (re)build them.
    pub skip_build_ms: Option<f64>,
    /// Raster-path counts (the fragment backend only).
    pub fragment: Option<FragmentStats>,
    /// Iso frames: surfaces found and pixels shaded (None in every other mode).
    pub iso: Option<IsoCounts>,
    /// Iso frames: per pixel (row-major), the depth of the surface that ended the ray, as t along
    /// the unit ray from its origin (the eye, or the orthographic ray's origin on the image
    /// plane through the eye), +inf where no surface ended it; None in other modes.
    pub depth: Option<Vec<f32>>,
    /// GPU time of the frame's dispatches: timestamp queries on wgpu (when the adapter has
    /// them), kernel event profiling on OpenCL; None on the CPU.
    pub gpu_time_ms: Option<f64>,
    /// Host wall time of `render`. A backend's first frame of a volume includes its upload
    /// and pipeline builds (wgpu) or excludes them (OpenCL); later frames reuse both.
    pub wall_time_ms: f64,
    /// Device buffers, textures and pipelines this frame created (wgpu and fragment: counted by
    /// `wgpu::context::Create`); 0 on the CPU reference, which has none; None where a backend
    /// does not count them (OpenCL). A backend kept across frames of one volume creates them
    /// on its first frame and on what a scene changes (image size, a new skip structure), not
    /// per frame.
    pub resources_created: Option<u64>,
}

impl Frame {
    /// A frame that is only an image (a cached reference read back, a test's): no counts, no
    /// depth, no timings.
    pub fn image(width: u32, height: u32, rgb: Vec<[f32; 3]>) -> Frame {
        Frame {
            width,
            height,
            rgb,
            counters: Counters::default(),
            passes: Vec::new(),
            layers: Vec::new(),
            skip_build_ms: None,
            fragment: None,
            iso: None,
            depth: None,
            gpu_time_ms: None,
            wall_time_ms: 0.0,
            resources_created: None,
        }
    }

    pub fn pixel(&self, x: u32, y: u32) -> [f32; 3] {
        self.rgb[(y * self.width + x) as usize]
    }

    /// 8-bit RGBA per model section 6: round(255 * clamp(c, 0, 1)), alpha 255, no sRGB curve.
    pub fn to_rgba8(&self) -> image::RgbaImage {
        let q = |c: f32| (255.0 * c.clamp(0.0, 1.0)).round() as u8;
        image::RgbaImage::from_fn(self.width, self.height, |x, y| {
            let p = self.pixel(x, y);
            image::Rgba([q(p[0]), q(p[1]), q(p[2]), 255])
        })
    }

    /// Writes a PNG through a temporary file and a rename, so a failed write never leaves a
    /// truncated image behind.
    pub fn save_png(&self, path: &Path) -> Result<()> {
        save_png_atomic(&self.to_rgba8(), path)
    }
}

/// Writes `img` as PNG through `output::write_png` (a temporary file and a rename).
pub fn save_png_atomic(img: &image::RgbaImage, path: &Path) -> Result<()> {
    crate::output::write_png(path, img)
}

/// A renderer of scenes. Backends keep their device, pipelines and uploaded volume between
/// frames; `render` re-uploads only what changed.
pub trait Backend {
    /// `cpu`, `wgpu` or `opencl`.
    fn name(&self) -> &'static str;
    /// The adapter / device the frames run on.
    fn device_name(&self) -> String;
    fn render(&mut self, scene: &Scene) -> Result<Frame>;
    /// The layers this backend peeled itself for its last frame (`GpuLayers` layout), for
    /// `volcast crosscheck`; None where it peels none (the CPU computes `LayerImage`s, the
    /// fragment path has no geometry yet) or the last frame had no geometry.
    fn last_layers(&self) -> Result<Option<crate::geometry::GpuLayers>> {
        Ok(None)
    }
    /// Where the cached skip structures were built; None where the backend builds only on the
    /// CPU (or has built none yet).
    fn skip_built_on(&self) -> Option<SkipBuiltOn> {
        None
    }
    /// The bytes of the buffers this backend's GPU skip-structure build takes for `dims` and
    /// `mode` (`wide`: 32-bit min/max keys), by buffer name, for `--stats`; None where the
    /// backend has no GPU build.
    fn skip_gpu_build_bytes(&self, _dims: [u32; 3], _mode: crate::scene::SkipMode, _wide: bool) -> Option<Vec<(String, u64)>> {
        None
    }
    /// The feature key the last frame ran with (after the backend's fallbacks), where the
    /// backend specialises pipelines on one.
    fn last_feature_key(&self) -> Option<crate::layout::FeatureKey> {
        None
    }
}

/// Where a GPU backend's cached skip structures were built (`--stats`'s `skip_built_on`, whose
/// strings `Display` and `Serialize` write: "gpu", "gpu (CPU classification: why)", "cpu",
/// "cpu (why)").
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SkipBuiltOn {
    /// On the device, the classification too.
    Gpu,
    /// On the device, from a classification the CPU made (`why`: e.g. f64 voxels).
    GpuCpuClassified { why: String },
    /// On the CPU, as the scene asked (`nn_build = "cpu"`) or with no structure to build.
    Cpu,
    /// On the CPU although the scene asked for the GPU: `why` the device build was refused.
    CpuFallback { why: String },
}

impl SkipBuiltOn {
    /// Whether the device built the structures (and its build buffers were taken).
    pub fn on_gpu(&self) -> bool {
        matches!(self, SkipBuiltOn::Gpu | SkipBuiltOn::GpuCpuClassified { .. })
    }
}

impl std::fmt::Display for SkipBuiltOn {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SkipBuiltOn::Gpu => f.write_str("gpu"),
            SkipBuiltOn::GpuCpuClassified { why } => write!(f, "gpu (CPU classification: {why})"),
            SkipBuiltOn::Cpu => f.write_str("cpu"),
            SkipBuiltOn::CpuFallback { why } => write!(f, "cpu ({why})"),
        }
    }
}

impl serde::Serialize for SkipBuiltOn {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// A GPU path that does not composite through geometry layers yet (docs/GEOMETRY.md: the
/// fragment path) refuses a scene with meshes or clips, rather than render the volume alone.
pub fn refuse_geometry(scene: &Scene, backend: &str) -> Result<()> {
    if scene.has_geometry() {
        return Err(Error::Scene(format!(
            "the {backend} backend does not render [[mesh]] / [[clip]] geometry yet; use --backend wgpu (the compute path), opencl or cpu"
        )));
    }
    Ok(())
}

/// Segments a single-pass ray may march in one shader invocation. Some drivers cap the loop
/// iterations of an invocation: llvmpipe stops the loops of an invocation after 65,535
/// iterations in total, silently, whatever their nesting, so a longer ray came back short. A
/// single-pass ray takes at most two iterations a segment (a skip, then a sample) plus its
/// layers and flips, so 16384 segments stay far below any such cap.
pub const SINGLE_PASS_MAX_SEGMENTS: f64 = 16384.0;
/// Samples a pass marches when a long single-pass frame is split into passes (the most a scene
/// may ask for): a 2^20-sample ray takes 256 passes.
pub const LONG_RAY_SAMPLES_PER_PASS: u32 = 4096;

/// A single-pass scene whose longest ray has more segments than one invocation may march
/// (`SINGLE_PASS_MAX_SEGMENTS`), as the multi-pass schedule that marches the same samples at
/// the same positions in windows of `LONG_RAY_SAMPLES_PER_PASS`, one invocation a window; None
/// for every other scene (every benchmark scene: ~900 segments at step 0.5 on 256^3). The GPU
/// backends render such a frame this way and report it as the single-pass frame it stands for
/// (no per-pass counts).
pub fn long_ray_schedule(scene: &Scene) -> Option<Scene> {
    let segments = scene.longest_ray_segments();
    if scene.passes != crate::scene::Passes::Single || segments.is_nan() || segments <= SINGLE_PASS_MAX_SEGMENTS {
        return None;
    }
    let mut s = scene.clone();
    s.passes = crate::scene::Passes::Multi;
    s.samples_per_pass = LONG_RAY_SAMPLES_PER_PASS;
    s.compaction = Some(true);
    Some(s)
}

/// Backends by name, for the CLI and tests.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize, strum::IntoStaticStr)]
#[strum(serialize_all = "kebab-case")]
#[serde(rename_all = "lowercase")]
pub enum BackendKind {
    Cpu,
    Wgpu,
    /// wgpu's raster pipeline: fragment-shader ray casting on proxy geometry.
    Fragment,
    Opencl,
}

impl BackendKind {
    pub fn name(self) -> &'static str {
        self.into()
    }
}

/// Options that pick a device within a backend.
#[derive(Debug, Clone, Default)]
pub struct BackendOptions {
    /// OpenCL `platform:device` indices or a name substring.
    pub cl_device: Option<String>,
}

/// An iso frame's `Frame::depth` from a GPU backend's deferred hits: `hits` gives, for each
/// pixel whose ray ended on a surface, its index and the hit's `t` on the GPU ray (whose origin
/// lies near the volume: `setup_ray` in wgsl/common.wgsl and opencl/common.h); the depth is
/// `t - t_eye`, the distance from the CPU's ray origin, with `t_eye` evaluated here in f64 as
/// the shaders do in f32 (`-D |f + x r + y u|`, `-D` for orthographic). +inf elsewhere.
pub fn gpu_hit_depths(scene: &Scene, hits: impl IntoIterator<Item = (usize, f32)>) -> Vec<f32> {
    let (w, h) = (scene.width as usize, scene.height as usize);
    let mut depth = vec![f32::INFINITY; w * h];
    let b = scene.camera.basis();
    let (tx, ty) = scene.camera.half_extents(scene.width, scene.height);
    let (_, d) = scene.camera.gpu_frame(glam::DVec3::ZERO);
    let ortho = matches!(scene.camera.projection, crate::camera::Projection::Orthographic { .. });
    for (i, t) in hits {
        if i >= depth.len() {
            continue;
        }
        let (px, py) = ((i % w) as f64, (i / w) as f64);
        let x = (2.0 * (px + 0.5) / w as f64 - 1.0) * tx;
        let y = (1.0 - 2.0 * (py + 0.5) / h as f64) * ty;
        let len = if ortho { 1.0 } else { (b.f + x * b.r + y * b.u).length() };
        depth[i] = (t as f64 + d * len) as f32;
    }
    depth
}
