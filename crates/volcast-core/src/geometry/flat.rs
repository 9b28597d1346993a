//! The scene's geometry flattened into f32 arrays for a GPU peel (opencl/peel.cl): the surface
//! hierarchy and every clip mesh's hierarchy in one node array and one triangle array, the
//! surface colours, and one record per clip. Layout: `Bvh::flatten_into`; docs/GEOMETRY.md,
//! section "OpenCL".
//!
//! Vertices are world coordinates rounded once to f32. The world box is centred on the origin
//! (`Volume::world_box`) and the GPU rays start near it (camera.rs), so both are O(scene size)
//! and f32 keeps ~6e-8 of it, whatever the eye's distance. Limits: `MAX_CLIPS` clips.

use super::clip::{Keep, Prepared};
use super::Geometry;

/// Most clips the GPU peel tracks per ray (their kept states are the bits of a u32 there).
pub const MAX_CLIPS: usize = 16;

/// A word-at-a-time fold (multiply, rotate, xor): fast, and every input bit reaches every
/// output bit within a few words.
struct Fold(u64);

impl Fold {
    fn word(&mut self, w: u64) {
        self.0 = (self.0 ^ w).wrapping_mul(0x1000_0000_01b3_f1a5).rotate_left(29) ^ (w >> 17);
    }
}

/// What the peel kernel uploads. OpenCL has no zero-sized buffers: the arrays hold one dummy
/// element where they would be empty, and the counts say what is real.
#[derive(Debug, Clone, PartialEq)]
pub struct FlatGeometry {
    /// Two per node (`Bvh::flatten_into`).
    pub nodes: Vec<[f32; 4]>,
    /// Three per triangle; the second corner's `w` is 1 for an opaque surface triangle.
    pub tris: Vec<[f32; 4]>,
    /// Per surface triangle (by its index over all meshes in scene order): rgba, not
    /// premultiplied.
    pub colors: Vec<[f32; 4]>,
    /// The surface hierarchy's root in `nodes`, `u32::MAX` without meshes.
    pub surface_root: u32,
    /// Whether any surface triangle is opaque (without, the peel may stop at the k-th layer).
    pub any_opaque: bool,
    /// Per clip: `[kind (0 plane, 1 mesh), keep (1 inside, 0 outside), mesh root, 0]`.
    pub clip_meta: Vec<[u32; 4]>,
    /// Per clip: the plane `[a, b, c, d]` (zeros for a mesh).
    pub clip_plane: Vec<[f32; 4]>,
    /// Real clips (the arrays above hold at least one entry).
    pub clip_count: u32,
}

impl FlatGeometry {
    /// A 64-bit fingerprint of everything `Geometry::from_scene` reads: every mesh's vertices,
    /// triangles, colours and classes bit for bit, every clip's shape and side, and the volume's
    /// world box. A backend keeps its flattened, uploaded geometry while the fingerprint stays
    /// (frames that move only the camera), since building the hierarchies takes milliseconds;
    /// hashing is one multiply-rotate per word, some 100x cheaper. Not cryptographic: two
    /// different scenes share a fingerprint with probability ~2^-64.
    pub fn fingerprint(scene: &crate::scene::Scene) -> u64 {
        let mut h = Fold(0x9e37_79b9_7f4a_7c15);
        let mesh = |h: &mut Fold, m: &super::Mesh| {
            h.word(m.vertices.len() as u64);
            for v in &m.vertices {
                v.to_array().iter().for_each(|c| h.word(c.to_bits()));
            }
            h.word(m.triangles.len() as u64);
            for t in &m.triangles {
                h.word(t[0] as u64 | (t[1] as u64) << 32);
                h.word(t[2] as u64);
            }
            for c in &m.colors {
                c.iter().for_each(|x| h.word(x.to_bits()));
            }
            for &o in &m.opaque {
                h.word(o as u64);
            }
        };
        let (lo, hi) = scene.volume.world_box();
        lo.iter().chain(&hi).for_each(|c| h.word(c.to_bits()));
        h.word(scene.meshes.len() as u64);
        for m in &scene.meshes {
            mesh(&mut h, m);
        }
        h.word(scene.clips.len() as u64);
        for c in &scene.clips {
            h.word(u64::from(c.keep == Keep::Inside));
            match &c.shape {
                super::ClipShape::Plane(p) => p.iter().for_each(|x| h.word(x.to_bits())),
                super::ClipShape::Mesh(m) => mesh(&mut h, m),
            }
        }
        h.0
    }

    /// Flattens `g`; an error names the limit it passes.
    pub fn new(g: &Geometry) -> Result<FlatGeometry, String> {
        if g.clips.len() > MAX_CLIPS {
            return Err(format!("{} clips; the OpenCL peel tracks at most {MAX_CLIPS} per ray", g.clips.len()));
        }
        let (mut nodes, mut tris) = (Vec::new(), Vec::new());
        let info = &g.info;
        let surface_root =
            g.surfaces.flatten_into(&mut nodes, &mut tris, &|id| u32::from(info[id as usize].1)).unwrap_or(u32::MAX);
        let colors: Vec<[f32; 4]> = info.iter().map(|(c, _)| c.map(|v| v as f32)).collect();
        let any_opaque = info.iter().any(|i| i.1);
        let (mut clip_meta, mut clip_plane) = (Vec::new(), Vec::new());
        for c in &g.clips {
            match c {
                Prepared::Plane { n, d, keep } => {
                    clip_meta.push([0, u32::from(*keep == Keep::Inside), 0, 0]);
                    clip_plane.push([n.x as f32, n.y as f32, n.z as f32, *d as f32]);
                }
                Prepared::Mesh { bvh, keep } => {
                    let root = bvh.flatten_into(&mut nodes, &mut tris, &|_| 0).unwrap_or(u32::MAX);
                    clip_meta.push([1, u32::from(*keep == Keep::Inside), root, 0]);
                    clip_plane.push([0.0; 4]);
                }
            }
        }
        let clip_count = clip_meta.len() as u32;
        let pad = |v: &mut Vec<[f32; 4]>, n: usize| v.resize(v.len().max(n), [0.0; 4]);
        pad(&mut nodes, 2);
        pad(&mut tris, 3);
        let mut colors = colors;
        pad(&mut colors, 1);
        pad(&mut clip_plane, 1);
        if clip_meta.is_empty() {
            clip_meta.push([0; 4]);
        }
        Ok(FlatGeometry { nodes, tris, colors, surface_root, any_opaque, clip_meta, clip_plane, clip_count })
    }
}
