//! Iso mode's deferred shading on wgpu (docs/LIGHTING.md section 4): the per-pixel hit records
//! and the compacted list of pixels whose ray ended on a surface (group 0 bindings 8 and 9,
//! written by the marching stages), the indirect arguments, and the shading pass
//! (`wgsl/iso_shade.wgsl`) that lights only the listed pixels after the march.
//!
//! Frames that are not iso bind small dummies, so the group-0 layout stays fixed and no frame
//! pays for a per-pixel buffer it does not use.

use super::bindings as bind;
use super::context::GpuContext;
use super::shaders::{PipelineCache, Stage};
use crate::context::Create;
use bytemuck::{Pod, Zeroable};
use volcast_core::backend::IsoCounts;
use volcast_core::error::{Error, Result};
use volcast_core::layout::FeatureKey;

/// Twin of `IsoHit` in wgsl/iso.wgsl: the surface (k at t) that ended a pixel's ray, and the
/// front-to-back state (C = rgb, T = trans) in front of it.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, PartialEq, Default)]
pub struct IsoHit {
    pub rgb: [f32; 3],
    pub trans: f32,
    pub t: f32,
    pub k: u32,
    /// 1 once listed (read by the fragment path's full-screen shading pass).
    pub listed: u32,
    pub pad: u32,
}

/// Twin of the header of `IsoList` in wgsl/iso.wgsl (the pixel ids follow it).
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, PartialEq, Eq, Default)]
pub struct IsoListHeader {
    /// Pixels listed for the shading pass.
    pub len: u32,
    /// Surfaces composited this frame.
    pub surfaces: u32,
    pub pad: [u32; 2],
}

const HEADER: u64 = std::mem::size_of::<IsoListHeader>() as u64;

pub struct IsoResources {
    /// Pixels the hit and list buffers hold (0: the dummies of a frame that is not iso).
    pixels: u32,
    pub hits: wgpu::Buffer,
    pub list: wgpu::Buffer,
    header_read: wgpu::Buffer,
    args: wgpu::Buffer,
    args_group: wgpu::BindGroup,
    /// Pipeline layouts by filterable: `iso_args` (groups 0 and 1), `iso_shade` (group 0).
    args_layouts: [wgpu::PipelineLayout; 2],
    shade_layouts: [wgpu::PipelineLayout; 2],
}

fn buffer(ctx: &GpuContext, label: &str, size: u64, usage: wgpu::BufferUsages) -> wgpu::Buffer {
    ctx.device.make_buffer(&wgpu::BufferDescriptor { label: Some(label), size, usage, mapped_at_creation: false })
}

impl IsoResources {
    /// `group0`: the compute frame layouts (non-filtering, filtering).
    pub fn new(ctx: &GpuContext, group0: &[wgpu::BindGroupLayout; 2]) -> IsoResources {
        use wgpu::BufferUsages as U;
        let device = &ctx.device;
        let args_bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("iso.args.bgl"),
            entries: &[bind::compute(0, bind::storage(false))],
        });
        let args = buffer(ctx, "iso.args", 16, U::STORAGE | U::INDIRECT);
        let args_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("iso.args.bind"),
            layout: &args_bgl,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: args.as_entire_binding() }],
        });
        let layout = |label: &str, groups: &[Option<&wgpu::BindGroupLayout>]| {
            device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some(label),
                bind_group_layouts: groups,
                immediate_size: 0,
            })
        };
        let args_layouts = [0, 1].map(|f| layout("iso.args.layout", &[Some(&group0[f]), Some(&args_bgl)]));
        let shade_layouts = [0, 1].map(|f| layout("iso.shade.layout", &[Some(&group0[f])]));
        let (hits, list) = Self::buffers(ctx, 0);
        IsoResources {
            pixels: 0,
            hits,
            list,
            header_read: buffer(ctx, "iso.list.read", HEADER, U::MAP_READ | U::COPY_DST),
            args,
            args_group,
            args_layouts,
            shade_layouts,
        }
    }

    /// Hit and list buffers for `pixels` pixels (0: one-entry dummies).
    fn buffers(ctx: &GpuContext, pixels: u32) -> (wgpu::Buffer, wgpu::Buffer) {
        use wgpu::BufferUsages as U;
        let n = pixels.max(1) as u64;
        // COPY_SRC: `read_depths` copies the records out for Frame::depth.
        let hits = buffer(ctx, "iso.hits", n * std::mem::size_of::<IsoHit>() as u64, U::STORAGE | U::COPY_SRC | U::COPY_DST);
        let list = buffer(ctx, "iso.list", HEADER + 4 * n, U::STORAGE | U::COPY_SRC | U::COPY_DST);
        (hits, list)
    }

    /// Makes the buffers hold an iso frame of `pixels` pixels (the device's limits checked
    /// first); frames that are not iso keep what is there (their shaders never touch it).
    pub fn ensure(&mut self, ctx: &GpuContext, pixels: u32, iso: bool) -> Result<()> {
        if !iso || pixels <= self.pixels {
            return Ok(());
        }
        let need = pixels as u64 * std::mem::size_of::<IsoHit>() as u64;
        let max = ctx.limits.max_storage_buffer_binding_size.min(ctx.limits.max_buffer_size);
        if need > max {
            return Err(Error::DeviceLimit(format!(
                "an iso frame of {pixels} pixels needs a {need}-byte hit buffer; {} allows {max}",
                ctx.info.name
            )));
        }
        (self.hits, self.list) = Self::buffers(ctx, pixels);
        self.pixels = pixels;
        Ok(())
    }

    /// Zeroes the list's header (length and surface count) before the march.
    pub fn reset(&self, enc: &mut wgpu::CommandEncoder) {
        enc.clear_buffer(&self.list, 0, Some(HEADER));
    }

    /// The shading pass after the march: the list's indirect arguments, then the dispatch over
    /// the listed pixels; its own compute pass (and timestamp span). `every_pixel` (the image's
    /// pixel count, `compaction = false`): one invocation per pixel instead, which needs the
    /// hit records cleared before the march (`reset_hits`). Copies the header for `read_counts`.
    #[allow(clippy::too_many_arguments)]
    pub fn encode(
        &self,
        device: &wgpu::Device,
        pipelines: &mut PipelineCache,
        key: FeatureKey,
        filterable: bool,
        enc: &mut wgpu::CommandEncoder,
        bind0: &wgpu::BindGroup,
        timestamp_writes: Option<wgpu::ComputePassTimestampWrites<'_>>,
        every_pixel: Option<u32>,
    ) {
        let f = filterable as usize;
        let key = key.untiled();
        if let Some(pixels) = every_pixel {
            // The naive variant: every pixel's invocation, folded into y past 65535 groups.
            let all = pipelines.get(device, Stage::IsoShadeAll, key, filterable, &self.shade_layouts[f]).clone();
            let groups = pixels.div_ceil(64);
            let x = groups.min(65535);
            let mut pass =
                enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("iso.shade_all"), timestamp_writes });
            pass.set_pipeline(&all);
            pass.set_bind_group(0, bind0, &[]);
            pass.dispatch_workgroups(x, groups.div_ceil(x.max(1)), 1);
        } else {
            let args_pipeline = pipelines.get(device, Stage::IsoArgs, key, filterable, &self.args_layouts[f]).clone();
            let shade_pipeline = pipelines.get(device, Stage::IsoShade, key, filterable, &self.shade_layouts[f]).clone();
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("iso.shade"), timestamp_writes });
            pass.set_pipeline(&args_pipeline);
            pass.set_bind_group(0, bind0, &[]);
            pass.set_bind_group(1, &self.args_group, &[]);
            pass.dispatch_workgroups(1, 1, 1);
            pass.set_pipeline(&shade_pipeline);
            pass.dispatch_workgroups_indirect(&self.args, 0);
        }
        self.copy_counts(enc);
    }

    /// Zeroes the hit records too: the fragment path's shading pass and the naive compute one
    /// (`compaction = false`) read `listed` of every pixel (the compacted pass reads only the
    /// listed ones and needs no clear).
    pub fn reset_hits(&self, enc: &mut wgpu::CommandEncoder) {
        enc.clear_buffer(&self.hits, 0, None);
    }

    /// Copies the list's header for `read_counts`.
    pub fn copy_counts(&self, enc: &mut wgpu::CommandEncoder) {
        enc.copy_buffer_to_buffer(&self.list, 0, &self.header_read, 0, HEADER);
    }

    /// The frame's counts, after its submission.
    /// This frame's hit depths (`Frame::depth`): the listed pixels' records copied out through
    /// staging buffers (labels `iso.hits.read`, `iso.list.read`), their GPU-ray `t` converted by
    /// `backend::gpu_hit_depths`. A blocking read after the frame, like the image's.
    pub fn read_depths(&self, ctx: &GpuContext, scene: &volcast_core::scene::Scene, shaded: u64) -> Result<Vec<f32>> {
        use wgpu::BufferUsages as U;
        let pixels = scene.width as u64 * scene.height as u64;
        let hit_bytes = pixels * std::mem::size_of::<IsoHit>() as u64;
        let list_bytes = HEADER + 4 * shaded.max(1);
        let hits_read = buffer(ctx, "iso.hits.read", hit_bytes, U::MAP_READ | U::COPY_DST);
        let list_read = buffer(ctx, "iso.list.read", list_bytes, U::MAP_READ | U::COPY_DST);
        let mut enc = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("iso.depths") });
        enc.copy_buffer_to_buffer(&self.hits, 0, &hits_read, 0, hit_bytes);
        enc.copy_buffer_to_buffer(&self.list, 0, &list_read, 0, list_bytes);
        ctx.queue.submit([enc.finish()]);
        let hits: Vec<IsoHit> = bytemuck::pod_collect_to_vec(&ctx.read_buffer(&hits_read)?);
        let list = ctx.read_buffer(&list_read)?;
        let ids: Vec<u32> = bytemuck::pod_collect_to_vec(&list[HEADER as usize..HEADER as usize + 4 * shaded as usize]);
        Ok(volcast_core::backend::gpu_hit_depths(
            scene,
            ids.iter().filter_map(|&i| hits.get(i as usize).map(|h| (i as usize, h.t))),
        ))
    }

    /// What an iso frame reads back after its march: its counts, and with a full readback
    /// the depths of its hits (`Frame::depth`); nothing for a frame of another mode.
    pub fn read_back(
        &self,
        ctx: &GpuContext,
        scene: &volcast_core::scene::Scene,
        iso: bool,
        full: bool,
    ) -> Result<(Option<IsoCounts>, Option<Vec<f32>>)> {
        if !iso {
            return Ok((None, None));
        }
        let counts = self.read_counts(ctx)?;
        let depth = if full { Some(self.read_depths(ctx, scene, counts.shaded)?) } else { None };
        Ok((Some(counts), depth))
    }

    pub fn read_counts(&self, ctx: &GpuContext) -> Result<IsoCounts> {
        let bytes = ctx.read_buffer(&self.header_read)?;
        let h: IsoListHeader = bytemuck::pod_read_unaligned(&bytes[..HEADER as usize]);
        Ok(IsoCounts { surfaces: h.surfaces as u64, shaded: h.len as u64 })
    }
}
