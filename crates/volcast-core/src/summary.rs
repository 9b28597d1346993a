//! Order statistics of measurements: the percentile that the benchmarks, the limit runs of the
//! GPU backends and the tables report.

/// The q-th percentile (0..=100) by linear interpolation between closest ranks; None when
/// `v` is empty. NaNs sort last.
pub fn percentile(v: &[f64], q: f64) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    let pos = (q.clamp(0.0, 100.0) / 100.0) * (s.len() - 1) as f64;
    let (i, f) = (pos.floor() as usize, pos.fract());
    let hi = s[(i + 1).min(s.len() - 1)];
    Some(s[i] + (hi - s[i]) * f)
}
