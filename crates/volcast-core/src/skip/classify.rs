//! Cell classification: which cells can hold a sample of non-zero opacity under the current
//! window and TF, for both the exact TF (CPU reference) and the GPUs' baked table.
//!
//! Limits: the test is per cell on its [min, max] of normalised s, so a cell whose range spans a
//! transparent gap between two opaque ranges is visible although no sample in it may be; that is
//! the price of a test that is independent of where in the cell a sample falls. Ranges are
//! widened by [`S_MARGIN`] so that f32 rounding of the GPUs' window map cannot push a sample out
//! of them.

use super::cell_dims;
use crate::transfer::TransferFunction;
#[cfg(test)]
use crate::transfer::TF_TABLE_SIZE;
use crate::volume::{Volume, VoxelData, Window};
use rayon::prelude::*;

/// Widening of each cell's [lo, hi] in s before the opacity test. The GPUs evaluate
/// `clamp(v * a + b, 0, 1)` in f32 on texture values that are themselves f32 (or unorm) copies;
/// with a window much narrower than the data's magnitude that cancels to a few 1e-6 of error,
/// so 2^-16 (about 0.06 table steps) covers it with room to spare.
pub const S_MARGIN: f64 = 1.0 / 65536.0;

/// Per-cell classification, x fastest (`i + cx * (j + cy * k)`).
#[derive(Debug, Clone)]
pub struct Visibility {
    /// Cells per axis, `cell_dims(vol.dims)`.
    pub cells: [u32; 3],
    pub visible: Vec<bool>,
    /// Min of normalised s over the cell's 8 corner voxels, rounded down to f32.
    pub lo: Vec<f32>,
    /// Max of normalised s over the cell's 8 corner voxels, rounded up to f32.
    pub hi: Vec<f32>,
}

impl Visibility {
    #[inline]
    pub fn index(&self, c: [u32; 3]) -> usize {
        let [nx, ny, _] = self.cells;
        c[0] as usize + nx as usize * (c[1] as usize + ny as usize * c[2] as usize)
    }

    #[inline]
    pub fn is_visible(&self, c: [u32; 3]) -> bool {
        self.visible[self.index(c)]
    }

    pub fn visible_count(&self) -> usize {
        self.visible.par_iter().filter(|&&v| v).count()
    }

    pub fn cell_count(&self) -> usize {
        self.visible.len()
    }
}

/// Answers "can alpha be non-zero for some s in [lo, hi]" for one TF, under the exact
/// piecewise-linear TF or the baked table's linear interpolation (either one suffices).
///
/// The common query is O(1): a zero run over the table entries answers the table test, and since
/// exact alpha is then zero at every table entry of the range, it can only be non-zero through a
/// control point strictly inside a bin (a spike narrower than a table step), which a prefix count
/// of such bins rules out; only a range that has one is evaluated exactly.
#[derive(Debug, Clone)]
pub struct OpacityBound {
    /// For entry i: the last j >= i with entries i..=j all of zero alpha, or i - 1 when entry i
    /// itself is non-zero. Entries are judged on the f64 TF value, which is zero whenever the f32
    /// baked entry is, so the table test can only err towards visible.
    zero_run_end: Vec<i64>,
    /// `spike_prefix[j]`: how many bins below j hold a positive-alpha control point strictly
    /// inside (bin j spans entries j and j + 1).
    spike_prefix: Vec<u32>,
    /// s of every control point with alpha > 0, sorted.
    positive_points: Vec<f64>,
    tf: TransferFunction,
    /// Pre-integration (docs/ACCURACY.md 2): the side P of the table, whose bilinear lookup at
    /// (s_f, s_b) reads the entries around both; a range is then widened out to the table's
    /// grid i / (P - 1) before the test, so every entry a lookup inside it can read is zero.
    grid: Option<usize>,
}

impl OpacityBound {
    pub fn new(tf: &TransferFunction) -> Self {
        let n = tf.table_size();
        let step = (n - 1) as f64;
        let zero: Vec<bool> = (0..n).map(|i| tf.eval(i as f64 / step)[3] == 0.0).collect();
        let mut zero_run_end = vec![0i64; n];
        let mut end = n as i64 - 1;
        for i in (0..n).rev() {
            if !zero[i] {
                end = i as i64 - 1;
            }
            zero_run_end[i] = end;
        }
        let positive_points: Vec<f64> = tf.points().iter().filter(|p| p[4] > 0.0).map(|p| p[0]).collect();
        let mut spike = vec![false; n - 1];
        for &s in &positive_points {
            let x = s * step;
            let j = x.floor() as usize;
            if j < n - 1 {
                spike[j] = true;
            }
            // A point exactly on an entry can still be a spike into the bin below: a step's
            // left value is not the entry's (right-continuous) value.
            if x == j as f64 && j > 0 {
                spike[j - 1] = true;
            }
        }
        let mut spike_prefix = vec![0u32; n];
        for j in 0..n - 1 {
            spike_prefix[j + 1] = spike_prefix[j] + spike[j] as u32;
        }
        OpacityBound { zero_run_end, spike_prefix, positive_points, tf: tf.clone(), grid: None }
    }

    /// The bound for pre-integrated segments looked up in a `side`-entry table.
    pub fn on_preint_grid(mut self, side: usize) -> Self {
        self.grid = Some(side.max(2));
        self
    }

    /// True when some s in [lo, hi] (widened by [`S_MARGIN`], clamped to [0, 1]) can get a
    /// non-zero alpha from the exact TF or from the baked table's interpolation.
    pub fn can_be_visible(&self, lo: f64, hi: f64) -> bool {
        let (lo, hi, il, ih) = self.bins(lo, hi);
        if self.zero_run_end[il] < ih as i64 {
            return true;
        }
        if self.spike_prefix[ih] == self.spike_prefix[il] {
            return false;
        }
        self.exact_positive(lo, hi)
    }

    /// What a one-point range `[s, s]` is decided by, when the table alone decides it: its
    /// first and last table entry, each non-decreasing in s, so every s of one signature gets
    /// one answer. None where the exact TF decides (a spike inside one table bin).
    pub fn point_signature(&self, s: f64) -> Option<[u32; 2]> {
        let (_, _, il, ih) = self.bins(s, s);
        (self.zero_run_end[il] < ih as i64 || self.spike_prefix[ih] == self.spike_prefix[il]).then_some([il as u32, ih as u32])
    }

    /// The widened (and pre-integration snapped) range and its first and last table entry.
    fn bins(&self, lo: f64, hi: f64) -> (f64, f64, usize, usize) {
        let (lo, hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        let mut lo = (lo - S_MARGIN).clamp(0.0, 1.0);
        let mut hi = (hi + S_MARGIN).clamp(0.0, 1.0);
        if let Some(p) = self.grid {
            let k = (p - 1) as f64;
            lo = (lo * k).floor() / k;
            hi = ((hi * k).ceil() / k).min(1.0);
        }
        let n = self.zero_run_end.len();
        let step = (n - 1) as f64;
        let il = ((lo * step).floor() as usize).min(n - 1);
        let ih = ((hi * step).ceil() as usize).clamp(il, n - 1);
        (lo, hi, il, ih)
    }

    /// Max of a piecewise-linear function over an interval is at its ends or at a control point
    /// inside it.
    fn exact_positive(&self, lo: f64, hi: f64) -> bool {
        if self.tf.eval(lo)[3] > 0.0 || self.tf.eval(hi)[3] > 0.0 {
            return true;
        }
        let first = self.positive_points.partition_point(|&s| s < lo);
        first < self.positive_points.len() && self.positive_points[first] <= hi
    }
}

/// What makes a cell visible: a sample in it can be opaque (composite, X-ray), or (iso mode,
/// model section 9) its range holds an iso value, so a surface can cross it.
#[derive(Debug, Clone)]
pub enum VisibleRule {
    Opacity(OpacityBound),
    /// The iso values `v_k`.
    Iso(Vec<f64>),
}

impl VisibleRule {
    /// The rule of a scene's mode.
    pub fn of(scene: &crate::scene::Scene) -> VisibleRule {
        match scene.mode {
            crate::scene::Mode::Iso => VisibleRule::Iso(scene.iso.iter().map(|s| s.value).collect()),
            _ if scene.integration == crate::scene::Integration::Preintegrated => {
                VisibleRule::Opacity(OpacityBound::new(&scene.transfer).on_preint_grid(crate::transfer::preint::PREINT_SIDE))
            }
            _ => VisibleRule::Opacity(OpacityBound::new(&scene.transfer)),
        }
    }

    /// What a one-point range `[s, s]` is decided by: values each monotone in s, so that every
    /// s of one signature gets the same answer (`skip::gpu_build::threshold_steps` walks runs of
    /// visible keys by them). Opacity: the table entries it reads (None where the exact TF
    /// decides); iso: how many values lie below `s - S_MARGIN` and how many at or below
    /// `s + S_MARGIN` (visible iff the second is larger).
    pub fn point_signature(&self, s: f64) -> Option<[u32; 2]> {
        match self {
            VisibleRule::Opacity(b) => b.point_signature(s),
            VisibleRule::Iso(values) => {
                let below = values.iter().filter(|&&v| v < s - S_MARGIN).count() as u32;
                let upto = values.iter().filter(|&&v| v <= s + S_MARGIN).count() as u32;
                Some([below, upto])
            }
        }
    }

    /// Whether a cell whose normalised values span [lo, hi] is visible; both rules widen the
    /// range by [`S_MARGIN`] (the GPUs' f32 window map).
    pub fn can_be_visible(&self, lo: f64, hi: f64) -> bool {
        match self {
            VisibleRule::Opacity(b) => b.can_be_visible(lo, hi),
            VisibleRule::Iso(values) => {
                let (lo, hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
                values.iter().any(|&v| v >= lo - S_MARGIN && v <= hi + S_MARGIN)
            }
        }
    }
}

/// Classifies every cell of `vol`: the min and max of its corner voxels (clamped to the grid,
/// so a one-voxel axis has one cell using voxel 0) through the window, then [`OpacityBound`].
pub fn classify(vol: &Volume, window: Window, tf: &TransferFunction) -> Visibility {
    classify_with(vol, window, &VisibleRule::Opacity(OpacityBound::new(tf)))
}

/// Classifies every cell of `vol` under `rule` (the cell ranges as in [`classify`]).
pub fn classify_with(vol: &Volume, window: Window, bound: &VisibleRule) -> Visibility {
    let cells = cell_dims(vol.dims);
    macro_rules! go {
        ($v:expr) => {
            classify_slice($v, vol.dims, cells, window, bound)
        };
    }
    match &vol.data {
        VoxelData::U8(v) => go!(v),
        VoxelData::I8(v) => go!(v),
        VoxelData::U16(v) => go!(v),
        VoxelData::I16(v) => go!(v),
        VoxelData::U32(v) => go!(v),
        VoxelData::I32(v) => go!(v),
        VoxelData::F32(v) => go!(v),
        VoxelData::F64(v) => go!(v),
    }
}

fn classify_slice<T: Copy + Into<f64> + Send + Sync>(
    data: &[T],
    dims: [u32; 3],
    cells: [u32; 3],
    window: Window,
    bound: &VisibleRule,
) -> Visibility {
    let [dx, dy, dz] = dims.map(|d| d as usize);
    let [cx, cy, cz] = cells.map(|c| c as usize);
    let layer = cx * cy;
    let mut visible = vec![false; layer * cz];
    let mut lo = vec![0f32; layer * cz];
    let mut hi = vec![0f32; layer * cz];
    visible.par_chunks_mut(layer).zip(lo.par_chunks_mut(layer)).zip(hi.par_chunks_mut(layer)).enumerate().for_each(
        |(k, ((vis, lo), hi))| {
            let k1 = (k + 1).min(dz - 1);
            // Min/max over the 2x2 (y, z) corners per voxel column first, then pairs along x:
            // each voxel is read twice instead of eight times.
            let mut col_min = vec![0f64; dx];
            let mut col_max = vec![0f64; dx];
            for j in 0..cy {
                let j1 = (j + 1).min(dy - 1);
                let rows = [(j, k), (j1, k), (j, k1), (j1, k1)].map(|(y, z)| dx * (y + dy * z));
                for x in 0..dx {
                    let mut mn = f64::INFINITY;
                    let mut mx = f64::NEG_INFINITY;
                    for r in rows {
                        let v: f64 = data[r + x].into();
                        mn = mn.min(v);
                        mx = mx.max(v);
                    }
                    col_min[x] = mn;
                    col_max[x] = mx;
                }
                for i in 0..cx {
                    let i1 = (i + 1).min(dx - 1);
                    // The window map is monotone, so it maps the value range onto the s range.
                    let s_lo = window.normalize(col_min[i].min(col_min[i1]));
                    let s_hi = window.normalize(col_max[i].max(col_max[i1]));
                    let c = i + cx * j;
                    vis[c] = bound.can_be_visible(s_lo, s_hi);
                    lo[c] = f32_down(s_lo);
                    hi[c] = f32_up(s_hi);
                }
            }
        },
    );
    Visibility { cells, visible, lo, hi }
}

#[inline]
fn f32_down(x: f64) -> f32 {
    let f = x as f32;
    if f as f64 > x {
        f.next_down()
    } else {
        f
    }
}

#[inline]
fn f32_up(x: f64) -> f32 {
    let f = x as f32;
    if (f as f64) < x {
        f.next_up()
    } else {
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tf(points: Vec<[f64; 5]>) -> TransferFunction {
        TransferFunction::new(points).unwrap()
    }

    #[test]
    fn bound_sees_ramp_through_its_table_neighbour() {
        let step = (TF_TABLE_SIZE - 1) as f64;
        // Exact alpha is zero below 100.5 table steps, the table's entry 101 is not.
        let s0 = 100.5 / step;
        let b = OpacityBound::new(&tf(vec![[s0, 0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0, 1.0]]));
        assert!(b.can_be_visible(100.2 / step, 100.3 / step));
        assert!(!b.can_be_visible(50.0 / step, 99.0 / step));
    }

    #[test]
    fn bound_sees_spike_inside_one_bin_only_where_it_is() {
        let step = (TF_TABLE_SIZE - 1) as f64;
        let c = 200.5 / step;
        let w = 0.1 / step;
        let b = OpacityBound::new(&tf(vec![[c - w, 0.0, 0.0, 0.0, 0.0], [c, 1.0, 1.0, 1.0, 1.0], [c + w, 0.0, 0.0, 0.0, 0.0]]));
        assert!(b.can_be_visible(200.45 / step, 200.46 / step));
        assert!(b.can_be_visible(150.0 / step, 250.0 / step));
        assert!(!b.can_be_visible(200.0 / step, 200.3 / step));
        assert!(!b.can_be_visible(0.0, 199.0 / step));
    }

    #[test]
    fn outward_rounding_brackets_the_f64_value() {
        for x in [0.1, 1.0 / 3.0, 0.7, 1e-9, 0.999_999_999] {
            assert!((f32_down(x) as f64) <= x && (f32_up(x) as f64) >= x);
        }
    }
}
