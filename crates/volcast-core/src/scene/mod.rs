//! Scenes: the TOML scene file (format in the README) and the resolved `Scene` every backend takes.
//!
//! Paths in a scene file are relative to the scene file. Unknown keys are errors, so a typo never
//! silently falls back to a default. Scenes built in code (tests, the demo) use `Scene::new`.

use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::geometry::{Clip, Mesh, DEFAULT_LAYERS, MAX_LAYERS};
use crate::transfer::TransferFunction;
use crate::volume::{Volume, Window};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;

pub mod accuracy;
pub mod auto;
mod file;
pub mod input;
pub mod lighting;
pub mod save;
pub use accuracy::{Integration, Jitter, Precision};
pub use file::*;
pub use lighting::{Gradient, IsoSurface, Light, LightFrame, LightKind, Shading, WorldLight, MAX_ISO, MAX_LIGHTS};

/// How samples along a ray become a pixel (README "Render modes" gives the formulas).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default, clap::ValueEnum, strum::IntoStaticStr)]
#[strum(serialize_all = "kebab-case")]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    #[default]
    Composite,
    Mip,
    Xray,
    // Opaque or transparent iso-surfaces, lit (model section 9, docs/LIGHTING.md). A plain
    // comment: a doc comment would turn clap's one-line list of values into a described list.
    Iso,
}

impl Mode {
    pub const ALL: [Mode; 4] = [Mode::Composite, Mode::Mip, Mode::Xray, Mode::Iso];
    pub fn name(self) -> &'static str {
        self.into()
    }
    /// Whether the mode may be lit (composite with `[shading]`; iso always is).
    pub fn can_be_lit(self) -> bool {
        matches!(self, Mode::Composite | Mode::Iso)
    }
}

/// How the GPU backends reconstruct f(p): the texture unit's trilinear filter (fast; on many
/// GPUs its weights have only 8 fractional bits) or eight loads blended in f32 (exact to f32).
/// The CPU reference is always exact in f64.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Filter {
    #[default]
    Hardware,
    Exact,
}

/// What the ray caster culls or skips (README "Skip modes"). Every mode gives the same image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default, clap::ValueEnum, strum::IntoStaticStr)]
#[strum(serialize_all = "kebab-case")]
#[serde(rename_all = "kebab-case")]
pub enum SkipMode {
    /// Nothing is culled: saturated rays are marched to the end of the box (not composited).
    None,
    /// Early ray termination: saturated rays stop (Kruger-Westermann).
    #[default]
    Ert,
    /// ERT plus empty 8^3 blocks skipped.
    Block,
    /// ERT plus the omnidirectional near-neighbour distance map.
    NnOmni,
    /// ERT plus the thesis's eight directional (octant) distance maps.
    NnOctant,
    /// ERT plus a distance map for the current view's cone of directions, rebuilt per view.
    NnView,
}

impl SkipMode {
    pub const ALL: [SkipMode; 6] =
        [SkipMode::None, SkipMode::Ert, SkipMode::Block, SkipMode::NnOmni, SkipMode::NnOctant, SkipMode::NnView];
    pub fn name(self) -> &'static str {
        self.into()
    }
    pub fn parse(s: &str) -> Option<SkipMode> {
        SkipMode::ALL.into_iter().find(|m| m.name() == s)
    }
    /// Shader id (`SKIP_MODE` override, OpenCL `-D SKIP_MODE`).
    pub fn id(self) -> u32 {
        SkipMode::ALL.iter().position(|m| *m == self).unwrap_or(1) as u32
    }
}

/// How the skip structures are built. All give maps that are safe to skip by; `fast` is exact
/// (separable distance transforms on the CPU), `thesis` is the thesis's section 3.1
/// construction with k-d trees (omni: identical values; octant: the sub-cube sweep, looser),
/// much slower at 256^3; `gpu` (the default) builds classification, blocks and the omni and
/// octant maps on the device (compute shaders on wgpu, kernels on OpenCL) with `fast`'s values
/// exactly, and is `fast` on the CPU reference and for nn-view's cone march.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default, clap::ValueEnum, strum::IntoStaticStr)]
#[strum(serialize_all = "kebab-case")]
#[serde(rename_all = "lowercase")]
pub enum NnBuild {
    Fast,
    Thesis,
    #[default]
    Gpu,
}

impl NnBuild {
    pub fn name(self) -> &'static str {
        self.into()
    }
}

/// How the GPU ray caster reads nn-octant's 8 maps (docs/BENCHMARKS.md section 11). `atlas`:
/// one 3-D texture with octant o's map at z offset o x cells, so a probe is one load at a
/// computed address (falls back to `ray` where 8 x cells exceeds the device's 3-D texture
/// depth). `frame`: the map of the frame's octant bound once, as the thesis binds one map per
/// view, when every ray of the frame has that octant (`Scene::frame_octant`; else `ray`).
/// `ray`: the 8 maps bound apart and one picked per probe (a switch). All three read the same
/// values, so the image and counts are the same.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default, clap::ValueEnum, strum::IntoStaticStr)]
#[strum(serialize_all = "kebab-case")]
#[serde(rename_all = "lowercase")]
pub enum OctantBind {
    #[default]
    Atlas,
    Frame,
    Ray,
}

impl OctantBind {
    pub const ALL: [OctantBind; 3] = [OctantBind::Atlas, OctantBind::Frame, OctantBind::Ray];
    pub fn name(self) -> &'static str {
        self.into()
    }
}

/// Single pass (one dispatch, in-loop skipping) or the thesis's multi-pass structure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Passes {
    #[default]
    Single,
    Multi,
}

/// How wgpu peels a geometry scene's surfaces into layers (docs/GEOMETRY.md section 10). The
/// CPU reference and OpenCL always peel by exact ray tests and ignore it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Peel {
    /// Per-pixel watertight ray/triangle tests in a compute pass (exact, the default).
    #[default]
    Compute,
    /// Raster depth peeling: a render pass per layer, exact t per fragment, early stop by
    /// occlusion query; coverage is the rasteriser's at silhouettes.
    Raster,
}

/// How the single-pass compute ray caster maps pixels to invocations (`volcast bench --tiles`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default, clap::ValueEnum, strum::IntoStaticStr)]
#[strum(serialize_all = "kebab-case")]
#[serde(rename_all = "lowercase")]
pub enum PixelOrder {
    /// Workgroups take consecutive runs of `w * h` pixels of the image in row-major order
    /// (a 1-D strip each, whatever the shape).
    Linear,
    /// Each workgroup takes a `w x h` rectangle; its invocations walk it row by row.
    #[default]
    Tile,
    /// Each workgroup takes a `w x h` rectangle; its invocations walk it in Morton (Z) order
    /// within squares of side min(w, h), so a SIMD group covers a compact 2-D patch.
    Morton,
}

impl PixelOrder {
    pub const ALL: [PixelOrder; 3] = [PixelOrder::Linear, PixelOrder::Tile, PixelOrder::Morton];
    pub fn name(self) -> &'static str {
        self.into()
    }
    pub fn parse(s: &str) -> Option<PixelOrder> {
        PixelOrder::ALL.into_iter().find(|m| m.name() == s)
    }
    /// Shader id (`PIXEL_ORDER` override in wgsl/pixel_order.wgsl).
    pub fn id(self) -> u32 {
        PixelOrder::ALL.iter().position(|m| *m == self).unwrap_or(1) as u32
    }
}

/// Workgroup shape and pixel order of the single-pass compute ray caster. The multi-pass
/// stages are 1-D over ray ids and the other backends have their own launch shapes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Tile {
    /// Invocations per workgroup along x and y; powers of two.
    pub size: [u32; 2],
    pub order: PixelOrder,
}

impl Default for Tile {
    fn default() -> Tile {
        Tile { size: DEFAULT_TILE, order: PixelOrder::Tile }
    }
}

/// Default workgroup shape of the single-pass compute ray caster (a scene's `tile` overrides
/// it); the key passes the shape to `@workgroup_size` as override constants and the dispatch is
/// sized from the same key, so the two cannot drift apart. 16x8 won the tile sweep on an H100
/// (docs/BENCHMARKS.md section 5), by 1-5 % over 8x8.
pub const DEFAULT_TILE: [u32; 2] = [16, 8];

impl Tile {
    /// The shapes `volcast bench --tiles` sweeps.
    pub const SHAPES: [[u32; 2]; 7] = [[8, 8], [16, 8], [16, 16], [32, 4], [32, 8], [64, 1], [256, 1]];
    pub fn label(&self) -> String {
        format!("{}x{}-{}", self.size[0], self.size[1], self.order.name())
    }
    /// Parses `16x8` or `16x8-morton`.
    pub fn parse(s: &str) -> Option<Tile> {
        let (shape, order) = match s.split_once('-') {
            Some((a, b)) => (a, PixelOrder::parse(b)?),
            None => (s, PixelOrder::Tile),
        };
        let (w, h) = shape.split_once(['x', 'X'])?;
        Some(Tile { size: [w.trim().parse().ok()?, h.trim().parse().ok()?], order })
    }
    /// `--tile` and the viewer's `set tile`: `parse` and `validate`, with a message that says
    /// what is expected.
    pub fn parse_arg(s: &str) -> std::result::Result<Tile, String> {
        let orders: Vec<&str> = PixelOrder::ALL.iter().map(|o| o.name()).collect();
        let tile = Tile::parse(s)
            .ok_or_else(|| format!("tile {s:?}: expected WxH or WxH-ORDER ({}), e.g. 16x8-morton", orders.join(", ")))?;
        tile.validate().map_err(|e| e.to_string())?;
        Ok(tile)
    }
    pub fn validate(&self) -> Result<()> {
        let [w, h] = self.size;
        // In u64: 65536 x 65536 would wrap to 0 in u32.
        if !(w.is_power_of_two() && h.is_power_of_two() && w as u64 * h as u64 <= 1024) {
            return Err(Error::Scene(format!(
                "[render] tile {w}x{h}: both sides must be powers of two with at most 1024 invocations"
            )));
        }
        Ok(())
    }
}

/// Largest |coordinate| of a placed mesh vertex, in world units (the volume's box is 1 across):
/// the GPUs peel in f32, whose values 1e4 away are 1e-3 apart, a quarter voxel of a 256^3
/// volume; farther out the depths of crossings in the volume cannot be trusted (meshes scaled
/// by 1e14 vanished on the GPUs, by 1e200 on the CPU).
pub const MAX_VERTEX_COORDINATE: f64 = 1e4;

/// A mesh as placed in the scene: its vertices within MAX_VERTEX_COORDINATE.
fn check_placed(m: &crate::geometry::Mesh) -> Result<()> {
    match m.vertices.iter().position(|v| v.abs().max_element() > MAX_VERTEX_COORDINATE) {
        Some(i) => Err(Error::format(
            &m.source,
            format!(
                "vertex {} at {:?} lies more than {MAX_VERTEX_COORDINATE:e} world units from the volume's centre once placed \
                 (the volume is 1 across): too far to peel in f32; scale the mesh down with [[mesh]] transform",
                i + 1,
                m.vertices[i].to_array()
            ),
        )),
        None => Ok(()),
    }
}

/// Default samples per main pass (the thesis's M).
pub const DEFAULT_SAMPLES_PER_PASS: u32 = 8;

/// The default sampling step, in voxels of the finest axis.
pub const DEFAULT_STEP: f64 = 0.5;
/// The default early-termination threshold on accumulated opacity `1 - T`. 0.999, from `volcast
/// study` on the H100 (docs/ACCURACY.md 6.2): on the front of every composite study scene, its
/// RMSE 1.9-7.9x lower than 0.99's for 1-7 % more time. Was 0.99.
pub const DEFAULT_TERMINATION: f64 = 0.999;
/// Smallest step a scene may ask for: below it a 256^3 volume needs > 10^5 samples a ray.
pub const MIN_STEP: f64 = 1e-3;
/// Largest image side: 32768, twice the 2-D texture limit of today's GPUs, so for the paths
/// that render into a texture (fragment) the device's own limit, checked up front, is the one
/// that speaks; MAX_IMAGE_PIXELS bounds the memory.
pub const MAX_IMAGE_SIDE: u32 = 32768;
/// Largest image in pixels, 2^26 (8192 x 8192, or 16384 x 4096): a frame holds 12 bytes a pixel
/// on the host (f32 RGB) and the GPU backends 16 a pixel in one storage buffer, 1 GiB here,
/// within what most devices allow in one binding; the pixel index stays far inside u32.
pub const MAX_IMAGE_PIXELS: u64 = 1 << 26;
/// Most samples one ray may take: 2^20, over 8 x those of a 512^3 volume's diagonal at the
/// smallest step (MIN_STEP), so any sensible scene fits, while a spacing that makes the voxel
/// unit vanish (`1 1 1e-9`) is refused before a frame runs for hours (or past a driver's loop
/// limit). Checked on the longest chord through the box, so it bounds every ray.
pub const MAX_SAMPLES_PER_RAY: f64 = 1_048_576.0;

#[derive(Debug, Clone)]
pub struct Scene {
    pub volume: Arc<Volume>,
    /// The window in force: the scene's, else the volume's natural one.
    pub window: Window,
    pub transfer: TransferFunction,
    pub camera: Camera,
    pub width: u32,
    pub height: u32,
    pub background: [f64; 3],
    pub mode: Mode,
    /// Sampling step in voxels of the finest axis.
    pub step: f64,
    pub termination: f64,
    pub filter: Filter,
    pub skip: SkipMode,
    pub passes: Passes,
    /// Samples each ray advances per main pass (multi-pass only).
    pub samples_per_pass: u32,
    /// Multi-pass (and iso's shading pass): dispatch over compacted lists of active rays (true)
    /// or launch every ray and let culled ones return at once (false, the naive variant). None,
    /// the default: the backend decides by its device ([`Scene::compaction_on`]).
    pub compaction: Option<bool>,
    /// How near-neighbour distance maps are built.
    pub nn_build: NnBuild,
    /// How the GPU ray caster picks nn-octant's map (`nn_octant_bind`).
    pub octant_bind: OctantBind,
    /// Workgroup shape and pixel order of the single-pass compute ray caster.
    pub tile: Tile,
    /// Embedded meshes, in world space (docs/GEOMETRY.md).
    pub meshes: Vec<Mesh>,
    /// Clip geometry: the volume is kept where every clip keeps it.
    pub clips: Vec<Clip>,
    /// Transparent layers, and clip flips, kept per pixel (the thesis's depth-peeling passes).
    pub layers: u32,
    /// How wgpu peels the surfaces (`[render] peel`, wgpu only).
    pub peel: Peel,
    /// Blinn-Phong terms: Some lights the scene (composite: per sample; iso: always Some).
    pub shading: Option<Shading>,
    /// The lights; a lit scene with none has the white headlight (`Scene::world_lights`).
    pub lights: Vec<Light>,
    /// Iso mode's surfaces (empty in every other mode).
    pub iso: Vec<IsoSurface>,
    /// How segments are integrated (docs/ACCURACY.md 2).
    pub integration: Integration,
    /// Per-pixel jitter of the sample positions (docs/ACCURACY.md 3).
    pub jitter: Jitter,
    /// The precision the volume is stored in (docs/ACCURACY.md 4). Applied by
    /// `Scene::with_precision`, which replaces `volume` by its stored form; the field records it.
    pub precision: Precision,
    /// Iso mode: bisection steps per bracket (None: the GPUs take GPU_ISO_REFINE_STEPS, the CPU
    /// refines to ISO_TOLERANCE).
    pub iso_refine: Option<u32>,
}

impl Scene {
    /// Whether a backend on a CPU device (`cpu_device`: lavapipe, PoCL) or a GPU compacts: as
    /// the scene asks, else compacted on a CPU and naive on a GPU. Measured (docs/BENCHMARKS.md
    /// section 11): on the H100 launching every ray is 1.10-1.48x faster than the compacted
    /// schedule (its cull and argument dispatches cost more than a culled ray's early return),
    /// on lavapipe the compacted schedule is 1.4-6x faster (a culled ray's launch costs what
    /// a CPU thread's work does). The images and counts are the same either way.
    /// The scene with `iso_refine` pinned to the GPUs' bisection steps where it is unset: then
    /// the GPUs bisect GPU_ISO_REFINE_STEPS times and the CPU to ISO_TOLERANCE, two answers to
    /// one question; pinned, every backend runs one algorithm, which is what a crosscheck of
    /// backends compares (the study measures the steps' own error against the exact CPU).
    pub fn with_pinned_iso_refine(&self) -> Scene {
        let mut s = self.clone();
        if s.mode == Mode::Iso && s.iso_refine.is_none() {
            s.iso_refine = Some(lighting::GPU_ISO_REFINE_STEPS);
        }
        s
    }

    pub fn compaction_on(&self, cpu_device: bool) -> bool {
        self.compaction.unwrap_or(cpu_device)
    }

    /// The direction octant every ray of the frame shares (bit 0: x < 0, bit 1: y < 0, bit 2:
    /// z < 0, as wgsl/skip.wgsl's `octant_of`), or None when the image's rays span octants.
    /// Directions are linear in the image plane, so the four corner pixels bound every ray's;
    /// a component within 1e-4 of zero (relative) at a corner counts as spanning, so the f32
    /// directions the GPU computes cannot disagree with this f64 test.
    pub fn frame_octant(&self) -> Option<u32> {
        const MARGIN: f64 = 1e-4;
        let (w, h) = (self.width.max(1), self.height.max(1));
        let corners = [(0, 0), (w - 1, 0), (0, h - 1), (w - 1, h - 1)].map(|(x, y)| self.camera.ray(x, y, w, h).1);
        let mut octant = 0;
        for a in 0..3 {
            if corners.iter().all(|d| d[a] < -MARGIN * d.length()) {
                octant |= 1 << a;
            } else if !corners.iter().all(|d| d[a] > MARGIN * d.length()) {
                return None;
            }
        }
        Some(octant)
    }

    /// A scene with the defaults of the file format around `volume`.
    pub fn new(volume: Volume) -> Scene {
        let window = volume.natural_window;
        Scene {
            volume: Arc::new(volume),
            window,
            transfer: TransferFunction::linear_ramp(1.0),
            camera: default_camera(),
            width: 256,
            height: 256,
            background: [0.0; 3],
            mode: Mode::Composite,
            step: DEFAULT_STEP,
            termination: DEFAULT_TERMINATION,
            filter: Filter::Hardware,
            skip: SkipMode::Ert,
            passes: Passes::Single,
            samples_per_pass: DEFAULT_SAMPLES_PER_PASS,
            compaction: None,
            nn_build: NnBuild::default(),
            octant_bind: OctantBind::default(),
            tile: Tile::default(),
            meshes: Vec::new(),
            clips: Vec::new(),
            layers: DEFAULT_LAYERS,
            peel: Peel::Compute,
            shading: None,
            lights: Vec::new(),
            iso: Vec::new(),
            integration: Integration::Midpoint,
            jitter: Jitter::default(),
            precision: Precision::Native,
            iso_refine: None,
        }
    }

    /// Whether samples (composite) or surfaces (iso) are lit.
    pub fn is_lit(&self) -> bool {
        self.shading.is_some() && self.mode.can_be_lit()
    }

    /// The shading terms in force: the scene's, or (iso mode without `[shading]`) the defaults.
    pub fn shading_in_force(&self) -> Option<Shading> {
        match self.mode {
            Mode::Iso => Some(self.shading.unwrap_or_default()),
            Mode::Composite => self.shading,
            _ => None,
        }
    }

    /// The lights in world space for this scene's camera (the headlight when none is given);
    /// empty for an unlit scene.
    pub fn world_lights(&self) -> Vec<WorldLight> {
        if self.shading_in_force().is_none() {
            return Vec::new();
        }
        let head = [Light::headlight()];
        let lights = if self.lights.is_empty() { &head[..] } else { &self.lights[..] };
        lighting::world_lights(lights, &self.camera)
    }

    /// Whether the scene has meshes or clips (then rays composite through layers).
    pub fn has_geometry(&self) -> bool {
        !self.meshes.is_empty() || !self.clips.is_empty()
    }

    /// Passes a multi-pass frame runs: enough for the longest chord the box allows (its
    /// diagonal) in samples, over the samples per pass.
    pub fn pass_count(&self) -> u32 {
        let (lo, hi) = self.volume.world_box();
        let diag = ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2) + (hi[2] - lo[2]).powi(2)).sqrt();
        let samples = (diag / self.world_step()).ceil() + 2.0;
        ((samples / self.samples_per_pass as f64).ceil() as u32).max(1)
    }

    /// World-space step `dt = step * dref`.
    pub fn world_step(&self) -> f64 {
        self.step * self.volume.reference_length()
    }

    pub fn validate(&self) -> Result<()> {
        self.camera.validate()?;
        if self.width == 0 || self.height == 0 {
            return Err(Error::Scene(format!("[image] size {}x{} has a zero side", self.width, self.height)));
        }
        let pixels = self.width as u64 * self.height as u64;
        if self.width > MAX_IMAGE_SIDE || self.height > MAX_IMAGE_SIDE || pixels > MAX_IMAGE_PIXELS {
            return Err(Error::Scene(format!(
                "image size {}x{} ({pixels} pixels): at most {MAX_IMAGE_SIDE} a side and {MAX_IMAGE_PIXELS} pixels (e.g. 8192x8192)",
                self.width, self.height
            )));
        }
        if !(self.step >= MIN_STEP && self.step.is_finite()) {
            return Err(Error::Scene(format!("[render] step {} must be >= {MIN_STEP} voxels", self.step)));
        }
        self.check_samples_per_ray()?;
        if !(self.termination > 0.0 && self.termination <= 1.0) {
            return Err(Error::Scene(format!("[render] termination {} must lie in (0, 1]", self.termination)));
        }
        if self.samples_per_pass == 0 || self.samples_per_pass > 4096 {
            return Err(Error::Scene(format!("[render] samples_per_pass {} must lie in 1..=4096", self.samples_per_pass)));
        }
        self.tile.validate()?;
        if self.background.iter().any(|c| !(0.0..=1.0).contains(c)) {
            return Err(Error::Scene(format!("[image] background {:?} must lie in [0, 1]", self.background)));
        }
        if !(1..=MAX_LAYERS).contains(&self.layers) {
            return Err(Error::Scene(format!("[render] layers {} must lie in 1..={MAX_LAYERS}", self.layers)));
        }
        if !self.meshes.is_empty() && self.mode != Mode::Composite {
            return Err(Error::Scene(format!(
                "[[mesh]] needs [render] mode = \"composite\" (mode {:?} has no front-to-back order to put a surface in; clips work in every mode)",
                self.mode.name()
            )));
        }
        self.validate_lighting()?;
        self.validate_accuracy()?;
        for m in &self.meshes {
            m.validate()?;
            check_placed(m)?;
        }
        for c in &self.clips {
            c.validate()?;
            if let crate::geometry::ClipShape::Mesh(m) = &c.shape {
                check_placed(m)?;
            }
        }
        Ok(())
    }

    /// Lighting and iso-surfaces against the mode (docs/LIGHTING.md).
    fn validate_lighting(&self) -> Result<()> {
        if (self.shading.is_some() || !self.lights.is_empty()) && !self.mode.can_be_lit() {
            return Err(Error::Scene(format!(
                "[shading] / [[light]] with [render] mode = {:?}: {} is unlit (it shows values, not surfaces); light composite or iso scenes",
                self.mode.name(),
                self.mode.name()
            )));
        }
        if self.lights.len() > MAX_LIGHTS {
            return Err(Error::Scene(format!("{} [[light]] entries: at most {MAX_LIGHTS}", self.lights.len())));
        }
        if self.mode == Mode::Composite && !self.lights.is_empty() && self.shading.is_none() {
            return Err(Error::Scene(
                "[[light]] in a composite scene needs [shading] (its presence turns per-sample lighting on)".into(),
            ));
        }
        match (self.mode, self.iso.len()) {
            (Mode::Iso, 0) => {
                return Err(Error::Scene(
                    "[render] mode = \"iso\" needs at least one [[iso]] with value = s (normalised, in [0, 1])".into(),
                ))
            }
            (Mode::Iso, n) if n > MAX_ISO => return Err(Error::Scene(format!("{n} [[iso]] entries: at most {MAX_ISO}"))),
            (Mode::Iso, _) => {}
            (_, 0) => {}
            (m, _) => return Err(Error::Scene(format!("[[iso]] needs [render] mode = \"iso\" (mode is {:?})", m.name()))),
        }
        for (k, s) in self.iso.iter().enumerate() {
            if !((0.0..=1.0).contains(&s.value) && s.opacity > 0.0 && s.opacity <= 1.0) {
                return Err(Error::Scene(format!(
                    "[[iso]] {}: value {} must lie in [0, 1], opacity {} in (0, 1]",
                    k + 1,
                    s.value,
                    s.opacity
                )));
            }
        }
        if self.mode == Mode::Iso && !self.clips.is_empty() {
            return Err(Error::Scene(
                "[[clip]] with [render] mode = \"iso\": clipped iso-surfaces are not rendered yet (the model's iso rules have no clip \
                 state); clip a composite scene instead"
                    .into(),
            ));
        }
        Ok(())
    }

    /// Segments of the longest ray: the box's diagonal over the step (no ray through the box
    /// is longer), NaN where the volume's extent is not representable.
    pub fn longest_ray_segments(&self) -> f64 {
        (self.box_diagonal() / self.world_step()).ceil()
    }

    /// The world box's diagonal: the longest chord any ray has through it.
    fn box_diagonal(&self) -> f64 {
        let (lo, hi) = self.volume.world_box();
        (0..3).map(|a| (hi[a] - lo[a]).powi(2)).sum::<f64>().sqrt()
    }

    /// The longest chord through the box (its diagonal) over the step must stay within
    /// MAX_SAMPLES_PER_RAY; the message gives both numbers and what to change.
    fn check_samples_per_ray(&self) -> Result<()> {
        let diag = self.box_diagonal();
        let dt = self.world_step();
        let samples = self.longest_ray_segments();
        // NaN (an extent that is not representable) is refused too.
        if samples.is_nan() || samples > MAX_SAMPLES_PER_RAY {
            return Err(Error::Scene(format!(
                "[render] step {} (voxels of the finest axis, {dt:.3e} world units) takes {samples:.3e} samples along the longest \
                 chord through the volume ({diag:.4} world units), more than the {MAX_SAMPLES_PER_RAY} a ray may take: raise \
                 [render] step, or check [volume] spacing {:?} (its finest axis is the step's unit)",
                self.step, self.volume.spacing
            )));
        }
        Ok(())
    }

    /// Loads and resolves a scene file; errors name the file.
    pub fn from_file(path: &Path) -> Result<Scene> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let file: SceneFile = toml::from_str(&text).map_err(|e| Error::format(path, format!("scene file: {e}")))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        file.resolve(dir).map_err(|e| in_scene(path, e))
    }
}

/// An error of resolving the scene file `path`: its own messages name the file, others (a
/// volume's, a mesh's) say which scene they came from.
pub fn in_scene(path: &Path, e: Error) -> Error {
    match e {
        Error::Scene(msg) => Error::format(path, msg),
        other => Error::InScene { scene: path.to_path_buf(), source: Box::new(other) },
    }
}
