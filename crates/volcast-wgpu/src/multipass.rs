//! The multi-pass ray caster on wgpu: setup, then per pass cull / intermediate / main, with the
//! work lists compacted and the heavy stages dispatched indirectly over them.
//!
//! No single-thread control stage runs between them (issue 19, item 3): a pass reads its index
//! from its own 256-byte slot of `pass_ctl` (bound at a dynamic offset), its list lengths are its
//! own words of `pass_counts`, and each append that opens a workgroup raises the list's indirect
//! arguments by atomicMax (wgsl/multipass.wgsl `args_for_slot`), in per-pass slots of
//! `list_args` and `main_args` zeroed once a frame. The compacted pass is three dispatches and
//! the naive one (`compaction = false`) two, where they were six and three: on a GPU each
//! dependent dispatch costs a few microseconds even with nothing to do.
//!
//! Passes go into compute passes of `BATCH_PASSES` passes each. After each batch the host reads
//! one counter, the rays finished so far, and stops the frame once every ray is: the pass count
//! is fixed up front from the longest chord the box allows, but most rays end well before it,
//! and on a GPU a pass costs tens of microseconds of dispatches even when it has nothing to do.

use super::bindings as bind;
use super::context::GpuContext;
use crate::context::Create;
use volcast_core::backend::{LayerCounts, PassCounts};
use volcast_core::error::{Error, Result};
use volcast_core::layout::{PassFrame, RayState, LINEAR_WORKGROUP};
use volcast_core::scene::Scene;

/// Layer sections the section counters hold: `geometry::MAX_LAYERS + 1` (MAX_SECTIONS in
/// wgsl/multipass.wgsl).
pub const MAX_SECTIONS: u32 = volcast_core::geometry::MAX_LAYERS + 1;

/// Passes between two checks of the finished-ray count: each check is a host round trip, so
/// not every pass; a frame runs at most this many passes past its last ray.
pub const BATCH_PASSES: u32 = 16;

/// Passes of a multi-pass frame (see `Scene::pass_count`).
pub fn pass_count(scene: &Scene) -> u32 {
    scene.pass_count()
}

/// Words of `pass_counts` per pass (PASS_WORDS in wgsl/multipass.wgsl): the three counts read
/// back as `PassCounts`, then the candidate and main list lengths.
pub const PASS_WORDS: u64 = 5;

/// Bytes of one pass's indirect arguments in `list_args` / `main_args` (x, y, z, unused).
const ARGS_STRIDE: u64 = 16;

pub struct Pipelines {
    pub setup: wgpu::ComputePipeline,
    pub cull: wgpu::ComputePipeline,
    pub intermediate: wgpu::ComputePipeline,
    pub march: wgpu::ComputePipeline,
}

pub struct MultiPassBuffers {
    rays: u32,
    passes: u32,
    frame: wgpu::Buffer,
    pass_counts: wgpu::Buffer,
    /// Per pass: the candidate list's and the main list's indirect arguments.
    list_args: wgpu::Buffer,
    main_args: wgpu::Buffer,
    /// Bytes between two passes' slots of `pass_ctl` (the adapter's uniform offset alignment).
    ctl_stride: u32,
    frame_read: wgpu::Buffer,
    counts_read: wgpu::Buffer,
    /// Rays finished so far (one u32), and its readback between batches of passes.
    finished: wgpu::Buffer,
    finished_read: wgpu::Buffer,
    /// Geometry: intermediate and main rays per layer section (2 u32 a section, MAX_SECTIONS
    /// sections as in multipass.wgsl), and its readback.
    section_counts: wgpu::Buffer,
    sections_read: wgpu::Buffer,
    /// Group 2 with `main_args` writable (setup, cull, intermediate), and with a stand-in there
    /// for the main stage, which is dispatched from `main_args`.
    state_group: wgpu::BindGroup,
    state_group_march: wgpu::BindGroup,
    args_group: wgpu::BindGroup,
}

pub fn state_group_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    let rw = |binding| bind::compute(binding, bind::storage(false));
    // The pass's slot of `pass_ctl`: one vec4<u32> at a dynamic offset.
    let pass_ctl = bind::compute(6, bind::uniform_dynamic(std::num::NonZeroU64::new(16)));
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("multipass.state.bgl"),
        entries: &[rw(0), rw(1), rw(2), rw(3), rw(4), rw(5), pass_ctl, rw(7)],
    })
}

pub fn args_group_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("multipass.args.bgl"),
        entries: &[bind::compute(0, bind::storage(false))],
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
            d.make_buffer(&wgpu::BufferDescriptor { label: Some(label), size, usage, mapped_at_creation: false })
        };
        let states = buf("multipass.states", state_size, U::STORAGE);
        let lists = buf("multipass.lists", list_size, U::STORAGE);
        let frame = buf("multipass.frame", std::mem::size_of::<PassFrame>() as u64, U::STORAGE | U::COPY_DST | U::COPY_SRC);
        let counts_size = passes as u64 * PASS_WORDS * 4;
        let pass_counts = buf("multipass.pass_counts", counts_size, U::STORAGE | U::COPY_DST | U::COPY_SRC);
        let args_size = passes as u64 * ARGS_STRIDE;
        let list_args = buf("multipass.list_args", args_size, U::STORAGE | U::INDIRECT | U::COPY_DST);
        let main_args = buf("multipass.main_args", args_size, U::STORAGE | U::INDIRECT | U::COPY_DST);
        let main_args_stand_in = buf("multipass.main_args.stand_in", ARGS_STRIDE, U::STORAGE);
        // Pass k's index at byte k * ctl_stride, written once: the passes never change it.
        let ctl_stride = ctx.limits.min_uniform_buffer_offset_alignment.max(16);
        let ctl_words = ctl_stride as usize / 4;
        let mut ctl = vec![0u32; passes.max(1) as usize * ctl_words];
        for k in 0..passes as usize {
            ctl[k * ctl_words] = k as u32;
        }
        let pass_ctl = d.make_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("multipass.pass_ctl"),
            contents: bytemuck::cast_slice(&ctl),
            usage: U::UNIFORM,
        });
        let frame_read = buf("multipass.frame.read", std::mem::size_of::<PassFrame>() as u64, U::MAP_READ | U::COPY_DST);
        let counts_read = buf("multipass.pass_counts.read", counts_size, U::MAP_READ | U::COPY_DST);
        let finished = buf("multipass.finished", 4, U::STORAGE | U::COPY_DST | U::COPY_SRC);
        let finished_read = buf("multipass.finished.read", 4, U::MAP_READ | U::COPY_DST);
        let sections_size = 2 * MAX_SECTIONS as u64 * 4;
        let section_counts = buf("multipass.section_counts", sections_size, U::STORAGE | U::COPY_DST | U::COPY_SRC);
        let sections_read = buf("multipass.section_counts.read", sections_size, U::MAP_READ | U::COPY_DST);
        let state = |label, main_args: &wgpu::Buffer| {
            d.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some(label),
                layout: state_layout,
                entries: &[
                    wgpu::BindGroupEntry { binding: 0, resource: states.as_entire_binding() },
                    wgpu::BindGroupEntry { binding: 1, resource: lists.as_entire_binding() },
                    wgpu::BindGroupEntry { binding: 2, resource: frame.as_entire_binding() },
                    wgpu::BindGroupEntry { binding: 3, resource: pass_counts.as_entire_binding() },
                    wgpu::BindGroupEntry { binding: 4, resource: finished.as_entire_binding() },
                    wgpu::BindGroupEntry { binding: 5, resource: section_counts.as_entire_binding() },
                    wgpu::BindGroupEntry {
                        binding: 6,
                        resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                            buffer: &pass_ctl,
                            offset: 0,
                            size: std::num::NonZeroU64::new(16),
                        }),
                    },
                    wgpu::BindGroupEntry { binding: 7, resource: main_args.as_entire_binding() },
                ],
            })
        };
        let state_group = state("multipass.state", &main_args);
        let state_group_march = state("multipass.state.march", &main_args_stand_in);
        let args_group = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("multipass.args"),
            layout: args_layout,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: list_args.as_entire_binding() }],
        });
        Ok(MultiPassBuffers {
            rays,
            passes,
            frame,
            pass_counts,
            list_args,
            main_args,
            ctl_stride,
            frame_read,
            counts_read,
            finished,
            finished_read,
            section_counts,
            sections_read,
            state_group,
            state_group_march,
            args_group,
        })
    }

    pub fn fits(&self, rays: u32, passes: u32) -> bool {
        self.rays == rays && self.passes == passes
    }

    /// Resets the control block, the per-pass counts and list lengths, and every pass's
    /// indirect arguments (zero groups until an append raises them).
    pub fn reset(&self, enc: &mut wgpu::CommandEncoder) {
        // Cleared on the GPU: no per-frame host allocation or upload of zeros.
        enc.clear_buffer(&self.frame, 0, None);
        enc.clear_buffer(&self.pass_counts, 0, None);
        enc.clear_buffer(&self.list_args, 0, None);
        enc.clear_buffer(&self.main_args, 0, None);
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
        let ray_stages = |pass: &mut wgpu::ComputePass<'_>| {
            if let Some(l) = layers {
                pass.set_bind_group(3, l, &[]);
            }
        };
        if setup {
            pass.set_bind_group(2, &self.state_group, &[0]);
            ray_stages(pass);
            pass.set_pipeline(&p.setup);
            pass.dispatch_workgroups(gx, gy, 1);
        }
        for k in passes {
            let ctl = [k * self.ctl_stride];
            let args = k as u64 * ARGS_STRIDE;
            pass.set_bind_group(2, &self.state_group, &ctl);
            if compaction {
                pass.set_bind_group(3, &self.args_group, &[]);
                pass.set_pipeline(&p.cull);
                pass.dispatch_workgroups(gx, gy, 1);
                ray_stages(pass);
                pass.set_pipeline(&p.intermediate);
                pass.dispatch_workgroups_indirect(&self.list_args, args);
                pass.set_bind_group(2, &self.state_group_march, &ctl);
                pass.set_pipeline(&p.march);
                pass.dispatch_workgroups_indirect(&self.main_args, args);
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
            .map(|p| p * PASS_WORDS as usize)
            .map(|w| PassCounts { intermediate: words[w] as u64, main: words[w + 1] as u64, samples: words[w + 2] as u64 })
            .collect();
        while out.last().is_some_and(|p| *p == PassCounts::default()) {
            out.pop();
        }
        Ok((out, frame.terminated as u64))
    }
}
