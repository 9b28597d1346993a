//! Streaming voxel decoding for the NIfTI, MetaImage, DICOM and TIFF loaders: voxels go from the
//! file (or a decoder's slice) straight into the one output vector, chunk by chunk, with the
//! format's rescale applied on the way, so that a volume is never held twice.

use super::{Endian, ScalarType, VoxelData};
use crate::error::{Error, Result};
use std::io::{self, Read};
use std::path::Path;

/// Bytes read per chunk: large enough for full-speed reads, small beside any volume.
const CHUNK_BYTES: usize = 1 << 20;

/// `value * slope + inter`: NIfTI `scl_slope`/`scl_inter`, DICOM Rescale Slope/Intercept (or
/// Dose Grid Scaling).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Rescale {
    pub slope: f64,
    pub inter: f64,
}

impl Rescale {
    /// None for the identity: the voxels keep their stored type.
    pub fn non_identity(slope: f64, inter: f64) -> Option<Rescale> {
        (slope != 1.0 || inter != 0.0).then_some(Rescale { slope, inter })
    }
}

/// The type rescaled voxels are stored as: f32 for sources of up to 16 bits and f32 (their
/// rescaled values keep every bit of the source in f32's 24), f64 for 32-bit integers and f64.
pub(crate) fn rescaled_type(src: ScalarType) -> ScalarType {
    match src {
        ScalarType::U8 | ScalarType::I8 | ScalarType::U16 | ScalarType::I16 | ScalarType::F32 => ScalarType::F32,
        ScalarType::U32 | ScalarType::I32 | ScalarType::F64 => ScalarType::F64,
    }
}

/// One stored element type: decoded from its bytes and pushed into its own `VoxelData` variant.
trait Sample: Copy {
    const N: usize;
    fn decode(c: &[u8], e: Endian) -> Self;
    fn to_f64(self) -> f64;
    fn extend_into(data: &mut VoxelData, it: impl Iterator<Item = Self>);
}

macro_rules! sample {
    ($t:ty, $variant:ident) => {
        impl Sample for $t {
            const N: usize = std::mem::size_of::<$t>();
            #[inline]
            fn decode(c: &[u8], e: Endian) -> Self {
                // `c` comes from chunks_exact(N): always N bytes.
                let mut a = [0u8; std::mem::size_of::<$t>()];
                a.copy_from_slice(c);
                match e {
                    Endian::Little => <$t>::from_le_bytes(a),
                    Endian::Big => <$t>::from_be_bytes(a),
                }
            }
            #[inline]
            fn to_f64(self) -> f64 {
                self as f64
            }
            fn extend_into(data: &mut VoxelData, it: impl Iterator<Item = Self>) {
                if let VoxelData::$variant(v) = data {
                    v.extend(it);
                }
            }
        }
    };
}
sample!(u8, U8);
sample!(i8, I8);
sample!(u16, U16);
sample!(i16, I16);
sample!(u32, U32);
sample!(i32, I32);
sample!(f32, F32);
sample!(f64, F64);

/// The output vector of one volume: reserved once for all `n` voxels (fallibly), then filled
/// from byte slices in the source type and byte order.
pub(crate) struct Builder {
    data: VoxelData,
    src: ScalarType,
    endian: Endian,
    rescale: Option<Rescale>,
    n: usize,
}

impl Builder {
    /// `n` must have passed `volume::voxel_count` (the caller checks dims before reading).
    pub fn new(path: &Path, src: ScalarType, endian: Endian, n: usize, rescale: Option<Rescale>) -> Result<Builder> {
        let out = if rescale.is_some() { rescaled_type(src) } else { src };
        macro_rules! reserve {
            ($variant:ident) => {{
                let mut v = Vec::new();
                v.try_reserve_exact(n)
                    .map_err(|_| Error::format(path, format!("cannot allocate memory for {n} voxels of {}", out.name())))?;
                VoxelData::$variant(v)
            }};
        }
        let data = match out {
            ScalarType::U8 => reserve!(U8),
            ScalarType::I8 => reserve!(I8),
            ScalarType::U16 => reserve!(U16),
            ScalarType::I16 => reserve!(I16),
            ScalarType::U32 => reserve!(U32),
            ScalarType::I32 => reserve!(I32),
            ScalarType::F32 => reserve!(F32),
            ScalarType::F64 => reserve!(F64),
        };
        Ok(Builder { data, src, endian, rescale, n })
    }

    /// The rescale of the voxels pushed from now on (a DICOM series may rescale each slice
    /// differently); only for a builder made with a rescale, whose output is already float.
    #[cfg_attr(not(feature = "dicom"), allow(dead_code))]
    pub fn set_rescale(&mut self, r: Rescale) {
        if self.rescale.is_some() {
            self.rescale = Some(r);
        }
    }

    /// Voxels pushed so far.
    pub fn len(&self) -> usize {
        self.data.len()
    }

    /// Appends the whole elements of `bytes` (a trailing partial element is the caller's to
    /// keep); voxels past `n` are dropped, so a long source cannot grow the vector.
    pub fn push_bytes(&mut self, bytes: &[u8]) {
        let room = self.n - self.data.len();
        let take = (bytes.len() / self.src.size()).min(room) * self.src.size();
        let bytes = &bytes[..take];
        match self.src {
            ScalarType::U8 => self.extend(bytes.iter().copied()),
            ScalarType::I8 => self.extend(bytes.iter().map(|&b| b as i8)),
            ScalarType::U16 => self.extend_decoded::<u16>(bytes),
            ScalarType::I16 => self.extend_decoded::<i16>(bytes),
            ScalarType::U32 => self.extend_decoded::<u32>(bytes),
            ScalarType::I32 => self.extend_decoded::<i32>(bytes),
            ScalarType::F32 => self.extend_decoded::<f32>(bytes),
            ScalarType::F64 => self.extend_decoded::<f64>(bytes),
        }
    }

    fn extend_decoded<T: Sample>(&mut self, bytes: &[u8]) {
        let e = self.endian;
        self.extend(bytes.chunks_exact(T::N).map(|c| T::decode(c, e)));
    }

    fn extend<T: Sample>(&mut self, it: impl Iterator<Item = T>) {
        match (&mut self.data, self.rescale) {
            (VoxelData::F32(v), Some(r)) => v.extend(it.map(|x| (x.to_f64() * r.slope + r.inter) as f32)),
            (VoxelData::F64(v), Some(r)) => v.extend(it.map(|x| x.to_f64() * r.slope + r.inter)),
            (data, _) => T::extend_into(data, it),
        }
    }

    /// The voxels, once all `n` have arrived; `what` says where the rest were expected.
    pub fn finish(self, path: &Path, what: &str) -> Result<VoxelData> {
        if self.data.len() != self.n {
            return Err(Error::format(path, format!("{what}: {} of the {} voxels were read", self.data.len(), self.n)));
        }
        Ok(self.data)
    }
}

/// Reads `n` voxels of `src` from `reader` in chunks into one vector; a source that ends early
/// is an error naming `path`, the bytes found and the bytes expected. `gzip` only words the
/// error of a corrupt stream.
pub(crate) fn read_voxels<R: Read>(
    path: &Path,
    reader: &mut R,
    src: ScalarType,
    endian: Endian,
    n: usize,
    rescale: Option<Rescale>,
    gzip: bool,
) -> Result<VoxelData> {
    let mut b = Builder::new(path, src, endian, n, rescale)?;
    let expected = n as u64 * src.size() as u64;
    let size = src.size();
    let mut buf = vec![0u8; CHUNK_BYTES.min(n.saturating_mul(size)).max(size)];
    // `carry` bytes of a partial element stay at the front of `buf` between reads.
    let mut carry = 0usize;
    let mut total = 0u64;
    while b.len() < n {
        let want = (buf.len() - carry).min((expected - total) as usize);
        let got = match reader.read(&mut buf[carry..carry + want]) {
            Ok(0) => {
                let gz = if gzip { " (decompressed)" } else { "" };
                return Err(Error::format(
                    path,
                    format!("data ends after {total} of the {expected} bytes of voxel data{gz}: the file is truncated"),
                ));
            }
            Ok(k) => k,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            Err(e) if gzip => {
                return Err(Error::format(
                    path,
                    format!("gzip stream is truncated or corrupt after {total} of the {expected} bytes of voxel data: {e}"),
                ))
            }
            Err(e) => return Err(Error::io(path, e)),
        };
        total += got as u64;
        let have = carry + got;
        let whole = have / size * size;
        b.push_bytes(&buf[..whole]);
        buf.copy_within(whole..have, 0);
        carry = have - whole;
    }
    b.finish(path, "voxel data")
}

/// Skips `count` bytes of `reader` (a frame before the one wanted, a header's padding); an end
/// inside them is an error saying what was being skipped.
pub(crate) fn skip<R: Read>(path: &Path, reader: &mut R, count: u64, what: &str) -> Result<()> {
    let skipped = io::copy(&mut reader.take(count), &mut io::sink())
        .map_err(|e| Error::format(path, format!("cannot read {what}: {e}")))?;
    if skipped < count {
        return Err(Error::format(path, format!("file ends {skipped} bytes into the {count} bytes of {what}")));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_split_inside_an_element_decode_whole() {
        // A reader returning 3 bytes at a time splits every u16 pair across reads.
        struct Trickle<'a>(&'a [u8]);
        impl Read for Trickle<'_> {
            fn read(&mut self, out: &mut [u8]) -> io::Result<usize> {
                let k = self.0.len().min(out.len()).min(3);
                out[..k].copy_from_slice(&self.0[..k]);
                self.0 = &self.0[k..];
                Ok(k)
            }
        }
        let bytes: Vec<u8> = (0..10u16).flat_map(|v| (v * 300).to_be_bytes()).collect();
        let d = read_voxels(Path::new("t"), &mut Trickle(&bytes), ScalarType::U16, Endian::Big, 10, None, false).unwrap();
        assert_eq!(d, VoxelData::U16((0..10).map(|v| v * 300).collect()));
    }

    #[test]
    fn rescale_makes_floats_and_short_data_is_an_error() {
        let bytes = [1u8, 0, 2, 0];
        let r = Rescale::non_identity(2.0, -1.0);
        let d = read_voxels(Path::new("t"), &mut &bytes[..], ScalarType::I16, Endian::Little, 2, r, false).unwrap();
        assert_eq!(d, VoxelData::F32(vec![1.0, 3.0]));
        let e = read_voxels(Path::new("t.nii"), &mut &bytes[..], ScalarType::I16, Endian::Little, 3, None, false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("t.nii") && e.contains("data ends after 4 of the 6 bytes"), "{e}");
        assert_eq!(rescaled_type(ScalarType::U32), ScalarType::F64);
    }
}
