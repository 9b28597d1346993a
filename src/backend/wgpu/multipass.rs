//! The multi-pass ray caster on wgpu: setup, then per pass begin / cull / intermediate / main,
//! with the work lists compacted and the heavy stages dispatched indirectly over them.
//!
//! Passes go into compute passes of `BATCH_PASSES` passes each. After each batch the host reads
//! one counter, the rays finished so far, and stops the frame once every ray is: the pass count
//! is fixed up front from the longest chord the box allows, but most rays end well before it,
//! and on a GPU a pass costs tens of microseconds of dispatches even when it has nothing to do.

use super::context::GpuContext;
use crate::backend::{LayerCounts, PassCounts};
use crate::error::{Error, Result};
use crate::layout::{DispatchArgs, PassFrame, RayState, LINEAR_WORKGROUP};
use crate::scene::Scene;

/// Layer sections the section counters hold: `geometry::MAX_LAYERS + 1` (MAX_SECTIONS in
/// wgsl/multipass.wgsl).
pub const MAX_SECTIONS: u32 = crate::geometry::MAX_LAYERS + 1;

/// Passes between two checks of the finished-ray count: each check is a host round trip, so
/// not every pass; a frame runs at most this many passes past its last ray.
pub const BATCH_PASSES: u32 = 16;

/// Passes of a multi-pass frame (see `Scene::pass_count`).
pub fn pass_count(scene: &Scene) -> u32 {
    scene.pass_count()
}

pub struct Pipelines {
    pub setup: wgpu::ComputePipeline,
    pub begin: wgpu::ComputePipeline,
    pub cull: wgpu::ComputePipeline,
    pub list_args: wgpu::ComputePipeline,
    pub intermediate: wgpu::ComputePipeline,
    pub main_args: wgpu::ComputePipeline,
    pub march: wgpu::ComputePipeline,
}

pub struct MultiPassBuffers {
    rays: u32,
    passes: u32,
    frame: wgpu::Buffer,
    pass_counts: wgpu::Buffer,
    args: wgpu::Buffer,
    frame_read: wgpu::Buffer,
    counts_read: wgpu::Buffer,
    /// Rays finished so far (one u32), and its readback between batches of passes.
    finished: wgpu::Buffer,
    finished_read: wgpu::Buffer,
    /// Geometry: intermediate and main rays per layer section (2 u32 a section, MAX_SECTIONS
    /// sections as in multipass.wgsl), and its readback.
    section_counts: wgpu::Buffer,
    sections_read: wgpu::Buffer,
    state_group: wgpu::BindGroup,
    args_group: wgpu::BindGroup,
}

/// A read-write storage buffer visible to compute (the multi-pass state and the iso arguments).
pub(super) fn storage_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only: false },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

pub fn state_group_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("multipass.state.bgl"),
        entries: &[storage_entry(0), storage_entry(1), storage_entry(2), storage_entry(3), storage_entry(4), storage_entry(5)],
    })
}

pub fn args_group_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("multipass.args.bgl"),
        entries: &[storage_entry(0)],
    })
}

/// Workgroups for `n` threads of a 1-D stage, folded into y past the per-dimension limit.
fn linear_groups(n: u32) -> (u32, u32) {
    let g = n.div_ceil(LINEAR_WORKGROUP).max(1);
    let x = g.min(65535);
    (x, g.div_ceil(x))
}

impl MultiPassBuffers {
    pub fn new(
        ctx: &GpuContext,
        rays: u32,
        passes: u32,
        state_layout: &wgpu::BindGroupLayout,
        args_layout: &wgpu::BindGroupLayout,
    ) -> Result<MultiPassBuffers> {
        let d = &ctx.device;
        let state_size = rays as u64 * std::mem::size_of::<RayState>() as u64;
        let list_size = 2 * rays as u64 * 4;
        let max = ctx.limits.max_storage_buffer_binding_size.min(ctx.limits.max_buffer_size);
        if state_size > max || list_size > max {
            return Err(Error::DeviceLimit(format!(
                "multi-pass state for {rays} rays needs {state_size} bytes; {} allows {max} per buffer",
                ctx.info.name
            )));
        }
        use wgpu::BufferUsages as U;
        let buf = |label, size, usage| {
            d.create_buffer(&wgpu::BufferDescriptor { label: Some(label), size, usage, mapped_at_creation: false })
        };
        let states = buf("multipass.states", state_size, U::STORAGE);
        let lists = buf("multipass.lists", list_size, U::STORAGE);
        let frame = buf("multipass.frame", std::mem::size_of::<PassFrame>() as u64, U::STORAGE | U::COPY_DST | U::COPY_SRC);
        let counts_size = passes as u64 * 3 * 4;
        let pass_counts = buf("multipass.pass_counts", counts_size, U::STORAGE | U::COPY_DST | U::COPY_SRC);
        let args = buf("multipass.args", std::mem::size_of::<DispatchArgs>() as u64, U::STORAGE | U::INDIRECT);
        let frame_read = buf("multipass.frame.read", std::mem::size_of::<PassFrame>() as u64, U::MAP_READ | U::COPY_DST);
        let counts_read = buf("multipass.pass_counts.read", counts_size, U::MAP_READ | U::COPY_DST);
        let finished = buf("multipass.finished", 4, U::STORAGE | U::COPY_DST | U::COPY_SRC);
        let finished_read = buf("multipass.finished.read", 4, U::MAP_READ | U::COPY_DST);
        let sections_size = 2 * MAX_SECTIONS as u64 * 4;
        let section_counts = buf("multipass.section_counts", sections_size, U::STORAGE | U::COPY_DST | U::COPY_SRC);
        let sections_read = buf("multipass.section_counts.read", sections_size, U::MAP_READ | U::COPY_DST);
        let state_group = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("multipass.state"),
            layout: state_layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: states.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: lists.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 2, resource: frame.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 3, resource: pass_counts.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 4, resource: finished.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 5, resource: section_counts.as_entire_binding() },
            ],
        });
        let args_group = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("multipass.args"),
            layout: args_layout,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: args.as_entire_binding() }],
        });
        Ok(MultiPassBuffers {
            rays,
            passes,
            frame,
            pass_counts,
            args,
            frame_read,
            counts_read,
            finished,
            finished_read,
            section_counts,
            sections_read,
            state_group,
            args_group,
        })
    }

    pub fn fits(&self, rays: u32, passes: u32) -> bool {
        self.rays == rays && self.passes == passes
    }

    /// Resets the control block (pass index to u32::MAX so `begin_pass` makes it 0) and the
    /// per-pass counts.
    pub fn reset(&self, queue: &wgpu::Queue, enc: &mut wgpu::CommandEncoder) {
        let f = PassFrame { pass_index: u32::MAX, ..Default::default() };
        queue.write_buffer(&self.frame, 0, bytemuck::bytes_of(&f));
        // Cleared on the GPU: no per-frame host allocation or upload of zeros.
        enc.clear_buffer(&self.pass_counts, 0, None);
        enc.clear_buffer(&self.finished, 0, None);
        enc.clear_buffer(&self.section_counts, 0, None);
    }

    /// Copies the finished-ray count for `finished_rays` after the encoder's batch.
    pub fn copy_finished(&self, enc: &mut wgpu::CommandEncoder) {
        enc.copy_buffer_to_buffer(&self.finished, 0, &self.finished_read, 0, 4);
    }

    /// Rays finished by the last submitted batch (waits for it).
    pub fn finished_rays(&self, ctx: &GpuContext) -> Result<u32> {
        let b = ctx.read_buffer(&self.finished_read)?;
        Ok(u32::from_le_bytes(b[..4].try_into().expect("4 bytes")))
    }

    /// Encodes the setup stage (when `setup`) and then `passes` passes into one compute pass.
    /// `layers`: a geometry frame's peel output, group 3 of its setup / intermediate / main
    /// stages (the control stages have the indirect arguments there).
    #[allow(clippy::too_many_arguments)]
    pub fn encode(
        &self,
        pass: &mut wgpu::ComputePass<'_>,
        p: &Pipelines,
        frame_group: &wgpu::BindGroup,
        skip_group: &wgpu::BindGroup,
        layers: Option<&wgpu::BindGroup>,
        rays: u32,
        setup: bool,
        passes: std::ops::Range<u32>,
        compaction: bool,
    ) {
        let (gx, gy) = linear_groups(rays);
        pass.set_bind_group(0, frame_group, &[]);
        pass.set_bind_group(1, skip_group, &[]);
        pass.set_bind_group(2, &self.state_group, &[]);
        let ray_stages = |pass: &mut wgpu::ComputePass<'_>| {
            if let Some(l) = layers {
                pass.set_bind_group(3, l, &[]);
            }
        };
        let control_stages = |pass: &mut wgpu::ComputePass<'_>| pass.set_bind_group(3, &self.args_group, &[]);
        if setup {
            ray_stages(pass);
            pass.set_pipeline(&p.setup);
            pass.dispatch_workgroups(gx, gy, 1);
        }
        let list_offset = 0;
        let main_offset = 16;
        for _ in passes {
            control_stages(pass);
            pass.set_pipeline(&p.begin);
            pass.dispatch_workgroups(1, 1, 1);
            if compaction {
                pass.set_pipeline(&p.cull);
                pass.dispatch_workgroups(gx, gy, 1);
                pass.set_pipeline(&p.list_args);
                pass.dispatch_workgroups(1, 1, 1);
                ray_stages(pass);
                pass.set_pipeline(&p.intermediate);
                pass.dispatch_workgroups_indirect(&self.args, list_offset);
                control_stages(pass);
                pass.set_pipeline(&p.main_args);
                pass.dispatch_workgroups(1, 1, 1);
                ray_stages(pass);
                pass.set_pipeline(&p.march);
                pass.dispatch_workgroups_indirect(&self.args, main_offset);
            } else {
                ray_stages(pass);
                pass.set_pipeline(&p.intermediate);
                pass.dispatch_workgroups(gx, gy, 1);
                pass.set_pipeline(&p.march);
                pass.dispatch_workgroups(gx, gy, 1);
            }
        }
    }

    pub fn copy_results(&self, enc: &mut wgpu::CommandEncoder) {
        enc.copy_buffer_to_buffer(&self.frame, 0, &self.frame_read, 0, self.frame.size());
        enc.copy_buffer_to_buffer(&self.pass_counts, 0, &self.counts_read, 0, self.pass_counts.size());
        enc.copy_buffer_to_buffer(&self.section_counts, 0, &self.sections_read, 0, self.section_counts.size());
    }

    /// The first `sections` layer sections' counts of the last frame (geometry frames).
    pub fn read_sections(&self, ctx: &GpuContext, sections: u32) -> Result<Vec<LayerCounts>> {
        let b = ctx.read_buffer(&self.sections_read)?;
        let words: &[u32] = bytemuck::cast_slice(&b);
        Ok((0..sections.min(MAX_SECTIONS) as usize)
            .map(|k| LayerCounts { intermediate: words[2 * k] as u64, main: words[2 * k + 1] as u64 })
            .collect())
    }

    /// Per-pass counts (trailing empty passes dropped) and the frame's terminated rays.
    pub fn read_results(&self, ctx: &GpuContext, passes: u32) -> Result<(Vec<PassCounts>, u64)> {
        let f = ctx.read_buffer(&self.frame_read)?;
        let frame: PassFrame = *bytemuck::from_bytes(&f);
        let c = ctx.read_buffer(&self.counts_read)?;
        let words: &[u32] = bytemuck::cast_slice(&c);
        let mut out: Vec<PassCounts> = (0..passes as usize)
            .map(|p| PassCounts {
                intermediate: words[3 * p] as u64,
                main: words[3 * p + 1] as u64,
                samples: words[3 * p + 2] as u64,
            })
            .collect();
        while out.last().is_some_and(|p| *p == PassCounts::default()) {
            out.pop();
        }
        Ok((out, frame.terminated as u64))
    }
}
