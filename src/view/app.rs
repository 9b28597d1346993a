//! The window: winit's event loop (X11 or Wayland), one wgpu device shared by the surface, egui
//! and the ray caster (an adapter compatible with the surface), the render thread
//! (worker.rs), the preview rule (stats.rs) and the scene file's watch.
//!
//! Each frame the egui layout (ui.rs) returns inputs, which go to `ViewState::handle`; a change
//! sends the scene to the render thread; its finished frames become the image egui draws. A
//! lost or outdated surface is configured again; a window of zero size draws nothing until it
//! has a size again; closing the window ends the loop.

// The window's own readback texture and buffer (F12) are not the ray caster's: not counted
// by `context::Create`.
#![allow(clippy::disallowed_methods)]

use super::state::{Input, Outcome, ViewState};
use super::stats::{preview_divisor, Stats, SETTLE_MS};
use super::worker::{Done, Job, Worker};
use crate::backend::wgpu::context::GpuContext;
use crate::backend::BackendKind;
use anyhow::{anyhow, Result};
use std::sync::Arc;
use std::time::{Duration, Instant};
use winit::application::ApplicationHandler;
use winit::event::WindowEvent;
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop, EventLoopProxy};
use winit::window::{Window, WindowId};

/// How often the scene file's modification time is read.
const WATCH_EVERY: Duration = Duration::from_millis(500);
/// Shortest time between two redraws the window asks itself for (input redraws at once).
const REDRAW_EVERY: Duration = Duration::from_millis(100);

/// Options of the window.
pub struct WindowOptions {
    pub backend: BackendKind,
    pub print_camera: bool,
}

#[derive(Debug, Clone, Copy)]
enum Wake {
    FrameDone,
}

struct Gfx {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    ctx: Arc<GpuContext>,
    egui: egui::Context,
    egui_state: egui_winit::State,
    renderer: egui_wgpu::Renderer,
    image: Option<egui::TextureHandle>,
    worker: Worker,
}

struct App {
    state: ViewState,
    opts: WindowOptions,
    proxy: EventLoopProxy<Wake>,
    gfx: Option<Gfx>,
    fatal: Option<anyhow::Error>,
    stats: Stats,
    messages: Vec<String>,
    /// The scene changed since the last frame sent.
    dirty: bool,
    /// The display job in flight: its id, what it is doing, since when.
    in_flight: Option<(u64, &'static str, Instant)>,
    next_id: u64,
    /// Divisor of the frame on screen.
    shown_divisor: u32,
    last_gesture: Option<Instant>,
    last_watch: Instant,
    first_frame_told: bool,
    last_redraw: Instant,
    window_shot: Option<std::path::PathBuf>,
    /// The last frame's skip-structure key (skip mode, TF, nn build): a job that changes it
    /// rebuilds the structures.
    last_skip_key: Option<(crate::scene::SkipMode, crate::transfer::TransferFunction, crate::scene::NnBuild)>,
}

/// Opens the window and runs until it is closed.
pub fn run(state: ViewState, opts: WindowOptions) -> Result<()> {
    let event_loop = EventLoop::<Wake>::with_user_event().build().map_err(|e| {
        anyhow!("cannot open a window: {e}. `volcast view` needs a display (X11: DISPLAY, Wayland: WAYLAND_DISPLAY); without one use --script, or `volcast render`")
    })?;
    let proxy = event_loop.create_proxy();
    let mut app = App {
        state,
        opts,
        proxy,
        gfx: None,
        fatal: None,
        stats: Stats::default(),
        messages: Vec::new(),
        dirty: true,
        in_flight: None,
        next_id: 0,
        shown_divisor: 1,
        last_gesture: None,
        last_watch: Instant::now(),
        first_frame_told: false,
        last_redraw: Instant::now(),
        window_shot: None,
        last_skip_key: None,
    };
    event_loop.run_app(&mut app).map_err(|e| anyhow!("the window's event loop failed: {e}"))?;
    if let Some(e) = app.fatal {
        return Err(e);
    }
    if app.opts.print_camera {
        print!("{}", crate::scene::save::camera_toml(&app.state.scene.camera));
    }
    Ok(())
}

impl App {
    fn start(&mut self, el: &ActiveEventLoop) -> Result<()> {
        let sc = &self.state.scene;
        let title = format!("volcast view - {}", self.state.scene_path.display());
        // The image at its own size beside the panel, within a 1600x1000 window, and tall
        // enough for the panel's settings and TF editor.
        let w = (sc.width as f64 + super::ui::PANEL_WIDTH as f64 + 16.0).clamp(640.0, 1600.0);
        let h = (sc.height as f64 + 16.0).clamp(720.0, 1000.0);
        let attrs = Window::default_attributes().with_title(title).with_inner_size(winit::dpi::LogicalSize::new(w, h));
        let window = Arc::new(el.create_window(attrs).map_err(|e| anyhow!("cannot create the window: {e}"))?);
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_with_display_handle_from_env(Box::new(el.owned_display_handle())));
        let surface =
            instance.create_surface(window.clone()).map_err(|e| anyhow!("cannot make a wgpu surface for the window: {e}"))?;
        let ctx = Arc::new(GpuContext::with_instance(&instance, Some(&surface))?);
        let size = window.inner_size();
        let caps = surface.get_capabilities(&ctx.adapter);
        let format = caps
            .formats
            .iter()
            .copied()
            .find(|f| f.is_srgb())
            .or_else(|| caps.formats.first().copied())
            .ok_or_else(|| anyhow!("the adapter {} cannot present to this window", ctx.adapter_name()))?;
        let config = wgpu::SurfaceConfiguration {
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            format,
            width: size.width.max(1),
            height: size.height.max(1),
            present_mode: wgpu::PresentMode::AutoVsync,
            desired_maximum_frame_latency: 2,
            alpha_mode: caps.alpha_modes.first().copied().unwrap_or(wgpu::CompositeAlphaMode::Auto),
            view_formats: vec![],
            color_space: wgpu::SurfaceColorSpace::Auto,
        };
        if size.width > 0 && size.height > 0 {
            surface.configure(&ctx.device, &config);
        }
        let egui = egui::Context::default();
        let egui_state = egui_winit::State::new(
            egui.clone(),
            egui::ViewportId::ROOT,
            &window,
            Some(window.scale_factor() as f32),
            None,
            Some(ctx.limits.max_texture_dimension_2d as usize),
        );
        let renderer = egui_wgpu::Renderer::new(&ctx.device, format, egui_wgpu::RendererOptions::default());
        let proxy = self.proxy.clone();
        let worker = Worker::spawn(self.opts.backend, ctx.clone(), move || {
            let _ = proxy.send_event(Wake::FrameDone);
        });
        self.gfx = Some(Gfx { window, surface, config, ctx, egui, egui_state, renderer, image: None, worker });
        Ok(())
    }

    fn interacting(&self) -> bool {
        self.state.editor.dragging() || self.last_gesture.is_some_and(|t| t.elapsed() < Duration::from_millis(SETTLE_MS))
    }

    /// Takes the render thread's results.
    fn collect(&mut self) {
        let Some(g) = self.gfx.as_mut() else { return };
        while let Ok(done) = g.worker.rx.try_recv() {
            match done {
                Done::Display { frame, stats, id } => {
                    if self.in_flight.is_some_and(|(i, ..)| i == id) {
                        self.in_flight = None;
                    }
                    let img = frame.to_rgba8();
                    let ci =
                        egui::ColorImage::from_rgba_unmultiplied([img.width() as usize, img.height() as usize], img.as_raw());
                    match g.image.as_mut() {
                        Some(t) => t.set(ci, egui::TextureOptions::LINEAR),
                        None => g.image = Some(g.egui.load_texture("volcast.view.image", ci, egui::TextureOptions::LINEAR)),
                    }
                    self.shown_divisor = stats.divisor;
                    self.stats.push(stats);
                }
                Done::Screenshot { path } => {
                    println!("volcast view: screenshot {}", path.display());
                    self.messages.push(format!("screenshot {}", path.display()));
                }
                Done::Failed { id, error } => {
                    if id.is_none() || self.in_flight.is_some_and(|(i, ..)| Some(i) == id) {
                        self.in_flight = None;
                    }
                    eprintln!("volcast view: error: {error}");
                    self.state.error = Some(error);
                }
            }
        }
    }

    /// Sends the scene to the render thread when it changed or a preview waits to be refined.
    fn schedule(&mut self) {
        if self.in_flight.is_some() || self.gfx.is_none() {
            return;
        }
        let interacting = self.interacting();
        let refine = self.shown_divisor > 1 && !interacting;
        if !(self.dirty || refine) {
            return;
        }
        let divisor = preview_divisor(self.stats.last_full.map(|s| s.ms()), interacting);
        let sc = &self.state.scene;
        let key = (sc.skip, sc.transfer.clone(), sc.nn_build);
        let structured = !matches!(sc.skip, crate::scene::SkipMode::None | crate::scene::SkipMode::Ert);
        let what =
            if self.last_skip_key.as_ref() != Some(&key) && structured { "rebuilding the skip structure" } else { "rendering" };
        self.last_skip_key = Some(key);
        self.next_id += 1;
        let job = Job::Display { scene: Box::new(sc.clone()), divisor, id: self.next_id };
        if self.gfx.as_ref().is_some_and(|g| g.worker.send(job)) {
            self.in_flight = Some((self.next_id, what, Instant::now()));
            self.dirty = false;
        }
    }

    fn handle(&mut self, input: Input, el: &ActiveEventLoop) {
        let gesture = matches!(input, Input::Orbit { .. } | Input::Pan { .. } | Input::Dolly(_) | Input::Tf(..));
        match self.state.handle(input) {
            Outcome::Nothing => {}
            Outcome::Changed => {
                self.dirty = true;
                if gesture {
                    self.last_gesture = Some(Instant::now());
                }
            }
            Outcome::Screenshot(path) => {
                let job = Job::Screenshot { scene: Box::new(self.state.scene.clone()), path };
                if let Some(g) = &self.gfx {
                    g.worker.send(job);
                }
            }
            Outcome::WindowShot(path) => self.window_shot = Some(path),
            Outcome::Quit => el.exit(),
        }
    }

    fn redraw(&mut self, el: &ActiveEventLoop) -> Result<()> {
        self.collect();
        self.last_redraw = Instant::now();
        let Some(g) = self.gfx.as_mut() else { return Ok(()) };
        let busy = self.in_flight.map(|(_, what, t)| (what, t.elapsed().as_secs_f64()));
        let adapter = g.ctx.adapter_name();
        let raw = g.egui_state.take_egui_input(&g.window);
        let mut result = (Vec::new(), None);
        let panel = super::ui::Panel {
            stats: &self.stats,
            adapter: &adapter,
            backend: self.opts.backend.name(),
            busy,
            image: g.image.as_ref(),
            messages: &self.messages,
        };
        let state = &self.state;
        let out = g.egui.run_ui(raw, |ui| result = super::ui::draw(ui, state, &panel));
        g.egui_state.handle_platform_output(&g.window, out.platform_output);
        let (inputs, image_rect) = result;
        let ppp = out.pixels_per_point;
        let jobs = g.egui.tessellate(out.shapes, ppp);
        let mut textures = out.textures_delta;
        // New and changed textures apply whether or not this frame is drawn (egui sends each
        // delta once).
        for (id, deltas) in textures.set.drain() {
            for delta in &deltas {
                g.renderer.update_texture(&g.ctx.device, &g.ctx.queue, id, delta);
            }
        }
        let size = g.window.inner_size();
        if size.width > 0 && size.height > 0 {
            let sd = egui_wgpu::ScreenDescriptor { size_in_pixels: [g.config.width, g.config.height], pixels_per_point: ppp };
            let mut enc = g.ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("view.egui") });
            let extra = g.renderer.update_buffers(&g.ctx.device, &g.ctx.queue, &mut enc, &jobs, &sd);
            let frame = match g.surface.get_current_texture() {
                wgpu::CurrentSurfaceTexture::Success(t) | wgpu::CurrentSurfaceTexture::Suboptimal(t) => Some(t),
                wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                    // Configured again; the next redraw draws.
                    g.surface.configure(&g.ctx.device, &g.config);
                    g.window.request_redraw();
                    None
                }
                _ => None,
            };
            if let Some(frame) = frame {
                let view = frame.texture.create_view(&wgpu::TextureViewDescriptor::default());
                paint(&g.renderer, &mut enc, &view, &jobs, &sd);
                let shot = self.window_shot.take().map(|p| (p, window_capture(g, &mut enc, &jobs, &sd)));
                g.ctx.queue.submit(extra.into_iter().chain([enc.finish()]));
                g.ctx.queue.present(frame);
                if let Some((path, (tex, buf, row))) = shot {
                    match save_capture(&g.ctx, &tex, &buf, row, g.config.format, &path) {
                        Ok(()) => {
                            println!("volcast view: window {}", path.display());
                            self.messages.push(format!("window {}", path.display()));
                        }
                        Err(e) => self.state.error = Some(crate::error::report(&e)),
                    }
                }
                if !self.first_frame_told && self.stats.last_full.is_some() {
                    self.first_frame_told = true;
                    if let Some(r) = image_rect {
                        println!(
                            "volcast view: first frame {}x{} on {}; image at {:.0},{:.0} size {:.0}x{:.0} (window pixels)",
                            self.state.scene.width,
                            self.state.scene.height,
                            adapter,
                            r.min.x * ppp,
                            r.min.y * ppp,
                            r.width() * ppp,
                            r.height() * ppp
                        );
                    }
                }
            }
        }
        for id in textures.free.drain() {
            g.renderer.free_texture(&id);
        }
        for input in inputs {
            self.handle(input, el);
        }
        self.schedule();
        Ok(())
    }
}

fn paint(
    renderer: &egui_wgpu::Renderer,
    enc: &mut wgpu::CommandEncoder,
    view: &wgpu::TextureView,
    jobs: &[egui::ClippedPrimitive],
    sd: &egui_wgpu::ScreenDescriptor,
) {
    let pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
        label: Some("view.egui.pass"),
        color_attachments: &[Some(wgpu::RenderPassColorAttachment {
            view,
            depth_slice: None,
            resolve_target: None,
            ops: wgpu::Operations {
                load: wgpu::LoadOp::Clear(wgpu::Color { r: 0.08, g: 0.08, b: 0.08, a: 1.0 }),
                store: wgpu::StoreOp::Store,
            },
        })],
        depth_stencil_attachment: None,
        timestamp_writes: None,
        occlusion_query_set: None,
        multiview_mask: None,
    });
    renderer.render(&mut pass.forget_lifetime(), jobs, sd);
}

/// F12: the same egui frame drawn into a texture of the surface's format, copied to a buffer.
fn window_capture(
    g: &Gfx,
    enc: &mut wgpu::CommandEncoder,
    jobs: &[egui::ClippedPrimitive],
    sd: &egui_wgpu::ScreenDescriptor,
) -> (wgpu::Texture, wgpu::Buffer, u32) {
    let (w, h) = (g.config.width, g.config.height);
    let tex = g.ctx.device.create_texture(&wgpu::TextureDescriptor {
        label: Some("view.capture"),
        size: wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: g.config.format,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        view_formats: &[],
    });
    let view = tex.create_view(&wgpu::TextureViewDescriptor::default());
    paint(&g.renderer, enc, &view, jobs, sd);
    let row = (w * 4).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
    let buf = g.ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("view.capture.read"),
        size: row as u64 * h as u64,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    enc.copy_texture_to_buffer(
        tex.as_image_copy(),
        wgpu::TexelCopyBufferInfo {
            buffer: &buf,
            layout: wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(row), rows_per_image: Some(h) },
        },
        wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
    );
    (tex, buf, row)
}

/// Writes the captured window as PNG (the surface's bytes as displayed, BGRA swizzled).
fn save_capture(
    ctx: &GpuContext,
    tex: &wgpu::Texture,
    buf: &wgpu::Buffer,
    row: u32,
    format: wgpu::TextureFormat,
    path: &std::path::Path,
) -> Result<()> {
    let (w, h) = (tex.width(), tex.height());
    let bytes = ctx.read_buffer(buf)?;
    let bgra = matches!(format, wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Bgra8UnormSrgb);
    let img = image::RgbaImage::from_fn(w, h, |x, y| {
        let i = (y * row + x * 4) as usize;
        let p = &bytes[i..i + 4];
        if bgra {
            image::Rgba([p[2], p[1], p[0], 255])
        } else {
            image::Rgba([p[0], p[1], p[2], 255])
        }
    });
    crate::output::write_png(path, &img)?;
    Ok(())
}

impl ApplicationHandler<Wake> for App {
    fn resumed(&mut self, el: &ActiveEventLoop) {
        if self.gfx.is_some() {
            return;
        }
        if let Err(e) = self.start(el) {
            self.fatal = Some(e);
            el.exit();
        }
    }

    fn user_event(&mut self, _el: &ActiveEventLoop, _wake: Wake) {
        if let Some(g) = &self.gfx {
            g.window.request_redraw();
        }
    }

    fn window_event(&mut self, el: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let Some(g) = self.gfx.as_mut() else { return };
        let resp = g.egui_state.on_window_event(&g.window, &event);
        match event {
            WindowEvent::CloseRequested => el.exit(),
            WindowEvent::Resized(size) => {
                // A zero-sized (minimised) window is not configured: nothing is drawn until it
                // has a size again.
                if size.width > 0 && size.height > 0 {
                    g.config.width = size.width;
                    g.config.height = size.height;
                    g.surface.configure(&g.ctx.device, &g.config);
                }
                g.window.request_redraw();
            }
            WindowEvent::RedrawRequested => {
                if let Err(e) = self.redraw(el) {
                    self.state.error = Some(crate::error::report(&e));
                }
            }
            _ => {
                if resp.repaint {
                    g.window.request_redraw();
                }
            }
        }
    }

    fn about_to_wait(&mut self, el: &ActiveEventLoop) {
        if self.last_watch.elapsed() >= WATCH_EVERY {
            self.last_watch = Instant::now();
            let error = self.state.error.clone();
            let reloaded = self.state.poll_file();
            if reloaded {
                self.dirty = true;
                self.messages.push(format!("reloaded {}", self.state.scene_path.display()));
            }
            if reloaded || self.state.error != error {
                if let Some(e) = self.state.error.as_ref().filter(|_| !reloaded) {
                    eprintln!("volcast view: error: {e}");
                }
                if let Some(g) = &self.gfx {
                    g.window.request_redraw();
                }
            }
        }
        let Some(g) = &self.gfx else { return };
        let next_watch = self.last_watch + WATCH_EVERY;
        // While a frame is in flight (the spinner) or a preview waits to be refined, redraw at
        // most every REDRAW_EVERY: on a CPU adapter the window's drawing shares the cores with
        // the ray caster.
        let mut wake = next_watch;
        if self.in_flight.is_some() || self.dirty || self.shown_divisor > 1 {
            let due = self.last_redraw + REDRAW_EVERY;
            if Instant::now() >= due {
                g.window.request_redraw();
            } else {
                wake = wake.min(due);
            }
        }
        el.set_control_flow(ControlFlow::WaitUntil(wake));
    }
}
