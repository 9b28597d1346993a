//! The scene file's TOML sections (`SceneFile` and its parts, serde with unknown keys refused)
//! and their resolution into a `Scene`: paths relative to the file, defaults, the volume loaded
//! or made, meshes placed. Split from `scene/mod.rs`, which holds the resolved `Scene`.

use super::*;
use crate::camera::{Camera, Projection};
use crate::error::{Error, Result};
use crate::geometry::{self, Clip, Keep, Transform, DEFAULT_LAYERS};
use crate::transfer::TransferFunction;
use crate::volume::{self, procedural, raw, Endian, ScalarType, Volume, Window};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub(super) fn default_camera() -> Camera {
    Camera {
        eye: DVec3::new(0.0, 0.0, 2.0),
        target: DVec3::ZERO,
        up: DVec3::Y,
        projection: Projection::Perspective { fov_deg: 40.0 },
    }
}

/// The scene file as written (README "Scene files").
#[derive(Debug, Clone, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    pub volume: VolumeSection,
    #[serde(default)]
    pub transfer: Option<TransferSection>,
    #[serde(default)]
    pub camera: Option<CameraSection>,
    #[serde(default)]
    pub image: Option<ImageSection>,
    #[serde(default)]
    pub render: Option<RenderSection>,
    /// `[[mesh]]` entries.
    #[serde(default, rename = "mesh")]
    pub meshes: Vec<MeshSection>,
    /// `[[clip]]` entries.
    #[serde(default, rename = "clip")]
    pub clips: Vec<ClipSection>,
    /// `[shading]`: lights a composite scene; an iso scene's defaults.
    #[serde(default)]
    pub shading: Option<lighting::ShadingSection>,
    /// `[[light]]` entries.
    #[serde(default, rename = "light")]
    pub lights: Vec<lighting::LightSection>,
    /// `[[iso]]` entries (iso mode).
    #[serde(default, rename = "iso")]
    pub iso: Vec<lighting::IsoSection>,
}

/// `[[mesh]]`: an OBJ placed in world space.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MeshSection {
    pub path: PathBuf,
    /// `[r, g, b, a]` for every triangle, overriding the materials.
    pub color: Option<[f64; 4]>,
    /// Default: opaque iff the opacity is 1.
    pub opaque: Option<bool>,
    pub transform: Option<TransformSection>,
}

/// `[[clip]]`: a closed mesh (`path`) or a plane (`plane = [a, b, c, d]`), and the side kept.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ClipSection {
    pub path: Option<PathBuf>,
    pub plane: Option<[f64; 4]>,
    pub keep: Option<Keep>,
    /// Mesh clips only.
    pub transform: Option<TransformSection>,
}

/// `transform = { translate = [x, y, z], rotate = [rx, ry, rz], scale = s | [sx, sy, sz] }`:
/// scale, then rotate (degrees about x, then y, then z), then translate.
#[derive(Debug, Clone, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct TransformSection {
    pub translate: Option<[f64; 3]>,
    pub rotate: Option<[f64; 3]>,
    pub scale: Option<ScaleSpec>,
}

#[derive(Debug, Clone, Copy, Deserialize, Serialize)]
#[serde(untagged)]
pub enum ScaleSpec {
    Uniform(f64),
    Axes([f64; 3]),
}

impl TransformSection {
    fn resolve(&self, what: &str) -> Result<Transform> {
        let t = Transform {
            scale: match self.scale {
                None => DVec3::ONE,
                Some(ScaleSpec::Uniform(s)) => DVec3::splat(s),
                Some(ScaleSpec::Axes(a)) => DVec3::from_array(a),
            },
            rotate_deg: DVec3::from_array(self.rotate.unwrap_or([0.0; 3])),
            translate: DVec3::from_array(self.translate.unwrap_or([0.0; 3])),
        };
        t.validate().map_err(|m| Error::Scene(format!("{what}: {m}")))?;
        Ok(t)
    }
}

#[derive(Debug, Clone, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct VolumeSection {
    pub path: Option<PathBuf>,
    pub phantom: Option<String>,
    /// Phantom size: one number for a cube or [nx, ny, nz].
    pub size: Option<SizeSpec>,
    /// Phantoms only: sub-samples per axis averaged into each voxel (1, the default: the voxel
    /// centre; procedural::phantom_antialiased).
    pub antialias: Option<u32>,
    /// Raw files only.
    pub dims: Option<[u32; 3]>,
    #[serde(rename = "type")]
    pub scalar: Option<String>,
    pub endian: Option<Endian>,
    pub header_bytes: Option<u64>,
    pub spacing: Option<[f64; 3]>,
    pub window: Option<[f64; 2]>,
    /// Replace NaN voxels by this value instead of refusing the volume.
    pub nan: Option<f64>,
    /// The time frame of a 4-D NIfTI file (default 0).
    pub frame: Option<u64>,
    /// The Series Instance UID to read from a DICOM directory holding several series.
    pub series: Option<String>,
}

#[derive(Debug, Clone, Copy, Deserialize, Serialize)]
#[serde(untagged)]
pub enum SizeSpec {
    Cube(u32),
    Dims([u32; 3]),
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TransferSection {
    pub points: Vec<[f64; 5]>,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSection {
    pub eye: [f64; 3],
    #[serde(default)]
    pub target: Option<[f64; 3]>,
    #[serde(default)]
    pub up: Option<[f64; 3]>,
    pub fov: Option<f64>,
    pub projection: Option<String>,
    pub half_height: Option<f64>,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ImageSection {
    pub size: Option<[u32; 2]>,
    pub background: Option<[f64; 3]>,
}

#[derive(Debug, Clone, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct RenderSection {
    pub mode: Option<Mode>,
    pub step: Option<f64>,
    pub termination: Option<f64>,
    pub filter: Option<Filter>,
    pub skip: Option<SkipMode>,
    pub passes: Option<Passes>,
    pub samples_per_pass: Option<u32>,
    pub compaction: Option<bool>,
    pub nn_build: Option<NnBuild>,
    /// nn-octant's map: bound once per frame ("frame") or picked per ray ("ray").
    pub nn_octant_bind: Option<OctantBind>,
    /// Workgroup shape [w, h] of the single-pass compute ray caster.
    pub tile: Option<[u32; 2]>,
    pub pixel_order: Option<PixelOrder>,
    pub layers: Option<u32>,
    pub peel: Option<Peel>,
    /// Entries of the baked TF table the GPU backends interpolate (default 4096).
    pub tf_table: Option<usize>,
    /// Accuracy options (docs/ACCURACY.md).
    pub integration: Option<Integration>,
    pub jitter: Option<bool>,
    pub jitter_seed: Option<u32>,
    pub precision: Option<Precision>,
    /// Iso mode: bisection steps per bracket.
    pub iso_refine: Option<u32>,
}

impl SceneFile {
    /// Loads the volume (relative to `dir`) and checks every value.
    pub fn resolve(&self, dir: &Path) -> Result<Scene> {
        let volume = self.volume.load(dir)?;
        self.resolve_with(dir, volume)
    }

    /// `resolve` around a volume already loaded by `self.volume.load(dir)` (the automatic
    /// scene reads the volume before it can write the rest of the file).
    pub fn resolve_with(&self, dir: &Path, volume: Volume) -> Result<Scene> {
        self.resolve_onto(dir, Scene::new(volume))
    }

    /// `resolve` onto `base`, a `Scene::new` of a volume already loaded (`VolumeSection::load`)
    /// or made in code (the Python module's arrays, its `Arc` shared by every scene of a loop
    /// over cameras): every section but the volume's own keys is applied and checked as
    /// `resolve` does; of `[volume]`, `window` only (the rest shapes the volume when it loads).
    pub fn resolve_onto(&self, dir: &Path, base: Scene) -> Result<Scene> {
        let window = match self.volume.window {
            Some([lo, hi]) if lo.is_finite() && hi.is_finite() && hi > lo => Window { lo, hi },
            Some(w) => return Err(Error::Scene(format!("[volume] window {w:?} needs finite lo < hi"))),
            None => base.volume.natural_window,
        };
        let mut scene = base;
        scene.window = window;
        if let Some(t) = &self.transfer {
            scene.transfer = TransferFunction::new(t.points.clone())?;
        }
        if let Some(c) = &self.camera {
            let projection = match c.projection.as_deref().unwrap_or("perspective") {
                "perspective" => {
                    if c.half_height.is_some() {
                        return Err(Error::Scene("[camera] half_height is for projection = \"orthographic\"".into()));
                    }
                    Projection::Perspective { fov_deg: c.fov.unwrap_or(40.0) }
                }
                "orthographic" => Projection::Orthographic {
                    half_height: c
                        .half_height
                        .ok_or_else(|| Error::Scene("[camera] projection = \"orthographic\" needs half_height".into()))?,
                },
                other => {
                    return Err(Error::Scene(format!("[camera] projection {other:?}: use \"perspective\" or \"orthographic\"")))
                }
            };
            scene.camera = Camera {
                eye: DVec3::from_array(c.eye),
                target: DVec3::from_array(c.target.unwrap_or([0.0; 3])),
                up: DVec3::from_array(c.up.unwrap_or([0.0, 1.0, 0.0])),
                projection,
            };
        }
        if let Some(i) = &self.image {
            if let Some([w, h]) = i.size {
                scene.width = w;
                scene.height = h;
            }
            if let Some(bg) = i.background {
                scene.background = bg;
            }
        }
        if let Some(r) = &self.render {
            scene.mode = r.mode.unwrap_or_default();
            scene.step = r.step.unwrap_or(DEFAULT_STEP);
            scene.termination = r.termination.unwrap_or(DEFAULT_TERMINATION);
            scene.filter = r.filter.unwrap_or_default();
            scene.skip = r.skip.unwrap_or_default();
            scene.passes = r.passes.unwrap_or_default();
            scene.samples_per_pass = r.samples_per_pass.unwrap_or(DEFAULT_SAMPLES_PER_PASS);
            scene.compaction = r.compaction;
            scene.nn_build = r.nn_build.unwrap_or_default();
            scene.octant_bind = r.nn_octant_bind.unwrap_or_default();
            scene.tile = Tile { size: r.tile.unwrap_or(DEFAULT_TILE), order: r.pixel_order.unwrap_or_default() };
            scene.layers = r.layers.unwrap_or(DEFAULT_LAYERS);
            scene.peel = r.peel.unwrap_or_default();
            if let Some(n) = r.tf_table {
                scene.transfer = scene.transfer.clone().with_table_size(n)?;
            }
            scene.integration = r.integration.unwrap_or_default();
            if r.jitter_seed.is_some() && r.jitter != Some(true) {
                return Err(Error::Scene("[render] jitter_seed needs jitter = true".into()));
            }
            scene.jitter = Jitter { on: r.jitter.unwrap_or(false), seed: r.jitter_seed.unwrap_or(0) };
            scene.iso_refine = r.iso_refine;
        }
        self.resolve_lighting(&mut scene)?;
        for (i, m) in self.meshes.iter().enumerate() {
            let what = format!("[[mesh]] {}", i + 1);
            let t = m.transform.clone().unwrap_or_default().resolve(&what)?;
            let mesh = geometry::load_obj(&dir.join(&m.path), m.color, m.opaque)?;
            scene.meshes.push(mesh.transformed(&t)?);
        }
        for (i, c) in self.clips.iter().enumerate() {
            let what = format!("[[clip]] {}", i + 1);
            let keep = c.keep.ok_or_else(|| Error::Scene(format!("{what} needs keep = \"inside\" or \"outside\"")))?;
            let clip = match (&c.path, c.plane) {
                (Some(p), None) => {
                    let t = c.transform.clone().unwrap_or_default().resolve(&what)?;
                    // Clip meshes need no colour: any will do.
                    let mesh = geometry::load_obj(&dir.join(p), Some([1.0; 4]), None)?.transformed(&t)?;
                    Clip::mesh(mesh, keep)?
                }
                (None, Some(plane)) => {
                    if c.transform.is_some() {
                        return Err(Error::Scene(format!(
                            "{what}: transform is for mesh clips; a plane is given in world space"
                        )));
                    }
                    Clip::plane(plane, keep).map_err(|e| match e {
                        Error::Scene(m) => Error::Scene(format!("{what}: {m}")),
                        other => other,
                    })?
                }
                _ => {
                    return Err(Error::Scene(format!(
                        "{what} needs path = \"...\" (a closed mesh) or plane = [a, b, c, d], not both"
                    )))
                }
            };
            scene.clips.push(clip);
        }
        scene.validate()?;
        match self.render.as_ref().and_then(|r| r.precision) {
            Some(p) => scene.with_precision(p),
            None => Ok(scene),
        }
    }
}

impl SceneFile {
    /// `[shading]`, `[[light]]` and `[[iso]]` against the mode: errors name the key.
    fn resolve_lighting(&self, scene: &mut Scene) -> Result<()> {
        let mode = scene.mode;
        if !mode.can_be_lit() && (self.shading.is_some() || !self.lights.is_empty()) {
            let key = if self.shading.is_some() { "[shading]" } else { "[[light]]" };
            return Err(Error::Scene(format!(
                "{key} with [render] mode = {:?}: {} is unlit (it shows values, not lit surfaces); remove {key} or use mode = \"composite\" or \"iso\"",
                mode.name(),
                mode.name()
            )));
        }
        if mode != Mode::Iso && !self.iso.is_empty() {
            return Err(Error::Scene(format!("[[iso]] needs [render] mode = \"iso\" (mode is {:?})", mode.name())));
        }
        if mode == Mode::Composite && self.shading.is_none() && !self.lights.is_empty() {
            return Err(Error::Scene(
                "[[light]] in a composite scene needs a [shading] section: its presence turns per-sample lighting on".into(),
            ));
        }
        if self.lights.len() > MAX_LIGHTS {
            return Err(Error::Scene(format!("[[light]]: {} entries, at most {MAX_LIGHTS}", self.lights.len())));
        }
        if self.iso.len() > MAX_ISO {
            return Err(Error::Scene(format!("[[iso]]: {} entries, at most {MAX_ISO}", self.iso.len())));
        }
        scene.shading = match &self.shading {
            Some(s) => Some(s.resolve()?),
            None if mode == Mode::Iso => Some(Shading::default()),
            None => None,
        };
        scene.lights =
            self.lights.iter().enumerate().map(|(i, l)| l.resolve(&format!("[[light]] {}", i + 1))).collect::<Result<_>>()?;
        scene.iso = self.iso.iter().enumerate().map(|(i, s)| s.resolve(&format!("[[iso]] {}", i + 1))).collect::<Result<_>>()?;
        if mode == Mode::Iso && scene.iso.is_empty() {
            return Err(Error::Scene(
                "[render] mode = \"iso\" needs at least one [[iso]] section with value = s (normalised, in [0, 1])".into(),
            ));
        }
        Ok(())
    }
}

impl VolumeSection {
    /// The volume this section names (relative to `dir`), with its overrides applied.
    pub fn load(&self, dir: &Path) -> Result<Volume> {
        let mut vol = match (&self.path, &self.phantom) {
            (Some(_), Some(_)) => return Err(Error::Scene("[volume] give either path or phantom, not both".into())),
            (None, None) => return Err(Error::Scene("[volume] needs path = \"...\" or phantom = \"...\"".into())),
            (None, Some(name)) => {
                if self.dims.is_some() || self.scalar.is_some() {
                    return Err(Error::Scene("[volume] dims/type are for raw files, not phantoms".into()));
                }
                if self.frame.is_some() || self.series.is_some() {
                    return Err(Error::Scene("[volume] frame/series are for NIfTI and DICOM files, not phantoms".into()));
                }
                let size = match self.size {
                    Some(SizeSpec::Cube(n)) => [n; 3],
                    Some(SizeSpec::Dims(d)) => d,
                    None => [64; 3],
                };
                procedural::phantom_antialiased(name, size, self.antialias.unwrap_or(1))?
            }
            (Some(_), None) if self.antialias.is_some() => {
                return Err(Error::Scene("[volume] antialias is for phantoms, not files".into()));
            }
            (Some(p), None) => {
                let path = dir.join(p);
                if !path.exists() {
                    return Err(Error::io(&path, std::io::Error::new(std::io::ErrorKind::NotFound, "volume file not found")));
                }
                if let Some(format) = volume::Format::detect(&path) {
                    if self.dims.is_some() || self.scalar.is_some() || self.header_bytes.is_some() {
                        return Err(Error::Scene(format!(
                            "[volume] dims/type/header_bytes are for raw files; a {} header gives them",
                            format.name()
                        )));
                    }
                    let opts = volume::LoadOptions {
                        nan: self.nan,
                        frame: self.frame,
                        series: self.series.clone(),
                        spacing: self.spacing,
                    };
                    volume::open(&path, &opts)?
                } else {
                    if path.is_dir() {
                        return Err(Error::format(&path, volume::NOT_A_VOLUME_DIR));
                    }
                    if self.frame.is_some() || self.series.is_some() {
                        let key = if self.frame.is_some() { "frame" } else { "series" };
                        return Err(Error::Scene(format!(
                            "[volume] {key} is for 4-D NIfTI files (frame) and DICOM directories (series); {} is a raw file",
                            path.display()
                        )));
                    }
                    let dims = self
                        .dims
                        .ok_or_else(|| Error::Scene(format!("[volume] raw file {} needs dims = [nx, ny, nz]", path.display())))?;
                    let tname = self.scalar.as_deref().ok_or_else(|| {
                        Error::Scene(format!(
                            "[volume] raw file {} needs type = \"u8\" (or i8, u16, i16, u32, i32, f32, f64)",
                            path.display()
                        ))
                    })?;
                    let scalar = ScalarType::parse(tname).ok_or_else(|| {
                        Error::Scene(format!("[volume] unknown type {tname:?}: use u8, i8, u16, i16, u32, i32, f32 or f64"))
                    })?;
                    let spec = raw::RawSpec {
                        dims,
                        scalar,
                        endian: self.endian.unwrap_or_default(),
                        spacing: self.spacing.unwrap_or([1.0; 3]),
                        header_bytes: self.header_bytes.unwrap_or(0),
                    };
                    raw::load_with(&path, &spec, self.nan)?
                }
            }
        };
        if let Some(sp) = self.spacing {
            if sp.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
                return Err(Error::Scene(format!("[volume] spacing {sp:?} must be finite and > 0")));
            }
            // The extent check of every loader, for the spacing that replaces the file's.
            volume::check_dims_and_spacing(Path::new(&vol.name), vol.dims, sp)?;
            vol.spacing = sp;
        }
        Ok(vol)
    }
}
