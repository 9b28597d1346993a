//! Voxel keys and the classification's threshold table for the GPU skip build (skip_build.rs's
//! module doc says why they make the GPU's classification the CPU's bit for bit).

use crate::skip::classify::VisibleRule;
use crate::volume::{VoxelData, Window};

/// Marks a min key that no max key makes visible (twin of NEVER in wgsl/skip_build.wgsl).
pub(super) const NEVER: u32 = u32::MAX;

/// How raw voxels become u32 keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum KeyKind {
    U8,
    I8,
    U16,
    I16,
}

impl KeyKind {
    pub(super) fn of(data: &VoxelData) -> Option<KeyKind> {
        match data {
            VoxelData::U8(_) => Some(KeyKind::U8),
            VoxelData::I8(_) => Some(KeyKind::I8),
            VoxelData::U16(_) => Some(KeyKind::U16),
            VoxelData::I16(_) => Some(KeyKind::I16),
            _ => None,
        }
    }
    fn raw(self, k: u32) -> f64 {
        match self {
            KeyKind::U8 | KeyKind::U16 => k as f64,
            KeyKind::I8 => k as f64 - 128.0,
            KeyKind::I16 => k as f64 - 32768.0,
        }
    }
}

pub(super) fn keys_of(data: &VoxelData, range: std::ops::Range<usize>) -> Vec<u32> {
    match data {
        VoxelData::U8(v) => v[range].iter().map(|&x| x as u32).collect(),
        VoxelData::I8(v) => v[range].iter().map(|&x| (x as i32 + 128) as u32).collect(),
        VoxelData::U16(v) => v[range].iter().map(|&x| x as u32).collect(),
        VoxelData::I16(v) => v[range].iter().map(|&x| (x as i32 + 32768) as u32).collect(),
        _ => unreachable!("keys only for 8- and 16-bit volumes"),
    }
}

/// `H` of the module doc, for keys `kmin..=kmax`: entry `a - kmin` is the least max key that
/// makes a cell of min key `a` visible (NEVER when none does).
pub(super) fn threshold_table(rule: &VisibleRule, window: Window, kind: KeyKind, kmin: u32, kmax: u32) -> Vec<u32> {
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
