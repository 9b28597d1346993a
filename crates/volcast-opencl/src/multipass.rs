//! The multi-pass schedule on OpenCL: the per-ray state and work lists, and the host loop that
//! runs `ray_setup` once and per pass `cull`, `intermediate` and `march_pass`
//! (`opencl/multipass.cl`). OpenCL 1.2 has no indirect dispatch, so the host sizes each launch
//! from the lists' lengths (`render_multipass` says how that differs from wgpu).

use super::device::{cl_err, launch};
use super::program::FrameArgs;
use super::OpenClBackend;
use ocl::flags::MemFlags;
use ocl::{Buffer, Event};
use volcast_core::backend::{LayerCounts, PassCounts};
use volcast_core::error::Result;
use volcast_core::layout::{PassFrame, RayState, LINEAR_WORKGROUP};

/// Multi-pass state for one image size and pass count.
pub(super) struct MultiPassBuffers {
    rays: u32,
    passes: u32,
    /// `RayState` per ray, as u32 words.
    pub(super) states: Buffer<u32>,
    /// [0, rays) the pass's candidates, [rays, 2 rays) its main-stage rays.
    pub(super) lists: Buffer<u32>,
    /// One `PassFrame`.
    pub(super) frame: Buffer<u32>,
    /// Per pass: rays of the intermediate stage, rays of the main stage, samples.
    pub(super) pass_counts: Buffer<u32>,
}

/// Work-items of a 1-D launch over `n` items: whole work-groups of LINEAR_WORKGROUP, each
/// work-item checking its index against `n` (as wgpu's dispatch of ceil(n / 64) groups).
fn linear_size(n: u32) -> usize {
    (n.div_ceil(LINEAR_WORKGROUP) * LINEAR_WORKGROUP) as usize
}

impl OpenClBackend {
    /// The multi-pass buffers for `rays` rays and `passes` passes (kept between frames).
    pub(super) fn ensure_multipass(&mut self, rays: u32, passes: u32) -> Result<()> {
        if matches!(&self.mp, Some(m) if m.rays == rays && m.passes == passes) {
            return Ok(());
        }
        self.mp = None;
        let words = |what: &str, n: u64| -> Result<Buffer<u32>> {
            self.check_alloc(n * 4, || format!("multi-pass {what} for {rays} rays needs {} bytes", n * 4))?;
            self.device_buffer(what, n as usize, MemFlags::new().read_write())
        };
        let state_words = (std::mem::size_of::<RayState>() / 4) as u64;
        self.mp = Some(MultiPassBuffers {
            rays,
            passes,
            states: words("ray states", rays as u64 * state_words)?,
            lists: words("work lists", 2 * rays as u64)?,
            frame: words("pass frame", (std::mem::size_of::<PassFrame>() / 4) as u64)?,
            pass_counts: words("pass counts", 3 * passes as u64)?,
        });
        Ok(())
    }
}

/// A multi-pass frame: `ray_setup`, then per pass `cull`, `intermediate`, `march_pass`, with
/// the same per-ray decisions as `backend::wgpu::multipass` (and the same pass count).
/// Returns the per-pass counts (trailing all-zero passes dropped, as wgpu and the CPU do), the
/// rays that terminated and, with geometry, the counts of every layer section (`n + 1`, none
/// dropped, as on the CPU).
///
/// How this differs from wgpu's indirect dispatch: OpenCL 1.2 cannot size a launch from a
/// device buffer, so the host runs the pass loop. At the start of each pass it writes
/// `PassFrame { pass_index, list_len: 0, main_len: 0 }` (non-blocking, from `headers`, which
/// outlives the queue's work), where wgpu's passes read their index from a per-pass uniform
/// slot and keep their list lengths per pass. With compaction it reads
/// back `list_len` after `cull` and `main_len` after `intermediate` (one-word blocking reads:
/// two host round trips per pass, which wgpu avoids) and launches `intermediate` /
/// `march_pass` over exactly those lists, rounded up to whole work-groups, or not at all when a
/// list is empty (wgpu dispatches zero groups). Without compaction (naive) nothing is read back
/// between passes: `intermediate` and `march_pass` run over every ray each pass and check
/// eligibility themselves (`skip.misc.z == 1`), as on wgpu.
pub(super) fn render_multipass(
    args: &FrameArgs,
    mp: &MultiPassBuffers,
    compaction: bool,
    events: &mut Vec<Event>,
) -> Result<(Vec<PassCounts>, u64, Vec<LayerCounts>)> {
    let q = args.queue;
    let (rays, passes) = (mp.rays, mp.passes);
    let setup = args.kernel("ray_setup", Some(mp))?;
    let cull = args.kernel("cull", Some(mp))?;
    let intermediate = args.kernel("intermediate", Some(mp))?;
    let march = args.kernel("march_pass", Some(mp))?;
    let lws = LINEAR_WORKGROUP as usize;
    mp.frame.write(&[0u32; 4][..]).queue(q).enq().map_err(cl_err("pass frame reset"))?;
    mp.pass_counts.write(&vec![0u32; 3 * passes as usize][..]).queue(q).enq().map_err(cl_err("pass counts reset"))?;
    let section_words = args.layers.map_or(0, |l| 2 * (l.n as usize + 1));
    if let Some(l) = args.layers {
        l.sections.write(&vec![0u32; section_words][..]).queue(q).enq().map_err(cl_err("section counts reset"))?;
    }
    launch(&setup, linear_size(rays), lws, events, "ray_setup")?;
    let headers: Vec<[u32; 3]> = (0..passes).map(|p| [p, 0, 0]).collect();
    let looped = (|| -> Result<()> {
        for header in &headers {
            // SAFETY: `headers` lives until queue.finish() below has returned, on every path.
            unsafe { mp.frame.write(&header[..]).queue(q).block(false).enq() }.map_err(cl_err("pass start"))?;
            if !compaction {
                launch(&intermediate, linear_size(rays), lws, events, "intermediate (naive)")?;
                launch(&march, linear_size(rays), lws, events, "march_pass (naive)")?;
                continue;
            }
            launch(&cull, linear_size(rays), lws, events, "cull")?;
            let mut len = [0u32];
            mp.frame.read(&mut len[..]).offset(1).queue(q).enq().map_err(cl_err("list length readback"))?;
            if len[0] == 0 {
                continue;
            }
            launch(&intermediate, linear_size(len[0]), lws, events, "intermediate")?;
            mp.frame.read(&mut len[..]).offset(2).queue(q).enq().map_err(cl_err("main list length readback"))?;
            if len[0] > 0 {
                launch(&march, linear_size(len[0]), lws, events, "march_pass")?;
            }
        }
        Ok(())
    })();
    // The non-blocking header writes read `headers`: let them finish before it can drop.
    let finished = q.finish().map_err(cl_err("multi-pass queue finish"));
    looped?;
    finished?;
    drop(headers);
    let mut words = vec![0u32; 3 * passes as usize];
    mp.pass_counts.read(&mut words).queue(q).enq().map_err(cl_err("pass counts readback"))?;
    let mut frame = [0u32; 4];
    mp.frame.read(&mut frame[..]).queue(q).enq().map_err(cl_err("pass frame readback"))?;
    let mut out: Vec<PassCounts> = words
        .chunks_exact(3)
        .map(|c| PassCounts { intermediate: c[0] as u64, main: c[1] as u64, samples: c[2] as u64 })
        .collect();
    while out.last().is_some_and(|p| *p == PassCounts::default()) {
        out.pop();
    }
    let mut sections = Vec::new();
    if let Some(l) = args.layers {
        let mut words = vec![0u32; section_words];
        l.sections.read(&mut words).queue(q).enq().map_err(cl_err("section counts readback"))?;
        sections = words.chunks_exact(2).map(|c| LayerCounts { intermediate: c[0] as u64, main: c[1] as u64 }).collect();
    }
    Ok((out, frame[3] as u64, sections))
}
