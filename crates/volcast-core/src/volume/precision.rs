//! The volume in its stored precision (`[render] precision`, docs/ACCURACY.md section 4): the
//! normalisation of model section 2 applied in f64, then the value quantised to the format.
//!
//! The stored volume replaces the scene's volume for every backend (`Scene::with_precision`),
//! so the CPU reference renders exactly the values the GPUs hold, the skip structures are built
//! on them (a rounded value can leave its cell's old [min, max]), and a GPU upload only has to
//! put them in the format `stored_as` names.

use super::{Volume, VoxelData, Window};
use crate::error::Result;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The format the volume is stored in on the GPU (and, for the reference, the values it holds):
/// docs/ACCURACY.md section 4.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default, clap::ValueEnum, strum::IntoStaticStr)]
#[strum(serialize_all = "kebab-case")]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// As loaded: u8 as r8unorm, u16 as r16unorm, every other type as f32 of the upload window.
    #[default]
    Native,
    /// `round(255 s)` of the normalised value s (model 2), as r8unorm: 1 byte a voxel.
    U8,
    /// `round(65535 s)`, as r16unorm: 2 bytes a voxel.
    U16,
    /// s (not clamped) rounded to IEEE half, as r16float: 2 bytes a voxel.
    F16,
    /// s (not clamped) in f32, as r32float: 4 bytes a voxel.
    F32,
}

impl Precision {
    pub const ALL: [Precision; 5] = [Precision::Native, Precision::U8, Precision::U16, Precision::F16, Precision::F32];
    pub fn name(self) -> &'static str {
        self.into()
    }
}

/// Largest magnitude an IEEE half holds: s beyond it (a window far inside the data) is clamped
/// there; such a value lies far outside [0, 1], where the window clamps it anyway.
const F16_MAX: f64 = 65504.0;

/// `vol` stored at `p` for a scene whose window in force is `window`: the stored volume and
/// the window that normalises it (None for `Native`: the volume as it is).
pub fn store(vol: &Volume, window: Window, p: Precision) -> Result<Option<(Volume, Window)>> {
    let origin = Path::new(&vol.name);
    let n = vol.data.len();
    let s_clamped = |i: usize| window.normalize(vol.data.get(i));
    let (a, b) = window.affine();
    // Unclamped s for the float formats: the window still clamps after interpolation, as the
    // model has it. A NaN voxel (only in a volume built in code) maps to s = 0 as normalize does.
    let s_free = |i: usize| {
        let s = vol.data.get(i) * a + b;
        if s.is_nan() {
            0.0
        } else {
            s.clamp(-F16_MAX, F16_MAX)
        }
    };
    let (data, win) = match p {
        Precision::Native => return Ok(None),
        Precision::U8 => {
            (VoxelData::U8((0..n).map(|i| (s_clamped(i) * 255.0).round() as u8).collect()), Window { lo: 0.0, hi: 255.0 })
        }
        Precision::U16 => {
            (VoxelData::U16((0..n).map(|i| (s_clamped(i) * 65535.0).round() as u16).collect()), Window { lo: 0.0, hi: 65535.0 })
        }
        Precision::F16 => {
            (VoxelData::F32((0..n).map(|i| half::f16::from_f64(s_free(i)).to_f32()).collect()), Window { lo: 0.0, hi: 1.0 })
        }
        Precision::F32 => (VoxelData::F32((0..n).map(|i| s_free(i) as f32).collect()), Window { lo: 0.0, hi: 1.0 }),
    };
    let mut out = Volume::new(origin, vol.dims, vol.spacing, data)?;
    out.name = vol.name.clone();
    out.facts = vol.facts.clone();
    out.facts.push(("stored as".into(), format!("{} ({} bytes a voxel)", p.name(), bytes_per_voxel(p, vol))));
    out.stored_as = Some(p);
    Ok(Some((out, win)))
}

/// Bytes a voxel takes on the GPU at precision `p` (native: by the loaded type, as
/// backend::wgpu::upload stores it: u8 1, u16 2 where r16unorm exists, every other type 4).
pub fn bytes_per_voxel(p: Precision, vol: &Volume) -> usize {
    match p {
        Precision::U8 => 1,
        Precision::U16 | Precision::F16 => 2,
        Precision::F32 => 4,
        Precision::Native => match vol.stored_as {
            Some(q) if q != Precision::Native => bytes_per_voxel(q, vol),
            _ => match vol.data {
                VoxelData::U8(_) => 1,
                VoxelData::U16(_) => 2,
                _ => 4,
            },
        },
    }
}

/// The texels of a volume stored at f16 or f32 (`stored_as`): s itself, which the GPUs upload
/// as they are (texel affine `(1, 0)`, no upload window); None for every other volume.
pub fn stored_float_texels(vol: &Volume) -> Option<Vec<f32>> {
    match (vol.stored_as, &vol.data) {
        (Some(Precision::F16 | Precision::F32), VoxelData::F32(v)) => Some(v.clone()),
        _ => None,
    }
}
