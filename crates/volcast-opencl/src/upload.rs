//! What the OpenCL kernels read and write, on the device: the volume (an f32 buffer for the
//! exact filter, a CL_R 3-D image for the hardware one), the TF table, the skip structures and
//! the image-sized output buffers, each checked against the device's allocation limit and
//! uploaded again only when the scene changes it.

use super::device::cl_err;
use super::OpenClBackend;
use ocl::enums::{ImageChannelDataType, ImageChannelOrder, MemObjectType};
use ocl::flags::MemFlags;
use ocl::{Buffer, Image};
use std::sync::Arc;
use volcast_core::backend::SkipBuiltOn;
use volcast_core::error::{Error, Result};
use volcast_core::scene::{Filter, Scene};
use volcast_core::skip::{SkipData, SkipKey, BLOCK_SIZE};
use volcast_core::transfer::TransferFunction;
use volcast_core::volume::{TexelMap, Volume, VoxelData, Window};

/// The volume as the kernel reads it.
pub(super) enum VolumeMem {
    /// EXACT_FILTER=1: texel values as f32.
    Buffer(Buffer<f32>),
    /// EXACT_FILTER=0: CL_R images, read through the linear sampler.
    Unorm8(Image<u8>),
    Unorm16(Image<u16>),
    Float(Image<f32>),
}

pub(super) struct VolumeUpload {
    /// Held so that `Arc::ptr_eq` identifies the uploaded volume safely.
    source: Arc<Volume>,
    /// The upload window f32 texels were normalised by (`Volume::upload_window`).
    window: Window,
    pub(super) mem: VolumeMem,
    /// `raw = texel * a + b`, as in the wgpu upload.
    pub(super) texel_affine: (f64, f64),
}

pub(super) struct TfUpload {
    source: TransferFunction,
    pub(super) table: Buffer<f32>,
    pub(super) size: usize,
    /// The step (dt / dref, its bits) of the pre-integration table that follows the baked TF in
    /// `table` (opencl/preint.h); None when the buffer holds the TF alone.
    preint: Option<u64>,
}

/// Buffers that depend only on the image size, with their host copies.
pub(super) struct FrameBuffers {
    width: u32,
    height: u32,
    pub(super) out: Buffer<f32>,
    pub(super) counters: Buffer<u32>,
    pub(super) host_out: Vec<f32>,
    pub(super) host_counters: Vec<u32>,
}

/// The skip structures on the device, as opencl/skip.h reads them.
pub(super) struct SkipUpload {
    key: SkipKey,
    /// Iso mode's values (their bits), which decide visibility there and which `SkipKey` does
    /// not hold: a structure built for composite, or for other values, is not reused.
    iso: Option<Vec<u64>>,
    pub(super) cells: [u32; 3],
    pub(super) blocks: [u32; 3],
    /// Edge of a block in cells: BLOCK_SIZE, or MIP_BLOCK_CELLS for MIP's bounds.
    pub(super) block_cells: u32,
    /// 1 per empty 8^3 block, x fastest (MIP: each block's bound on s, an f32); one 0 byte
    /// when the mode has no block grid (OpenCL has no zero-sized buffers, and every kernel
    /// takes the argument).
    pub(super) block_empty: Buffer<u8>,
    /// The mode's distance maps concatenated (octant: eight, in `skip::octant_of` order); one 0
    /// byte when it has none.
    pub(super) dist: Buffer<u8>,
}

/// `(texels, affine)` exactly as `backend::wgpu::upload` stores them, as f32: u8 / 255,
/// u16 / 65535, anything else through the `TexelMap` of the upload window
/// (`Volume::upload_window` of the window in force), which cannot overflow.
fn texels_f32(vol: &Volume, window: Window) -> (Vec<f32>, (f64, f64)) {
    // Stored at f16 or f32 (`[render] precision`): the texels are s. OpenCL keeps f16 values
    // in a float image (the same values; the memory saving is measured on wgpu).
    if let Some(t) = volcast_core::volume::precision::stored_float_texels(vol) {
        return (t, (1.0, 0.0));
    }
    match &vol.data {
        VoxelData::U8(v) => (v.iter().map(|&x| (x as f64 / 255.0) as f32).collect(), (255.0, 0.0)),
        VoxelData::U16(v) => (v.iter().map(|&x| (x as f64 / 65535.0) as f32).collect(), (65535.0, 0.0)),
        _ => {
            let map = TexelMap::of(vol.upload_window(window));
            (vol.texels(&map), map.affine())
        }
    }
}

/// The image channel type the hardware path uses for this volume.
pub(super) fn image_type(vol: &Volume) -> ImageChannelDataType {
    match vol.data {
        VoxelData::U8(_) => ImageChannelDataType::UnormInt8,
        VoxelData::U16(_) => ImageChannelDataType::UnormInt16,
        _ => ImageChannelDataType::Float,
    }
}

impl OpenClBackend {
    /// `Error::DeviceLimit` when `bytes` exceed one allocation of this device: `needs()` says
    /// what needs them ("image 64x64 needs a 65536-byte output buffer"), the rest of the
    /// message names the limit. The check comes before any allocation, so it fails cleanly.
    pub(super) fn check_alloc(&self, bytes: u64, needs: impl FnOnce() -> String) -> Result<()> {
        if bytes > self.limits.max_alloc {
            return Err(Error::DeviceLimit(format!(
                "{}; {} allows {} bytes in one allocation (CL_DEVICE_MAX_MEM_ALLOC_SIZE)",
                needs(),
                self.label,
                self.limits.max_alloc
            )));
        }
        Ok(())
    }

    /// A device buffer of `len` elements with `flags`, uninitialised (`what` names it in errors).
    pub(super) fn device_buffer<T: ocl::traits::OclPrm>(&self, what: &str, len: usize, flags: MemFlags) -> Result<Buffer<T>> {
        Buffer::<T>::builder().context(&self.context).flags(flags).len(len).build().map_err(cl_err(what))
    }

    /// A read-only device copy of `data` (`what` names it in errors), unchecked: for data whose
    /// size the caller has checked or that is small (the TF table).
    fn read_only<T: ocl::traits::OclPrm>(&self, what: &str, data: &[T]) -> Result<Buffer<T>> {
        Buffer::<T>::builder()
            .context(&self.context)
            .flags(MemFlags::new().read_only())
            .len(data.len())
            .copy_host_slice(data)
            .build()
            .map_err(cl_err(what))
    }

    /// A read-only device copy of `data`, checked against the allocation limit; `what` names it
    /// in the limit's message, `err_what` in a failed upload's.
    fn read_only_copy<T: ocl::traits::OclPrm>(&self, what: &str, err_what: &str, data: &[T]) -> Result<Buffer<T>> {
        let bytes = std::mem::size_of_val(data) as u64;
        self.check_alloc(bytes, || format!("{what} needs {bytes} bytes"))?;
        self.read_only(err_what, data)
    }

    /// A read-only device copy of `data` named `what` ("peel.triangles"), checked against the
    /// allocation limit.
    pub(super) fn upload<T: ocl::traits::OclPrm>(&self, what: &str, data: &[T]) -> Result<Buffer<T>> {
        self.read_only_copy(what, &format!("{what} upload"), data)
    }

    /// A read-only device copy of `bytes`, checked against the allocation limit.
    fn byte_buffer(&self, what: &str, bytes: &[u8]) -> Result<Buffer<u8>> {
        self.read_only_copy(what, what, bytes)
    }

    pub(super) fn ensure_volume(&mut self, scene: &Scene, filter: Filter) -> Result<()> {
        // A new volume, or f32 texels normalised by another upload window than this scene's.
        let up_window = scene.volume.upload_window(scene.window);
        let float = !matches!(scene.volume.data, VoxelData::U8(_) | VoxelData::U16(_)) && scene.volume.stored_as.is_none();
        let stale = |u: &Option<VolumeUpload>| matches!(u, Some(v) if !Arc::ptr_eq(&v.source, &scene.volume) || (float && v.window != up_window));
        if stale(&self.volume_buffer) || stale(&self.volume_image) {
            // A new volume: free the old one's device memory before allocating.
            self.volume_buffer = None;
            self.volume_image = None;
        }
        let vol = &scene.volume;
        let [nx, ny, nz] = vol.dims;
        let voxels = nx as u64 * ny as u64 * nz as u64;
        match filter {
            Filter::Exact if self.volume_buffer.is_none() => {
                let bytes = voxels * 4;
                self.check_alloc(bytes, || {
                    format!("volume {} is {nx}x{ny}x{nz} voxels, a {bytes}-byte f32 buffer for the exact filter", vol.name)
                })?;
                let (texels, texel_affine) = texels_f32(vol, scene.window);
                let buf = self.read_only("volume buffer upload", &texels)?;
                self.volume_buffer =
                    Some(VolumeUpload { source: vol.clone(), mem: VolumeMem::Buffer(buf), texel_affine, window: up_window });
            }
            Filter::Hardware if self.volume_image.is_none() => {
                let m = self.limits.image3d_max;
                if nx as usize > m[0] || ny as usize > m[1] || nz as usize > m[2] {
                    return Err(Error::DeviceLimit(format!(
                        "volume {} is {nx}x{ny}x{nz} voxels; {} allows at most {}x{}x{} for a 3-D image \
                         (CL_DEVICE_IMAGE3D_MAX_WIDTH/HEIGHT/DEPTH); filter = \"exact\" uses a buffer instead",
                        vol.name, self.label, m[0], m[1], m[2]
                    )));
                }
                let ty = image_type(vol);
                let bpp: u64 = match ty {
                    ImageChannelDataType::UnormInt8 => 1,
                    ImageChannelDataType::UnormInt16 => 2,
                    _ => 4,
                };
                self.check_alloc(voxels * bpp, || {
                    format!("volume {} is {nx}x{ny}x{nz} voxels, a {}-byte 3-D image", vol.name, voxels * bpp)
                })?;
                let dims = [nx as usize, ny as usize, nz as usize];
                let (mem, texel_affine) = match &vol.data {
                    VoxelData::U8(v) => (VolumeMem::Unorm8(self.image(dims, ty, v)?), (255.0, 0.0)),
                    VoxelData::U16(v) => (VolumeMem::Unorm16(self.image(dims, ty, v)?), (65535.0, 0.0)),
                    _ => {
                        let (texels, affine) = texels_f32(vol, scene.window);
                        (VolumeMem::Float(self.image(dims, ty, &texels)?), affine)
                    }
                };
                self.volume_image = Some(VolumeUpload { source: vol.clone(), mem, texel_affine, window: up_window });
            }
            _ => {}
        }
        if !matches!(&self.tf, Some(t) if t.source == scene.transfer) {
            let table: Vec<f32> = scene.transfer.bake().into_iter().flatten().collect();
            let buf = self.read_only("transfer-function upload", &table)?;
            self.tf = Some(TfUpload { source: scene.transfer.clone(), table: buf, size: table.len() / 4, preint: None });
        }
        Ok(())
    }

    /// Pre-integrated frames: the baked TF followed by the PREINT_SIDE^2 table for the scene's
    /// step, built by the `preint_build` kernel of `program` (docs/ACCURACY.md 2), unless the
    /// TF buffer already holds the table for this TF and step.
    pub(super) fn ensure_preint(&mut self, scene: &Scene, program: &ocl::Program) -> Result<()> {
        use volcast_core::transfer::preint::{PREINT_BUILD_SUBSTEPS, PREINT_SIDE};
        let step = scene.step.to_bits();
        if matches!(&self.tf, Some(t) if t.source == scene.transfer && t.preint == Some(step)) {
            return Ok(());
        }
        let baked: Vec<f32> = scene.transfer.bake().into_iter().flatten().collect();
        let n = baked.len() / 4;
        let mut host = baked;
        host.resize((n + PREINT_SIDE * PREINT_SIDE) * 4, 0.0);
        self.tf = None;
        let buf = Buffer::<f32>::builder()
            .context(&self.context)
            .flags(MemFlags::new().read_write())
            .len(host.len())
            .copy_host_slice(&host)
            .build()
            .map_err(cl_err("pre-integration table"))?;
        let kernel = ocl::Kernel::builder()
            .program(program)
            .name("preint_build")
            .queue(self.queue.clone())
            .global_work_size([PREINT_SIDE, PREINT_SIDE])
            .arg(&buf)
            .arg(n as u32)
            .arg(scene.step as f32)
            .arg(PREINT_SIDE as u32)
            .arg(PREINT_BUILD_SUBSTEPS)
            .build()
            .map_err(|e| Error::Device(format!("OpenCL preint_build kernel: {e}")))?;
        // SAFETY: the arguments are those opencl/preint.cl declares, in its order, and the
        // buffer holds the n + PREINT_SIDE^2 entries the kernel writes behind the TF.
        unsafe { kernel.enq() }.map_err(|e| Error::Device(format!("OpenCL preint_build: {e}")))?;
        self.queue.finish().map_err(|e| Error::Device(format!("OpenCL preint_build: {e}")))?;
        self.tf = Some(TfUpload { source: scene.transfer.clone(), table: buf, size: n, preint: Some(step) });
        Ok(())
    }

    fn image<T: ocl::traits::OclPrm>(&self, dims: [usize; 3], ty: ImageChannelDataType, data: &[T]) -> Result<Image<T>> {
        Image::<T>::builder()
            .context(&self.context)
            .channel_order(ImageChannelOrder::R)
            .channel_data_type(ty)
            .image_type(MemObjectType::Image3d)
            .dims(dims)
            .flags(MemFlags::new().read_only())
            .copy_host_slice(data)
            .build()
            .map_err(cl_err("volume image upload"))
    }

    pub(super) fn ensure_frame(&mut self, w: u32, h: u32) -> Result<()> {
        if matches!(&self.frame, Some(f) if f.width == w && f.height == h) {
            return Ok(());
        }
        self.frame = None;
        let pixels = w as usize * h as usize;
        let bytes = pixels as u64 * 16;
        self.check_alloc(bytes, || format!("image {w}x{h} needs a {bytes}-byte output buffer"))?;
        let out = self.device_buffer("output buffer", pixels * 4, MemFlags::new().write_only())?;
        let counters = self.device_buffer("counter buffer", pixels * 4, MemFlags::new().write_only())?;
        self.frame = Some(FrameBuffers {
            width: w,
            height: h,
            out,
            counters,
            host_out: vec![0.0; pixels * 4],
            host_counters: vec![0; pixels * 4],
        });
        Ok(())
    }

    /// Builds (or reuses) the skip structures of `scene`, on the device where `nn_build =
    /// "gpu"` and `skip_build` can (else on the CPU); `skip_build_ms` is their build time when
    /// this call rebuilt them (profiled kernel time of a device build), else None (as on the
    /// wgpu path). A device-built nn-view map is built for the view's cone widened by
    /// `view_margin` and kept while the view's cone stays inside it; a CPU-built one only
    /// serves its own cone.
    pub(super) fn ensure_skip(&mut self, scene: &Scene) -> Result<()> {
        let key = SkipKey::of(scene);
        let iso = (scene.mode == volcast_core::scene::Mode::Iso)
            .then(|| scene.iso.iter().map(|s| s.value.to_bits()).collect::<Vec<_>>());
        if self.skip.as_ref().is_some_and(|s| s.key.same(&key) && s.iso == iso) {
            self.skip_build_ms = None;
            return Ok(());
        }
        self.skip = None;
        // MIP's block bounds are built on the CPU (skip::BlockMax, one pass over the cells).
        if scene.nn_build == volcast_core::scene::NnBuild::Gpu && scene.mode != volcast_core::scene::Mode::Mip {
            let mut builder = std::mem::take(&mut self.skip_builder);
            let built = builder.build(self, scene, self.view_margin);
            self.skip_builder = builder;
            if let Some(b) = built? {
                self.skip_built_on = Some(match &b.cpu_classified_why {
                    None => SkipBuiltOn::Gpu,
                    Some(why) => SkipBuiltOn::GpuCpuClassified { why: why.clone() },
                });
                self.skip_build_ms = Some(b.gpu_ms.unwrap_or(b.wall_ms));
                // nn-view: keyed by the cone the map was built for, so it serves every view
                // whose cone stays inside (`SkipKey::same`), as on wgpu.
                let key = match b.cone {
                    Some(cone) => key.with_built_cone(cone),
                    None => key,
                };
                let (block_empty, dist) = (b.block_empty, b.dist);
                self.skip =
                    Some(SkipUpload { key, iso, cells: b.cells, blocks: b.blocks, block_cells: BLOCK_SIZE, block_empty, dist });
                return Ok(());
            }
        }
        let data = SkipData::build(scene);
        self.skip_built_on = Some(match (&self.skip_builder.fallback, scene.nn_build) {
            (Some(why), volcast_core::scene::NnBuild::Gpu) if data.structure_build_ms().is_some() => {
                SkipBuiltOn::CpuFallback { why: why.clone() }
            }
            _ => SkipBuiltOn::Cpu,
        });
        let mut blocks = data.cells.map(|c| c.div_ceil(BLOCK_SIZE));
        let mut block_cells = BLOCK_SIZE;
        let block_bytes: Vec<u8> = match (&data.block, &data.mip_max) {
            (Some(bg), _) => {
                blocks = bg.blocks;
                bg.empty.iter().map(|&e| e as u8).collect()
            }
            // MIP: the blocks' bounds as little-endian f32 (skip.h reads them as float).
            (None, Some(bm)) => {
                blocks = bm.blocks;
                block_cells = volcast_core::skip::MIP_BLOCK_CELLS;
                bm.max.iter().flat_map(|m| m.to_le_bytes()).collect()
            }
            (None, None) => vec![0],
        };
        let mut dist_bytes = Vec::new();
        for (i, m) in data.maps.iter().enumerate() {
            // skip.h indexes every map with the volume's cell dims.
            if m.cells != data.cells {
                return Err(Error::Device(format!(
                    "skip structure: distance map {i} is {:?} cells, the volume has {:?}",
                    m.cells, data.cells
                )));
            }
            dist_bytes.extend_from_slice(&m.dist);
        }
        if dist_bytes.is_empty() {
            dist_bytes.push(0);
        }
        let block_empty = self.byte_buffer("skip block grid upload", &block_bytes)?;
        let dist = self.byte_buffer(&format!("skip distance maps upload ({} maps)", data.maps.len()), &dist_bytes)?;
        self.skip = Some(SkipUpload { key, iso, cells: data.cells, blocks, block_cells, block_empty, dist });
        self.skip_build_ms = data.structure_build_ms();
        Ok(())
    }
}
