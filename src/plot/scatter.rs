//! Log-log scatter charts with a Pareto front (`volcast study --plot`): one panel per scene,
//! error against time, the front's points filled and joined as a staircase, the others hollow,
//! the scene's default configuration ringed and named. Drawn as the bar charts are (embedded
//! font, `Ticked` axes at `log_ticks`), written through `output::write_png`.

use super::{
    fmt_tick, log_ticks, series_colour, text, truncate, usable, DrawResult, Ticked, AXIS, FONT, GRID, INK, MAX_DIM, MIN_DIM,
};
use image::RgbImage;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// One point: `x` and `y` must be positive to be drawn (log axes).
#[derive(Debug, Clone)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub on_front: bool,
    pub is_default: bool,
    /// Written beside front points.
    pub label: String,
}

#[derive(Debug, Clone)]
pub struct Panel {
    pub title: String,
    pub points: Vec<Point>,
}

pub struct ScatterChart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub panels: Vec<Panel>,
}

const OTHER: RGBColor = RGBColor(150, 150, 150);

impl ScatterChart {
    /// The chart as an RGB image (sides at most `MAX_DIM`; below `MIN_DIM` a white image).
    pub fn render(&self, width: u32, height: u32) -> Result<RgbImage, String> {
        let (w, h) = (width.min(MAX_DIM), height.min(MAX_DIM));
        let mut buf = vec![255u8; w as usize * h as usize * 3];
        if w >= MIN_DIM && h >= MIN_DIM {
            let font = text::font().ok_or("the embedded chart font cannot be read")?;
            let root = text::Backend::new(&mut buf, (w, h), font).into_drawing_area();
            self.draw(&root).and_then(|()| Ok(root.present()?)).map_err(|e| format!("cannot draw the chart: {e}"))?;
        }
        RgbImage::from_raw(w, h, buf).ok_or_else(|| "chart buffer of the wrong size".to_string())
    }

    /// The panels' grid: about square, `cols x rows`.
    pub fn grid(&self) -> (usize, usize) {
        let n = self.panels.len().max(1);
        let cols = (n as f64).sqrt().ceil() as usize;
        (cols, n.div_ceil(cols))
    }

    /// Renders and writes the chart as PNG, `panel` pixels a panel.
    pub fn save(&self, path: &Path, panel: (u32, u32)) -> crate::Result<()> {
        let (cols, rows) = self.grid();
        let img = self.render(panel.0 * cols as u32, panel.1 * rows as u32 + 60).map_err(|e| crate::Error::format(path, e))?;
        crate::output::write_png(path, &img)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, plotters::coord::Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let (w, _) = root.dim_in_pixel();
        let (cols, rows) = self.grid();
        let fs = ((w as f64 / cols as f64) / 40.0).clamp(9.0, 40.0);
        let style = |size: f64| TextStyle::from((FONT, size).into_font()).color(&INK);
        let width_of = |t: &str, s: &TextStyle| root.estimate_text_size(t, s).map(|(tw, _)| tw as i32).unwrap_or(i32::MAX);
        let title_style = style(fs * 1.3);
        let title = truncate(&self.title, &|t| width_of(t, &title_style) <= w as i32 - 20);
        let area = if title.is_empty() { root.clone() } else { root.titled(&title, title_style)? };
        for (panel, cell) in self.panels.iter().zip(area.split_evenly((rows, cols))) {
            self.draw_panel(panel, &cell, fs)?;
        }
        Ok(())
    }

    fn draw_panel<DB: DrawingBackend>(&self, p: &Panel, area: &DrawingArea<DB, plotters::coord::Shift>, fs: f64) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let style = |size: f64| TextStyle::from((FONT, size).into_font()).color(&INK);
        let pts: Vec<&Point> = p.points.iter().filter(|q| usable(q.x, true) && usable(q.y, true)).collect();
        let area = area.titled(&p.title, style(fs * 1.05))?;
        if pts.is_empty() {
            let (aw, ah) = area.dim_in_pixel();
            area.draw(&Text::new(
                "no data",
                (aw as i32 / 2, ah as i32 / 2),
                style(fs).pos(Pos::new(HPos::Center, VPos::Center)),
            ))?;
            return Ok(());
        }
        let axis = |v: Vec<f64>| {
            let (lo, hi) = v.iter().fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
            // A little room on both sides, so no point sits on the frame.
            let ticks = log_ticks(lo / 1.3, hi * 1.3, 6);
            let labels: Vec<(f64, String)> = ticks.iter().map(|&t| (t.log10(), fmt_tick(t, t))).collect();
            let (a, b) = (labels[0].0, labels[labels.len() - 1].0);
            let (a, b) = if b > a { (a, b) } else { (a - 1.0, a + 1.0) };
            (Ticked { lo: a, hi: b, ticks: labels.iter().map(|l| l.0).collect() }, labels)
        };
        let (xr, xl) = axis(pts.iter().map(|q| q.x).collect());
        let (yr, yl) = axis(pts.iter().map(|q| q.y).collect());
        let fmt = |labels: &Vec<(f64, String)>, v: &f64| {
            labels.iter().find(|l| (l.0 - v).abs() < 1e-9 * (1.0 + v.abs())).map(|l| l.1.clone()).unwrap_or_default()
        };
        let tick_style = style(fs * 0.8);
        let mut chart = ChartBuilder::on(&area)
            .margin((fs * 0.6) as i32)
            .x_label_area_size((fs * 3.0) as i32)
            .y_label_area_size((fs * 4.5) as i32)
            .build_cartesian_2d(xr, yr)?;
        chart
            .configure_mesh()
            .x_label_formatter(&|v| fmt(&xl, v))
            .y_label_formatter(&|v| fmt(&yl, v))
            .x_label_style(tick_style.clone())
            .y_label_style(tick_style)
            .x_desc(self.x_label.as_str())
            .y_desc(self.y_label.as_str())
            .axis_desc_style(style(fs * 0.85))
            .bold_line_style(GRID)
            .light_line_style(WHITE)
            .axis_style(AXIS)
            .draw()?;
        let at = |q: &Point| (q.x.log10(), q.y.log10());
        let front_colour = series_colour(0);
        let r = (fs * 0.35).max(3.0) as i32;
        // The front as a staircase: from each front point right to the next one's time, then down.
        let mut front: Vec<&Point> = pts.iter().copied().filter(|q| q.on_front).collect();
        front.sort_by(|a, b| a.x.total_cmp(&b.x));
        let mut stair = Vec::new();
        for (i, q) in front.iter().enumerate() {
            if i > 0 {
                stair.push((q.x.log10(), front[i - 1].y.log10()));
            }
            stair.push(at(q));
        }
        chart.draw_series([PathElement::new(stair, front_colour.stroke_width(2))])?;
        chart.draw_series(pts.iter().copied().filter(|q| !q.on_front).map(|q| Circle::new(at(q), r, OTHER.stroke_width(1))))?;
        chart.draw_series(front.iter().copied().map(|q| Circle::new(at(q), r, front_colour.filled())))?;
        let ring = series_colour(3);
        for q in pts.iter().copied().filter(|q| q.is_default) {
            chart.draw_series([Circle::new(at(q), r * 2, ring.stroke_width(2))])?;
            let s = style(fs * 0.8).color(&ring).pos(Pos::new(HPos::Left, VPos::Bottom));
            let (px, py) = chart.backend_coord(&at(q));
            let o = area.get_base_pixel();
            area.draw(&Text::new("default", (px - o.0 + r * 2, py - o.1 - r * 2), s))?;
        }
        let label_style = style(fs * 0.65).color(&RGBColor(60, 60, 60)).pos(Pos::new(HPos::Left, VPos::Top));
        let fits = |t: &str| area.estimate_text_size(t, &label_style).map(|(tw, _)| tw as f64 <= fs * 16.0).unwrap_or(false);
        for q in front.iter().copied().filter(|q| !q.is_default) {
            let (px, py) = chart.backend_coord(&at(q));
            let o = area.get_base_pixel();
            area.draw(&Text::new(truncate(&q.label, &fits), (px - o.0 + r + 2, py - o.1 + 2), label_style.clone()))?;
        }
        Ok(())
    }
}
