//! Empty-block grid of the thesis's block skipping (its section 2.4): one flag per 8^3 cells.
//!
//! Limits: derived from a [`Visibility`], so it is rebuilt whenever the TF or window changes (the
//! thesis keeps per-block min/max plus a 2-D lookup instead; a cell classification is as cheap
//! and exact per cell). A block is only as fine as 8 cells: one visible cell keeps all 512 busy.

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

impl BlockGrid {
    /// A block is empty iff none of its cells is visible.
    pub fn build(vis: &Visibility) -> BlockGrid {
        let t0 = Instant::now();
        let blocks = vis.cells.map(|c| c.div_ceil(BLOCK_SIZE));
        let [bx, by, bz] = blocks.map(|b| b as usize);
        let [cx, cy, cz] = vis.cells.map(|c| c as usize);
        let bs = BLOCK_SIZE as usize;
        let empty: Vec<bool> = (0..bx * by * bz)
            .into_par_iter()
            .map(|b| {
                let (i, j, k) = (b % bx, (b / bx) % by, b / (bx * by));
                let xr = i * bs..((i + 1) * bs).min(cx);
                for z in k * bs..((k + 1) * bs).min(cz) {
                    for y in j * bs..((j + 1) * bs).min(cy) {
                        let row = cx * (y + cy * z);
                        if vis.visible[row + xr.start..row + xr.end].iter().any(|&v| v) {
                            return false;
                        }
                    }
                }
                true
            })
            .collect();
        BlockGrid { blocks, empty, build_ms: t0.elapsed().as_secs_f64() * 1e3 }
    }

    #[inline]
    pub fn is_empty(&self, b: [u32; 3]) -> bool {
        let [bx, by, _] = self.blocks;
        self.empty[b[0] as usize + bx as usize * (b[1] as usize + by as usize * b[2] as usize)]
    }

    pub fn empty_count(&self) -> usize {
        self.empty.iter().filter(|&&e| e).count()
    }
}
