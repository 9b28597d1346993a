//! The render thread: owns the backend (on the window's device), renders what the event loop
//! asks, and wakes it when a frame is done, so neither a slow frame nor a skip-structure rebuild
//! (part of the frame that first needs it) ever blocks the window. Only the newest display
//! request is rendered; every screenshot is.

use super::stats::FrameStats;
use crate::backend::wgpu::context::GpuContext;
use crate::backend::wgpu::fragment::FragmentBackend;
use crate::backend::wgpu::WgpuBackend;
use crate::backend::{Backend, BackendKind, Frame};
use crate::scene::Scene;
use std::path::PathBuf;
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::Arc;

pub enum Job {
    /// A frame for the window at `1 / divisor` of the scene's size along each side.
    Display { scene: Box<Scene>, divisor: u32, id: u64 },
    /// The scene at full size into a PNG, through `Frame::save_png` as `volcast render` writes.
    Screenshot { scene: Box<Scene>, path: PathBuf },
}

pub enum Done {
    Display { frame: Box<Frame>, stats: FrameStats, id: u64 },
    Screenshot { path: PathBuf },
    Failed { id: Option<u64>, error: String },
}

pub struct Worker {
    tx: Option<Sender<Job>>,
    pub rx: Receiver<Done>,
    thread: Option<std::thread::JoinHandle<()>>,
}

/// The scene at `1 / divisor` of its size along each side (at least one pixel).
pub fn scaled(scene: &Scene, divisor: u32) -> Scene {
    let mut s = scene.clone();
    s.width = (scene.width / divisor).max(1);
    s.height = (scene.height / divisor).max(1);
    s
}

impl Worker {
    /// Starts the thread; `wake` is called after each finished job.
    pub fn spawn(kind: BackendKind, ctx: Arc<GpuContext>, wake: impl Fn() + Send + 'static) -> Worker {
        let (tx, jobs) = channel::<Job>();
        let (done, rx) = channel::<Done>();
        let thread = std::thread::Builder::new()
            .name("volcast-render".into())
            .spawn(move || {
                let made: crate::Result<Box<dyn Backend>> = match kind {
                    BackendKind::Fragment => {
                        WgpuBackend::with_context(ctx).map(|b| Box::new(FragmentBackend::with_backend(b)) as _)
                    }
                    _ => WgpuBackend::with_context(ctx).map(|b| Box::new(b) as _),
                };
                let mut backend = match made {
                    Ok(b) => b,
                    Err(e) => {
                        let _ = done.send(Done::Failed { id: None, error: super::state::chain(&e) });
                        wake();
                        return;
                    }
                };
                while let Ok(first) = jobs.recv() {
                    // Everything queued meanwhile: every screenshot, and the newest display frame.
                    let mut pending = vec![first];
                    pending.extend(jobs.try_iter());
                    let newest = pending.iter().rposition(|j| matches!(j, Job::Display { .. }));
                    for (i, job) in pending.into_iter().enumerate() {
                        if matches!(job, Job::Display { .. }) && Some(i) != newest {
                            continue;
                        }
                        let _ = done.send(run(backend.as_mut(), job));
                        wake();
                    }
                }
            })
            .expect("spawning the render thread");
        Worker { tx: Some(tx), rx, thread: Some(thread) }
    }

    /// Queues a job; false once the thread has stopped.
    pub fn send(&self, job: Job) -> bool {
        self.tx.as_ref().is_some_and(|tx| tx.send(job).is_ok())
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        // Closing the channel ends the thread's loop after its current job.
        self.tx = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// One job; a panic inside the backend (a wgpu validation error) becomes a message.
fn run(backend: &mut dyn Backend, job: Job) -> Done {
    let id = match &job {
        Job::Display { id, .. } => Some(*id),
        Job::Screenshot { .. } => None,
    };
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| match job {
        Job::Display { scene, divisor, id } => {
            let frame = backend.render(&scaled(&scene, divisor)).map_err(|e| super::state::chain(&e))?;
            let stats = FrameStats::of(&frame, divisor);
            Ok(Done::Display { frame: Box::new(frame), stats, id })
        }
        Job::Screenshot { scene, path } => {
            let frame = backend.render(&scene).map_err(|e| super::state::chain(&e))?;
            frame.save_png(&path).map_err(|e| super::state::chain(&e))?;
            Ok(Done::Screenshot { path })
        }
    }));
    match result {
        Ok(Ok(done)) => done,
        Ok(Err(error)) => Done::Failed { id, error },
        Err(panic) => {
            let what = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown panic".into());
            Done::Failed { id, error: format!("the renderer failed: {what}") }
        }
    }
}
