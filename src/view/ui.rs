//! The window's egui layout: the side panel (settings, lighting, the TF editor over the
//! histogram, statistics, camera, keys) and the image. Widgets never change the state
//! themselves: they return `Input`s, which app.rs hands to `ViewState::handle` like a script's.

use super::keys::{key_input, KEY_HELP};
use super::settings::Settings;
use super::state::{Input, ViewState};
use super::stats::Stats;
use super::tf_editor::TfInput;
use crate::scene::{Filter, Mode, Passes, PixelOrder, SkipMode, Tile};
use crate::transfer::TransferFunction;
use egui::{Color32, Pos2, Rect, Sense, Stroke, Vec2};

/// What the panel shows besides the state.
pub struct Panel<'a> {
    pub stats: &'a Stats,
    pub adapter: &'a str,
    pub backend: &'a str,
    /// What the render thread is doing and since when (seconds), if anything.
    pub busy: Option<(&'static str, f64)>,
    pub image: Option<&'a egui::TextureHandle>,
    pub messages: &'a [String],
}

/// Side panel width in points.
pub const PANEL_WIDTH: f32 = 330.0;

/// Lays out one frame; returns the inputs and the image's rectangle in points.
pub fn draw(ui: &mut egui::Ui, st: &ViewState, p: &Panel) -> (Vec<Input>, Option<Rect>) {
    let mut inputs = Vec::new();
    egui::Panel::left("volcast.panel").exact_size(PANEL_WIDTH).resizable(false).show(ui, |ui| {
        egui::ScrollArea::vertical().show(ui, |ui| side_panel(ui, st, p, &mut inputs));
    });
    let mut image_rect = None;
    egui::CentralPanel::default().frame(egui::Frame::NONE.fill(Color32::from_gray(20))).show(ui, |ui| {
        image_rect = image_view(ui, st, p, &mut inputs);
    });
    // Keys, unless a text field has the keyboard.
    if !ui.ctx().egui_wants_keyboard_input() {
        ui.input(|i| {
            for e in &i.events {
                if let egui::Event::Key { key, pressed: true, repeat: false, modifiers, .. } = e {
                    if let Some(input) =
                        key_input(&key.name().to_ascii_lowercase(), modifiers.ctrl || modifiers.command, modifiers.shift)
                    {
                        inputs.push(input);
                    }
                }
            }
        });
    }
    (inputs, image_rect)
}

fn image_view(ui: &mut egui::Ui, st: &ViewState, p: &Panel, inputs: &mut Vec<Input>) -> Option<Rect> {
    let avail = ui.available_rect_before_wrap();
    let (w, h) = (st.scene.width as f32, st.scene.height as f32);
    let scale = (avail.width() / w).min(avail.height() / h);
    let size = Vec2::new(w * scale, h * scale);
    let rect = Rect::from_center_size(avail.center(), size);
    let resp = ui.allocate_rect(rect, Sense::click_and_drag());
    match p.image {
        Some(tex) => {
            let uv = Rect::from_min_max(Pos2::ZERO, Pos2::new(1.0, 1.0));
            ui.painter().image(tex.id(), rect, uv, Color32::WHITE);
        }
        None => {
            ui.painter().text(
                rect.center(),
                egui::Align2::CENTER_CENTER,
                "waiting for the first frame…",
                egui::FontId::proportional(16.0),
                Color32::GRAY,
            );
        }
    }
    let shift = ui.input(|i| i.modifiers.shift);
    let d = resp.drag_delta();
    if d != Vec2::ZERO {
        if resp.dragged_by(egui::PointerButton::Middle) || (shift && resp.dragged_by(egui::PointerButton::Primary)) {
            inputs.push(Input::Pan { dx: d.x as f64, dy: d.y as f64, height: rect.height() as f64 });
        } else if resp.dragged_by(egui::PointerButton::Primary) {
            inputs.push(Input::Orbit { dx: d.x as f64, dy: d.y as f64 });
        }
    }
    if resp.hovered() {
        let steps: f32 = ui.input(|i| {
            i.events
                .iter()
                .map(|e| match e {
                    egui::Event::MouseWheel { unit: egui::MouseWheelUnit::Line, delta, .. } => delta.y,
                    egui::Event::MouseWheel { unit: egui::MouseWheelUnit::Page, delta, .. } => delta.y * 10.0,
                    egui::Event::MouseWheel { unit: egui::MouseWheelUnit::Point, delta, .. } => delta.y / 50.0,
                    _ => 0.0,
                })
                .sum()
        });
        if steps != 0.0 {
            inputs.push(Input::Dolly(steps as f64));
        }
    }
    if let Some(e) = &st.error {
        let banner = Rect::from_min_size(avail.min + Vec2::new(8.0, 8.0), Vec2::new(avail.width() - 16.0, 0.0));
        let galley = ui.painter().layout(e.clone(), egui::FontId::proportional(14.0), Color32::WHITE, banner.width() - 12.0);
        let bg = Rect::from_min_size(banner.min, galley.size() + Vec2::splat(12.0));
        ui.painter().rect_filled(bg, 4.0, Color32::from_rgb(150, 30, 30));
        ui.painter().galley(bg.min + Vec2::splat(6.0), galley, Color32::WHITE);
    }
    Some(rect)
}

fn side_panel(ui: &mut egui::Ui, st: &ViewState, p: &Panel, inputs: &mut Vec<Input>) {
    ui.heading("volcast view");
    let v = &st.scene.volume;
    ui.label(format!("{}  ({}x{}x{})", st.scene_path.display(), v.dims[0], v.dims[1], v.dims[2]));
    ui.label(format!("{} on {}", p.backend, p.adapter));
    match p.busy {
        Some((what, secs)) => {
            ui.horizontal(|ui| {
                ui.spinner();
                ui.label(format!("{what} {secs:.1} s"));
            });
        }
        None => {
            ui.label("idle");
        }
    }
    if let Some(e) = &st.error {
        ui.colored_label(Color32::from_rgb(255, 110, 110), format!("error: {e}"));
    }
    let before = st.settings();
    let mut s = before.clone();
    egui::CollapsingHeader::new("Render").default_open(true).show(ui, |ui| render_controls(ui, &mut s));
    egui::CollapsingHeader::new("Lighting and iso").default_open(false).show(ui, |ui| lighting_controls(ui, &mut s));
    if s != before {
        inputs.push(Input::Settings(Box::new(s)));
    }
    egui::CollapsingHeader::new("Transfer function").default_open(true).show(ui, |ui| tf_editor(ui, st, inputs));
    egui::CollapsingHeader::new("Statistics").default_open(true).show(ui, |ui| stats_view(ui, p.stats));
    egui::CollapsingHeader::new("Camera").default_open(false).show(ui, |ui| {
        let c = &st.scene.camera;
        ui.label(format!("eye {:.3} {:.3} {:.3}", c.eye.x, c.eye.y, c.eye.z));
        ui.label(format!("target {:.3} {:.3} {:.3}", c.target.x, c.target.y, c.target.z));
        ui.horizontal(|ui| {
            if ui.button("Reset").clicked() {
                inputs.push(Input::ResetCamera);
            }
            for (axis, name) in ["X", "Y", "Z"].iter().enumerate() {
                if ui.button(*name).clicked() {
                    inputs.push(Input::AxisView { axis, negative: false });
                }
            }
        });
    });
    ui.horizontal(|ui| {
        if ui.button("Screenshot (S)").clicked() {
            inputs.push(Input::Screenshot(None));
        }
        if ui.button("Save scene (Ctrl+S)").clicked() {
            inputs.push(Input::SaveScene(None));
        }
    });
    ui.label(format!("Ctrl+S writes {}", st.save_path.display()));
    for m in p.messages.iter().rev().take(3) {
        ui.small(m);
    }
    egui::CollapsingHeader::new("Keys").default_open(false).show(ui, |ui| {
        egui::Grid::new("keys").show(ui, |ui| {
            for (k, what) in KEY_HELP {
                ui.label(*k);
                ui.label(*what);
                ui.end_row();
            }
        });
    });
}

fn combo<T: PartialEq + Copy>(ui: &mut egui::Ui, label: &str, value: &mut T, all: &[T], name: impl Fn(T) -> String) {
    egui::ComboBox::from_label(label).selected_text(name(*value)).show_ui(ui, |ui| {
        for v in all {
            ui.selectable_value(value, *v, name(*v));
        }
    });
}

fn render_controls(ui: &mut egui::Ui, s: &mut Settings) {
    combo(ui, "mode", &mut s.mode, &Mode::ALL, |m| m.name().into());
    combo(ui, "skip", &mut s.skip, &SkipMode::ALL, |m| m.name().into());
    combo(ui, "passes", &mut s.passes, &[Passes::Single, Passes::Multi], |m| format!("{m:?}").to_lowercase());
    combo(ui, "filter", &mut s.filter, &[Filter::Hardware, Filter::Exact], |m| format!("{m:?}").to_lowercase());
    let tiles: Vec<Tile> =
        PixelOrder::ALL.iter().flat_map(|&order| Tile::SHAPES.iter().map(move |&size| Tile { size, order })).collect();
    combo(ui, "tile", &mut s.tile, &tiles, |t| t.label());
    ui.add(egui::Slider::new(&mut s.step, crate::scene::MIN_STEP.max(0.05)..=4.0).logarithmic(true).text("step (voxels)"));
    ui.add(egui::Slider::new(&mut s.termination, 0.5..=1.0).text("termination"));
    if s.passes == Passes::Multi {
        ui.add(egui::Slider::new(&mut s.samples_per_pass, 1..=64).text("samples / pass"));
        combo(ui, "compaction", &mut s.compaction, &[None, Some(true), Some(false)], |c| match c {
            None => "auto (by device)".into(),
            Some(true) => "compacted".into(),
            Some(false) => "every ray".into(),
        });
    }
}

fn lighting_controls(ui: &mut egui::Ui, s: &mut Settings) {
    if s.mode == Mode::Composite {
        let mut lit = s.shading.is_some();
        if ui.checkbox(&mut lit, "lit (per-sample Blinn-Phong)").changed() {
            s.shading = if lit { Some(s.shading.unwrap_or_default()) } else { None };
        }
    }
    if let Some(sh) = s.shading.as_mut().filter(|_| s.mode.can_be_lit()) {
        ui.add(egui::Slider::new(&mut sh.ambient, 0.0..=1.0).text("ambient"));
        ui.add(egui::Slider::new(&mut sh.diffuse, 0.0..=1.0).text("diffuse"));
        ui.add(egui::Slider::new(&mut sh.specular, 0.0..=1.0).text("specular"));
        ui.add(egui::Slider::new(&mut sh.shininess, 1.0..=128.0).logarithmic(true).text("shininess"));
    }
    if s.mode == Mode::Iso {
        for (k, surf) in s.iso.iter_mut().enumerate() {
            ui.label(format!("iso-surface {}", k + 1));
            ui.add(egui::Slider::new(&mut surf.value, 0.0..=1.0).text("value"));
            ui.add(egui::Slider::new(&mut surf.opacity, 0.01..=1.0).text("opacity"));
            let mut c = surf.color.map(|v| v as f32);
            if ui.color_edit_button_rgb(&mut c).changed() {
                surf.color = c.map(|v| v as f64);
            }
        }
    } else if !s.mode.can_be_lit() {
        ui.label(format!("{} is unlit", s.mode.name()));
    }
}

/// Normalised (s, opacity) of a position in the editor's rectangle.
fn tf_coords(r: Rect, p: Pos2) -> (f64, f64) {
    (((p.x - r.left()) / r.width()) as f64, ((r.bottom() - p.y) / r.height()) as f64)
}

fn tf_editor(ui: &mut egui::Ui, st: &ViewState, inputs: &mut Vec<Input>) {
    let width = ui.available_width();
    let (resp, painter) = ui.allocate_painter(Vec2::new(width, 150.0), Sense::click_and_drag());
    let r = resp.rect;
    painter.rect_filled(r, 2.0, Color32::from_gray(30));
    // The histogram of s, log scale: bar height ln(1 + n) / ln(1 + max).
    let max = st.histogram.iter().copied().max().unwrap_or(1).max(1) as f32;
    let bw = r.width() / st.histogram.len().max(1) as f32;
    for (i, &n) in st.histogram.iter().enumerate() {
        let h = (1.0 + n as f32).ln() / (1.0 + max).ln() * r.height();
        let x = r.left() + i as f32 * bw;
        painter.rect_filled(
            Rect::from_min_max(Pos2::new(x, r.bottom() - h), Pos2::new(x + bw, r.bottom())),
            0.0,
            Color32::from_gray(70),
        );
    }
    let pts = st.editor.points();
    let tf = TransferFunction::new(pts.to_vec()).ok();
    // The colour strip along the bottom and the opacity curve.
    if let Some(tf) = &tf {
        let n = 96;
        for i in 0..n {
            let c = tf.eval((i as f64 + 0.5) / n as f64);
            let x = r.left() + r.width() * i as f32 / n as f32;
            let q = |v: f64| (v.clamp(0.0, 1.0) * 255.0) as u8;
            painter.rect_filled(
                Rect::from_min_max(Pos2::new(x, r.bottom() - 6.0), Pos2::new(x + r.width() / n as f32 + 0.5, r.bottom())),
                0.0,
                Color32::from_rgb(q(c[0]), q(c[1]), q(c[2])),
            );
        }
    }
    let to_screen = |p: &[f64; 5]| Pos2::new(r.left() + p[0] as f32 * r.width(), r.bottom() - p[4] as f32 * r.height());
    let mut line: Vec<Pos2> = Vec::new();
    if let Some(first) = pts.first() {
        line.push(Pos2::new(r.left(), to_screen(first).y));
    }
    line.extend(pts.iter().map(to_screen));
    if let Some(last) = pts.last() {
        line.push(Pos2::new(r.right(), to_screen(last).y));
    }
    painter.add(egui::Shape::line(line, Stroke::new(1.5, Color32::WHITE)));
    for (i, p) in pts.iter().enumerate() {
        let q = |v: f64| (v.clamp(0.0, 1.0) * 255.0) as u8;
        let sel = st.editor.selected == Some(i);
        painter.circle(
            to_screen(p),
            if sel { 6.0 } else { 4.5 },
            Color32::from_rgb(q(p[1]), q(p[2]), q(p[3])),
            Stroke::new(if sel { 2.0 } else { 1.0 }, if sel { Color32::YELLOW } else { Color32::WHITE }),
        );
    }
    // Gestures: press adds or picks, drag moves, release ends, right click deletes.
    let pick = [8.0 / r.width() as f64, 8.0 / r.height() as f64];
    let (pressed, down, released, pos) = ui.input(|i| {
        (i.pointer.primary_pressed(), i.pointer.primary_down(), i.pointer.primary_released(), i.pointer.interact_pos())
    });
    if let Some(pos) = pos {
        let (s, a) = tf_coords(r, pos);
        if pressed && resp.hovered() {
            inputs.push(Input::Tf(TfInput::Press { s, a }, pick));
        } else if down && st.editor.dragging() && ui.input(|i| i.pointer.delta() != Vec2::ZERO) {
            inputs.push(Input::Tf(TfInput::Move { s, a }, pick));
        }
        if resp.secondary_clicked() {
            inputs.push(Input::Tf(TfInput::DeleteAt { s, a }, pick));
        }
    }
    if released && st.editor.dragging() {
        inputs.push(Input::Tf(TfInput::Release, pick));
    }
    ui.horizontal(|ui| {
        ui.label(format!("{} points", pts.len()));
        if let Some(i) = st.editor.selected.filter(|&i| i < pts.len()) {
            let p = pts[i];
            ui.label(format!("#{i}: s {:.3} a {:.3}", p[0], p[4]));
            let mut c = [p[1] as f32, p[2] as f32, p[3] as f32];
            if ui.color_edit_button_rgb(&mut c).changed() {
                inputs.push(Input::Tf(TfInput::Color(c.map(|v| v as f64)), pick));
            }
            if ui.button("delete").clicked() {
                inputs.push(Input::Tf(TfInput::DeleteSelected, pick));
            }
        }
    });
    ui.small("click: add or pick a point; drag: move it; right click: delete; histogram: log scale");
}

fn stats_view(ui: &mut egui::Ui, stats: &Stats) {
    let Some(l) = stats.last else {
        ui.label("no frame yet");
        return;
    };
    let grid = |ui: &mut egui::Ui, k: &str, v: String| {
        ui.label(k);
        ui.label(v);
        ui.end_row();
    };
    egui::Grid::new("stats").num_columns(2).show(ui, |ui| {
        let res = if l.divisor > 1 {
            format!("{}x{} (preview 1/{})", l.width, l.height, l.divisor)
        } else {
            format!("{}x{}", l.width, l.height)
        };
        grid(ui, "frame", res);
        grid(ui, "GPU", l.gpu_ms.map(|t| format!("{t:.3} ms")).unwrap_or_else(|| "no timestamp queries".into()));
        grid(ui, "wall", format!("{:.1} ms", l.wall_ms));
        grid(ui, "samples", l.samples.to_string());
        grid(ui, "rays", l.rays.to_string());
        grid(ui, "terminated", l.terminated.to_string());
        grid(
            ui,
            "skip build",
            stats.last_skip_build_ms.map(|t| format!("{t:.1} ms (last rebuild)")).unwrap_or_else(|| "none yet".into()),
        );
    });
    // Rolling plot of the last frames' times.
    let (resp, painter) = ui.allocate_painter(Vec2::new(ui.available_width(), 70.0), Sense::hover());
    let r = resp.rect;
    painter.rect_filled(r, 2.0, Color32::from_gray(30));
    let max = stats.history.iter().copied().fold(1e-6, f64::max);
    let n = super::stats::HISTORY as f32;
    let pts: Vec<Pos2> = stats
        .history
        .iter()
        .enumerate()
        .map(|(i, &t)| Pos2::new(r.left() + r.width() * i as f32 / (n - 1.0), r.bottom() - (t / max) as f32 * (r.height() - 4.0)))
        .collect();
    painter.add(egui::Shape::line(pts, Stroke::new(1.0, Color32::from_rgb(120, 200, 255))));
    let what = if l.gpu_ms.is_some() { "GPU" } else { "wall" };
    painter.text(
        r.left_top() + Vec2::new(4.0, 2.0),
        egui::Align2::LEFT_TOP,
        format!("{what} ms, max {max:.2}, last {} frames", stats.history.len()),
        egui::FontId::proportional(11.0),
        Color32::GRAY,
    );
}
