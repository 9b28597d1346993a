//! Lighting and iso-surfaces of a scene (model sections 8 and 9, docs/LIGHTING.md): the
//! `[shading]`, `[[light]]` and `[[iso]]` sections as written, and what they resolve to.
//!
//! Lights are resolved to world space once per frame (`Scene::world_lights`), so every backend
//! lights with the same vectors: camera-frame vectors use `x = r`, `y = u`, `z = -f` of the
//! camera's basis, and camera-frame positions are relative to the eye.

use crate::error::{Error, Result};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Most lights a scene may have (the GPUs' uniform holds this many).
pub const MAX_LIGHTS: usize = 8;
/// Most iso-surfaces a scene may have.
pub const MAX_ISO: usize = 8;
/// Largest shininess exponent: beyond it the highlight is narrower than f32 can resolve.
pub const MAX_SHININESS: f64 = 4096.0;
/// Largest light colour component or specular weight: lights may be brighter than 1 (the
/// result is not clamped before compositing), but not absurdly so.
pub const MAX_LIGHT_INTENSITY: f64 = 1e3;
/// The CPU reference refines an iso bracket by bisection until it is at most this wide, in
/// world units (the volume is 1 across); the hit is the final bracket's midpoint.
pub const ISO_TOLERANCE: f64 = 1e-9;
/// Bisection steps the GPU backends take in an iso bracket (f32): the bracket, one step `dt`
/// wide, shrinks by 2^8 (1/512 of a voxel at the default step). Chosen from `volcast study` of
/// engine_iso on the H100 (docs/ACCURACY.md 6.2): 8 steps give 20's RMSE (5.83e-3) and hit depth
/// error (7.4e-5 against 7.3e-5 mean) 1.19x faster; the sampling of thin parts, not the
/// bisection, is the depth error past 4 steps. Was 20 (below f32's resolution of `t`).
pub const GPU_ISO_REFINE_STEPS: u32 = 8;

/// How the gradient of model section 8 is evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default, clap::ValueEnum, strum::IntoStaticStr)]
#[strum(serialize_all = "kebab-case")]
#[serde(rename_all = "lowercase")]
pub enum Gradient {
    /// Central differences of the reconstructed field, one voxel wide (the model): six
    /// extra fetches a lit sample.
    #[default]
    Central,
    /// Central differences at voxel centres, stored per voxel and trilinearly interpolated
    /// (an approximation, one extra fetch; the GPUs build the texture at load).
    Precomputed,
}

impl Gradient {
    pub fn name(self) -> &'static str {
        self.into()
    }
    /// Shader id (`GRADIENT` override, OpenCL `-D GRADIENT`).
    pub fn id(self) -> u32 {
        match self {
            Gradient::Central => 0,
            Gradient::Precomputed => 1,
        }
    }
}

/// Blinn-Phong material terms (model section 8), resolved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shading {
    pub ambient: f64,
    pub diffuse: f64,
    pub specular: f64,
    pub shininess: f64,
    pub gradient: Gradient,
}

impl Default for Shading {
    fn default() -> Shading {
        Shading { ambient: 0.2, diffuse: 0.8, specular: 0.3, shininess: 32.0, gradient: Gradient::Central }
    }
}

/// Which frame a light's vector is given in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum LightFrame {
    /// `x = r`, `y = u`, `z = -f` of the camera (section 5); positions relative to the eye.
    #[default]
    Camera,
    World,
}

/// A light as the scene gives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Light {
    /// Directional (`l` constant, towards the light) or point (`l = normalize(position - x)`).
    pub kind: LightKind,
    pub frame: LightFrame,
    pub color: [f64; 3],
    /// This light's specular weight `w`.
    pub specular: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LightKind {
    Directional(DVec3),
    Point(DVec3),
}

impl Light {
    /// The default when a lit scene has no `[[light]]`: a white headlight.
    pub fn headlight() -> Light {
        Light { kind: LightKind::Directional(DVec3::Z), frame: LightFrame::Camera, color: [1.0; 3], specular: 1.0 }
    }
}

/// A light in world space, for one camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WorldLight {
    /// Unit vector towards the light.
    Directional {
        l: DVec3,
        color: DVec3,
        specular: f64,
    },
    Point {
        position: DVec3,
        color: DVec3,
        specular: f64,
    },
}

impl WorldLight {
    /// `(l, color, w)` at point `x`; None where a point light sits exactly at `x` (it lights
    /// nothing there: docs/LIGHTING.md).
    pub fn at(&self, x: DVec3) -> Option<(DVec3, DVec3, f64)> {
        match *self {
            WorldLight::Directional { l, color, specular } => Some((l, color, specular)),
            WorldLight::Point { position, color, specular } => {
                let v = position - x;
                let len = v.length();
                (len > 0.0).then(|| (v / len, color, specular))
            }
        }
    }
}

/// One iso-surface of an iso scene (model section 9).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IsoSurface {
    /// Normalised s.
    pub value: f64,
    pub color: [f64; 3],
    /// `a_k`; 1 is opaque and ends the ray.
    pub opacity: f64,
}

/// `[shading]` as written.
#[derive(Debug, Clone, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ShadingSection {
    pub ambient: Option<f64>,
    pub diffuse: Option<f64>,
    pub specular: Option<f64>,
    pub shininess: Option<f64>,
    pub gradient: Option<Gradient>,
}

/// `[[light]]` as written.
#[derive(Debug, Clone, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct LightSection {
    pub direction: Option<[f64; 3]>,
    pub position: Option<[f64; 3]>,
    pub frame: Option<LightFrame>,
    pub color: Option<[f64; 3]>,
    pub specular: Option<f64>,
}

/// `[[iso]]` as written.
#[derive(Debug, Clone, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct IsoSection {
    pub value: Option<f64>,
    pub color: Option<[f64; 3]>,
    pub opacity: Option<f64>,
}

fn check_range(what: &str, v: f64, lo: f64, hi: f64) -> Result<f64> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(v)
    } else {
        Err(Error::Scene(format!("{what} = {v} must lie in [{lo}, {hi}]")))
    }
}

impl ShadingSection {
    pub fn resolve(&self) -> Result<Shading> {
        let d = Shading::default();
        let shininess = self.shininess.unwrap_or(d.shininess);
        if !(shininess.is_finite() && shininess > 0.0 && shininess <= MAX_SHININESS) {
            return Err(Error::Scene(format!("[shading] shininess = {shininess} must lie in (0, {MAX_SHININESS}]")));
        }
        Ok(Shading {
            ambient: check_range("[shading] ambient", self.ambient.unwrap_or(d.ambient), 0.0, MAX_LIGHT_INTENSITY)?,
            diffuse: check_range("[shading] diffuse", self.diffuse.unwrap_or(d.diffuse), 0.0, MAX_LIGHT_INTENSITY)?,
            specular: check_range("[shading] specular", self.specular.unwrap_or(d.specular), 0.0, MAX_LIGHT_INTENSITY)?,
            shininess,
            gradient: self.gradient.unwrap_or_default(),
        })
    }
}

impl LightSection {
    /// `what` names the entry (`[[light]] 2`).
    pub fn resolve(&self, what: &str) -> Result<Light> {
        let finite = |name: &str, v: [f64; 3]| -> Result<DVec3> {
            let v = DVec3::from_array(v);
            if !v.is_finite() {
                return Err(Error::Scene(format!("{what} {name} {:?} must be finite", v.to_array())));
            }
            Ok(v)
        };
        let kind = match (self.direction, self.position) {
            (Some(d), None) => {
                let d = finite("direction", d)?;
                // Scale-free, like the camera's up: any finite non-zero length gives a direction.
                let unit = (d / d.abs().max_element()).normalize_or_zero();
                if unit == DVec3::ZERO {
                    return Err(Error::Scene(format!("{what} direction must not be zero")));
                }
                LightKind::Directional(unit)
            }
            (None, Some(p)) => {
                let p = finite("position", p)?;
                if p.abs().max_element() > crate::camera::MAX_CAMERA_COORDINATE {
                    return Err(Error::Scene(format!(
                        "{what} position {:?} lies farther than {:e} world units out: use a directional light",
                        p.to_array(),
                        crate::camera::MAX_CAMERA_COORDINATE
                    )));
                }
                LightKind::Point(p)
            }
            _ => {
                return Err(Error::Scene(format!(
                    "{what} needs direction = [x, y, z] (a directional light, towards the light) or position = [x, y, z] (a point light), not both"
                )))
            }
        };
        let color = self.color.unwrap_or([1.0; 3]);
        for c in color {
            check_range(&format!("{what} color component"), c, 0.0, MAX_LIGHT_INTENSITY)?;
        }
        let specular = check_range(&format!("{what} specular"), self.specular.unwrap_or(1.0), 0.0, MAX_LIGHT_INTENSITY)?;
        Ok(Light { kind, frame: self.frame.unwrap_or_default(), color, specular })
    }
}

impl IsoSection {
    pub fn resolve(&self, what: &str) -> Result<IsoSurface> {
        let value = self.value.ok_or_else(|| Error::Scene(format!("{what} needs value = s (normalised, in [0, 1])")))?;
        let value = check_range(&format!("{what} value"), value, 0.0, 1.0)?;
        let color = self.color.unwrap_or([1.0; 3]);
        for c in color {
            check_range(&format!("{what} color component"), c, 0.0, 1.0)?;
        }
        let opacity = self.opacity.unwrap_or(1.0);
        if !(opacity.is_finite() && opacity > 0.0 && opacity <= 1.0) {
            return Err(Error::Scene(format!("{what} opacity = {opacity} must lie in (0, 1]")));
        }
        Ok(IsoSurface { value, color, opacity })
    }
}

/// The lights of a scene in world space for `camera`.
pub fn world_lights(lights: &[Light], camera: &crate::camera::Camera) -> Vec<WorldLight> {
    let b = camera.basis();
    let to_world = |v: DVec3| v.x * b.r + v.y * b.u - v.z * b.f;
    lights
        .iter()
        .map(|l| {
            let color = DVec3::from_array(l.color);
            match (l.kind, l.frame) {
                (LightKind::Directional(d), LightFrame::World) => WorldLight::Directional { l: d, color, specular: l.specular },
                (LightKind::Directional(d), LightFrame::Camera) => {
                    WorldLight::Directional { l: to_world(d).normalize(), color, specular: l.specular }
                }
                (LightKind::Point(p), LightFrame::World) => WorldLight::Point { position: p, color, specular: l.specular },
                (LightKind::Point(p), LightFrame::Camera) => {
                    WorldLight::Point { position: camera.eye + to_world(p), color, specular: l.specular }
                }
            }
        })
        .collect()
}
