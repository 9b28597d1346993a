//! Skip structures of the thesis's chapter 5: which cells can hold a visible sample, 8^3 empty
//! blocks, and near-neighbour distance maps (omnidirectional, per octant, per view).
//!
//! Everything is conservative: a skip never jumps over a sample whose opacity can be non-zero.
//! The unit is the *cell*, the box between 2x2x2 neighbouring voxel centres: a sample's value is
//! a convex combination of its cell's eight voxels, so the cell's [min, max] bounds it. Cell
//! `c` spans `[c, c + 1]` in continuous voxel coordinates `g = uvw * dims - 0.5` (clamped to
//! `[0, dims - 1]`), so there are `max(dims - 1, 1)` cells per axis.
//!
//! Distances are in cell (= voxel index) units, Euclidean, between cell *boxes*, stored as u8
//! rounded down (255 = at least 255). Semantics of a distance map value `D(c)`: for any point
//! `p` in box `c`, no point `q` with `|q - p| < D(c)` (index space) lies in a visible cell box,
//! restricted for octant maps to points `q` with `(q - p)_i * s_i >= 0` for the octant's signs
//! `s`, and for view maps to the view's cone of ray directions. For octant maps "lies in a
//! visible cell box" means "lies in no invisible cell box": a ray with a zero direction
//! component may run along a face shared with a visible cell behind it, but a point on that
//! face interpolates only the face's voxels, which the invisible cell's range already bounds.

pub mod block;
pub mod classify;
pub mod distance;
pub mod gpu_build;
pub mod gpu_view;
mod transform;

pub use block::{BlockGrid, BlockMax, MIP_BLOCK_CELLS};
pub use classify::Visibility;
pub use distance::DistanceMap;

/// Edge of an empty-space block, in cells (the thesis's 8^3).
pub const BLOCK_SIZE: u32 = 8;

/// Octant index of a direction: bit 0 set when x < 0, bit 1 when y < 0, bit 2 when z < 0.
/// A zero component counts as positive (the ray stays in its cell's slab on that axis).
pub fn octant_of(d: [f64; 3]) -> usize {
    (d[0] < 0.0) as usize | ((d[1] < 0.0) as usize) << 1 | ((d[2] < 0.0) as usize) << 2
}

/// Cells per axis of a volume with `dims` voxels.
pub fn cell_dims(dims: [u32; 3]) -> [u32; 3] {
    dims.map(|n| n.saturating_sub(1).max(1))
}

use crate::scene::{NnBuild, Scene, SkipMode};
use glam::DVec3;

/// The skip structures a scene's skip mode needs, built on the CPU (for every backend).
#[derive(Debug, Clone)]
pub struct SkipData {
    pub mode: SkipMode,
    pub cells: [u32; 3],
    pub block: Option<BlockGrid>,
    /// MIP with any mode from block on: the per-block bound on s (`BlockMax`) in place of the
    /// TF's structures, which say nothing of a maximum.
    pub mip_max: Option<BlockMax>,
    /// Omni and view: one map; octant: eight, indexed by `octant_of`.
    pub maps: Vec<DistanceMap>,
    /// Wall time of classification plus the structure's build.
    pub build_ms: f64,
}

impl SkipData {
    pub fn build(scene: &Scene) -> SkipData {
        let start = std::time::Instant::now();
        let cells = cell_dims(scene.volume.dims);
        let mut data = SkipData { mode: scene.skip, cells, block: None, mip_max: None, maps: Vec::new(), build_ms: 0.0 };
        let needs = matches!(scene.skip, SkipMode::Block | SkipMode::NnOmni | SkipMode::NnOctant | SkipMode::NnView);
        if needs {
            let vis = classify::classify_with(&scene.volume, scene.window, &classify::VisibleRule::of(scene));
            if scene.mode == crate::scene::Mode::Mip {
                data.mip_max = Some(BlockMax::build(&vis));
                data.build_ms = start.elapsed().as_secs_f64() * 1e3;
                return data;
            }
            match scene.skip {
                SkipMode::Block => data.block = Some(BlockGrid::build(&vis)),
                SkipMode::NnOmni => data.maps.push(match scene.nn_build {
                    NnBuild::Fast | NnBuild::Gpu => DistanceMap::omni(&vis),
                    NnBuild::Thesis => DistanceMap::omni_kd(&vis),
                }),
                SkipMode::NnOctant => data.maps.extend(match scene.nn_build {
                    NnBuild::Fast | NnBuild::Gpu => DistanceMap::octants_exact(&vis),
                    NnBuild::Thesis => DistanceMap::octants(&vis),
                }),
                SkipMode::NnView => {
                    let (axis, half) = view_cone(scene);
                    data.maps.push(DistanceMap::view(&vis, axis, half));
                }
                _ => {}
            }
        }
        data.build_ms = start.elapsed().as_secs_f64() * 1e3;
        data
    }

    /// Build time, for modes that have a structure to build (None for none / ert).
    pub fn structure_build_ms(&self) -> Option<f64> {
        (self.block.is_some() || self.mip_max.is_some() || !self.maps.is_empty()).then_some(self.build_ms)
    }

    /// CPU twin of `skip_to` in wgsl/skip.wgsl: the first sample index >= i that may be
    /// visible, for a ray `o + t d` (world) whose sample i sits at world `p`. (The arguments
    /// are the WGSL function's, one for one, so the twins read alike.) Pre-integrated scenes
    /// ask at segment i's front boundary instead (`p` is there): the structure then clears the
    /// `more` whole segments from p on, not sample i itself and `more` behind it. MIP skips
    /// a block only where the ray's running maximum `max_s` (None: no sample yet) is at or above
    /// the block's bound (`BlockMax`): the samples there cannot raise it.
    #[allow(clippy::too_many_arguments)]
    pub fn skip_to(
        &self,
        scene: &Scene,
        bmin: DVec3,
        bmax: DVec3,
        d: DVec3,
        p: DVec3,
        i: u64,
        n: u64,
        dt: f64,
        max_s: Option<f64>,
    ) -> u64 {
        if scene.mode == crate::scene::Mode::Mip && (self.mip_max.is_none() || max_s.is_none()) {
            return i;
        }
        let dims = scene.volume.dims;
        let nd = DVec3::new(dims[0] as f64, dims[1] as f64, dims[2] as f64);
        let size = bmax - bmin;
        let g = (p - bmin) / size * nd - DVec3::splat(0.5);
        let mut c = [0u32; 3];
        for a in 0..3 {
            let gc = g[a].clamp(0.0, nd[a] - 1.0);
            c[a] = (gc.floor() as u32).min(self.cells[a] - 1);
        }
        let dg = d * nd / size;
        // Samples to the exit of the block of edge `e` cells holding c (of `blocks` per axis), past
        // sample i.
        let block_exit = |e: u32, blocks: [u32; 3]| {
            let b = c.map(|x| x / e);
            let mut t_exit = f64::INFINITY;
            for a in 0..3 {
                let lo = if b[a] == 0 { f64::NEG_INFINITY } else { (b[a] * e) as f64 };
                let hi = if b[a] + 1 >= blocks[a] { f64::INFINITY } else { ((b[a] + 1) * e).min(self.cells[a]) as f64 };
                if dg[a] > 0.0 {
                    t_exit = t_exit.min((hi - g[a]) / dg[a]);
                } else if dg[a] < 0.0 {
                    t_exit = t_exit.min((lo - g[a]) / dg[a]);
                }
            }
            (t_exit / dt - SKIP_EPS_STEPS).floor()
        };
        if let (Some(bm), Some(m)) = (&self.mip_max, max_s) {
            if m < bm.at(c.map(|x| x / MIP_BLOCK_CELLS)) as f64 {
                return i;
            }
            return ((i as f64 + 1.0 + block_exit(MIP_BLOCK_CELLS, bm.blocks).max(0.0)).min(n as f64)) as u64;
        }
        let more = match self.mode {
            SkipMode::Block => {
                let Some(bg) = &self.block else { return i };
                if !bg.is_empty(c.map(|x| x / BLOCK_SIZE)) {
                    return i;
                }
                block_exit(BLOCK_SIZE, bg.blocks)
            }
            SkipMode::NnOmni | SkipMode::NnOctant | SkipMode::NnView => {
                let slot = if self.mode == SkipMode::NnOctant { octant_of(d.to_array()) } else { 0 };
                let Some(map) = self.maps.get(slot) else { return i };
                let dist = map.at(c) as f64;
                if dist == 0.0 {
                    return i;
                }
                ((dist - SKIP_EPS_CELLS) / (dg.length() * dt)).floor()
            }
            _ => return i,
        };
        let own = if scene.integration == crate::scene::Integration::Preintegrated { 0.0 } else { 1.0 };
        let skipped = own + more.max(0.0);
        ((i as f64 + skipped).min(n as f64)) as u64
    }
}

/// Bytes of the structures a GPU backend keeps for `mode` on a volume of `dims` (R8Uint
/// textures: one byte a block or cell per map). Maps are kept at cell resolution: at 1024^3
/// that is 1.07 GB a map, 8.6 GB for the octant maps (no distance is lost to a coarser grid).
pub fn structure_bytes(dims: [u32; 3], mode: SkipMode) -> Vec<(&'static str, u64)> {
    let c = cell_dims(dims);
    let cells = c.iter().map(|&x| x as u64).product::<u64>();
    let blocks = c.iter().map(|&x| x.div_ceil(BLOCK_SIZE) as u64).product::<u64>();
    match mode {
        SkipMode::Block => vec![("skip.blocks", blocks)],
        SkipMode::NnOmni | SkipMode::NnView => vec![("skip.distance", cells)],
        SkipMode::NnOctant => vec![("skip.distance (8 octant maps)", 8 * cells)],
        _ => Vec::new(),
    }
}

/// What a backend's cached skip structures were built from (volume identity, window, TF, mode,
/// and for nn-view the cone of directions the map was built for): both GPU backends rebuild on
/// exactly these changes, and nn-view also when the view's cone leaves the built one
/// ([`cone_holds`]).
#[derive(Clone)]
pub struct SkipKey {
    volume: std::sync::Arc<crate::volume::Volume>,
    window: (u64, u64),
    tf: crate::transfer::TransferFunction,
    mode: SkipMode,
    build: NnBuild,
    /// nn-view: the cone (unit axis in index space, half-angle) of the map, or in a key made
    /// for a scene, of the view.
    view: Option<([f64; 3], f64)>,
    /// Iso mode: the iso values' bits (they, not the TF, decide visibility there); None in
    /// the other modes, whose rule is the TF's opacity.
    iso: Option<Vec<u64>>,
    /// Pre-integrated: classified on the pre-integration table's grid (classify::OpacityBound).
    preint: bool,
    /// MIP: the per-block bound on s (`BlockMax`), not the TF's structures.
    mip: bool,
}

impl SkipKey {
    pub fn of(scene: &Scene) -> SkipKey {
        let view = (scene.skip == SkipMode::NnView).then(|| view_cone(scene));
        SkipKey {
            volume: scene.volume.clone(),
            window: (scene.window.lo.to_bits(), scene.window.hi.to_bits()),
            tf: scene.transfer.clone(),
            mode: scene.skip,
            build: scene.nn_build,
            view,
            iso: (scene.mode == crate::scene::Mode::Iso).then(|| scene.iso.iter().map(|s| s.value.to_bits()).collect()),
            preint: scene.integration == crate::scene::Integration::Preintegrated,
            mip: scene.mode == crate::scene::Mode::Mip,
        }
    }

    /// The key of a map built for the cone `(axis, half)` instead of the scene's own (nn-view).
    pub fn with_built_cone(mut self, cone: ([f64; 3], f64)) -> SkipKey {
        if self.view.is_some() {
            self.view = Some(cone);
        }
        self
    }

    /// Whether structures built for `self` serve a scene whose key is `o`: everything equal,
    /// and for nn-view the scene's cone inside the built one.
    pub fn same(&self, o: &SkipKey) -> bool {
        let view = match (self.view, o.view) {
            (Some(built), Some(now)) => cone_holds(built, now),
            (a, b) => a.is_none() && b.is_none(),
        };
        std::sync::Arc::ptr_eq(&self.volume, &o.volume)
            && self.window == o.window
            // MIP's block bounds do not depend on the TF: a TF edit keeps them.
            && (self.tf == o.tf || (self.mip && o.mip))
            && self.mode == o.mode
            && self.build == o.build
            && view
            && self.iso == o.iso
            && self.preint == o.preint
            && self.mip == o.mip
    }
}

/// Safety margins of `skip_to` (twins of SKIP_EPS_STEPS / SKIP_EPS_CELLS in wgsl/skip.wgsl):
/// f32 rounding on the GPU can only make a skip shorter than the structure allows.
pub const SKIP_EPS_STEPS: f64 = 1e-3;
pub const SKIP_EPS_CELLS: f64 = 1e-2;

/// MIP probes its block bounds after a sample that did not raise the maximum, at most every
/// this many segments (segment i with `i % MIP_PROBE_EVERY == MIP_PROBE_EVERY - 1`; twin of the
/// WGSL and OpenCL constants). Nearly every sample of a MIP ray leaves the maximum as it was,
/// and a probe costs a texel load and the block's exit. (On lavapipe, MIP with block skipping
/// is 2x slower than without whatever the period, 4 or 1024: the README's "MIP skipping".)
pub const MIP_PROBE_EVERY: u64 = 4;

/// How much wider than the view's own cone the GPU builders (wgpu, OpenCL) build nn-view's map,
/// in radians of half-angle (3 degrees): the map then serves every view whose cone stays inside
/// the built one (a camera turn of up to about 3 degrees for an unchanged field of view) without
/// a rebuild.
/// A wider cone gives shorter distances: +0.5-0.7 % samples on the counts scenes (README).
pub const VIEW_CONE_MARGIN: f64 = 3.0 * std::f64::consts::PI / 180.0;

/// The cone a GPU backend builds nn-view's map for: the view's axis, its half-angle plus
/// `margin` (at most pi, the whole sphere).
pub fn built_view_cone(scene: &Scene, margin: f64) -> ([f64; 3], f64) {
    let (axis, half) = view_cone(scene);
    (axis, (half + margin.max(0.0)).min(std::f64::consts::PI))
}

/// Whether the cone `built` (unit axis, half-angle) holds every direction of the cone `now`:
/// the angle between their axes plus `now`'s half-angle at most `built`'s (bit-equal cones
/// always hold, so a map built for the exact cone serves the same view again).
pub fn cone_holds(built: ([f64; 3], f64), now: ([f64; 3], f64)) -> bool {
    if built.0.map(f64::to_bits) == now.0.map(f64::to_bits) && now.1 <= built.1 {
        return true;
    }
    let (a, b) = (DVec3::from_array(built.0).normalize(), DVec3::from_array(now.0).normalize());
    // acos near 1 loses digits: the angle from the chord instead, 2 asin(|a - b| / 2).
    let angle = 2.0 * ((a - b).length() / 2.0).min(1.0).asin();
    angle + now.1 <= built.1
}

/// The view's cone of ray directions in voxel-index space: the unit axis (the view direction)
/// and the largest angle to it of any pixel's ray. For orthographic views the cone is a line.
pub fn view_cone(scene: &Scene) -> ([f64; 3], f64) {
    let dims = scene.volume.dims;
    let (bmin, bmax) = scene.volume.world_box();
    let to_idx = DVec3::new(
        dims[0] as f64 / (bmax[0] - bmin[0]),
        dims[1] as f64 / (bmax[1] - bmin[1]),
        dims[2] as f64 / (bmax[2] - bmin[2]),
    );
    let b = scene.camera.basis();
    let axis = (b.f * to_idx).normalize();
    let mut half: f64 = 0.0;
    if matches!(scene.camera.projection, crate::camera::Projection::Perspective { .. }) {
        // Corner rays bound the frustum, a convex cone, also after the linear map to index space.
        let (w, h) = (scene.width, scene.height);
        for (px, py) in [(0, 0), (w - 1, 0), (0, h - 1), (w - 1, h - 1)] {
            let (_, d) = scene.camera.ray(px, py, w, h);
            let di = (d * to_idx).normalize();
            half = half.max(di.dot(axis).clamp(-1.0, 1.0).acos());
        }
    }
    // A hair wider than measured, so f32 ray directions stay inside.
    (axis.to_array(), half + 1e-4)
}
