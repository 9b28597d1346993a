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
