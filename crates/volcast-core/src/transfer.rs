//! The transfer function (model section 3): piecewise-linear RGBA over s in [0, 1].
//!
//! The CPU reference evaluates it exactly; the GPU backends bake it into a table of
//! `table_size()` entries (`TF_TABLE_SIZE` unless the scene's `[render] tf_table` says) and
//! interpolate linearly between entries, which is exact wherever control points fall on table
//! entries and otherwise differs by at most the TF's slope over one table step.

use crate::error::{Error, Result};

pub mod preint;

/// Entries in the baked TF table by default (a 1-D texture / buffer). 4096 keeps the bake error
/// below 1/4096 of the steepest ramp and fits every adapter's 1-D texture limit (>= 8192).
pub const TF_TABLE_SIZE: usize = 4096;

/// The table sizes a scene may ask for (`[render] tf_table`): from a coarse 256 entries (what
/// an 8-bit lookup table holds) to 16384; the wgpu backends check the adapter's 1-D texture
/// limit before they upload a table.
pub const TF_TABLE_SIZES: std::ops::RangeInclusive<usize> = 256..=16384;

#[derive(Debug, Clone, PartialEq)]
pub struct TransferFunction {
    /// Control points `[s, r, g, b, a]`, sorted by `s`, at least one.
    points: Vec<[f64; 5]>,
    /// Entries of the baked table (`bake`), in `TF_TABLE_SIZES`. Part of the TF, so that an
    /// upload or a skip structure keyed on the TF follows a change of size.
    table_size: usize,
}

impl TransferFunction {
    /// Sorts the points by `s` and checks that every value lies in [0, 1].
    pub fn new(mut points: Vec<[f64; 5]>) -> Result<Self> {
        if points.is_empty() {
            return Err(Error::Scene("[transfer] points must hold at least one [s, r, g, b, a]".into()));
        }
        for p in &points {
            if p.iter().any(|v| !v.is_finite() || *v < 0.0 || *v > 1.0) {
                return Err(Error::Scene(format!("[transfer] point {p:?}: s, r, g, b, a must all lie in [0, 1]")));
            }
        }
        points.sort_by(|a, b| a[0].total_cmp(&b[0]));
        Ok(TransferFunction { points, table_size: TF_TABLE_SIZE })
    }

    /// The same TF baked into `n` entries; an error unless `n` lies in `TF_TABLE_SIZES`.
    pub fn with_table_size(mut self, n: usize) -> Result<Self> {
        if !TF_TABLE_SIZES.contains(&n) {
            return Err(Error::Scene(format!(
                "[render] tf_table = {n}: the baked TF table holds {} to {} entries",
                TF_TABLE_SIZES.start(),
                TF_TABLE_SIZES.end()
            )));
        }
        self.table_size = n;
        Ok(self)
    }

    /// Entries of the baked table.
    pub fn table_size(&self) -> usize {
        self.table_size
    }

    /// A TF with the same colour and opacity everywhere; each value is clamped to [0, 1] (NaN
    /// to 0), as `new` would require of it.
    pub fn constant(rgba: [f64; 4]) -> Self {
        let [r, g, b, a] = rgba.map(unit);
        TransferFunction { points: vec![[0.0, r, g, b, a]], table_size: TF_TABLE_SIZE }
    }

    /// A grey ramp with opacity `a(s) = s * max_alpha`, the thesis's "linear TF" (`max_alpha`
    /// clamped to [0, 1], NaN to 0).
    pub fn linear_ramp(max_alpha: f64) -> Self {
        TransferFunction {
            points: vec![[0.0, 0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0, unit(max_alpha)]],
            table_size: TF_TABLE_SIZE,
        }
    }

    pub fn points(&self) -> &[[f64; 5]] {
        &self.points
    }

    /// `TF(s)`, constant beyond the first and last points. Defined for every f64: s is clamped
    /// to [0, 1] first (+-inf and values past the ends give `TF(1)` and `TF(0)`), and NaN, a
    /// sample no window could place, gives `TF(0)`. Every component is in [0, 1], since every
    /// point's is.
    pub fn eval(&self, s: f64) -> [f64; 4] {
        let s = if s.is_nan() { 0.0 } else { s.clamp(0.0, 1.0) };
        let p = &self.points;
        let first = p[0];
        let last = p[p.len() - 1];
        // Right-continuous at a step (two points with the same s): the later point wins.
        if s >= last[0] {
            return [last[1], last[2], last[3], last[4]];
        }
        if s < first[0] {
            return [first[1], first[2], first[3], first[4]];
        }
        // First point strictly above s; the one before is at or below it.
        let hi = p.partition_point(|q| q[0] <= s);
        let (a, b) = (p[hi - 1], p[hi]);
        let w = if b[0] > a[0] { (s - a[0]) / (b[0] - a[0]) } else { 1.0 };
        std::array::from_fn(|c| a[c + 1] + (b[c + 1] - a[c + 1]) * w)
    }

    /// True when no value of s gets a non-zero opacity.
    pub fn is_transparent(&self) -> bool {
        self.points.iter().all(|p| p[4] == 0.0)
    }

    /// The table the GPU backends interpolate: entry `i` is `TF(i / (N - 1))`.
    pub fn bake(&self) -> Vec<[f32; 4]> {
        let n = self.table_size;
        (0..n)
            .map(|i| {
                let c = self.eval(i as f64 / (n - 1) as f64);
                [c[0] as f32, c[1] as f32, c[2] as f32, c[3] as f32]
            })
            .collect()
    }
}

/// `v` clamped to [0, 1], NaN to 0.
fn unit(v: f64) -> f64 {
    if v.is_nan() {
        0.0
    } else {
        v.clamp(0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eval_interpolates_and_clamps() {
        let tf = TransferFunction::new(vec![[0.5, 1.0, 0.0, 0.0, 1.0], [0.25, 0.0, 0.0, 0.0, 0.0]]).unwrap();
        assert_eq!(tf.eval(0.0), [0.0, 0.0, 0.0, 0.0]);
        assert_eq!(tf.eval(1.0), [1.0, 0.0, 0.0, 1.0]);
        let m = tf.eval(0.375);
        assert!((m[0] - 0.5).abs() < 1e-15 && (m[3] - 0.5).abs() < 1e-15);
    }

    #[test]
    fn step_tf_takes_upper_value_at_the_step() {
        let tf = TransferFunction::new(vec![[0.5, 0.0, 0.0, 0.0, 0.0], [0.5, 1.0, 1.0, 1.0, 1.0]]).unwrap();
        assert_eq!(tf.eval(0.5)[3], 1.0);
        assert_eq!(tf.eval(0.4999)[3], 0.0);
    }

    #[test]
    fn eval_is_defined_for_every_f64() {
        let tf = TransferFunction::new(vec![[0.25, 0.2, 0.0, 0.0, 0.1], [0.75, 1.0, 0.0, 0.0, 0.9]]).unwrap();
        assert_eq!(tf.eval(f64::NAN), tf.eval(0.0));
        assert_eq!(tf.eval(f64::INFINITY), tf.eval(1.0));
        assert_eq!(tf.eval(f64::NEG_INFINITY), tf.eval(0.0));
        assert_eq!(tf.eval(-1e308), [0.2, 0.0, 0.0, 0.1]);
    }

    #[test]
    fn out_of_range_point_is_rejected() {
        assert!(TransferFunction::new(vec![[0.0, 2.0, 0.0, 0.0, 0.0]]).is_err());
        assert!(TransferFunction::new(vec![]).is_err());
    }
}
