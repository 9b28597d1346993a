//! A configuration's error against the study's reference (docs/ACCURACY.md, "Metrics").
//!
//! The per-pixel difference is `compare::pixel_diffs`'s (largest |a - b| over r, g, b, linear
//! 0..1 units; a non-finite pixel counts 1); over it RMSE (the root of its mean square), the 99th
//! percentile (the rank `compare::diff` takes) and the max. The perceptual metric is
//! SSIMULACRA 2 (the `ssimulacra2` crate, rust-av): 100 is identical, about 90 is visually
//! lossless, 70 high quality, 50 medium, below 30 poor. Both images are taken as the PNG shows
//! them: values clamped to [0, 1] and read as sRGB-encoded (volcast writes linear values with
//! no curve, model section 6, so that is what a viewer displays). Iso frames add the hit-depth
//! error: |depth - reference depth| (world units along the ray) over the pixels hit in both,
//! and the pixels hit in one only.

use crate::backend::Frame;
use crate::compare::pixel_diffs;

/// The hit-depth error of an iso frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DepthError {
    /// Mean and max |depth difference| (world units) over the pixels hit in both frames.
    pub mean: f64,
    pub max: f64,
    /// Pixels hit in both.
    pub compared: usize,
    /// Pixels hit in one frame only (a surface found or missed near a silhouette).
    pub mismatched: usize,
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ErrorStats {
    pub rmse: f64,
    pub p99: f64,
    pub max: f64,
    /// SSIMULACRA 2 score (None: an image smaller than the metric's 8x8).
    pub ssimulacra2: Option<f64>,
    /// Iso frames only.
    pub depth: Option<DepthError>,
    /// Pixels that are NaN or infinite in the frame.
    pub non_finite: usize,
}

/// `f`'s error against the reference `r` (same size; a size mismatch is every pixel off by 1).
pub fn error(f: &Frame, r: &Frame) -> ErrorStats {
    let non_finite = f.rgb.iter().filter(|p| p.iter().any(|c| !c.is_finite())).count();
    if (f.width, f.height) != (r.width, r.height) {
        return ErrorStats { rmse: 1.0, p99: 1.0, max: 1.0, ssimulacra2: None, depth: None, non_finite };
    }
    let mut d = pixel_diffs(f, r);
    let n = d.len();
    let (rmse, p99, max) = if n == 0 {
        (0.0, 0.0, 0.0)
    } else {
        let rmse = (d.iter().map(|x| x * x).sum::<f64>() / n as f64).sqrt();
        d.sort_by(|x, y| x.total_cmp(y));
        (rmse, d[((n as f64 * 0.99).ceil() as usize).clamp(1, n) - 1], d[n - 1])
    };
    let depth = match (&f.depth, &r.depth) {
        (Some(a), Some(b)) => Some(depth_error(a, b)),
        _ => None,
    };
    ErrorStats { rmse, p99, max, ssimulacra2: ssimulacra2(f, r), depth, non_finite }
}

/// |a - b| over the pixels finite in both; pixels finite in one only are mismatches.
pub fn depth_error(a: &[f32], b: &[f32]) -> DepthError {
    let (mut sum, mut max, mut compared, mut mismatched) = (0.0, 0.0f64, 0, 0);
    for (x, y) in a.iter().zip(b) {
        match (x.is_finite(), y.is_finite()) {
            (true, true) => {
                let e = (*x as f64 - *y as f64).abs();
                sum += e;
                max = max.max(e);
                compared += 1;
            }
            (false, false) => {}
            _ => mismatched += 1,
        }
    }
    DepthError { mean: if compared > 0 { sum / compared as f64 } else { 0.0 }, max, compared, mismatched }
}

/// The SSIMULACRA 2 score of `f` against the reference `r`, both as displayed (see the module
/// comment); None below 8x8 pixels, where the metric is not defined.
pub fn ssimulacra2(f: &Frame, r: &Frame) -> Option<f64> {
    use ssimulacra2::{ColorPrimaries, Rgb, TransferCharacteristic};
    let displayed = |fr: &Frame| {
        let data = fr.rgb.iter().map(|p| p.map(|c| if c.is_finite() { c.clamp(0.0, 1.0) } else { 0.0 })).collect();
        Rgb::new(data, fr.width as usize, fr.height as usize, TransferCharacteristic::SRGB, ColorPrimaries::BT709).ok()
    };
    ssimulacra2::compute_frame_ssimulacra2(displayed(r)?, displayed(f)?).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(w: u32, h: u32, v: f32) -> Frame {
        Frame::image(w, h, vec![[v; 3]; (w * h) as usize])
    }

    #[test]
    fn rmse_p99_and_max_have_their_known_answers() {
        // 100 pixels: 99 off by 0.1, one off by 0.5.
        let r = flat(10, 10, 0.2);
        let mut f = flat(10, 10, 0.3);
        f.rgb[37] = [0.7, 0.2, 0.2];
        let e = error(&f, &r);
        let want = ((99.0 * 0.01 + 0.25) / 100.0f64).sqrt();
        assert!((e.rmse - want).abs() < 1e-6, "{} vs {want}", e.rmse);
        assert!((e.p99 - 0.1).abs() < 1e-6 && (e.max - 0.5).abs() < 1e-6, "{e:?}");
        let same = error(&r, &r);
        assert_eq!((same.rmse, same.max), (0.0, 0.0));
        assert!(same.ssimulacra2.unwrap() > 99.9, "{same:?}");
        assert!(e.ssimulacra2.unwrap() < same.ssimulacra2.unwrap());
        assert_eq!(error(&flat(4, 4, 0.1), &flat(4, 4, 0.1)).ssimulacra2, None, "below 8x8");
    }

    #[test]
    fn depth_error_compares_pixels_hit_in_both() {
        let inf = f32::INFINITY;
        let d = depth_error(&[1.0, 2.0, inf, inf, 5.0], &[1.5, 2.0, inf, 4.0, 4.0]);
        assert_eq!((d.compared, d.mismatched), (3, 1));
        assert!((d.mean - 0.5).abs() < 1e-12 && d.max == 1.0, "{d:?}");
    }
}
