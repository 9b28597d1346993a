//! Embedded geometry (thesis chapter 6): triangle meshes in the scene's world space, clip
//! geometry, and the per-pixel layers the ray caster composites the volume between.
//!
//! The rules (layers, edges, tangent rays, clipping, how samples split at a layer) are in
//! docs/GEOMETRY.md. Everything here is f64 and exact up to rounding: the CPU reference reads
//! the layers from a `LayerImage`, and a GPU backend uploads the same image (`GpuLayers`), so
//! the two agree to float rounding. Meshes are unlit: a layer's colour is its triangle's.

pub mod bvh;
pub mod clip;
pub mod flat;
pub mod layers;
pub mod obj;
pub mod shapes;

pub use clip::{Clip, ClipShape, Keep};
pub use layers::{Geometry, GpuLayers, Layer, LayerImage, PixelLayers};
pub use obj::load_obj;

use crate::error::{Error, Result};
use glam::{DMat3, DVec3};
use std::collections::HashMap;

/// Default number of transparent layers (and of clip boundaries) kept per pixel: the thesis
/// finds "3 or 4 layers usually sufficient".
pub const DEFAULT_LAYERS: u32 = 4;
/// Most layers a scene may ask for (GPU memory: (layers + 1) slices of the image per array).
pub const MAX_LAYERS: u32 = 16;

/// Object to world: `p' = R (s * p) + t`, i.e. scale, then rotate, then translate.
///
/// `rotate_deg = [rx, ry, rz]` are rotations in degrees about the world x, then y, then z axis
/// (`R = Rz Ry Rx`), each counter-clockwise looking down the axis towards the origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    pub scale: DVec3,
    pub rotate_deg: DVec3,
    pub translate: DVec3,
}

impl Default for Transform {
    fn default() -> Self {
        Transform::IDENTITY
    }
}

impl Transform {
    pub const IDENTITY: Transform = Transform { scale: DVec3::ONE, rotate_deg: DVec3::ZERO, translate: DVec3::ZERO };

    /// Finite values and no zero scale (which would flatten the mesh).
    pub fn validate(&self) -> std::result::Result<(), String> {
        if !(self.scale.is_finite() && self.rotate_deg.is_finite() && self.translate.is_finite()) {
            return Err(format!("transform {self:?} must be finite"));
        }
        if self.scale.to_array().contains(&0.0) {
            return Err(format!("transform scale {:?} has a zero component (a degenerate transform)", self.scale.to_array()));
        }
        Ok(())
    }

    pub fn rotation(&self) -> DMat3 {
        let r = self.rotate_deg;
        DMat3::from_rotation_z(r.z.to_radians())
            * DMat3::from_rotation_y(r.y.to_radians())
            * DMat3::from_rotation_x(r.x.to_radians())
    }

    pub fn point(&self, p: DVec3) -> DVec3 {
        self.rotation() * (self.scale * p) + self.translate
    }

    /// Normals transform by the inverse transpose: `R (n / s)`, renormalised.
    pub fn normal(&self, n: DVec3) -> DVec3 {
        (self.rotation() * (n / self.scale)).normalize_or_zero()
    }
}

/// A triangle mesh in world space.
#[derive(Clone)]
pub struct Mesh {
    /// The file it came from (or a name for meshes built in code), for messages.
    pub source: String,
    pub vertices: Vec<DVec3>,
    /// Indices into `vertices`.
    pub triangles: Vec<[u32; 3]>,
    /// Unit normals at each triangle's corners, when the file gives normals for every face.
    /// Kept for shading on the GPU side; the layer model itself is unlit.
    pub normals: Option<Vec<[DVec3; 3]>>,
    /// Per triangle: linear RGB and opacity in [0, 1], not premultiplied.
    pub colors: Vec<[f64; 4]>,
    /// Per triangle: true when the triangle ends rays (opaque) rather than being a layer.
    pub opaque: Vec<bool>,
}

impl std::fmt::Debug for Mesh {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Mesh({}, {} vertices, {} triangles)", self.source, self.vertices.len(), self.triangles.len())
    }
}

impl Mesh {
    /// A mesh of one colour from vertices and triangles (tests, shapes). `opaque` defaults to
    /// `color[3] == 1`.
    pub fn new(
        source: impl Into<String>,
        vertices: Vec<DVec3>,
        triangles: Vec<[u32; 3]>,
        color: [f64; 4],
        opaque: Option<bool>,
    ) -> Result<Mesh> {
        let n = triangles.len();
        let m = Mesh {
            source: source.into(),
            vertices,
            triangles,
            normals: None,
            colors: vec![color; n],
            opaque: vec![opaque.unwrap_or(color[3] == 1.0); n],
        };
        m.validate()?;
        Ok(m)
    }

    /// This mesh placed by `t` (an error for a degenerate transform).
    pub fn transformed(mut self, t: &Transform) -> Result<Mesh> {
        t.validate().map_err(|m| Error::Scene(format!("{}: {m}", self.source)))?;
        self.vertices.iter_mut().for_each(|v| *v = t.point(*v));
        if let Some(ns) = &mut self.normals {
            ns.iter_mut().flatten().for_each(|n| *n = t.normal(*n));
        }
        self.validate()?;
        Ok(self)
    }

    /// At least one triangle, indices in range, finite vertices, colours in [0, 1].
    pub fn validate(&self) -> Result<()> {
        let bad = |msg: String| Err(Error::format(&self.source, msg));
        if self.triangles.is_empty() {
            return bad("the mesh has no triangles".into());
        }
        if let Some(i) = self.vertices.iter().position(|v| !v.is_finite()) {
            return bad(format!("vertex {} is not finite: {:?}", i + 1, self.vertices[i].to_array()));
        }
        let nv = self.vertices.len() as u64;
        if let Some(t) = self.triangles.iter().find(|t| t.iter().any(|&i| i as u64 >= nv)) {
            return bad(format!("triangle {t:?} indexes past the {nv} vertices"));
        }
        if self.colors.len() != self.triangles.len() || self.opaque.len() != self.triangles.len() {
            return bad("colors/opaque need one entry per triangle".into());
        }
        if self.normals.as_ref().is_some_and(|n| n.len() != self.triangles.len()) {
            return bad("normals need one entry per triangle".into());
        }
        for c in &self.colors {
            check_color(&self.source, *c)?;
        }
        Ok(())
    }

    /// The corners of triangle `i`.
    pub fn corners(&self, i: usize) -> [DVec3; 3] {
        self.triangles[i].map(|k| self.vertices[k as usize])
    }

    /// Edges bounding an odd number of triangles (0 for a closed mesh). Vertices are matched by
    /// position, bit for bit, since OBJ objects and per-face normals duplicate vertices.
    pub fn open_edges(&self) -> usize {
        let key = |v: DVec3| v.to_array().map(f64::to_bits);
        let mut count: HashMap<([u64; 3], [u64; 3]), u32> = HashMap::new();
        for t in &self.triangles {
            let c = t.map(|k| key(self.vertices[k as usize]));
            for (a, b) in [(c[0], c[1]), (c[1], c[2]), (c[2], c[0])] {
                if a != b {
                    *count.entry(if a < b { (a, b) } else { (b, a) }).or_default() += 1;
                }
            }
        }
        count.values().filter(|&&n| n % 2 == 1).count()
    }

    /// Axis-aligned bounds of the vertices.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        let lo = self.vertices.iter().fold(DVec3::splat(f64::INFINITY), |a, v| a.min(*v));
        let hi = self.vertices.iter().fold(DVec3::splat(f64::NEG_INFINITY), |a, v| a.max(*v));
        (lo, hi)
    }
}

fn check_color(source: &str, c: [f64; 4]) -> Result<()> {
    if c.iter().any(|v| !(0.0..=1.0).contains(v)) {
        return Err(Error::format(source, format!("color {c:?}: r, g, b, a must lie in [0, 1]")));
    }
    Ok(())
}
