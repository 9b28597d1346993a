//! The host side both GPU skip-structure builders share (`backend::wgpu::skip_build`, WGSL;
//! `backend::opencl::skip_build`, OpenCL C): the order-preserving integer keys of the raw
//! voxels, the per-TF threshold table `H` that makes the GPU classification an integer test,
//! the saturation and line limits of the transforms, and what a build reads back for tests.
//! The exactness argument is `backend::wgpu::skip_build`'s module doc (README "Skip structures
//! built on the GPU"); both builders follow it kernel for kernel.

use super::classify::VisibleRule;
use crate::scene::{Scene, SkipMode};
use crate::volume::{Volume, VoxelData, Window};
use std::sync::Arc;

/// Longest line of cells the transform's private stack holds (twin of MAX_LINE in
/// wgsl/skip_edt.wgsl and opencl/skip_build.cl).
pub const MAX_LINE: u32 = 1024;
/// Squared distances saturate here (twin of CAP in wgsl/skip_build.wgsl and
/// opencl/skip_build.cl).
pub const CAP: u32 = 255 * 255;
/// A threshold-table entry for a min key that no max key makes visible (twin of NEVER).
pub const NEVER: u32 = u32::MAX;
/// Voxel keys uploaded per min/max dispatch (a z slab).
pub const SLAB_VOXELS: u64 = 16 << 20;

/// How raw voxels become integer keys (all fit 16 bits).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KeyKind {
    U8,
    I8,
    U16,
    I16,
}

impl KeyKind {
    /// The key kind of an 8- or 16-bit volume; None for f32, 32-bit and f64 volumes (2^32
    /// keys: no table; the CPU classifies them).
    pub fn of(data: &VoxelData) -> Option<KeyKind> {
        match data {
            VoxelData::U8(_) => Some(KeyKind::U8),
            VoxelData::I8(_) => Some(KeyKind::I8),
            VoxelData::U16(_) => Some(KeyKind::U16),
            VoxelData::I16(_) => Some(KeyKind::I16),
            _ => None,
        }
    }
    /// The raw voxel value of key `k`.
    pub fn raw(self, k: u32) -> f64 {
        match self {
            KeyKind::U8 | KeyKind::U16 => k as f64,
            KeyKind::I8 => k as f64 - 128.0,
            KeyKind::I16 => k as f64 - 32768.0,
        }
    }
}

/// A volume's key range, as a builder's min/max pass found it (kept across TF changes: min/max
/// runs once per volume).
pub struct MinMax {
    /// The volume it was computed for (compared by identity).
    pub source: Arc<Volume>,
    pub kind: KeyKind,
    pub kmin: u32,
    pub kmax: u32,
}

impl MinMax {
    /// Whether this is `vol`'s (the same volume object, so its min/max need not run again).
    pub fn is_of(&self, vol: &Arc<Volume>) -> bool {
        Arc::ptr_eq(&self.source, vol)
    }
}

/// The keys of voxels `range` (u8 and u16 as they are, i8 and i16 offset by 128 and 32768),
/// as `T` (u32 for WGSL storage, u16 for OpenCL's ushort buffers).
pub fn keys_of<T: From<u16>>(data: &VoxelData, range: std::ops::Range<usize>) -> Vec<T> {
    match data {
        VoxelData::U8(v) => v[range].iter().map(|&x| T::from(x as u16)).collect(),
        VoxelData::I8(v) => v[range].iter().map(|&x| T::from((x as i32 + 128) as u16)).collect(),
        VoxelData::U16(v) => v[range].iter().map(|&x| T::from(x)).collect(),
        VoxelData::I16(v) => v[range].iter().map(|&x| T::from((x as i32 + 32768) as u16)).collect(),
        _ => unreachable!("keys only for 8- and 16-bit volumes"),
    }
}

/// `H` of the module doc, for keys `kmin..=kmax`: entry `a - kmin` is the least max key that
/// makes a cell of min key `a` visible (NEVER when none does).
pub fn threshold_table(rule: &VisibleRule, window: Window, kind: KeyKind, kmin: u32, kmax: u32) -> Vec<u32> {
    let len = (kmax - kmin + 1) as usize;
    let s: Vec<f64> = (kmin..=kmax).map(|k| window.normalize(kind.raw(k))).collect();
    let mut out = vec![NEVER; len];
    let mut b = 0usize;
    for a in 0..len {
        b = b.max(a);
        while b < len && !rule.can_be_visible(s[a], s[b]) {
            b += 1;
        }
        if b == len {
            break;
        }
        out[a] = kmin + b as u32;
    }
    out
}

/// Whether the GPU builders build `scene`'s mode at all (block, nn-omni, nn-octant and
/// nn-view: both have every stage, nn-view's cone march included), and its lines fit the
/// transform's stack; Err says why not (the structures then build on the CPU). Device limits
/// are each builder's own check on top of this.
pub fn check_scene(scene: &Scene) -> std::result::Result<(), String> {
    if !matches!(scene.skip, SkipMode::Block | SkipMode::NnOmni | SkipMode::NnOctant | SkipMode::NnView) {
        return Err(format!("skip mode {} builds on the CPU", scene.skip.name()));
    }
    let c = super::cell_dims(scene.volume.dims);
    if c.iter().any(|&n| n > MAX_LINE) {
        return Err(format!("{c:?} cells: the GPU transform holds lines of at most {MAX_LINE} cells"));
    }
    Ok(())
}

/// A GPU build of a scene's structures, read back: the visibility and the block grid or
/// distance maps as the CPU's `SkipData` holds them (tests compare the two). nn-view's map is
/// built for the view's cone widened by the margin asked for (none: the view's own cone,
/// `skip::view_cone`, as the CPU's is).
pub struct GpuMaps {
    pub visible: Vec<bool>,
    pub block: Option<Vec<u8>>,
    pub maps: Vec<Vec<u8>>,
    pub classified_on_gpu: bool,
    /// nn-view: the cone the map was built for.
    pub cone: Option<([f64; 3], f64)>,
}
