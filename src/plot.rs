//! Grouped bar charts for benchmark reports (`volcast compare --plot`, `volcast bench --plot`;
//! `scatter`: the log-log Pareto charts of `volcast study --plot`),
//! drawn by plotters into an RGB buffer and written as PNG through `output::write_png`.
//!
//! Text is DejaVu Sans (assets/fonts, licence beside it), embedded and drawn by ab_glyph through
//! the backend in `text`, so no system font is looked up. A log-scale value axis plots log10 of
//! the values on a linear axis with labels at 1-2-5 values or decades.

pub mod scatter;
mod text;

use image::RgbImage;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// One bar per category; `whiskers[i]`, when present, is an upper marker (e.g. p90) for `values[i]`.
pub struct Series {
    pub name: String,
    pub values: Vec<f64>,
    pub whiskers: Option<Vec<f64>>,
}

/// A grouped bar chart: each category is a group holding one bar per series.
pub struct BarChart {
    pub title: String,
    /// What the categories are (below their labels); may be empty.
    pub x_label: String,
    pub y_label: String,
    pub categories: Vec<String>,
    pub series: Vec<Series>,
    pub log_y: bool,
}

// Okabe-Ito, chosen because it stays distinguishable under the common colour-vision
// deficiencies; black goes last so it is only used once seven series are exhausted.
const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(230, 159, 0),
    RGBColor(0, 158, 115),
    RGBColor(213, 94, 0),
    RGBColor(86, 180, 233),
    RGBColor(204, 121, 167),
    RGBColor(240, 228, 66),
    RGBColor(0, 0, 0),
];
const INK: RGBColor = RGBColor(25, 25, 25);
const GRID: RGBColor = RGBColor(222, 222, 222);
const AXIS: RGBColor = RGBColor(90, 90, 90);
const WHISKER: RGBColor = RGBColor(45, 45, 45);
/// Caps the pixel buffer so width * height * 3 can neither overflow nor exhaust memory.
pub const MAX_DIM: u32 = 8192;
/// Below this a side holds no readable chart: the image stays white.
pub const MIN_DIM: u32 = 64;
/// Data beyond this would make axis spans overflow to infinity; such values are clipped.
const MAX_ABS: f64 = 1e300;
/// The family plotters' styles name; `text::Backend` draws every family in the embedded font.
const FONT: &str = "sans-serif";

pub fn series_colour(j: usize) -> RGBColor {
    PALETTE[j % PALETTE.len()]
}

type DrawResult<T = ()> = Result<T, Box<dyn std::error::Error>>;

/// A linear f64 axis over `lo..hi` whose grid lines and labels are at `ticks` (plotters' own
/// f64 axes pick their key points themselves).
#[derive(Clone)]
struct Ticked {
    lo: f64,
    hi: f64,
    ticks: Vec<f64>,
}

impl Ranged for Ticked {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        let t = ((v - self.lo) / (self.hi - self.lo)).clamp(-1.0, 2.0);
        let t = if t.is_finite() { t } else { 0.0 };
        limit.0 + (t * (limit.1 - limit.0) as f64).round() as i32
    }

    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            self.ticks.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }
}

fn usable(v: f64, log: bool) -> bool {
    v.is_finite() && (!log || v > 0.0)
}

/// 1-2-5 ticks covering [lo, hi]; the outer ticks become the axis limits so no bar overruns.
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    let (lo, hi) = if lo.is_finite() && hi.is_finite() { (lo.min(hi), lo.max(hi)) } else { (0.0, 1.0) };
    let (lo, hi) = match (hi > lo, lo == 0.0) {
        (true, _) => (lo, hi),
        (false, true) => (0.0, 1.0),
        (false, false) => (lo - lo.abs() * 0.5, hi + hi.abs() * 0.5),
    };
    let raw = (hi - lo) / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let norm = raw / mag;
    let step = mag * [1.0, 2.0, 5.0].into_iter().find(|&m| norm <= m).unwrap_or(10.0);
    let (a, b) = ((lo / step).floor(), (hi / step).ceil());
    if !(step > 0.0 && b > a && b - a <= 1000.0) {
        return vec![lo, hi];
    }
    // Multiplying (rather than accumulating) keeps ticks exact; the snap turns -0.0 and 1e-17 into 0.
    (0..=(b - a) as i64).map(|k| (a + k as f64) * step).map(|t| if t.abs() < step * 1e-9 { 0.0 } else { t }).collect()
}

/// Decade ticks, several decades per step when one per decade would crowd the axis; a range of
/// few decades gets 1-2-5 ticks instead, so 2.8..15 spans 1..20 rather than a mostly empty 1..100.
pub fn log_ticks(min: f64, max: f64, target: usize) -> Vec<f64> {
    if !(min > 0.0 && max.is_finite() && min.is_finite()) {
        return vec![1.0, 10.0];
    }
    let d0 = min.log10().floor().clamp(-300.0, 300.0);
    let d1 = max.log10().ceil().clamp(-300.0, 300.0).max(d0 + 1.0);
    if (d1 - d0) * 3.0 <= target as f64 {
        let c: Vec<f64> = (d0 as i64 - 1..=d1 as i64)
            .flat_map(|d| [1.0, 2.0, 5.0].map(|m| m * 10f64.powi(d as i32)))
            .filter(|t| *t <= 10f64.powf(d1))
            .collect();
        // One step below the minimum, else the shortest bar would have zero height.
        let a = c.iter().rposition(|&t| t <= min * (1.0 + 1e-12)).unwrap_or(0).saturating_sub(1);
        let b = c.iter().position(|&t| t >= max * (1.0 - 1e-12)).unwrap_or(c.len() - 1);
        return c[a..=b.max(a)].to_vec();
    }
    let k = ((d1 - d0) / target.max(1) as f64).ceil().max(1.0);
    let n = ((d1 - d0) / k).ceil() as i64;
    (0..=n).map(|i| 10f64.powf(d0 + i as f64 * k)).take_while(|t| t.is_finite()).collect()
}

/// A tick label: plain decimals within 1e-4..1e6 (as many as the tick step needs), else `me±x`.
fn fmt_tick(v: f64, step: f64) -> String {
    let a = v.abs();
    if v == 0.0 || (1e-4..1e6).contains(&a) {
        let dec = if step >= 1.0 { 0 } else { (-step.log10() - 1e-9).ceil().clamp(0.0, 10.0) as usize };
        return format!("{v:.dec$}");
    }
    let e = a.log10().floor();
    let m = format!("{:.2}", v / 10f64.powf(e));
    format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.'))
}

/// Greedy wrap at spaces to lines of at most `fits` width; None when a word alone is too wide
/// or more than `max_lines` lines are needed.
fn wrap(text: &str, max_lines: usize, fits: &dyn Fn(&str) -> bool) -> Option<Vec<String>> {
    let mut lines: Vec<String> = Vec::new();
    for word in text.split_whitespace() {
        match lines.last_mut() {
            Some(l) if fits(&format!("{l} {word}")) => {
                l.push(' ');
                l.push_str(word);
            }
            _ if fits(word) => lines.push(word.to_string()),
            _ => return None,
        }
    }
    (lines.len() <= max_lines).then_some(lines)
}

/// Cuts `text` to the longest prefix that fits, marked with an ellipsis.
fn truncate(text: &str, fits: &dyn Fn(&str) -> bool) -> String {
    if fits(text) {
        return text.to_string();
    }
    let chars: Vec<char> = text.chars().collect();
    (0..chars.len()).rev().map(|n| format!("{}…", chars[..n].iter().collect::<String>())).find(|t| fits(t)).unwrap_or_default()
}

impl BarChart {
    /// Drawable bars as (category, series, value, whisker); values past the last category,
    /// non-finite ones and, on a log axis, non-positive ones are left out.
    fn cells(&self) -> Vec<(usize, usize, f64, Option<f64>)> {
        let (n, log) = (self.categories.len(), self.log_y);
        let clip = |v: f64| v.clamp(-MAX_ABS, MAX_ABS);
        let mut out = Vec::new();
        for (j, s) in self.series.iter().enumerate() {
            for (i, &v) in s.values.iter().take(n).enumerate().filter(|(_, v)| usable(**v, log)) {
                let wk = s.whiskers.as_ref().and_then(|w| w.get(i).copied()).filter(|&w| usable(w, log));
                out.push((i, j, clip(v), wk.map(clip)));
            }
        }
        out
    }

    /// The chart as an RGB image of `width` x `height` (each side at most `MAX_DIM`); sides below
    /// `MIN_DIM` give a white image. Errs only where plotters fails to draw.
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

    /// Renders the chart and writes it as PNG (temporary file and rename).
    pub fn save(&self, path: &Path, width: u32, height: u32) -> crate::Result<()> {
        let img = self.render(width, height).map_err(|e| crate::Error::format(path, e))?;
        crate::output::write_png(path, &img)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, plotters::coord::Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let (w, h) = root.dim_in_pixel();
        let fs = (w.min(h) as f64 / 40.0).clamp(9.0, 60.0);
        let m = (fs * 0.6) as i32;
        let style = |size: f64| TextStyle::from((FONT, size).into_font()).color(&INK);
        let width_of = |t: &str, s: &TextStyle| root.estimate_text_size(t, s).map(|(tw, _)| tw as i32).unwrap_or(i32::MAX);
        let title_style = style(fs * 1.3);
        let title = truncate(&self.title, &|t| width_of(t, &title_style) <= w as i32 - 2 * m);
        let area = if title.is_empty() { root.clone() } else { root.titled(&title, title_style.clone())? };
        let cells = self.cells();
        if cells.is_empty() {
            let (aw, ah) = area.dim_in_pixel();
            let msg = style(fs).pos(Pos::new(HPos::Center, VPos::Center));
            area.draw(&Text::new("no data", (aw as i32 / 2, ah as i32 / 2), msg))?;
            return Ok(());
        }
        let area = self.draw_legend(&area, fs, m)?;
        let (aw, ah) = area.dim_in_pixel();

        // The value axis: ticks first, their outer values are its limits.
        let ty = |v: f64| if self.log_y { v.log10() } else { v };
        let values = cells.iter().flat_map(|c| std::iter::once(c.2).chain(c.3));
        let (lo, hi) = values.fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
        let target = ((ah as f64 / (fs * 3.0)) as usize).clamp(2, 10);
        let ticks = if self.log_y { log_ticks(lo, hi, target) } else { nice_ticks(lo.min(0.0), hi.max(0.0), target) };
        let step = if ticks.len() >= 2 { ticks[1] - ticks[0] } else { 1.0 };
        let labels: Vec<(f64, String)> = ticks.iter().map(|&t| (ty(t), fmt_tick(t, if self.log_y { t } else { step }))).collect();
        let (y0, y1) = (labels[0].0, labels[labels.len() - 1].0);
        let (y0, y1) = if y1 > y0 { (y0, y1) } else { (y0 - 1.0, y0 + 1.0) };
        let base = if self.log_y { y0 } else { 0f64.clamp(y0, y1) };

        // Category labels: wrapped horizontal lines while every label fits its group in three
        // lines, else one rotated line each; the label area is sized to what they need.
        let tick_style = style(fs * 0.85);
        let tick_w = labels.iter().map(|l| width_of(&l.1, &tick_style)).max().unwrap_or(0);
        let y_area = tick_w + (fs * 2.2) as i32;
        let ncat = self.categories.len();
        let group_w = ((aw as i32 - y_area - 2 * m) / ncat.max(1) as i32).max(1);
        let line_h = (fs * 1.05) as i32;
        let cat_style = style(fs * 0.8);
        let fits = |t: &str| width_of(t, &cat_style) <= group_w - (fs * 0.3) as i32;
        let wrapped: Option<Vec<Vec<String>>> = self.categories.iter().map(|c| wrap(c, 3, &fits)).collect();
        let desc_h = if self.x_label.is_empty() { 0 } else { (fs * 1.6) as i32 };
        let (cat_h, rotated) = match &wrapped {
            Some(lines) => (lines.iter().map(Vec::len).max().unwrap_or(1) as i32 * line_h, None),
            None => {
                let max_len = (ah as i32 * 35 / 100).max(line_h);
                let fits_len = |t: &str| width_of(t, &cat_style) <= max_len;
                let cut: Vec<String> = self.categories.iter().map(|c| truncate(c, &fits_len)).collect();
                (cut.iter().map(|c| width_of(c, &cat_style)).max().unwrap_or(0), Some(cut))
            }
        };
        let x_area = cat_h + desc_h + (fs * 0.8) as i32;
        let desc_style = style(fs * 0.9);
        let y_desc = truncate(&self.y_label, &|t| width_of(t, &desc_style) <= ah as i32 - x_area - 2 * m);
        let x_desc = truncate(&self.x_label, &|t| width_of(t, &desc_style) <= aw as i32 - y_area - 2 * m);

        let key_x: Vec<f64> = (0..ncat).map(|i| i as f64 + 0.5).collect();
        let key_y: Vec<f64> = labels.iter().map(|l| l.0).collect();
        let mut chart =
            ChartBuilder::on(&area)
                .margin(m)
                .margin_top(m / 2)
                .x_label_area_size(x_area)
                .y_label_area_size(y_area)
                .build_cartesian_2d(Ticked { lo: 0.0, hi: ncat as f64, ticks: key_x }, Ticked { lo: y0, hi: y1, ticks: key_y })?;
        let y_fmt = |v: &f64| {
            let label = labels.iter().find(|l| (l.0 - v).abs() <= 1e-9 * (1.0 + v.abs()));
            label.map(|l| l.1.clone()).unwrap_or_default()
        };
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_label_formatter(&|_| String::new())
            .y_label_formatter(&y_fmt)
            .y_label_style(tick_style.clone())
            .y_desc(y_desc)
            .axis_desc_style(desc_style.clone())
            .bold_line_style(GRID)
            .axis_style(AXIS)
            .draw()?;

        let nser = self.series.len().max(1) as f64;
        let bar_x = |i: usize, j: usize| {
            let x = i as f64 + 0.1 + 0.8 * j as f64 / nser;
            (x + 0.8 / nser * 0.06, x + 0.8 / nser * 0.94)
        };
        chart.draw_series(cells.iter().map(|&(i, j, v, _)| {
            let (x0, x1) = bar_x(i, j);
            Rectangle::new([(x0, base), (x1, ty(v).clamp(y0, y1))], series_colour(j).filled())
        }))?;
        let whisker = ShapeStyle::from(&WHISKER).stroke_width(((fs / 10.0) as u32).max(1));
        for &(i, j, v, wk) in &cells {
            let Some(wv) = wk else { continue };
            let (x0, x1) = bar_x(i, j);
            let (xm, cap) = ((x0 + x1) / 2.0, (x1 - x0) / 4.0);
            let (top, bar) = (ty(wv).clamp(y0, y1), ty(v).clamp(y0, y1));
            chart.draw_series([PathElement::new(vec![(xm, bar), (xm, top)], whisker)])?;
            chart.draw_series([PathElement::new(vec![(xm - cap, top), (xm + cap, top)], whisker)])?;
        }

        // Labels below the axis, centred on their groups, then the axis description.
        let axis_px = chart.backend_coord(&(0.0, y0)).1 + (fs * 0.4) as i32;
        let (ox, oy) = (area.get_base_pixel().0, area.get_base_pixel().1);
        for i in 0..ncat {
            let cx = chart.backend_coord(&(i as f64 + 0.5, y0)).0 - ox;
            match (&wrapped, &rotated) {
                (Some(lines), _) => {
                    for (k, line) in lines[i].iter().enumerate() {
                        let s = cat_style.pos(Pos::new(HPos::Center, VPos::Top));
                        area.draw(&Text::new(line.as_str(), (cx, axis_px - oy + k as i32 * line_h), s))?;
                    }
                }
                (None, Some(cut)) => {
                    let s = cat_style.transform(FontTransform::Rotate270).pos(Pos::new(HPos::Right, VPos::Center));
                    area.draw(&Text::new(cut[i].as_str(), (cx, axis_px - oy), s))?;
                }
                (None, None) => {}
            }
        }
        if desc_h > 0 {
            let cx = chart.backend_coord(&(ncat as f64 / 2.0, y0)).0 - ox;
            let s = desc_style.pos(Pos::new(HPos::Center, VPos::Top));
            area.draw(&Text::new(x_desc, (cx, axis_px - oy + cat_h + (fs * 0.3) as i32), s))?;
        }
        Ok(())
    }

    /// The legend, one swatch and name per series in centred rows above the plot (at most a
    /// quarter of the height); returns the area left below it.
    fn draw_legend<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, plotters::coord::Shift>,
        fs: f64,
        m: i32,
    ) -> DrawResult<DrawingArea<DB, plotters::coord::Shift>>
    where
        DB::ErrorType: 'static,
    {
        let (w, h) = area.dim_in_pixel();
        let style = TextStyle::from((FONT, fs * 0.9).into_font()).color(&INK).pos(Pos::new(HPos::Left, VPos::Center));
        let (sw, gap, row_h) = ((fs * 0.8) as i32, (fs * 1.5) as i32, (fs * 1.4) as i32);
        let width_of = |t: &str| area.estimate_text_size(t, &style).map(|(tw, _)| tw as i32).unwrap_or(i32::MAX);
        let max_rows = ((h as i32 / 4) / row_h).max(1) as usize;
        let mut rows: Vec<Vec<(usize, String, i32)>> = vec![Vec::new()];
        let mut x = 0;
        for (j, s) in self.series.iter().enumerate() {
            let name = truncate(&s.name, &|t| width_of(t) <= w as i32 - 2 * m - sw * 2);
            let iw = sw + sw / 2 + width_of(&name);
            if x > 0 && x + iw > w as i32 - 2 * m {
                if rows.len() == max_rows {
                    break;
                }
                rows.push(Vec::new());
                x = 0;
            }
            if let Some(r) = rows.last_mut() {
                r.push((j, name, iw));
            }
            x += iw + gap;
        }
        for (r, items) in rows.iter().enumerate() {
            let total: i32 = items.iter().map(|it| it.2).sum::<i32>() + gap * (items.len() as i32 - 1).max(0);
            let (mut x, yc) = ((w as i32 - total) / 2, r as i32 * row_h + row_h / 2);
            for (j, name, iw) in items {
                area.draw(&Rectangle::new([(x, yc - sw / 2), (x + sw, yc + sw / 2)], series_colour(*j).filled()))?;
                area.draw(&Text::new(name.as_str(), (x + sw + sw / 2, yc), style.clone()))?;
                x += iw + gap;
            }
        }
        Ok(area.split_vertically(rows.len() as i32 * row_h + m / 2).1)
    }
}
