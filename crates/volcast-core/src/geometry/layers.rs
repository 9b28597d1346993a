//! Depth peeling done exactly: per pixel ray, the first N transparent layers (depth, colour),
//! the nearest opaque surface (which ends the ray), and the clip boundaries along the ray, all
//! flattened into a `LayerImage` that the CPU reference composites and a GPU uploads.
//!
//! Depths are ray parameters of the model's f64 pixel ray (`Camera::ray`: from the eye, unit
//! direction). `GpuLayers` re-expresses them from the GPU rays' own origin (camera.rs) in f32.
//! Layout and rules: docs/GEOMETRY.md.

use super::bvh::{sort_hits, Bvh, Hit, Ray};
use super::clip::{combined_runs, Prepared, RunScratch};
use super::{Clip, Mesh};
use crate::backend::cpu::setup_span;
use crate::camera::{Camera, Projection};
use crate::scene::Scene;
use glam::DVec3;
use rayon::prelude::*;

/// One surface crossing of a ray: its depth and its triangle's colour (not premultiplied).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layer {
    pub t: f64,
    pub rgba: [f64; 4],
}

/// What one pixel's ray meets.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PixelLayers {
    /// The first `n` transparent crossings in front of the opaque one, by depth (ties by
    /// mesh and triangle order).
    pub layers: Vec<Layer>,
    /// The nearest opaque crossing: the ray ends there.
    pub opaque: Option<Layer>,
    /// Clip flips inside the ray's volume span (up to the opaque depth), ascending, at most
    /// `n`: the volume is kept from the span's start and each flip toggles that; a leading
    /// `-inf` means "not kept from the start". Empty without clips.
    pub clip: Vec<f64>,
    /// Transparent crossings in front of the opaque one beyond the first `n`, dropped.
    pub dropped_layers: u32,
    /// Clip flips beyond the first `n`, dropped (the state after the n-th one persists).
    pub dropped_flips: u32,
}

/// The scene's geometry, ready for rays.
#[derive(Debug, Clone)]
pub struct Geometry {
    pub(super) surfaces: Bvh,
    /// Colour and class of each surface triangle, by its index over all meshes in order.
    pub(super) info: Vec<([f64; 4], bool)>,
    pub(super) clips: Vec<Prepared>,
    box_lo: DVec3,
    box_hi: DVec3,
}

/// Reused per thread.
#[derive(Default)]
struct Scratch {
    hits: Vec<Hit>,
    flips: Vec<f64>,
    runs: RunScratch,
}

impl Geometry {
    /// `volume_box` is the world box the clip flips are restricted to (the volume's).
    pub fn new(meshes: &[Mesh], clips: &[Clip], volume_box: (DVec3, DVec3)) -> Geometry {
        let mut tris = Vec::new();
        let mut info = Vec::new();
        for m in meshes {
            for i in 0..m.triangles.len() {
                tris.push(m.corners(i));
                info.push((m.colors[i], m.opaque[i]));
            }
        }
        Geometry {
            surfaces: Bvh::new(&tris),
            info,
            clips: clips.iter().map(Prepared::new).collect(),
            box_lo: volume_box.0,
            box_hi: volume_box.1,
        }
    }

    pub fn from_scene(scene: &Scene) -> Geometry {
        let (lo, hi) = scene.volume.world_box();
        Geometry::new(&scene.meshes, &scene.clips, (DVec3::from_array(lo), DVec3::from_array(hi)))
    }

    /// No meshes and no clips.
    pub fn is_empty(&self) -> bool {
        self.surfaces.is_empty() && self.clips.is_empty()
    }

    /// What the ray `o + t d` (t > 0, `d` unit) meets, keeping `n` layers and `n` flips.
    pub fn pixel(&self, o: DVec3, d: DVec3, n: usize) -> PixelLayers {
        let mut out = PixelLayers::default();
        self.pixel_into(o, d, n, &mut Scratch::default(), &mut out);
        out
    }

    fn pixel_into(&self, o: DVec3, d: DVec3, n: usize, s: &mut Scratch, out: &mut PixelLayers) {
        out.layers.clear();
        out.clip.clear();
        out.opaque = None;
        out.dropped_layers = 0;
        out.dropped_flips = 0;
        let ray = Ray::new(o, d);
        // Every crossing in front of the nearest opaque one found so far.
        s.hits.clear();
        let mut t_op = f64::INFINITY;
        let info = &self.info;
        self.surfaces.for_each_hit(&ray, 0.0, f64::INFINITY, |h| {
            s.hits.push(h);
            if info[h.tri as usize].1 {
                t_op = t_op.min(h.t);
            }
            // Hits at t_op itself are still reported, so coincident opaque ones tie-break
            // by index, not by traversal order.
            t_op
        });
        sort_hits(&mut s.hits);
        // The first opaque crossing by (t, triangle); transparent ones count strictly before it.
        if let Some(h) = s.hits.iter().find(|h| info[h.tri as usize].1) {
            let c = info[h.tri as usize].0;
            out.opaque = Some(Layer { t: h.t, rgba: [c[0], c[1], c[2], 1.0] });
        }
        let t_end = out.opaque.map_or(f64::INFINITY, |l| l.t);
        for h in s.hits.iter().take_while(|h| h.t < t_end).filter(|h| !info[h.tri as usize].1) {
            if out.layers.len() < n {
                out.layers.push(Layer { t: h.t, rgba: info[h.tri as usize].0 });
            } else {
                out.dropped_layers += 1;
            }
        }
        if self.clips.is_empty() {
            return;
        }
        let Some((t0, t1)) = setup_span(o, d, self.box_lo, self.box_hi) else { return };
        let end = t1.min(t_end);
        if end <= t0 {
            return;
        }
        let kept = combined_runs(&self.clips, o, d, (t0, end), &mut s.runs, &mut s.flips);
        if !kept {
            out.clip.push(f64::NEG_INFINITY);
        }
        out.clip.extend_from_slice(&s.flips);
        if out.clip.len() > n {
            out.dropped_flips = (out.clip.len() - n) as u32;
            out.clip.truncate(n);
        }
    }

    /// Whether every clip keeps the volume at `p` (true without clips).
    pub fn keeps_point(&self, p: DVec3) -> bool {
        let mut scratch = Vec::new();
        self.clips.iter().all(|c| c.keeps_point(p, &mut scratch))
    }

    /// The layers of every pixel of a `width x height` image, `n` a pixel, rows in parallel.
    pub fn layer_image(&self, camera: &Camera, width: u32, height: u32, n: u32) -> LayerImage {
        let (w, h, nl) = (width as usize, height as usize, n as usize);
        let rows: Vec<Vec<PixelLayers>> = (0..height)
            .into_par_iter()
            .map_init(Scratch::default, |s, py| {
                (0..width)
                    .map(|px| {
                        let (o, d) = camera.ray(px, py, width, height);
                        let mut p = PixelLayers::default();
                        self.pixel_into(o, d, nl, s, &mut p);
                        p
                    })
                    .collect()
            })
            .collect();
        let plane = w * h;
        let mut img = LayerImage {
            width,
            height,
            n_layers: n,
            depth: vec![f64::INFINITY; (nl + 1) * plane],
            rgba: vec![[0.0; 4]; (nl + 1) * plane],
            clip: vec![f64::INFINITY; nl * plane],
            dropped_layers: 0,
            dropped_flips: 0,
        };
        for (py, row) in rows.iter().enumerate() {
            for (px, p) in row.iter().enumerate() {
                let i = py * w + px;
                for (k, l) in p.layers.iter().enumerate() {
                    img.depth[k * plane + i] = l.t;
                    img.rgba[k * plane + i] = l.rgba;
                }
                if let Some(l) = p.opaque {
                    img.depth[nl * plane + i] = l.t;
                    img.rgba[nl * plane + i] = l.rgba;
                }
                for (k, &t) in p.clip.iter().enumerate() {
                    img.clip[k * plane + i] = t;
                }
                img.dropped_layers += p.dropped_layers as u64;
                img.dropped_flips += p.dropped_flips as u64;
            }
        }
        img
    }
}

/// Every pixel's layers, slice by slice (the GPU layout, docs/GEOMETRY.md): element
/// `k * width * height + py * width + px`. Slices `0..n_layers` of `depth`/`rgba` are the
/// transparent layers, slice `n_layers` the opaque one (alpha 1); `clip` has `n_layers` slices
/// of flips. Missing entries are `+inf` (depth and flips) and `[0, 0, 0, 0]` (colour).
#[derive(Debug, Clone, PartialEq)]
pub struct LayerImage {
    pub width: u32,
    pub height: u32,
    pub n_layers: u32,
    /// `(n_layers + 1) * width * height` ray parameters of the model's pixel rays.
    pub depth: Vec<f64>,
    /// `(n_layers + 1) * width * height` colours, not premultiplied.
    pub rgba: Vec<[f64; 4]>,
    /// `n_layers * width * height` clip flips (`-inf` first: not kept from the span's start).
    pub clip: Vec<f64>,
    /// Transparent crossings dropped over the image (pixels with more than `n_layers`).
    pub dropped_layers: u64,
    /// Clip flips dropped over the image.
    pub dropped_flips: u64,
}

impl LayerImage {
    fn plane(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// One pixel's entries back (without the dropped counts).
    pub fn pixel(&self, px: u32, py: u32) -> PixelLayers {
        let (plane, n) = (self.plane(), self.n_layers as usize);
        let i = py as usize * self.width as usize + px as usize;
        let layers = (0..n)
            .map(|k| Layer { t: self.depth[k * plane + i], rgba: self.rgba[k * plane + i] })
            .take_while(|l| l.t != f64::INFINITY)
            .collect();
        let t_op = self.depth[n * plane + i];
        let opaque = (t_op != f64::INFINITY).then(|| Layer { t: t_op, rgba: self.rgba[n * plane + i] });
        let clip = (0..n).map(|k| self.clip[k * plane + i]).take_while(|&t| t != f64::INFINITY).collect();
        PixelLayers { layers, opaque, clip, dropped_layers: 0, dropped_flips: 0 }
    }

    /// The arrays a GPU uploads: the same layout in f32, depths and flips measured from the
    /// GPU ray's origin (`q + D (x r + y u)`, see camera.rs and `setup_ray` in common.wgsl),
    /// which keeps them O(1) and exact in f32 however far the eye is.
    pub fn to_gpu(&self, camera: &Camera) -> GpuLayers {
        let (w, h) = (self.width, self.height);
        let plane = self.plane();
        let offsets: Vec<f64> = (0..h).flat_map(|py| (0..w).map(move |px| gpu_origin_offset(camera, px, py, w, h))).collect();
        let rel = |v: &[f64]| -> Vec<f32> {
            v.iter().enumerate().map(|(j, &t)| if t.is_finite() { (t - offsets[j % plane]) as f32 } else { t as f32 }).collect()
        };
        GpuLayers {
            width: w,
            height: h,
            n_layers: self.n_layers,
            depth: rel(&self.depth),
            rgba: self.rgba.iter().map(|c| c.map(|v| v as f32)).collect(),
            clip: rel(&self.clip),
        }
    }
}

/// The f32 twin of `LayerImage` for upload: same layout, depths from the GPU rays' origins.
/// `depth` and `clip` fit R32Float texture arrays of `n_layers + 1` and `n_layers` layers (or
/// storage buffers), `rgba` an Rgba32Float array of `n_layers + 1` layers.
#[derive(Debug, Clone, PartialEq)]
pub struct GpuLayers {
    pub width: u32,
    pub height: u32,
    pub n_layers: u32,
    pub depth: Vec<f32>,
    pub rgba: Vec<[f32; 4]>,
    pub clip: Vec<f32>,
}

/// The model-ray parameter of the GPU ray's origin for pixel (px, py): `D |f + x r + y u|`
/// (perspective) or `D` (orthographic), D from `Camera::gpu_frame` at the box centre.
pub fn gpu_origin_offset(camera: &Camera, px: u32, py: u32, width: u32, height: u32) -> f64 {
    let (_, dist) = camera.gpu_frame(DVec3::ZERO);
    match camera.projection {
        Projection::Orthographic { .. } => dist,
        Projection::Perspective { .. } => {
            let b = camera.basis();
            let (tx, ty) = camera.half_extents(width, height);
            let x = (2.0 * (px as f64 + 0.5) / width as f64 - 1.0) * tx;
            let y = (1.0 - 2.0 * (py as f64 + 0.5) / height as f64) * ty;
            dist * (b.f + x * b.r + y * b.u).length()
        }
    }
}
