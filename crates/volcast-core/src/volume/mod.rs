//! Scalar volumes: the grid, its voxel type, spacing and value normalisation (model sections 1-2).
//!
//! Loaders live in `raw`, `nrrd`, `nifti`, `dicom`, `metaimage` and `tiff` (docs/FORMATS.md),
//! their shared streaming decoder in `stream`, test and demo volumes in `procedural`. A `Volume` keeps the
//! voxels in their stored type so that the CPU reference interpolates the original values in f64;
//! backends convert to their texture format at upload.

#[cfg(feature = "dicom")]
pub mod dicom;
pub mod dicom_magic;
pub mod metaimage;
pub mod nifti;
pub mod nrrd;
mod open;
pub mod precision;
pub mod procedural;
pub mod raw;
mod stream;
pub mod tiff;

pub use open::{load, open, Format, LoadOptions, NOT_A_VOLUME_DIR};

use crate::error::{Error, Result};
use std::path::Path;

/// Largest volume, in voxels: 2^40 (about 1.1e12, e.g. 16384 x 16384 x 4096), for every source
/// (file headers, raw `dims`, phantoms). It lies within the largest 3-D texture any GPU backend
/// reports (16384 a side, 2^42 texels) and far past any scan (a 2048^3 CT is 2^33), so a size
/// over it is a bogus header or a typo. Checked in u64 before anything is allocated or read; so
/// a volume holds at most `MAX_VOLUME_BYTES`. (A smaller limit would refuse before reading sizes
/// that tests/volume_io.rs wants reported as a size mismatch against the data actually there.)
pub const MAX_VOXELS: u64 = 1 << 40;
/// Largest stored payload: `MAX_VOXELS` of the widest type (f64), 8 TiB. Reading stops at the
/// data's end or one byte past the expected size, whichever comes first, so a short file costs
/// only its own length.
pub const MAX_VOLUME_BYTES: u64 = MAX_VOXELS * 8;

/// Voxel element type, as named in NRRD headers and scene files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize, strum::IntoStaticStr)]
#[strum(serialize_all = "kebab-case")]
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
        self.into()
    }
    /// The smallest and largest finite value the type holds, as f64 (exact for every type).
    pub fn value_range(self) -> (f64, f64) {
        match self {
            ScalarType::U8 => (u8::MIN as f64, u8::MAX as f64),
            ScalarType::I8 => (i8::MIN as f64, i8::MAX as f64),
            ScalarType::U16 => (u16::MIN as f64, u16::MAX as f64),
            ScalarType::I16 => (i16::MIN as f64, i16::MAX as f64),
            ScalarType::U32 => (u32::MIN as f64, u32::MAX as f64),
            ScalarType::I32 => (i32::MIN as f64, i32::MAX as f64),
            ScalarType::F32 => (f32::MIN as f64, f32::MAX as f64),
            ScalarType::F64 => (f64::MIN, f64::MAX),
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
    /// Index of the first NaN or infinite voxel, if any (only float types can hold one).
    pub fn first_non_finite(&self) -> Option<usize> {
        match self {
            VoxelData::F32(v) => v.iter().position(|x| !x.is_finite()),
            VoxelData::F64(v) => v.iter().position(|x| !x.is_finite()),
            _ => None,
        }
    }
    /// Replaces NaN voxels by `value` (infinite ones stay: see `replace_non_finite`).
    pub fn replace_nan(&mut self, value: f64) {
        match self {
            VoxelData::F32(v) => v.iter_mut().filter(|x| x.is_nan()).for_each(|x| *x = value as f32),
            VoxelData::F64(v) => v.iter_mut().filter(|x| x.is_nan()).for_each(|x| *x = value),
            _ => {}
        }
    }
    /// Replaces NaN and +-inf voxels by `value` (for scenes that say `nan = <value>`). The caller
    /// checks that `value` is finite in the type (`Volume::new_with_nan` does).
    pub fn replace_non_finite(&mut self, value: f64) {
        match self {
            VoxelData::F32(v) => v.iter_mut().filter(|x| !x.is_finite()).for_each(|x| *x = value as f32),
            VoxelData::F64(v) => v.iter_mut().filter(|x| !x.is_finite()).for_each(|x| *x = value),
            _ => {}
        }
    }
}

/// The linear map from stored value to `s in [0, 1]` (model section 2), before clamping.
///
/// Its arithmetic never overflows for finite `lo < hi`, even where `hi - lo` does (a window of
/// +-1e308): see `affine`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    pub lo: f64,
    pub hi: f64,
}

impl Window {
    /// `s = clamp((v - lo) / (hi - lo), 0, 1)`. A degenerate window (hi == lo, only from a
    /// constant float volume: scenes must give hi > lo) maps every value to 1. NaN maps to 0,
    /// +-inf to 1 and 0 (a window with a non-finite bound, which only code can build, maps
    /// everything to 0).
    #[inline]
    pub fn normalize(&self, v: f64) -> f64 {
        let (a, b) = self.affine();
        let s = v * a + b;
        if s.is_nan() {
            0.0
        } else {
            s.clamp(0.0, 1.0)
        }
    }
    /// `(a, b)` with `s = clamp(v * a + b, 0, 1)`; the form the shaders evaluate. Both are finite
    /// for every window: `a = 1 / (hi - lo)`, from the halves `0.5 / (hi/2 - lo/2)` where
    /// `hi - lo` overflows, and `f64::MAX` where `1 / (hi - lo)` would (a window narrower than
    /// 1 / f64::MAX is taken as that wide); `b = -lo * a`, at most 2^53 in magnitude.
    pub fn affine(&self) -> (f64, f64) {
        let (lo, hi) = (self.lo, self.hi);
        if !(lo.is_finite() && hi.is_finite()) {
            return (0.0, 0.0);
        }
        if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
            return (0.0, 1.0);
        }
        let span = hi - lo;
        let a = if !span.is_finite() {
            0.5 / (hi / 2.0 - lo / 2.0)
        } else if (1.0 / span).is_finite() {
            1.0 / span
        } else {
            f64::MAX
        };
        (a, -lo * a)
    }
    /// Finite bounds with `lo < hi`: what scenes require of an explicit window.
    pub fn is_valid(&self) -> bool {
        self.lo.is_finite() && self.hi.is_finite() && self.hi > self.lo
    }
    /// `(hi - lo) / 2`, which cannot overflow.
    fn half_span(&self) -> f64 {
        self.hi / 2.0 - self.lo / 2.0
    }
}

/// Upload texels are clamped to +-2^64 (in units of the upload window's span): finite in f32,
/// and a sum of eight of them, or one times the shader's rescale factor (at most
/// `UPLOAD_SPAN_RATIO`), stays finite too. A sample that takes a clamped texel with a weight
/// above 2^-60 lies far outside the window either way, so clamping changes no image.
pub const TEXEL_LIMIT: f64 = 18446744073709551616.0;

/// The GPU backends upload a volume normalised by its data range unless the data range is more
/// than this many times wider than the window in force: then f32 texels of the data range would
/// keep fewer than 14 of their 24 bits across the window (s would be off by up to 2^-14), and
/// the window itself is the upload window.
pub const UPLOAD_SPAN_RATIO: f64 = 1024.0;

/// How the GPU backends store a volume as f32 texels (all types but unorm u8 / u16): `texel =
/// (v - lo) * inv`, clamped to +-`TEXEL_LIMIT`, and `raw = texel * scale + lo` (the texel
/// affine the shaders undo). Values inside the upload window map into [0, 1], or [0, 2] where
/// the window's span overflows f64 (then `scale` is the half span).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TexelMap {
    pub lo: f64,
    inv: f64,
    /// 1 for the plain form, 2 for the halves form (`texel = (v/2 - lo/2) * inv`).
    halves: bool,
    pub scale: f64,
}

impl TexelMap {
    /// The map for upload window `w` (finite bounds; a degenerate one maps everything to 0).
    pub fn of(w: Window) -> TexelMap {
        let span = w.hi - w.lo;
        if w.hi.partial_cmp(&w.lo) != Some(std::cmp::Ordering::Greater) || !w.lo.is_finite() || !w.hi.is_finite() {
            let lo = if w.lo.is_finite() { w.lo } else { 0.0 };
            return TexelMap { lo, inv: 0.0, halves: false, scale: 0.0 };
        }
        if !span.is_finite() {
            let half = w.half_span();
            return TexelMap { lo: w.lo, inv: 2.0 / half, halves: true, scale: half };
        }
        let inv = 1.0 / span;
        if inv.is_finite() {
            TexelMap { lo: w.lo, inv, halves: false, scale: span }
        } else {
            TexelMap { lo: w.lo, inv: f64::MAX, halves: false, scale: 1.0 / f64::MAX }
        }
    }
    /// The f32 texel of stored value `v`; NaN (only in a volume built by hand) goes up as
    /// `-TEXEL_LIMIT`, far below any window, as the CPU reference's NaN samples map to s = 0.
    #[inline]
    pub fn texel(&self, v: f64) -> f32 {
        let t = if self.halves { (v / 2.0 - self.lo / 2.0) * self.inv } else { (v - self.lo) * self.inv };
        if t.is_nan() {
            -TEXEL_LIMIT as f32
        } else {
            t.clamp(-TEXEL_LIMIT, TEXEL_LIMIT) as f32
        }
    }
    /// `(scale, lo)`: `raw = texel * scale + lo`.
    pub fn affine(&self) -> (f64, f64) {
        (self.scale, self.lo)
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
    /// The file format's own facts for `volcast info` (orientation, series UID, frame count,
    /// rescale...), as (label, value) in print order; empty for NRRD, raw and phantoms.
    pub facts: Vec<(String, String)>,
    /// Set by `precision::store`: the values are s already rounded to this format, which the
    /// GPU uploads use (f16 and f32 hold s itself; u8 and u16 are their own types).
    pub stored_as: Option<precision::Precision>,
    /// The display window the file itself recommends (DICOM Window Center/Width, in the values
    /// as loaded, i.e. after Rescale Slope/Intercept); the automatic scene's first choice.
    pub display_window: Option<Window>,
    /// The patient direction of each index axis (columns i, j, k; unit vectors in DICOM's LPS+
    /// frame, NIfTI's RAS+ converted) where the file gives its orientation; the automatic
    /// scene's camera looks from anterior with superior up (docs/AUTO_SCENE.md).
    pub patient_axes: Option<[[f64; 3]; 3]>,
}

impl Volume {
    /// Checks dims, spacing, size, length and non-finite voxels; `origin` names the file for errors.
    pub fn new(origin: &Path, dims: [u32; 3], spacing: [f64; 3], data: VoxelData) -> Result<Volume> {
        Self::new_with_nan(origin, dims, spacing, data, None)
    }

    /// `new`, but NaN and +-inf voxels are replaced by `nan` when it is given instead of refused;
    /// `nan` must be finite and within the voxel type's range.
    pub fn new_with_nan(
        origin: &Path,
        dims: [u32; 3],
        spacing: [f64; 3],
        mut data: VoxelData,
        nan: Option<f64>,
    ) -> Result<Volume> {
        let ty = data.scalar_type();
        if let Some(v) = nan {
            check_replacement(origin, v, ty)?;
            data.replace_non_finite(v);
        }
        check_dims_and_spacing(origin, dims, spacing)?;
        let n = voxel_count(origin, dims, ty)?;
        if n != data.len() as u64 {
            return Err(Error::format(
                origin,
                format!("dims {}x{}x{} need {} voxels but the data holds {}", dims[0], dims[1], dims[2], n, data.len()),
            ));
        }
        if let Some(i) = data.first_non_finite() {
            let (x, y, z) = unravel(i, dims);
            let v = data.get(i);
            let what = if v.is_nan() {
                "NaN".to_string()
            } else {
                let sign = if v > 0.0 { "+" } else { "-" };
                match ty {
                    ScalarType::F32 => format!("{sign}inf (a float holds at most +-{:e})", f32::MAX),
                    _ => format!("{sign}inf"),
                }
            };
            return Err(Error::format(
                origin,
                format!(
                    "voxel ({x}, {y}, {z}) is {what}; give `nan = <value>` in the scene's [volume] to replace NaN and +-inf voxels"
                ),
            ));
        }
        let range = value_range(&data);
        let natural_window = match data.scalar_type() {
            ScalarType::U8 => Window { lo: 0.0, hi: 255.0 },
            ScalarType::U16 => Window { lo: 0.0, hi: 65535.0 },
            _ => Window { lo: range[0], hi: range[1] },
        };
        Ok(Volume {
            name: origin.display().to_string(),
            dims,
            spacing,
            data,
            range,
            natural_window,
            facts: Vec::new(),
            stored_as: None,
            display_window: None,
            patient_axes: None,
        })
    }

    /// The window the GPU backends normalise f32 texels by when `in_force` is the window in
    /// force: the data range, unless it is not finite (a volume built by hand) or more than
    /// `UPLOAD_SPAN_RATIO` times wider than `in_force` (an outlier such as a replaced NaN far
    /// from the data), where f32 texels of the data range could not tell the window's values
    /// apart; then `in_force` itself. The data range keeps the upload independent of the window
    /// for every ordinary scene, so that changing the window needs no new upload.
    pub fn upload_window(&self, in_force: Window) -> Window {
        let range = Window { lo: self.range[0], hi: self.range[1] };
        let range_ok = range.lo.is_finite() && range.hi.is_finite();
        if !in_force.is_valid() {
            return if range_ok { range } else { Window { lo: 0.0, hi: 1.0 } };
        }
        if range_ok && range.half_span() <= UPLOAD_SPAN_RATIO * in_force.half_span() {
            range
        } else {
            in_force
        }
    }

    /// Every voxel as an f32 texel of `map`, in storage order.
    pub fn texels(&self, map: &TexelMap) -> Vec<f32> {
        (0..self.data.len()).map(|i| map.texel(self.data.get(i))).collect()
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
        [self.dims[0] as f64 * self.spacing[0], self.dims[1] as f64 * self.spacing[1], self.dims[2] as f64 * self.spacing[2]]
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
        let bins = bins.max(1);
        let mut h = vec![0u64; bins];
        for i in 0..self.data.len() {
            let s = window.normalize(self.data.get(i));
            let b = ((s * bins as f64) as usize).min(bins - 1);
            h[b] += 1;
        }
        h
    }
}

/// The voxel count of `dims` in checked u64 arithmetic, refused past `MAX_VOXELS` (or where the
/// stored bytes do not fit this machine's address space) before anything is allocated or read.
pub fn voxel_count(origin: &Path, dims: [u32; 3], ty: ScalarType) -> Result<u64> {
    let n = dims.iter().try_fold(1u64, |acc, &d| acc.checked_mul(d as u64));
    let dims_s = format!("{}x{}x{}", dims[0], dims[1], dims[2]);
    match n {
        Some(n) if n <= MAX_VOXELS => {
            let bytes = n * ty.size() as u64;
            if usize::try_from(bytes).is_err() {
                return Err(Error::format(
                    origin,
                    format!("dims {dims_s} of {} is too large: {bytes} bytes do not fit this machine's memory", ty.name()),
                ));
            }
            Ok(n)
        }
        Some(n) => Err(Error::format(
            origin,
            format!("dims {dims_s} of {} is too large: {n} voxels, over the limit of {MAX_VOXELS} (2^40)", ty.name()),
        )),
        None => Err(Error::format(
            origin,
            format!("dims {dims_s} of {} is too large: over 2^64 voxels (the limit is {MAX_VOXELS}, 2^40)", ty.name()),
        )),
    }
}

/// `voxel_count * ty.size()`: the bytes of the stored voxels, checked the same way.
pub fn volume_bytes(origin: &Path, dims: [u32; 3], ty: ScalarType) -> Result<usize> {
    // In range by `voxel_count`'s check.
    Ok(voxel_count(origin, dims, ty)? as usize * ty.size())
}

/// Zero axes, bad spacing, and an extent `dims * spacing` that overflows or vanishes in f64 (the
/// world box is the extent over its longest side): refused before any data are read.
pub fn check_dims_and_spacing(origin: &Path, dims: [u32; 3], spacing: [f64; 3]) -> Result<()> {
    if dims.contains(&0) {
        return Err(Error::format(origin, format!("dims {:?} has a zero axis", dims)));
    }
    if let Some(bad) = spacing.iter().find(|s| !(s.is_finite() && **s > 0.0)) {
        return Err(Error::format(origin, format!("spacing {:?} must be finite and > 0 (found {bad})", spacing)));
    }
    let e = [dims[0] as f64 * spacing[0], dims[1] as f64 * spacing[1], dims[2] as f64 * spacing[2]];
    let longest = e[0].max(e[1]).max(e[2]);
    if !longest.is_finite() || !(1.0 / longest).is_normal() {
        return Err(Error::format(
            origin,
            format!("spacing {spacing:?} with dims {dims:?} gives an extent of {e:?}, which f64 cannot scale to the unit box"),
        ));
    }
    Ok(())
}

/// A `nan = <value>` replacement must be finite and a value of the voxel type.
fn check_replacement(origin: &Path, v: f64, ty: ScalarType) -> Result<()> {
    let (lo, hi) = ty.value_range();
    if !v.is_finite() {
        return Err(Error::format(origin, format!("nan replacement {v} must be finite")));
    }
    if v < lo || v > hi {
        let range = match ty {
            ScalarType::F32 | ScalarType::F64 => format!("+-{hi:e}"),
            _ => format!("{lo} ..= {hi}"),
        };
        return Err(Error::format(origin, format!("nan replacement {v} is outside the range of {} ({range})", ty.name())));
    }
    Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ordinary_windows_keep_the_plain_map_bit_for_bit() {
        for (lo, hi) in [(0.0, 1.0), (-1024.0, 3071.0), (0.3, 0.7), (1e6, 1e6 + 3.0)] {
            let w = Window { lo, hi };
            let a = 1.0 / (hi - lo);
            assert_eq!(w.affine(), (a, -lo * a));
            let m = TexelMap::of(w);
            assert_eq!(m.affine(), (hi - lo, lo));
            let v = lo * 0.25 + hi * 0.75;
            assert_eq!(m.texel(v), ((v - lo) * (1.0 / (hi - lo))) as f32);
        }
    }

    #[test]
    fn windows_whose_span_overflows_map_without_overflow() {
        let w = Window { lo: -1e308, hi: 1e308 };
        let (a, b) = w.affine();
        assert!(a.is_finite() && a > 0.0 && b.is_finite());
        assert_eq!(w.normalize(-1e308), 0.0);
        assert!((w.normalize(0.0) - 0.5).abs() < 1e-12);
        assert!((w.normalize(1e308) - 1.0).abs() < 1e-12);
        assert!((w.normalize(5e307) - 0.75).abs() < 1e-12);
        let m = TexelMap::of(w);
        let (ta, tb) = m.affine();
        assert!(ta.is_finite() && tb.is_finite());
        // The shaders' composition: s = texel * (ta * a) + (tb * a + b).
        for v in [-1e308, -3e307, 0.0, 7e307, 1e308] {
            let s = m.texel(v) as f64 * (ta * a) + (tb * a + b);
            assert!((s - w.normalize(v)).abs() < 1e-6, "{v}: {s}");
        }
    }

    #[test]
    fn tiny_and_non_finite_windows_stay_finite() {
        let w = Window { lo: 0.0, hi: 1e-310 };
        let (a, b) = w.affine();
        assert!(a.is_finite() && b.is_finite());
        assert_eq!(w.normalize(1.0), 1.0);
        assert_eq!(w.normalize(-1.0), 0.0);
        assert_eq!(w.normalize(f64::NAN), 0.0);
        let m = TexelMap::of(w);
        assert!(m.affine().0.is_finite() && m.texel(1e-310).is_finite());
        for w in [Window { lo: 0.0, hi: f64::INFINITY }, Window { lo: f64::NAN, hi: 1.0 }] {
            let (a, b) = w.affine();
            assert!(a.is_finite() && b.is_finite(), "{w:?}");
            assert!(TexelMap::of(w).texel(0.5).is_finite());
        }
    }

    #[test]
    fn texels_are_clamped_finite() {
        let m = TexelMap::of(Window { lo: 0.0, hi: 1.0 });
        assert_eq!(m.texel(f64::INFINITY), TEXEL_LIMIT as f32);
        assert_eq!(m.texel(f64::NEG_INFINITY), -TEXEL_LIMIT as f32);
        assert_eq!(m.texel(f64::NAN), -TEXEL_LIMIT as f32);
        assert_eq!(m.texel(1e300), TEXEL_LIMIT as f32);
    }

    #[test]
    fn upload_window_is_the_data_range_unless_an_outlier_widens_it() {
        let mut data = vec![0.25f32; 8];
        data[7] = 0.75;
        let v = Volume::new(Path::new("v"), [2, 2, 2], [1.0; 3], VoxelData::F32(data.clone())).unwrap();
        let range = Window { lo: 0.25, hi: 0.75 };
        assert_eq!(v.upload_window(Window { lo: 0.0, hi: 1.0 }), range);
        assert_eq!(v.upload_window(Window { lo: 0.4, hi: 0.5 }), range);
        data[0] = -1e30;
        let v = Volume::new(Path::new("v"), [2, 2, 2], [1.0; 3], VoxelData::F32(data)).unwrap();
        assert_eq!(v.upload_window(Window { lo: 0.0, hi: 1.0 }), Window { lo: 0.0, hi: 1.0 });
    }
}
