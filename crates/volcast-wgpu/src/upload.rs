//! Volume and TF textures: format choice, device-limit checks, upload.
//!
//! u8 volumes go up as R8Unorm and u16 as R16Unorm (where the adapter has it), so the texture
//! unit can filter them; every other type goes up as R32Float holding `(v - lo) / (hi - lo)` of
//! an upload window (`Volume::upload_window`): the data range, which keeps f32 precision for
//! large-offset integers, or the window in force where the data range is far wider than it (an
//! outlier would otherwise squeeze the window's values into a few f32 steps). The map's
//! arithmetic cannot overflow (`TexelMap`: a +-1e308 range included) and texels are clamped
//! finite. The shader undoes the upload map and applies the window after interpolation
//! (clamping does not commute with interpolation, so windowing before upload would change the
//! image).

use super::context::GpuContext;
use crate::context::Create;
use std::sync::Arc;
use volcast_core::error::{Error, Result};
use volcast_core::transfer::TransferFunction;
use volcast_core::volume::{TexelMap, Volume, VoxelData, Window};

pub struct VolumeTexture {
    /// The uploaded volume, held so that `Arc::ptr_eq` identifies it safely.
    pub source: Arc<Volume>,
    pub texture: wgpu::Texture,
    pub view: wgpu::TextureView,
    pub format: wgpu::TextureFormat,
    /// `raw = texel * a + b`.
    pub texel_affine: (f64, f64),
    /// The window the f32 texels were normalised by (`Volume::upload_window`; the natural window
    /// for unorm formats, whose texels depend on no window).
    pub window: Window,
    /// Whether the format can be sampled with a filtering sampler on this device.
    pub filterable: bool,
}

impl VolumeTexture {
    /// Whether this upload can render `vol` with `window` in force: the same volume and, for f32
    /// texels, the same upload window (a window change within the data range's reach reuses it).
    pub fn serves(&self, vol: &Arc<Volume>, window: Window) -> bool {
        // Stored volumes (`[render] precision`) hold s itself: no window enters their texels.
        Arc::ptr_eq(&self.source, vol)
            && (self.format != wgpu::TextureFormat::R32Float
                || vol.stored_as.is_some()
                || self.window == vol.upload_window(window))
    }
}

/// Checks the volume against the device's limits before anything is allocated.
pub fn check_volume_limits(ctx: &GpuContext, vol: &Volume) -> Result<()> {
    let max = ctx.limits.max_texture_dimension_3d;
    let [nx, ny, nz] = vol.dims;
    if nx > max || ny > max || nz > max {
        return Err(Error::DeviceLimit(format!(
            "volume {} is {nx}x{ny}x{nz} voxels; {} allows at most {max} per side of a 3-D texture",
            vol.name, ctx.info.name
        )));
    }
    Ok(())
}

/// `upload_volume_for` with the volume's natural window in force.
pub fn upload_volume(ctx: &GpuContext, vol: &Arc<Volume>) -> Result<VolumeTexture> {
    upload_volume_for(ctx, vol, vol.natural_window)
}

/// Uploads `vol` for a scene whose window in force is `window` (it picks the upload window).
pub fn upload_volume_for(ctx: &GpuContext, vol: &Arc<Volume>, window: Window) -> Result<VolumeTexture> {
    check_volume_limits(ctx, vol)?;
    let stored = volcast_core::volume::precision::stored_float_texels(vol);
    let unit = Window { lo: 0.0, hi: 1.0 };
    let (format, bytes, affine, upload_window): (wgpu::TextureFormat, Vec<u8>, (f64, f64), Window) = match &vol.data {
        // `[render] precision = "f16"` / "f32": s as stored, in the format it was rounded to.
        _ if stored.is_some() && vol.stored_as == Some(volcast_core::scene::Precision::F16) => {
            let half: Vec<half::f16> = stored.unwrap_or_default().iter().map(|&x| half::f16::from_f32(x)).collect();
            (wgpu::TextureFormat::R16Float, bytemuck::cast_slice(&half).to_vec(), (1.0, 0.0), unit)
        }
        _ if stored.is_some() => {
            (wgpu::TextureFormat::R32Float, bytemuck::cast_slice(&stored.unwrap_or_default()).to_vec(), (1.0, 0.0), unit)
        }
        VoxelData::U8(v) => (wgpu::TextureFormat::R8Unorm, v.clone(), (255.0, 0.0), vol.natural_window),
        VoxelData::U16(v) if ctx.unorm16 => {
            (wgpu::TextureFormat::R16Unorm, bytemuck::cast_slice(v).to_vec(), (65535.0, 0.0), vol.natural_window)
        }
        _ => {
            let w = vol.upload_window(window);
            let map = TexelMap::of(w);
            let texels = vol.texels(&map);
            (wgpu::TextureFormat::R32Float, bytemuck::cast_slice(&texels).to_vec(), map.affine(), w)
        }
    };
    let bpp = format.block_copy_size(None).unwrap_or(1) as u64;
    let [nx, ny, nz] = vol.dims;
    let total = bpp * nx as u64 * ny as u64 * nz as u64;
    let filterable = match format {
        wgpu::TextureFormat::R32Float => ctx.float32_filterable,
        _ => true,
    };
    let size = wgpu::Extent3d { width: nx, height: ny, depth_or_array_layers: nz };
    let texture = ctx.device.make_texture(&wgpu::TextureDescriptor {
        label: Some("raycast.volume"),
        size,
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D3,
        format,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    // Upload in slabs of z so a large volume never needs a second full-size staging copy.
    let slice_bytes = bpp * nx as u64 * ny as u64;
    let slabs = ((64u64 << 20) / slice_bytes.max(1)).clamp(1, nz as u64) as u32;
    let mut z = 0;
    while z < nz {
        let depth = slabs.min(nz - z);
        let start = (z as u64 * slice_bytes) as usize;
        let end = ((z + depth) as u64 * slice_bytes).min(total) as usize;
        ctx.queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &texture,
                mip_level: 0,
                origin: wgpu::Origin3d { x: 0, y: 0, z },
                aspect: wgpu::TextureAspect::All,
            },
            &bytes[start..end],
            wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(bpp as u32 * nx), rows_per_image: Some(ny) },
            wgpu::Extent3d { width: nx, height: ny, depth_or_array_layers: depth },
        );
        z += depth;
    }
    let view = texture.create_view(&wgpu::TextureViewDescriptor { label: Some("raycast.volume.view"), ..Default::default() });
    Ok(VolumeTexture { source: vol.clone(), texture, view, format, texel_affine: affine, window: upload_window, filterable })
}

pub struct TfTexture {
    pub source: TransferFunction,
    pub texture: wgpu::Texture,
    pub view: wgpu::TextureView,
    pub size: usize,
}

pub fn upload_transfer(ctx: &GpuContext, tf: &TransferFunction) -> Result<TfTexture> {
    // Checked before the bake: a table the adapter cannot hold is a clear error, not a
    // validation panic inside wgpu.
    let max = ctx.limits.max_texture_dimension_1d as usize;
    if tf.table_size() > max {
        return Err(Error::DeviceLimit(format!(
            "[render] tf_table = {}: {} holds 1-D textures of at most {max} texels",
            tf.table_size(),
            ctx.info.name
        )));
    }
    let table = tf.bake();
    let texture = ctx.device.make_texture(&wgpu::TextureDescriptor {
        label: Some("raycast.transfer"),
        size: wgpu::Extent3d { width: table.len() as u32, height: 1, depth_or_array_layers: 1 },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D1,
        format: wgpu::TextureFormat::Rgba32Float,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    write_table(ctx, &texture, &table);
    let view = texture.create_view(&wgpu::TextureViewDescriptor { label: Some("raycast.transfer.view"), ..Default::default() });
    Ok(TfTexture { source: tf.clone(), texture, view, size: table.len() })
}

/// A new TF into `t`'s texture when its table has `t`'s size (a loop over TFs then creates no
/// texture per frame); false, with `t` unchanged, when the size differs.
pub fn rewrite_transfer(ctx: &GpuContext, t: &mut TfTexture, tf: &TransferFunction) -> bool {
    if tf.table_size() != t.size {
        return false;
    }
    let table = tf.bake();
    if table.len() != t.size {
        return false;
    }
    write_table(ctx, &t.texture, &table);
    t.source = tf.clone();
    true
}

fn write_table(ctx: &GpuContext, texture: &wgpu::Texture, table: &[[f32; 4]]) {
    ctx.queue.write_texture(
        wgpu::TexelCopyTextureInfo { texture, mip_level: 0, origin: wgpu::Origin3d::ZERO, aspect: wgpu::TextureAspect::All },
        bytemuck::cast_slice(table),
        wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(16 * table.len() as u32), rows_per_image: Some(1) },
        wgpu::Extent3d { width: table.len() as u32, height: 1, depth_or_array_layers: 1 },
    );
}
