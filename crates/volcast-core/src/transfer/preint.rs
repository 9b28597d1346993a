//! Pre-integrated segments (`[render] integration = "preintegrated"`, docs/ACCURACY.md 2):
//! the rule, evaluated in f64 for the CPU reference, and the table the GPUs look it up in.
//!
//! A segment of length `L` whose ends have the values `s_f` (front) and `s_b` (back) is taken
//! to have `s` linear between them (Engel, Kraus and Ertl 2001). Its contribution is model
//! section 4's integral along it: opacity `alpha = 1 - exp(-integral sigma)` and premultiplied
//! colour `C = integral T sigma rgb`, with `sigma = -ln(1 - a(s)) / dref`. The CPU reference
//! integrates that in f64 (`segment`); the GPUs build a `PREINT_SIDE^2` table of it for the
//! scene's step `dt` (wgsl/preint_build.wgsl, opencl/preint.cl), interpolate it bilinearly at
//! `(s_f, s_b)`, and rescale it for a shorter segment (`rescale`).

use crate::transfer::TransferFunction;

/// Entries per side of the GPUs' pre-integration table: entry (i, j) is the segment from
/// s = i / (P - 1) to s = j / (P - 1). 256 puts the entries on the values of 8-bit data and
/// costs 1 MiB (rgba32float); the table's smear of a TF kink is about one entry (1/255 in s).
pub const PREINT_SIDE: usize = 256;

/// Substeps per table entry of |s_b - s_f| the GPU build integrates with (plus as many again),
/// at the substeps' midpoints through the baked TF.
pub const PREINT_BUILD_SUBSTEPS: u32 = 8;

/// Premultiplied colour and opacity of one segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    pub rgb: [f64; 3],
    pub alpha: f64,
}

/// The segment from `s_f` to `s_b` over `rel_len` reference lengths (`L / dref`), integrated in
/// f64 under the exact TF. Equal ends are exactly the midpoint rule's segment (its integrand
/// is constant); otherwise the midpoint rule over `32 + 2048 |s_b - s_f|` substeps, each
/// composited as a slab of its own length, which stays exact for an opacity of 1 (the slab is
/// opaque) and converges with the square of the substep.
pub fn segment(tf: &TransferFunction, s_f: f64, s_b: f64, rel_len: f64) -> Segment {
    let slab = |a: f64, len: f64| if a >= 1.0 { 1.0 } else { 1.0 - (1.0 - a).powf(len) };
    if s_f == s_b {
        let c = tf.eval(s_f);
        let alpha = slab(c[3], rel_len);
        return Segment { rgb: [c[0] * alpha, c[1] * alpha, c[2] * alpha], alpha };
    }
    let n = 32 + ((s_b - s_f).abs() * 2048.0).ceil() as u64;
    let h = rel_len / n as f64;
    let (mut rgb, mut trans) = ([0.0f64; 3], 1.0f64);
    for k in 0..n {
        let u = (k as f64 + 0.5) / n as f64;
        let c = tf.eval(s_f + (s_b - s_f) * u);
        let a = slab(c[3], h);
        for ch in 0..3 {
            rgb[ch] += trans * a * c[ch];
        }
        trans *= 1.0 - a;
        if trans == 0.0 {
            break;
        }
    }
    Segment { rgb, alpha: 1.0 - trans }
}

/// A table entry for `dt` rescaled to a segment `ratio = L / dt` of its length: the optical
/// depth of a linear ramp grows with its length, so `alpha_L = 1 - (1 - alpha)^ratio` exactly;
/// the colour keeps the entry's mean colour `C / alpha` (exact where the colour is constant
/// along the segment, close where it is not). Twins: `preint_rescale` in wgsl/preint.wgsl and
/// opencl/preint.h.
pub fn rescale(seg: Segment, ratio: f64) -> Segment {
    if seg.alpha <= 0.0 {
        return Segment { rgb: [0.0; 3], alpha: 0.0 };
    }
    let alpha = if seg.alpha >= 1.0 { 1.0 } else { 1.0 - (1.0 - seg.alpha).powf(ratio) };
    let k = alpha / seg.alpha;
    Segment { rgb: seg.rgb.map(|c| c * k), alpha }
}
