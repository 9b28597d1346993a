//! Image comparison: difference statistics in linear 0..1 units, tolerances, heat maps.
//!
//! The per-pixel difference is the largest |a - b| over r, g, b. `DiffStats` gives its mean,
//! max and 99th percentile; a `Tolerance` bounds all three. `Comparison` is `#[must_use]` and
//! writes the two images and a heat map only when a check fails.

use crate::backend::{save_png_atomic, Frame};
use std::path::{Path, PathBuf};

/// Bounds on the per-pixel difference, each in linear 0..1 units.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Tolerance {
    /// Largest allowed mean over all pixels.
    pub mean: f64,
    /// Largest allowed difference at any pixel.
    pub max: f64,
    /// Largest allowed 99th percentile; also the per-pixel level counted as "over tolerance".
    pub p99: f64,
}

/// `volcast crosscheck`'s bound for two backends that both use the exact filter (or one is
/// the CPU reference and the other exact): f32 ray setup and the 4096-entry TF table only.
pub const CROSSCHECK_EXACT_TOL: Tolerance = Tolerance { mean: 1e-5, max: 1e-3, p99: 1e-4 };
/// `volcast crosscheck`'s bound when a hardware-filtered image takes part: texture units
/// interpolate with fixed-point weights (8 fractional bits), up to ~1/256 voxel per sample.
pub const CROSSCHECK_HARDWARE_TOL: Tolerance = Tolerance { mean: 2e-3, max: 5e-2, p99: 1e-2 };

/// `volcast crosscheck`'s bound on two peels' layer depths (and clip flips), in **world units**
/// of |depth difference| over the entries both peels have: an f32 peel (f32 ray setup, f32
/// vertices, f32 edge functions) against the f64 reference's `to_gpu` depths, which differ by
/// ~1e-5 of the distance from the GPU ray's origin (O(1) world units here), more at grazing
/// incidence where the depth of a crossing is ill-conditioned. A peel that missed a surface or
/// mis-ordered two would be off by the distance between surfaces, ~1e-2 and more.
pub const CROSSCHECK_LAYER_TOL: Tolerance = Tolerance { mean: 1e-5, max: 1e-3, p99: 1e-4 };

/// Two peels' layers compared (`layer_diff`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LayerDiff {
    /// Mean, max and 99th percentile of |depth difference| (world units) over the entries
    /// (layers, opaque depth, finite clip flips) that both peels have, at pixels whose counts
    /// agree.
    pub mean: f64,
    pub max: f64,
    pub p99: f64,
    /// Entries compared.
    pub compared: usize,
    /// Pixels whose number of layers, opaque surfaces or clip flips differs: rays within f32
    /// rounding of a silhouette or a clip surface, where f32 and f64 may decide differently.
    pub count_mismatch: usize,
    /// Pixels with equal counts whose layer colours differ (a different surface was peeled).
    pub color_mismatch: usize,
    pub pixels: usize,
}

impl LayerDiff {
    /// Within `tol` (world units) and at most `max_count_mismatch` pixels with other counts.
    pub fn within(&self, tol: &Tolerance, max_count_mismatch: usize) -> bool {
        self.mean <= tol.mean && self.max <= tol.max && self.p99 <= tol.p99 && self.count_mismatch <= max_count_mismatch
    }
}

/// Pixels whose layer counts may differ between an f32 peel and the f64 one: those within f32
/// rounding of a silhouette (0.1 % of the image, plus two).
pub fn layer_count_bound(pixels: usize) -> usize {
    pixels / 1000 + 2
}

/// `a` against `b`, entry by entry (both in the `GpuLayers` layout); sizes that differ make
/// every pixel a mismatch.
pub fn layer_diff(a: &crate::geometry::GpuLayers, b: &crate::geometry::GpuLayers) -> LayerDiff {
    let plane = a.width as usize * a.height as usize;
    if (a.width, a.height, a.n_layers) != (b.width, b.height, b.n_layers) {
        let pixels = plane.max(b.width as usize * b.height as usize);
        return LayerDiff {
            mean: f64::INFINITY,
            max: f64::INFINITY,
            p99: f64::INFINITY,
            count_mismatch: pixels,
            pixels,
            ..Default::default()
        };
    }
    let n = a.n_layers as usize;
    let mut d = Vec::new();
    let (mut count_mismatch, mut color_mismatch) = (0, 0);
    for i in 0..plane {
        let depths = |g: &crate::geometry::GpuLayers| (0..=n).map(|k| g.depth[k * plane + i]).collect::<Vec<f32>>();
        let flips = |g: &crate::geometry::GpuLayers| (0..n).map(|k| g.clip[k * plane + i]).collect::<Vec<f32>>();
        let (da, db, fa, fb) = (depths(a), depths(b), flips(a), flips(b));
        let count = |v: &[f32]| v.iter().filter(|t| **t != f32::INFINITY).count();
        let (la, lb) = (count(&da[..n]), count(&db[..n]));
        let same = la == lb
            && da[n].is_finite() == db[n].is_finite()
            && count(&fa) == count(&fb)
            && (fa[0] == f32::NEG_INFINITY) == (fb[0] == f32::NEG_INFINITY);
        if !same {
            count_mismatch += 1;
            continue;
        }
        let rgba = |g: &crate::geometry::GpuLayers, k: usize| g.rgba[k * plane + i];
        if (0..la).chain(da[n].is_finite().then_some(n)).any(|k| rgba(a, k) != rgba(b, k)) {
            color_mismatch += 1;
        }
        for (x, y) in da.iter().zip(&db).chain(fa.iter().zip(&fb)) {
            if x.is_finite() && y.is_finite() {
                d.push((*x as f64 - *y as f64).abs());
            }
        }
    }
    let compared = d.len();
    let (mut mean, mut max, mut p99) = (0.0, 0.0, 0.0);
    if compared > 0 {
        mean = d.iter().sum::<f64>() / compared as f64;
        d.sort_by(|x, y| x.total_cmp(y));
        max = d[compared - 1];
        p99 = d[((compared as f64 * 0.99).ceil() as usize).clamp(1, compared) - 1];
    }
    LayerDiff { mean, max, p99, compared, count_mismatch, color_mismatch, pixels: plane }
}

/// How far two backends' counters may differ and why (`volcast crosscheck`).
/// Rays are exact. A ray that grazes the box within f32 rounding may hit in one backend and
/// miss in the other, and `ceil(L / dt)` or the termination test can flip for a ray whose value
/// sits within rounding of the boundary: each such flip moves hits or terminated by one and
/// samples by at most the samples of one ray. The bound allows 0.1 % of rays to flip.
pub fn counters_within_bound(a: &crate::Counters, b: &crate::Counters) -> Result<(), String> {
    if a.rays != b.rays {
        return Err(format!("rays differ: {} vs {}", a.rays, b.rays));
    }
    let flips = a.rays / 1000 + 2;
    let per_ray = (a.samples.max(b.samples) / a.hits.max(1)).max(1) * 4;
    let checks = [
        ("hits", a.hits, b.hits, flips),
        ("terminated", a.terminated, b.terminated, flips),
        ("samples", a.samples, b.samples, flips * per_ray),
    ];
    for (name, x, y, bound) in checks {
        if x.abs_diff(y) > bound {
            return Err(format!("{name} differ by {} (bound {bound}): {x} vs {y}", x.abs_diff(y)));
        }
    }
    Ok(())
}

/// How far two backends' per-layer-section counts (multi-pass frames with geometry) may
/// differ. A float decision that flips between f32 and f64 (a skip length, the segment holding
/// a layer's depth, a termination test) moves one ray's visits by at most a pass in one
/// section, so each count may differ by 2 % plus four (the per-pass bound of
/// tests/skip_safety.rs); the number of sections must be equal.
pub fn sections_within_bound(a: &[crate::backend::LayerCounts], b: &[crate::backend::LayerCounts]) -> Result<(), String> {
    if a.len() != b.len() {
        return Err(format!("{} vs {} layer sections", a.len(), b.len()));
    }
    let bound = |x: u64| x / 50 + 4;
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        for (name, p, q) in [("intermediate", x.intermediate, y.intermediate), ("main", x.main, y.main)] {
            if p.abs_diff(q) > bound(p.max(q)) {
                return Err(format!("layer {k} {name} differ by {} (bound {}): {p} vs {q}", p.abs_diff(q), bound(p.max(q))));
            }
        }
    }
    Ok(())
}

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct DiffStats {
    pub mean: f64,
    pub max: f64,
    pub p99: f64,
    /// Pixels whose difference exceeds the tolerance's p99 level.
    pub over: usize,
    pub pixels: usize,
    /// Pixels that are NaN or infinite in either image.
    pub non_finite: usize,
}

impl DiffStats {
    pub fn within(&self, tol: &Tolerance) -> bool {
        self.non_finite == 0 && self.mean <= tol.mean && self.max <= tol.max && self.p99 <= tol.p99
    }
}

/// Per-pixel differences (max over channels); non-finite pixels count as difference 1.
pub fn pixel_diffs(a: &Frame, b: &Frame) -> Vec<f64> {
    a.rgb
        .iter()
        .zip(&b.rgb)
        .map(|(p, q)| {
            let mut d = 0f64;
            for c in 0..3 {
                let (x, y) = (p[c] as f64, q[c] as f64);
                d = d.max(if x.is_finite() && y.is_finite() { (x - y).abs() } else { 1.0 });
            }
            d
        })
        .collect()
}

/// Statistics of `a` against `b`; panics never: differing sizes give max difference 1.
pub fn diff(a: &Frame, b: &Frame, tol: &Tolerance) -> DiffStats {
    let non_finite = a.rgb.iter().chain(&b.rgb).filter(|p| p.iter().any(|c| !c.is_finite())).count();
    if a.width != b.width || a.height != b.height {
        let n = a.rgb.len().max(b.rgb.len());
        return DiffStats { mean: 1.0, max: 1.0, p99: 1.0, over: n, pixels: n, non_finite };
    }
    let mut d = pixel_diffs(a, b);
    let n = d.len();
    if n == 0 {
        return DiffStats { mean: 0.0, max: 0.0, p99: 0.0, over: 0, pixels: 0, non_finite };
    }
    let mean = d.iter().sum::<f64>() / n as f64;
    let over = d.iter().filter(|&&x| x > tol.p99).count();
    d.sort_by(|x, y| x.total_cmp(y));
    let max = d[n - 1];
    let p99 = d[((n as f64 * 0.99).ceil() as usize).clamp(1, n) - 1];
    DiffStats { mean, max, p99, over, pixels: n, non_finite }
}

/// Heat map of the per-pixel difference: black 0, through red, to white at `full` and above.
pub fn heat_map(a: &Frame, b: &Frame, full: f64) -> image::RgbaImage {
    let d = pixel_diffs(a, b);
    image::RgbaImage::from_fn(a.width, a.height, |x, y| {
        let v = d.get((y * a.width + x) as usize).copied().unwrap_or(1.0);
        let t = (v / full.max(1e-12)).clamp(0.0, 1.0);
        let r = (t * 2.0).min(1.0);
        let g = (t * 2.0 - 1.0).max(0.0);
        image::Rgba([(r * 255.0) as u8, (g * 255.0) as u8, (g * 255.0) as u8, 255])
    })
}

/// The result of comparing two frames; check it or it is a warning.
#[must_use = "a comparison does nothing unless checked"]
pub struct Comparison<'a> {
    pub stats: DiffStats,
    pub tol: Tolerance,
    a: &'a Frame,
    b: &'a Frame,
    labels: (String, String),
}

pub fn compare<'a>(a: &'a Frame, b: &'a Frame, tol: Tolerance, labels: (&str, &str)) -> Comparison<'a> {
    Comparison { stats: diff(a, b, &tol), tol, a, b, labels: (labels.0.into(), labels.1.into()) }
}

impl Comparison<'_> {
    pub fn passed(&self) -> bool {
        self.stats.within(&self.tol)
    }

    /// Ok when within tolerance; otherwise writes both images and the heat map under
    /// `dir/name.*.png` and returns a message naming them.
    pub fn check_in(&self, dir: &Path, name: &str) -> Result<(), String> {
        if self.passed() {
            return Ok(());
        }
        let _ = std::fs::create_dir_all(dir);
        let files: Vec<PathBuf> = vec![
            dir.join(format!("{name}.{}.png", self.labels.0)),
            dir.join(format!("{name}.{}.png", self.labels.1)),
            dir.join(format!("{name}.diff.png")),
        ];
        let _ = save_png_atomic(&self.a.to_rgba8(), &files[0]);
        let _ = save_png_atomic(&self.b.to_rgba8(), &files[1]);
        let _ = save_png_atomic(&heat_map(self.a, self.b, self.tol.max.max(1e-3)), &files[2]);
        Err(format!(
            "{name}: {} vs {}: mean {:.3e} (tol {:.1e}), max {:.3e} (tol {:.1e}), p99 {:.3e} (tol {:.1e}), \
             {} of {} pixels over {:.1e}, {} non-finite; images in {}",
            self.labels.0,
            self.labels.1,
            self.stats.mean,
            self.tol.mean,
            self.stats.max,
            self.tol.max,
            self.stats.p99,
            self.tol.p99,
            self.stats.over,
            self.stats.pixels,
            self.tol.p99,
            self.stats.non_finite,
            dir.display()
        ))
    }

    /// `check_in` under `target/volcast-failures` (for tests).
    pub fn check(&self, name: &str) -> Result<(), String> {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target").join("volcast-failures");
        self.check_in(&dir, name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::{Counters, Frame};

    fn frame(v: f32) -> Frame {
        Frame::image(10, 10, vec![[v; 3]; 100])
    }

    #[test]
    fn one_bad_pixel_moves_max_not_p99() {
        let a = frame(0.5);
        let mut b = frame(0.5);
        b.rgb[7] = [0.5, 0.9, 0.5];
        let tol = Tolerance { mean: 1e-2, max: 0.1, p99: 1e-3 };
        let d = diff(&a, &b, &tol);
        assert!((d.max - 0.4).abs() < 1e-6 && d.p99 == 0.0 && d.over == 1);
        assert!((d.mean - 0.004).abs() < 1e-6);
        assert!(!d.within(&tol), "max 0.4 is over 0.1");
        b.rgb[8] = [f32::NAN; 3];
        assert_eq!(diff(&a, &b, &tol).non_finite, 1);
    }

    #[test]
    fn counters_bound_allows_few_flips_only() {
        let a = Counters { rays: 10_000, hits: 8_000, samples: 800_000, terminated: 1_000 };
        let mut b = a;
        b.hits += 3;
        b.samples += 300;
        assert!(counters_within_bound(&a, &b).is_ok());
        b.hits += 100;
        assert!(counters_within_bound(&a, &b).unwrap_err().contains("hits"));
        let mut c = a;
        c.rays += 1;
        assert!(counters_within_bound(&a, &c).is_err());
    }
}

/// `volcast crosscheck`'s bound on two iso frames' hit depths, exact filter, in **world units**
/// of |depth difference| over the pixels where both rays ended on a surface: an f32 march and
/// f32 bisection against the f64 reference's, the same number of steps on both sides
/// (`Scene::with_pinned_iso_refine`; measured with 20 on the GPUs and the CPU to 1e-9 before
/// the GPUs' default became 8), i.e. f32 rounding of the O(1)
/// t (~1e-7; measured on lavapipe, the engine at 40^2: mean 3.7e-8, p99 2.4e-7) and the
/// reconstruction's rounding over the field's slope along the ray, which grows at grazing
/// incidence (`max`). A surface found in the wrong bracket is off by a step (~2e-3 at 256^3).
pub const CROSSCHECK_ISO_DEPTH_TOL: Tolerance = Tolerance { mean: 1e-6, max: 5e-3, p99: 1e-5 };
/// The same when a hardware-filtered frame takes part: the fixed-point filter moves the field
/// by up to ~1/256 of a voxel-to-voxel change, so a hit by that over the field's slope along
/// the ray (measured on lavapipe at 40^2: the engine mean 4.5e-5, p99 2.0e-4; bucky mean
/// 1.5e-4, p99 7.2e-4, max 1.2e-3).
pub const CROSSCHECK_ISO_DEPTH_HARDWARE_TOL: Tolerance = Tolerance { mean: 2e-4, max: 2e-2, p99: 2e-3 };

/// Two iso frames' hit depths compared (`depth_diff`).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct DepthDiff {
    /// Mean, max and 99th percentile of |depth difference| (world units) over the pixels where
    /// both rays ended on a surface.
    pub mean: f64,
    pub max: f64,
    pub p99: f64,
    pub compared: usize,
    /// Pixels where one ray ended on a surface and the other did not: rays within rounding of a
    /// silhouette (tangent to a surface) or of an iso value's plateau.
    pub hit_mismatch: usize,
    pub pixels: usize,
}

impl DepthDiff {
    /// Within `tol` and at most `max_mismatch` pixels hit in one frame only.
    pub fn within(&self, tol: &Tolerance, max_mismatch: usize) -> bool {
        self.mean <= tol.mean && self.max <= tol.max && self.p99 <= tol.p99 && self.hit_mismatch <= max_mismatch
    }
}

/// Pixels of an iso frame that may hit in one backend and not in another: 1 % of the image
/// plus two (rays tangent to a surface decide in f32 and f64 differently, and so does the
/// texture unit's fixed-point filter).
pub fn hit_mismatch_bound(pixels: usize) -> usize {
    pixels / 100 + 2
}

/// Compares the depths of two iso frames; None when either has none.
pub fn depth_diff(a: &Frame, b: &Frame) -> Option<DepthDiff> {
    let (da, db) = (a.depth.as_ref()?, b.depth.as_ref()?);
    if da.len() != db.len() {
        return None;
    }
    let mut d = Vec::new();
    let mut hit_mismatch = 0;
    for (x, y) in da.iter().zip(db) {
        match (x.is_finite(), y.is_finite()) {
            (true, true) => d.push((*x as f64 - *y as f64).abs()),
            (false, false) => {}
            _ => hit_mismatch += 1,
        }
    }
    let compared = d.len();
    if compared == 0 {
        return Some(DepthDiff { hit_mismatch, pixels: da.len(), ..Default::default() });
    }
    d.sort_by(f64::total_cmp);
    let mean = d.iter().sum::<f64>() / compared as f64;
    let p99 = d[((compared as f64 * 0.99) as usize).min(compared - 1)];
    Some(DepthDiff { mean, max: d[compared - 1], p99, compared, hit_mismatch, pixels: da.len() })
}

/// How far two backends' iso counts may differ: each ray that flips (see
/// `counters_within_bound`) or hits in one backend only moves `shaded` by one and `surfaces` by
/// the surfaces of a ray (at most 2 per iso value and bracket, bounded here by 4 per value).
pub fn iso_counts_within_bound(
    a: &crate::backend::IsoCounts,
    b: &crate::backend::IsoCounts,
    rays: u64,
    values: usize,
) -> Result<(), String> {
    let flips = rays / 100 + 2;
    for (name, x, y, bound) in
        [("shaded", a.shaded, b.shaded, flips), ("surfaces", a.surfaces, b.surfaces, flips * 4 * values.max(1) as u64)]
    {
        if x.abs_diff(y) > bound {
            return Err(format!("iso {name} differ by {} (bound {bound}): {x} vs {y}", x.abs_diff(y)));
        }
    }
    Ok(())
}
