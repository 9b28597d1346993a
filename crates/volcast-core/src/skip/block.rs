//! Empty-block grid of the thesis's block skipping (its section 2.4): one flag per 8^3 cells.
//!
//! Limits: derived from a [`Visibility`], so it is rebuilt whenever the TF or window changes (the
//! thesis keeps per-block min/max plus a 2-D lookup instead; a cell classification is as cheap
//! and exact per cell). A block is only as fine as 8 cells: one visible cell keeps all 512 busy.

use super::classify::S_MARGIN;
use super::{Visibility, BLOCK_SIZE};
use rayon::prelude::*;
use std::time::Instant;

#[derive(Debug, Clone)]
pub struct BlockGrid {
    /// Blocks per axis, `ceil(cells / BLOCK_SIZE)`.
    pub blocks: [u32; 3],
    /// x fastest, like the cells. Block b covers cells `[b * 8, min(b * 8 + 8, cells))` per
    /// axis, i.e. voxels `[8b, 8b + 8]`: its samples read one voxel past its last cell's start.
    pub empty: Vec<bool>,
    pub build_ms: f64,
}

/// Folds each block of `edge`^3 cells over a cell grid of `cells` (both x fastest), in
/// parallel: `fold` starts from `init` and takes the block's rows one by one, each the range of
/// cell indices it covers at one (y, z). The results come back in block order, with the block
/// counts per axis.
fn fold_blocks<T: Copy + Send + Sync>(
    cells: [u32; 3],
    edge: u32,
    init: T,
    fold: impl Fn(T, std::ops::Range<usize>) -> T + Sync,
) -> ([u32; 3], Vec<T>) {
    let blocks = cells.map(|c| c.div_ceil(edge));
    let [bx, by, bz] = blocks.map(|b| b as usize);
    let [cx, cy, cz] = cells.map(|c| c as usize);
    let bs = edge as usize;
    let out = (0..bx * by * bz)
        .into_par_iter()
        .map(|b| {
            let (i, j, k) = (b % bx, (b / bx) % by, b / (bx * by));
            let xr = i * bs..((i + 1) * bs).min(cx);
            let mut acc = init;
            for z in k * bs..((k + 1) * bs).min(cz) {
                for y in j * bs..((j + 1) * bs).min(cy) {
                    let row = cx * (y + cy * z);
                    acc = fold(acc, row + xr.start..row + xr.end);
                }
            }
            acc
        })
        .collect();
    (blocks, out)
}

/// Index of block `b` in a grid of `blocks` per axis, x fastest.
#[inline]
fn block_index(blocks: [u32; 3], b: [u32; 3]) -> usize {
    let [bx, by, _] = blocks;
    b[0] as usize + bx as usize * (b[1] as usize + by as usize * b[2] as usize)
}

impl BlockGrid {
    /// A block is empty iff none of its cells is visible.
    pub fn build(vis: &Visibility) -> BlockGrid {
        let t0 = Instant::now();
        // `&&` leaves the rows after a visible one unread.
        let (blocks, empty) = fold_blocks(vis.cells, BLOCK_SIZE, true, |e, r| e && !vis.visible[r].iter().any(|&v| v));
        BlockGrid { blocks, empty, build_ms: t0.elapsed().as_secs_f64() * 1e3 }
    }

    #[inline]
    pub fn is_empty(&self, b: [u32; 3]) -> bool {
        self.empty[block_index(self.blocks, b)]
    }

    pub fn empty_count(&self) -> usize {
        self.empty.iter().filter(|&&e| e).count()
    }
}

/// Edge of MIP's blocks, in cells. Finer than the empty-block grid's 8: a block is skipped only
/// when all of it lies below the ray's maximum, and a bright shell (a skull) keeps every block
/// it touches: on the 48^3 Shepp-Logan head single pass took 0.80 of ert's samples with 4^3
/// blocks, 0.90 with 8^3 (tests/skip_safety.rs, probing after every sample). 4 bytes a block:
/// 1/16 of a u8 volume's bytes.
pub const MIP_BLOCK_CELLS: u32 = 4;

/// MIP's skip structure: per block of [`MIP_BLOCK_CELLS`]^3 cells, an upper bound on
/// the normalised s of any sample in it: the largest of its cells' `hi` (each sample is a convex
/// combination of its cell's voxels) plus [`S_MARGIN`], the GPUs' f32 window map's error. A
/// sample there cannot raise a running maximum at or above the bound, so a MIP ray whose
/// maximum has reached it skips the block, and the image is the one without skipping.
/// TF-independent (`SkipKey` keeps it across TF edits); a window change rebuilds.
#[derive(Debug, Clone)]
pub struct BlockMax {
    /// Blocks per axis, `ceil(cells / MIP_BLOCK_CELLS)`.
    pub blocks: [u32; 3],
    /// x fastest, as `BlockGrid::empty`.
    pub max: Vec<f32>,
}

impl BlockMax {
    pub fn build(vis: &Visibility) -> BlockMax {
        let (blocks, max) =
            fold_blocks(vis.cells, MIP_BLOCK_CELLS, f32::NEG_INFINITY, |m, r| vis.hi[r].iter().fold(m, |a, &h| a.max(h)));
        let max = max.into_iter().map(|m| m + S_MARGIN as f32).collect();
        BlockMax { blocks, max }
    }

    #[inline]
    pub fn at(&self, b: [u32; 3]) -> f32 {
        self.max[block_index(self.blocks, b)]
    }
}
