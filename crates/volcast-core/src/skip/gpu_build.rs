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

/// How raw voxels become order-preserving integer keys: 8- and 16-bit keys fit 16 bits (a
/// dense threshold table), 32-bit keys are full u32 (the table's steps).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KeyKind {
    U8,
    I8,
    U16,
    I16,
    U32,
    I32,
    F32,
}

impl KeyKind {
    /// The key kind of a volume; None for f64 volumes (64-bit values have no u32 key that
    /// preserves their order; the CPU classifies them).
    pub fn of(data: &VoxelData) -> Option<KeyKind> {
        match data {
            VoxelData::U8(_) => Some(KeyKind::U8),
            VoxelData::I8(_) => Some(KeyKind::I8),
            VoxelData::U16(_) => Some(KeyKind::U16),
            VoxelData::I16(_) => Some(KeyKind::I16),
            VoxelData::U32(_) => Some(KeyKind::U32),
            VoxelData::I32(_) => Some(KeyKind::I32),
            VoxelData::F32(_) => Some(KeyKind::F32),
            VoxelData::F64(_) => None,
        }
    }
    /// Whether keys take 32 bits (two words a cell for min/max, the threshold's steps).
    pub fn wide(self) -> bool {
        matches!(self, KeyKind::U32 | KeyKind::I32 | KeyKind::F32)
    }
    /// The raw voxel value of key `k` (the inverse of the key maps of [`keys_of`] and
    /// [`wide_keys_of`]).
    pub fn raw(self, k: u32) -> f64 {
        match self {
            KeyKind::U8 | KeyKind::U16 | KeyKind::U32 => k as f64,
            KeyKind::I8 => k as f64 - 128.0,
            KeyKind::I16 => k as f64 - 32768.0,
            KeyKind::I32 => (k ^ 0x8000_0000) as i32 as f64,
            KeyKind::F32 => f32::from_bits(if k & 0x8000_0000 != 0 { k & 0x7fff_ffff } else { !k }) as f64,
        }
    }
}

/// The order-preserving key of an f32: the sign-magnitude bits made two's-complement-like
/// (negatives: all bits flipped; positives: the sign bit set). -0 and +0 get neighbouring keys
/// of one value. Volumes hold no NaN or infinity (`Volume::new` refuses them).
#[inline]
pub fn f32_key(x: f32) -> u32 {
    let b = x.to_bits();
    if b & 0x8000_0000 != 0 {
        !b
    } else {
        b | 0x8000_0000
    }
}

/// The 32-bit keys of voxels `range` of a u32, i32 or f32 volume (u32 as it is, i32 with its
/// sign bit flipped, f32 by [`f32_key`]).
pub fn wide_keys_of(data: &VoxelData, range: std::ops::Range<usize>) -> Vec<u32> {
    match data {
        VoxelData::U32(v) => v[range].to_vec(),
        VoxelData::I32(v) => v[range].iter().map(|&x| (x as u32) ^ 0x8000_0000).collect(),
        VoxelData::F32(v) => v[range].iter().map(|&x| f32_key(x)).collect(),
        _ => unreachable!("wide keys only for 32-bit volumes"),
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
        _ => unreachable!("narrow keys only for 8- and 16-bit volumes"),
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

/// Most steps of `H` a 32-bit volume's classification uploads (twin of the kernels' search
/// bound: a binary search over at most this many).
pub const MAX_STEPS: usize = 1024;

/// `H` of the module doc as steps, for 32-bit keys `kmin..=kmax`: `[start, threshold]` pairs,
/// starts increasing from `kmin`; a cell of min key `a` takes the last step whose start is at
/// most `a` and is visible iff its max key is at least the threshold (never where it is
/// NEVER). A threshold of 0 marks a run of keys that are visible on their own (any max
/// works). Err says why not (more than [`MAX_STEPS`] steps, or a visible key decided by a spike
/// inside one TF table bin); the CPU then classifies.
pub fn threshold_steps(
    rule: &VisibleRule,
    window: Window,
    kind: KeyKind,
    kmin: u32,
    kmax: u32,
) -> std::result::Result<Vec<[u32; 2]>, String> {
    let s = |k: u64| window.normalize(kind.raw(k as u32));
    let visible = |a: u64, b: u64| rule.can_be_visible(s(a), s(b));
    let (kmin, kmax) = (kmin as u64, kmax as u64);
    let mut steps: Vec<[u32; 2]> = Vec::new();
    let mut push = |start: u64, t: u32| -> std::result::Result<(), String> {
        if steps.last().is_none_or(|l| l[1] != t) {
            if steps.len() == MAX_STEPS {
                return Err(format!("the TF's threshold has more than {MAX_STEPS} steps over the volume's values"));
            }
            steps.push([start as u32, t]);
        }
        Ok(())
    };
    let mut a = kmin;
    while a <= kmax {
        if visible(a, a) {
            // A key visible on its own: so is every key of its signature (the rule's answer on
            // a one-key range depends on the signature alone, which is monotone in the key).
            let sig = rule
                .point_signature(s(a))
                .ok_or_else(|| format!("value {} is visible through a TF spike inside one table bin", kind.raw(a as u32)))?;
            push(a, 0)?;
            a = last_true(a, kmax, |k| rule.point_signature(s(k)) == Some(sig)) + 1;
            continue;
        }
        if !visible(a, kmax) {
            // No max makes `a` visible, nor any larger min (narrower ranges).
            push(a, NEVER)?;
            break;
        }
        // H(a) > a: the least max that works; the step runs while that max still works.
        let h = first_true(a + 1, kmax, |b| visible(a, b));
        push(a, h as u32)?;
        a = last_true(a, h - 1, |x| visible(x, h)) + 1;
    }
    Ok(steps)
}

/// The least k in `lo..=hi` where `f` holds, given f(hi) and f false then true.
fn first_true(mut lo: u64, mut hi: u64, f: impl Fn(u64) -> bool) -> u64 {
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if f(mid) {
            hi = mid;
        } else {
            lo = mid + 1;
        }
    }
    hi
}

/// The largest k in `lo..=hi` where `f` holds, given f(lo) and f true then false.
fn last_true(mut lo: u64, mut hi: u64, f: impl Fn(u64) -> bool) -> u64 {
    while lo < hi {
        let mid = lo + (hi - lo).div_ceil(2);
        if f(mid) {
            lo = mid;
        } else {
            hi = mid - 1;
        }
    }
    lo
}

/// The visibility of a cell whose min and max key are `a` and `b` under `steps` (the kernels'
/// lookup, for the host's own tests).
pub fn step_visible(steps: &[[u32; 2]], a: u32, b: u32) -> bool {
    let i = steps.partition_point(|s| s[0] <= a).saturating_sub(1);
    let t = steps[i][1];
    t != NEVER && b >= t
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
