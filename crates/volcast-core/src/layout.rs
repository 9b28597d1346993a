//! What the backends build a frame's GPU data from: the frame's uniforms filled from a scene
//! (`RaycastParams::new`, `ShadeParams::new`), the feature key a pipeline is specialised on, and
//! the launch shapes. The structs themselves are declared once, in `crate::abi`, from which the
//! shaders' twins are generated; they are re-exported here.

pub use crate::abi::{
    FragPass, GpuIso, GpuLight, OctantLookup, PassFrame, PeelParams, RasterPass, RayState, RaycastParams, ShadeParams,
    SkipParams, WgCounters,
};
use crate::scene::{Filter, Gradient, Mode, Scene, SkipMode, Tile, WorldLight, MAX_ISO, MAX_LIGHTS};

/// Work-group shape of the OpenCL single-pass kernel.
pub const WORKGROUP: [u32; 2] = [8, 8];

/// The scene's default workgroup shape (defined with the scene's other defaults).
pub use crate::scene::DEFAULT_TILE;

/// Threads per workgroup of the 1-D multi-pass stages (`LINEAR_WG` in wgsl/multipass.wgsl).
pub const LINEAR_WORKGROUP: u32 = 64;

impl ShadeParams {
    pub fn new(scene: &Scene) -> ShadeParams {
        let sh = scene.shading_in_force().unwrap_or_default();
        let vol = &scene.volume;
        let scale = vol.world_scale();
        let dref = vol.reference_length();
        let mut lights = [GpuLight::default(); MAX_LIGHTS];
        let world = scene.world_lights();
        for (g, l) in lights.iter_mut().zip(&world) {
            let f = |v: glam::DVec3| [v.x as f32, v.y as f32, v.z as f32];
            *g = match *l {
                WorldLight::Directional { l, color, specular } => {
                    GpuLight { vector: f(l), kind: crate::abi::LIGHT_DIRECTIONAL, color: f(color), specular: specular as f32 }
                }
                WorldLight::Point { position, color, specular } => {
                    GpuLight { vector: f(position), kind: crate::abi::LIGHT_POINT, color: f(color), specular: specular as f32 }
                }
            };
        }
        let mut iso = [GpuIso::default(); MAX_ISO];
        for (g, s) in iso.iter_mut().zip(&scene.iso) {
            g.color = [s.color[0] as f32, s.color[1] as f32, s.color[2] as f32];
            g.opacity = s.opacity as f32;
            g.value = s.value as f32;
        }
        let sp = vol.spacing;
        ShadeParams {
            ambient: sh.ambient as f32,
            diffuse: sh.diffuse as f32,
            specular: sh.specular as f32,
            shininess: sh.shininess as f32,
            grad_step: [(scale * sp[0]) as f32, (scale * sp[1]) as f32, (scale * sp[2]) as f32],
            grad_eps: (1e-3 / dref) as f32,
            n_lights: world.len() as u32,
            n_iso: scene.iso.len() as u32,
            iso_refine: scene.iso_refine.unwrap_or(crate::scene::lighting::GPU_ISO_REFINE_STEPS),
            _pad0: 0,
            lights,
            iso,
        }
    }
}

/// Slots each raster-path counter is spread over (`COUNTER_SLOTS` in wgsl/fragment.wgsl).
pub const FRAG_COUNTER_SLOTS: u32 = 64;

/// What a pipeline is specialised on. Each field becomes a WGSL override constant (and an
/// OpenCL `-D` option), so a frame compiles in only the effects its scene asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct FeatureKey {
    pub mode: Mode,
    pub filter: Filter,
    pub skip: SkipMode,
    /// Single-pass compute only; other stages are keyed with the default.
    pub tile: Tile,
    /// The scene has meshes or clips: wgpu peels (`Stage::Peel`) and its marching stages read
    /// the layers (`layers_tex.wgsl` composed in); OpenCL builds with `-D GEOMETRY=1`
    /// (docs/GEOMETRY.md).
    pub geometry: bool,
    /// The scene has clips (override `CLIPS` of wgsl/layers_tex.wgsl; false compiles the flip
    /// test out). Only meaningful with `geometry`.
    pub clip: bool,
    /// Lights of a lit frame (override `LIGHTS`), 0 for an unlit one: 0 compiles no gradient
    /// or lighting code. Iso frames are always lit (>= 1).
    pub lights: u32,
    /// How a lit frame evaluates gradients (override `GRADIENT`; central for unlit frames).
    pub gradient: Gradient,
    /// Jittered sample positions (override `JITTER`; docs/ACCURACY.md 3).
    pub jitter: bool,
    /// Pre-integrated segments (override `PREINT`; docs/ACCURACY.md 2).
    pub preint: bool,
    /// How nn-octant's maps are read (override `OCTANT_LOOKUP`; `scene::OctantBind`).
    pub octant: OctantLookup,
}

impl FeatureKey {
    pub fn of(scene: &Scene) -> FeatureKey {
        FeatureKey {
            mode: scene.mode,
            filter: scene.filter,
            skip: scene.skip,
            tile: scene.tile,
            geometry: scene.has_geometry(),
            clip: !scene.clips.is_empty(),
            lights: scene.world_lights().len() as u32,
            gradient: scene.shading_in_force().map(|s| s.gradient).unwrap_or_default(),
            jitter: scene.jitter.on,
            preint: scene.integration == crate::scene::Integration::Preintegrated,
            octant: match (scene.skip, scene.octant_bind) {
                // MIP reads its block bounds, no octant map (skip::BlockMax).
                _ if scene.mode == Mode::Mip => OctantLookup::Switch,
                (SkipMode::NnOctant, crate::scene::OctantBind::Atlas) => OctantLookup::Atlas,
                (SkipMode::NnOctant, crate::scene::OctantBind::Frame) if scene.frame_octant().is_some() => OctantLookup::Bound,
                _ => OctantLookup::Switch,
            },
        }
    }

    /// A key without geometry (the pipelines every scene without meshes or clips runs), unlit
    /// except in iso mode (one light).
    pub fn plain(mode: Mode, filter: Filter, skip: SkipMode) -> FeatureKey {
        let lights = if mode == Mode::Iso { 1 } else { 0 };
        FeatureKey {
            mode,
            filter,
            skip,
            tile: Tile::default(),
            geometry: false,
            clip: false,
            lights,
            gradient: Gradient::Central,
            jitter: false,
            preint: false,
            octant: OctantLookup::Switch,
        }
    }

    /// The key lit by `lights` lights with `gradient`.
    pub fn lit(self, lights: u32, gradient: Gradient) -> FeatureKey {
        FeatureKey { lights, gradient, ..self }
    }

    /// Every key, for validating all shader permutations: every mode (unlit, and composite and
    /// iso lit by 1 and MAX_LIGHTS lights with both gradients) x filter x skip mode.
    pub fn all() -> Vec<FeatureKey> {
        let mut v = Vec::new();
        for mode in Mode::ALL {
            for filter in [Filter::Hardware, Filter::Exact] {
                for skip in SkipMode::ALL {
                    let k = FeatureKey::plain(mode, filter, skip);
                    if mode != Mode::Iso {
                        v.push(k);
                    }
                    // The accuracy options: jitter in every mode and skip mode (one filter:
                    // jitter touches only where samples sit, not how they are read), and
                    // pre-integration (unlit composite only, without jitter).
                    if filter == Filter::Hardware {
                        v.push(FeatureKey { jitter: true, ..k });
                    }
                    if mode == Mode::Composite {
                        v.push(FeatureKey { preint: true, ..k });
                    }
                    if skip == SkipMode::NnOctant && mode != Mode::Mip {
                        for octant in [OctantLookup::Bound, OctantLookup::Atlas] {
                            v.push(FeatureKey { octant, ..k });
                        }
                    }
                    if mode.can_be_lit() {
                        for lights in [1, MAX_LIGHTS as u32] {
                            for g in [Gradient::Central, Gradient::Precomputed] {
                                v.push(k.lit(lights, g));
                            }
                        }
                    }
                }
            }
        }
        v
    }

    /// Every key of a geometry frame (every skip mode, with and without clips): the
    /// permutations of the geometry stages.
    pub fn all_geometry() -> Vec<FeatureKey> {
        let mut v = Vec::new();
        for mode in [Mode::Composite, Mode::Mip, Mode::Xray] {
            for filter in [Filter::Hardware, Filter::Exact] {
                for skip in SkipMode::ALL {
                    for clip in [false, true] {
                        let k = FeatureKey { geometry: true, clip, ..FeatureKey::plain(mode, filter, skip) };
                        v.push(k);
                        v.push(FeatureKey { jitter: true, ..k });
                        // Lit composite through geometry: volume samples are lit, layers are not.
                        if mode == Mode::Composite {
                            v.push(k.lit(1, Gradient::Central));
                            v.push(k.lit(2, Gradient::Precomputed));
                        }
                    }
                }
            }
        }
        v
    }

    /// The override constants, named as in the WGSL modules that declare them
    /// (`shaders::MODULES` lists which; a stage gets only those its composition declares).
    pub fn constants(&self) -> Vec<(&'static str, f64)> {
        vec![
            ("MODE", self.mode_id() as f64),
            ("EXACT_FILTER", if self.filter == Filter::Exact { 1.0 } else { 0.0 }),
            ("SKIP_MODE", self.skip.id() as f64),
            ("WG_X", self.tile.size[0] as f64),
            ("WG_Y", self.tile.size[1] as f64),
            ("PIXEL_ORDER", self.tile.order.id() as f64),
            ("CLIPS", if self.clip { 1.0 } else { 0.0 }),
            ("LIGHTS", self.lights as f64),
            ("GRADIENT", self.gradient.id() as f64),
            ("JITTER", if self.jitter { 1.0 } else { 0.0 }),
            ("PREINT", if self.preint { 1.0 } else { 0.0 }),
            ("OCTANT_LOOKUP", self.octant.id() as f64),
        ]
    }

    pub fn mode_id(&self) -> u32 {
        crate::abi::mode_id(self.mode)
    }

    /// The key with the default tile: for the stages whose launch shape it does not set.
    /// (Geometry stays: it picks the stages, see `backend::wgpu::shaders::Stage`.)
    pub fn untiled(&self) -> FeatureKey {
        FeatureKey { tile: Tile::default(), ..*self }
    }

    /// Short label for pipeline names and stats: `composite+hardware+ert` (+ the tile when it
    /// is not the default).
    pub fn label(&self) -> String {
        let tile = if self.tile == Tile::default() { String::new() } else { format!("+{}", self.tile.label()) };
        let geometry = match (self.geometry, self.clip) {
            (false, _) => "",
            (true, false) => "+geometry",
            (true, true) => "+geometry+clip",
        };
        let lit = if self.lights == 0 { String::new() } else { format!("+lit{}-{}", self.lights, self.gradient.name()) };
        let accuracy = match (self.jitter, self.preint) {
            (false, false) => "",
            (true, false) => "+jitter",
            (_, true) => "+preint",
        };
        let bound = match self.octant {
            OctantLookup::Switch => "",
            OctantLookup::Bound => "+bound",
            OctantLookup::Atlas => "+atlas",
        };
        format!(
            "{}+{}+{}{bound}{tile}{geometry}{lit}{accuracy}",
            self.mode.name(),
            if self.filter == Filter::Exact { "exact" } else { "hardware" },
            self.skip.name()
        )
    }
}

impl RaycastParams {
    /// `texel_affine`: the map from the texture's value to the window's input (`tv * a + b`
    /// gives the raw-value form the window expects), set by the backend's upload format.
    pub fn new(scene: &Scene, texel_affine: (f64, f64), tf_size: usize) -> RaycastParams {
        let cam = &scene.camera;
        let b = cam.basis();
        let (tx, ty) = cam.half_extents(scene.width, scene.height);
        let (q, d) = cam.gpu_frame(glam::DVec3::ZERO);
        let (bmin, bmax) = scene.volume.world_box();
        // s = clamp((tv * ta + tb) * wa + wb) = clamp(tv * (ta wa) + (tb wa + wb)).
        let (wa, wb) = scene.window.affine();
        let (ta, tb) = texel_affine;
        let ortho = matches!(cam.projection, crate::camera::Projection::Orthographic { .. });
        let v3 = |v: glam::DVec3| [v.x as f32, v.y as f32, v.z as f32];
        let dims = scene.volume.dims;
        RaycastParams {
            focus: v3(q),
            focus_dist: d as f32,
            right: v3(b.r),
            tan_x: tx as f32,
            up: v3(b.u),
            tan_y: ty as f32,
            forward: v3(b.f),
            ortho: if ortho { 1.0 } else { 0.0 },
            box_min: [bmin[0] as f32, bmin[1] as f32, bmin[2] as f32],
            dt: scene.world_step() as f32,
            box_max: [bmax[0] as f32, bmax[1] as f32, bmax[2] as f32],
            dref: scene.volume.reference_length() as f32,
            background: [scene.background[0] as f32, scene.background[1] as f32, scene.background[2] as f32],
            termination: scene.termination as f32,
            norm_scale: (ta * wa) as f32,
            norm_offset: (tb * wa + wb) as f32,
            tf_size: tf_size as f32,
            _pad0: 0.0,
            dims: [dims[0], dims[1], dims[2]],
            _pad1: 0,
            image: [scene.width, scene.height],
            jitter_seed: scene.jitter.seed,
            _pad2: 0,
        }
    }
}
