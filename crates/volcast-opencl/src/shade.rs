//! Lighting and iso-surfaces on OpenCL (docs/LIGHTING.md): the frame's `ShadeParams` buffer,
//! iso mode's deferred-hit buffers and its `iso_shade` dispatch (twin of the wgpu deferred
//! shading stage), and the precomputed gradient (`gradient` kernel, opencl/gradient.cl), built
//! at upload and cached with the volume and window it was built from.

use super::device::{cl_err, launch};
use super::program::{ClParams, FrameArgs};
use super::upload::VolumeMem;
use super::OpenClBackend;
use ocl::enums::{ImageChannelDataType, ImageChannelOrder, MemObjectType};
use ocl::flags::MemFlags;
use ocl::{Buffer, Event, Image, Kernel};
use std::sync::Arc;
use volcast_core::backend::IsoCounts;
use volcast_core::error::Result;
use volcast_core::layout::{FeatureKey, RaycastParams, ShadeParams, LINEAR_WORKGROUP};
use volcast_core::scene::{Filter, Scene};
use volcast_core::volume::{Volume, Window};

/// Iso mode's per-pixel deferred hits (two float4 a pixel: (C, T), (t, k)), the compacted list
/// of the pixels that have one, and two counters: the list's length, the surfaces composited.
pub(super) struct IsoBuffers {
    pixels: usize,
    pub(super) hits: Buffer<f32>,
    pub(super) list: Buffer<u32>,
    pub(super) counts: Buffer<u32>,
}

/// The precomputed gradient as the kernels read it (shade.h's GRADIENT_T).
pub(super) enum GradientMem {
    /// EXACT_FILTER=1: the build kernel's buffer itself (four floats a voxel).
    Buffer(Buffer<f32>),
    /// EXACT_FILTER=0: a CL_RGBA image copied from it, read through the linear sampler.
    Half(Image<u16>),
    Float(Image<f32>),
}

/// The gradient of one volume under one window, for one filter.
pub(super) struct GradientUpload {
    source: Arc<Volume>,
    window: Window,
    filter: Filter,
    pub(super) mem: GradientMem,
}

impl OpenClBackend {
    /// Whether the hardware filter's precomputed gradient image is CL_RGBA / CL_HALF_FLOAT:
    /// where this device supports that 3-D image format (half the memory and bandwidth of
    /// floats; PoCL 3.1 does), else CL_FLOAT. The exact filter reads a float buffer always:
    /// halves cost it its f32 agreement with the CPU (measured on PoCL, the sparse scene of
    /// tests/opencl_backend.rs: max |diff| 1.2e-2 with halves, 5.8e-5 with floats).
    pub(super) fn gradient_half(&self, filter: Filter) -> bool {
        filter == Filter::Hardware && self.rgba_types.contains(&ImageChannelDataType::HalfFloat)
    }

    /// The `-D` options of `key`'s program beyond `build_options`: the gradient's storage.
    pub(super) fn device_options(&self, key: &FeatureKey) -> String {
        if key.lights > 0 && key.gradient == volcast_core::scene::Gradient::Precomputed {
            format!(" -D GRAD_HALF={}", u32::from(self.gradient_half(key.filter)))
        } else {
            String::new()
        }
    }

    /// The frame's `ShadeParams` in the device buffer (written every lit frame: 560 bytes).
    pub(super) fn ensure_shade(&mut self, scene: &Scene) -> Result<()> {
        let words: Vec<u32> = bytemuck::cast_slice(&[ShadeParams::new(scene)]).to_vec();
        if self.shade.is_none() {
            self.shade = Some(self.device_buffer("shade parameters", words.len(), MemFlags::new().read_only())?);
        }
        let buf = self.shade.as_ref().expect("made above");
        buf.write(&words[..]).queue(&self.queue).enq().map_err(cl_err("shade parameters upload"))?;
        Ok(())
    }

    /// Iso buffers for `pixels` pixels, counters reset for the frame.
    pub(super) fn ensure_iso(&mut self, pixels: usize) -> Result<()> {
        if !matches!(&self.iso, Some(b) if b.pixels == pixels) {
            self.iso = None;
            let bytes = pixels as u64 * 32;
            self.check_alloc(bytes, || format!("iso mode's deferred hits for {pixels} pixels need {bytes} bytes"))?;
            self.iso = Some(IsoBuffers {
                pixels,
                hits: self.device_buffer("iso hits", pixels * 8, MemFlags::new().read_write())?,
                list: self.device_buffer("iso hit list", pixels, MemFlags::new().read_write())?,
                counts: self.device_buffer("iso counts", 2, MemFlags::new().read_write())?,
            });
        }
        let b = self.iso.as_ref().expect("made above");
        b.counts.write(&[0u32; 2][..]).queue(&self.queue).enq().map_err(cl_err("iso counts reset"))?;
        Ok(())
    }

    /// The precomputed gradient of the scene's volume under its window for `key` (built by
    /// the `gradient` kernel on first use, again when the volume, window or filter changes).
    pub(super) fn ensure_gradient(&mut self, scene: &Scene, key: &FeatureKey) -> Result<()> {
        if matches!(&self.gradient, Some(g) if Arc::ptr_eq(&g.source, &scene.volume) && g.window == scene.window && g.filter == key.filter)
        {
            return Ok(());
        }
        self.gradient = None;
        let half = self.gradient_half(key.filter);
        let [nx, ny, nz] = scene.volume.dims;
        let voxels = nx as usize * ny as usize * nz as usize;
        let bytes = voxels as u64 * if half { 8 } else { 16 };
        self.check_alloc(bytes, || {
            format!(
                "the precomputed gradient of {nx}x{ny}x{nz} voxels needs a {bytes}-byte {} image",
                if half { "half" } else { "float" }
            )
        })?;
        // The frame's own program (its filter reads the volume as uploaded).
        let program = self.program(*key, false)?.clone();
        let vol = match key.filter {
            Filter::Exact => self.volume_buffer.as_ref(),
            Filter::Hardware => self.volume_image.as_ref(),
        }
        .expect("volume uploaded before the gradient");
        let tf_size = self.tf.as_ref().map_or(2, |t| t.size);
        let params = ClParams(RaycastParams::new(scene, vol.texel_affine, tf_size));
        let mut kb = Kernel::builder();
        kb.program(&program).name("gradient").queue(self.queue.clone()).global_work_size([nx as usize, ny as usize, nz as usize]);
        kb.arg(params);
        match &vol.mem {
            VolumeMem::Buffer(b) => kb.arg(b),
            VolumeMem::Unorm8(i) => kb.arg(i),
            VolumeMem::Unorm16(i) => kb.arg(i),
            VolumeMem::Float(i) => kb.arg(i),
        };
        let out16 = if half {
            Some(self.device_buffer::<u16>("gradient buffer", voxels * 4, MemFlags::new().read_write())?)
        } else {
            None
        };
        let out32 = if half {
            None
        } else {
            Some(self.device_buffer::<f32>("gradient buffer", voxels * 4, MemFlags::new().read_write())?)
        };
        match (&out16, &out32) {
            (Some(b), _) => kb.arg(b),
            (_, Some(b)) => kb.arg(b),
            _ => unreachable!("one of the two is made"),
        };
        // SAFETY: the by-value struct argument defeats ocl's type check; the types are those
        // gradient.cl declares, in its order.
        unsafe { kb.disable_arg_type_check() };
        let kernel = kb.build().map_err(cl_err("kernel creation (gradient)"))?;
        // SAFETY: the kernel writes one element per voxel of its global size into a buffer of
        // that many elements (four halves or floats each), and reads the uploaded volume.
        unsafe { kernel.enq() }.map_err(cl_err("kernel launch (gradient)"))?;
        let dims = [nx as usize, ny as usize, nz as usize];
        let mem = match (key.filter, out16, out32) {
            (Filter::Exact, _, Some(b)) => GradientMem::Buffer(b),
            (Filter::Hardware, Some(b), _) => {
                let img = rgba_image::<u16>(&self.context, ImageChannelDataType::HalfFloat, dims)?;
                b.cmd()
                    .queue(&self.queue)
                    .copy_to_image(img.as_core(), [0; 3], dims)
                    .enq()
                    .map_err(cl_err("gradient image copy"))?;
                GradientMem::Half(img)
            }
            (Filter::Hardware, _, Some(b)) => {
                let img = rgba_image::<f32>(&self.context, ImageChannelDataType::Float, dims)?;
                b.cmd()
                    .queue(&self.queue)
                    .copy_to_image(img.as_core(), [0; 3], dims)
                    .enq()
                    .map_err(cl_err("gradient image copy"))?;
                GradientMem::Float(img)
            }
            _ => unreachable!("one of the two is made"),
        };
        self.queue.finish().map_err(cl_err("gradient build"))?;
        self.gradient = Some(GradientUpload { source: scene.volume.clone(), window: scene.window, filter: key.filter, mem });
        Ok(())
    }
}

/// An empty read-only CL_RGBA 3-D image of `ty` texels.
fn rgba_image<T: ocl::traits::OclPrm>(context: &ocl::Context, ty: ImageChannelDataType, dims: [usize; 3]) -> Result<Image<T>> {
    Image::<T>::builder()
        .context(context)
        .channel_order(ImageChannelOrder::Rgba)
        .channel_data_type(ty)
        .image_type(MemObjectType::Image3d)
        .dims(dims)
        .flags(MemFlags::new().read_only())
        .build()
        .map_err(cl_err("gradient image"))
}

/// After the march: `iso_shade` over the listed pixels (the list's length read back to size
/// the launch; none when no ray ended on a surface), and the frame's iso counts.
pub(super) fn run_iso_shade(args: &FrameArgs, iso: &IsoBuffers, events: &mut Vec<Event>) -> Result<IsoCounts> {
    let mut counts = [0u32; 2];
    iso.counts.read(&mut counts[..]).queue(args.queue).enq().map_err(cl_err("iso counts readback"))?;
    if counts[0] > 0 {
        let kernel = args.kernel("iso_shade", None)?;
        let n = (counts[0].div_ceil(LINEAR_WORKGROUP) * LINEAR_WORKGROUP) as usize;
        launch(&kernel, n, LINEAR_WORKGROUP as usize, events, "iso_shade")?;
    }
    Ok(IsoCounts { surfaces: counts[1] as u64, shaded: counts[0] as u64 })
}

/// The hit depths of an iso frame (`Frame::depth`): the listed pixels' `t` read back from the
/// hit buffer, converted by `backend::gpu_hit_depths`. A blocking read after the frame.
pub(super) fn read_hit_depths(queue: &ocl::Queue, iso: &IsoBuffers, shaded: u64, scene: &Scene) -> Result<Vec<f32>> {
    let mut list = vec![0u32; shaded as usize];
    if !list.is_empty() {
        iso.list.read(&mut list[..]).queue(queue).enq().map_err(cl_err("iso list readback"))?;
    }
    let mut hits = vec![0f32; iso.pixels * 8];
    iso.hits.read(&mut hits[..]).queue(queue).enq().map_err(cl_err("iso hits readback"))?;
    Ok(volcast_core::backend::gpu_hit_depths(scene, list.iter().map(|&p| (p as usize, hits[p as usize * 8 + 4]))))
}
