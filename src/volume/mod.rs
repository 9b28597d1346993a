//! Scalar volumes: the grid, its voxel type, spacing and value normalisation (model sections 1-2).
//!
//! Loaders live in `raw` and `nrrd`, test and demo volumes in `procedural`. A `Volume` keeps the
//! voxels in their stored type so that the CPU reference interpolates the original values in f64;
//! backends convert to their texture format at upload.

pub mod nrrd;
pub mod procedural;
pub mod raw;

use crate::error::{Error, Result};
use std::path::Path;

/// Voxel element type, as named in NRRD headers and scene files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ScalarType {
    U8,
    I8,
    U16,
    I16,
    U32,
    I32,
    F32,
    F64,
}

impl ScalarType {
    pub fn size(self) -> usize {
        match self {
            ScalarType::U8 | ScalarType::I8 => 1,
            ScalarType::U16 | ScalarType::I16 => 2,
            ScalarType::U32 | ScalarType::I32 | ScalarType::F32 => 4,
            ScalarType::F64 => 8,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            ScalarType::U8 => "u8",
            ScalarType::I8 => "i8",
            ScalarType::U16 => "u16",
            ScalarType::I16 => "i16",
            ScalarType::U32 => "u32",
            ScalarType::I32 => "i32",
            ScalarType::F32 => "f32",
            ScalarType::F64 => "f64",
        }
    }
    /// Parses the scene-file spelling (`u8`, `int16`, `float`, ...).
    pub fn parse(s: &str) -> Option<Self> {
        Some(match s.to_ascii_lowercase().as_str() {
            "u8" | "uint8" | "uchar" => ScalarType::U8,
            "i8" | "int8" | "char" => ScalarType::I8,
            "u16" | "uint16" | "ushort" => ScalarType::U16,
            "i16" | "int16" | "short" => ScalarType::I16,
            "u32" | "uint32" | "uint" => ScalarType::U32,
            "i32" | "int32" | "int" => ScalarType::I32,
            "f32" | "float32" | "float" => ScalarType::F32,
            "f64" | "float64" | "double" => ScalarType::F64,
            _ => return None,
        })
    }
}

/// Byte order of multi-byte voxels on disk.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Endian {
    #[default]
    Little,
    Big,
}

/// The voxels in their stored type, x fastest (`i + nx * (j + ny * k)`).
#[derive(Debug, Clone, PartialEq)]
pub enum VoxelData {
    U8(Vec<u8>),
    I8(Vec<i8>),
    U16(Vec<u16>),
    I16(Vec<i16>),
    U32(Vec<u32>),
    I32(Vec<i32>),
    F32(Vec<f32>),
    F64(Vec<f64>),
}

impl VoxelData {
    pub fn len(&self) -> usize {
        match self {
            VoxelData::U8(v) => v.len(),
            VoxelData::I8(v) => v.len(),
            VoxelData::U16(v) => v.len(),
            VoxelData::I16(v) => v.len(),
            VoxelData::U32(v) => v.len(),
            VoxelData::I32(v) => v.len(),
            VoxelData::F32(v) => v.len(),
            VoxelData::F64(v) => v.len(),
        }
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    pub fn scalar_type(&self) -> ScalarType {
        match self {
            VoxelData::U8(_) => ScalarType::U8,
            VoxelData::I8(_) => ScalarType::I8,
            VoxelData::U16(_) => ScalarType::U16,
            VoxelData::I16(_) => ScalarType::I16,
            VoxelData::U32(_) => ScalarType::U32,
            VoxelData::I32(_) => ScalarType::I32,
            VoxelData::F32(_) => ScalarType::F32,
            VoxelData::F64(_) => ScalarType::F64,
        }
    }
    /// Voxel `idx` as f64 (exact for every stored type).
    #[inline]
    pub fn get(&self, idx: usize) -> f64 {
        match self {
            VoxelData::U8(v) => v[idx] as f64,
            VoxelData::I8(v) => v[idx] as f64,
            VoxelData::U16(v) => v[idx] as f64,
            VoxelData::I16(v) => v[idx] as f64,
            VoxelData::U32(v) => v[idx] as f64,
            VoxelData::I32(v) => v[idx] as f64,
            VoxelData::F32(v) => v[idx] as f64,
            VoxelData::F64(v) => v[idx],
        }
    }
    /// Decodes `bytes` (exactly `n * ty.size()` long) in the given byte order.
    pub fn from_bytes(ty: ScalarType, endian: Endian, bytes: &[u8]) -> VoxelData {
        macro_rules! decode {
            ($t:ty, $variant:ident) => {{
                const N: usize = std::mem::size_of::<$t>();
                VoxelData::$variant(
                    bytes
                        .chunks_exact(N)
                        .map(|c| {
                            let a: [u8; N] = c.try_into().unwrap();
                            match endian {
                                Endian::Little => <$t>::from_le_bytes(a),
                                Endian::Big => <$t>::from_be_bytes(a),
                            }
                        })
                        .collect(),
                )
            }};
        }
        match ty {
            ScalarType::U8 => VoxelData::U8(bytes.to_vec()),
            ScalarType::I8 => VoxelData::I8(bytes.iter().map(|&b| b as i8).collect()),
            ScalarType::U16 => decode!(u16, U16),
            ScalarType::I16 => decode!(i16, I16),
            ScalarType::U32 => decode!(u32, U32),
            ScalarType::I32 => decode!(i32, I32),
            ScalarType::F32 => decode!(f32, F32),
            ScalarType::F64 => decode!(f64, F64),
        }
    }
    /// Index of the first NaN voxel, if any (only float types can hold one).
    pub fn first_nan(&self) -> Option<usize> {
        match self {
            VoxelData::F32(v) => v.iter().position(|x| x.is_nan()),
            VoxelData::F64(v) => v.iter().position(|x| x.is_nan()),
            _ => None,
        }
    }
    /// Replaces NaN voxels by `value` (for scenes that say `nan = <value>`).
    pub fn replace_nan(&mut self, value: f64) {
        match self {
            VoxelData::F32(v) => v.iter_mut().filter(|x| x.is_nan()).for_each(|x| *x = value as f32),
            VoxelData::F64(v) => v.iter_mut().filter(|x| x.is_nan()).for_each(|x| *x = value),
            _ => {}
        }
    }
}

/// The linear map from stored value to `s in [0, 1]` (model section 2), before clamping.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    pub lo: f64,
    pub hi: f64,
}

impl Window {
    /// `s = clamp((v - lo) / (hi - lo), 0, 1)`. A degenerate window (hi == lo, only from a
    /// constant float volume: scenes must give hi > lo) maps every value at or above lo to 1.
    #[inline]
    pub fn normalize(&self, v: f64) -> f64 {
        let (a, b) = self.affine();
        (v * a + b).clamp(0.0, 1.0)
    }
    /// `(a, b)` with `s = clamp(v * a + b, 0, 1)`; the form the shaders evaluate.
    pub fn affine(&self) -> (f64, f64) {
        if self.hi > self.lo {
            let a = 1.0 / (self.hi - self.lo);
            (a, -self.lo * a)
        } else {
            (0.0, 1.0)
        }
    }
}

/// A scalar volume on a regular grid.
#[derive(Debug, Clone)]
pub struct Volume {
    /// Where it came from, for messages and stats (file path or phantom name).
    pub name: String,
    pub dims: [u32; 3],
    pub spacing: [f64; 3],
    pub data: VoxelData,
    /// Data min and max (computed once at construction).
    pub range: [f64; 2],
    /// The window the volume's own format implies when the scene gives none: u8 by 255, u16 by
    /// 65535, procedural volumes [0, 1]; others the data range.
    pub natural_window: Window,
}

impl Volume {
    /// Checks dims, spacing, length and NaNs; `origin` names the file for errors.
    pub fn new(origin: &Path, dims: [u32; 3], spacing: [f64; 3], data: VoxelData) -> Result<Volume> {
        Self::new_with_nan(origin, dims, spacing, data, None)
    }

    /// `new`, but NaN voxels are replaced by `nan` when it is given instead of refused.
    pub fn new_with_nan(
        origin: &Path,
        dims: [u32; 3],
        spacing: [f64; 3],
        mut data: VoxelData,
        nan: Option<f64>,
    ) -> Result<Volume> {
        if let Some(v) = nan {
            if !v.is_finite() {
                return Err(Error::format(origin, format!("nan replacement {v} must be finite")));
            }
            data.replace_nan(v);
        }
        if dims.contains(&0) {
            return Err(Error::format(origin, format!("dims {:?} has a zero axis", dims)));
        }
        if spacing.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(Error::format(origin, format!("spacing {spacing:?}: every axis must be finite and > 0")));
        }
        let n = dims.iter().map(|&d| d as u64).product::<u64>();
        if n != data.len() as u64 {
            return Err(Error::format(
                origin,
                format!(
                    "dims {}x{}x{} need {} voxels but the data holds {}",
                    dims[0],
                    dims[1],
                    dims[2],
                    n,
                    data.len()
                ),
            ));
        }
        if let Some(i) = data.first_nan() {
            let (x, y, z) = unravel(i, dims);
            return Err(Error::format(
                origin,
                format!(
                    "voxel ({x}, {y}, {z}) is NaN; give `nan = <value>` in the scene's [volume] to replace NaNs"
                ),
            ));
        }
        let range = value_range(&data);
        let natural_window = match data.scalar_type() {
            ScalarType::U8 => Window { lo: 0.0, hi: 255.0 },
            ScalarType::U16 => Window { lo: 0.0, hi: 65535.0 },
            _ => Window { lo: range[0], hi: range[1] },
        };
        Ok(Volume { name: origin.display().to_string(), dims, spacing, data, range, natural_window })
    }

    pub fn voxel_count(&self) -> usize {
        self.data.len()
    }

    #[inline]
    pub fn at(&self, i: u32, j: u32, k: u32) -> f64 {
        let [nx, ny, _] = self.dims;
        self.data.get(i as usize + nx as usize * (j as usize + ny as usize * k as usize))
    }

    /// Physical extent `e = dims * spacing`.
    pub fn extent(&self) -> [f64; 3] {
        [
            self.dims[0] as f64 * self.spacing[0],
            self.dims[1] as f64 * self.spacing[1],
            self.dims[2] as f64 * self.spacing[2],
        ]
    }

    /// `scale = 1 / max(e)`: the world box has its longest side 1.
    pub fn world_scale(&self) -> f64 {
        let e = self.extent();
        1.0 / e[0].max(e[1]).max(e[2])
    }

    /// The box in world space, centred on the origin.
    pub fn world_box(&self) -> ([f64; 3], [f64; 3]) {
        let e = self.extent();
        let s = self.world_scale();
        let h = [e[0] * s * 0.5, e[1] * s * 0.5, e[2] * s * 0.5];
        ([-h[0], -h[1], -h[2]], h)
    }

    /// `dref = scale * min(spacing)`: one voxel of the finest axis in world units.
    pub fn reference_length(&self) -> f64 {
        self.world_scale() * self.spacing[0].min(self.spacing[1]).min(self.spacing[2])
    }

    /// Histogram of normalised values over `bins` equal bins of [0, 1].
    pub fn histogram(&self, window: Window, bins: usize) -> Vec<u64> {
        let mut h = vec![0u64; bins.max(1)];
        for i in 0..self.data.len() {
            let s = window.normalize(self.data.get(i));
            let b = ((s * bins as f64) as usize).min(bins - 1);
            h[b] += 1;
        }
        h
    }
}

fn unravel(i: usize, dims: [u32; 3]) -> (usize, usize, usize) {
    let nx = dims[0] as usize;
    let ny = dims[1] as usize;
    (i % nx, (i / nx) % ny, i / (nx * ny))
}

fn value_range(data: &VoxelData) -> [f64; 2] {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for i in 0..data.len() {
        let v = data.get(i);
        lo = lo.min(v);
        hi = hi.max(v);
    }
    [lo, hi]
}

/// Loads a volume file by its extension: `.nrrd` / `.nhdr` as NRRD; anything else needs a raw
/// description, so it is refused here with a hint.
pub fn load(path: &Path) -> Result<Volume> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    match ext.as_str() {
        "nrrd" | "nhdr" => nrrd::load(path),
        _ => Err(Error::format(
            path,
            "not a NRRD file (.nrrd/.nhdr); raw volumes need dims and type: use a scene file with [volume] path, dims, type",
        )),
    }
}
