//! Grouped bar charts as `RgbImage`s for benchmark reports; built-in 5x8 bitmap font, ASCII only, no antialiasing.

use image::{Rgb, RgbImage};

/// One bar per category; `whiskers[i]`, when present, is an upper marker (e.g. p90) for `values[i]`.
pub struct Series {
    pub name: String,
    pub values: Vec<f64>,
    pub whiskers: Option<Vec<f64>>,
}

/// A grouped bar chart: each category is a group holding one bar per series.
pub struct BarChart {
    pub title: String,
    pub y_label: String,
    pub categories: Vec<String>,
    pub series: Vec<Series>,
    pub log_y: bool,
}

// Okabe-Ito, chosen because it stays distinguishable under the common colour-vision
// deficiencies; black goes last so it is only used once seven series are exhausted.
const PALETTE: [[u8; 3]; 8] = [
    [0, 114, 178],
    [230, 159, 0],
    [0, 158, 115],
    [213, 94, 0],
    [86, 180, 233],
    [204, 121, 167],
    [240, 228, 66],
    [0, 0, 0],
];
const BG: Rgb<u8> = Rgb([255, 255, 255]);
const INK: Rgb<u8> = Rgb([25, 25, 25]);
const GRID: Rgb<u8> = Rgb([222, 222, 222]);
const AXIS: Rgb<u8> = Rgb([90, 90, 90]);
const WHISKER: Rgb<u8> = Rgb([45, 45, 45]);
// Caps the pixel buffer so width * height * 3 can neither overflow nor exhaust memory.
const MAX_DIM: u32 = 8192;
// Data beyond this would make axis spans overflow to infinity; such bars are clipped instead.
const MAX_ABS: f64 = 1e300;

pub(crate) fn series_colour(j: usize) -> Rgb<u8> {
    Rgb(PALETTE[j % PALETTE.len()])
}

fn usable(v: f64, log: bool) -> bool {
    v.is_finite() && (!log || v > 0.0)
}

/// Value-to-row mapping shared by the renderer and the tests, so both agree on bar heights.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Axis {
    pub lo: f64,
    pub hi: f64,
    pub log: bool,
    pub top: i64,
    pub bottom: i64,
}

impl Axis {
    pub(crate) fn row(&self, v: f64) -> Option<i64> {
        if !usable(v, self.log) {
            return None;
        }
        let t = if self.log {
            (v.log10() - self.lo.log10()) / (self.hi.log10() - self.lo.log10())
        } else {
            (v - self.lo) / (self.hi - self.lo)
        };
        let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
        Some(self.bottom - (t * (self.bottom - self.top) as f64).round() as i64)
    }

    /// Where bars start: zero on a linear axis, the lowest decade on a log axis (which has no zero).
    pub(crate) fn base(&self) -> f64 {
        if self.log {
            self.lo
        } else {
            0.0f64.max(self.lo).min(self.hi)
        }
    }
}

/// 1-2-5 ticks covering [lo, hi]; the outer ticks become the axis limits so no bar overruns.
pub(crate) fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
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
pub(crate) fn log_ticks(min: f64, max: f64, target: usize) -> Vec<f64> {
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

fn glyph(c: char) -> &'static [u8; 8] {
    let i = c as u32;
    let i = if (0x20..=0x7E).contains(&i) { i - 0x20 } else { '?' as u32 - 0x20 };
    &FONT[i as usize]
}

pub(crate) fn text_width(text: &str, sc: i64) -> i64 {
    (text.chars().count() as i64 * 6 * sc - sc).max(0)
}

/// How many glyphs fit in `max_w` pixels at scale `sc`.
fn chars_fit(max_w: i64, sc: i64) -> usize {
    ((max_w + sc) / (6 * sc)).max(0) as usize
}

/// Cuts to `max` characters, marking the cut with '~' so a shortened label is not mistaken for a real one.
fn truncate(text: &str, max: usize) -> String {
    if text.chars().count() <= max {
        return text.to_string();
    }
    let mut s: String = text.chars().take(max.saturating_sub(1)).collect();
    if max > 0 {
        s.push('~');
    }
    s
}

/// Largest scale <= `s` at which `text` fits `max_w`, truncating at scale 1 as a last resort.
fn fit_line(text: &str, max_w: i64, s: i64) -> (String, i64) {
    for sc in (1..=s).rev() {
        if text_width(text, sc) <= max_w {
            return (text.to_string(), sc);
        }
    }
    (truncate(text, chars_fit(max_w, 1)), 1)
}

/// Greedy wrap to `max` chars per line, breaking after separators common in mode names
/// ("nn-omni", "ray_march"); the flag tells whether some word had to be split mid-word.
pub(crate) fn wrap(text: &str, max: usize) -> (Vec<String>, bool) {
    let (mut lines, mut hard) = (Vec::new(), false);
    if max == 0 {
        return (lines, !text.is_empty());
    }
    let mut pieces: Vec<Vec<char>> = vec![Vec::new()];
    for c in text.chars() {
        if let Some(p) = pieces.last_mut() {
            p.push(c);
        }
        if " -_/.".contains(c) {
            pieces.push(Vec::new());
        }
    }
    let mut cur: Vec<char> = Vec::new();
    let push = |l: &[char], lines: &mut Vec<String>| lines.push(l.iter().collect::<String>().trim_end().to_string());
    for p in pieces.into_iter().filter(|p| !p.is_empty()) {
        if cur.len() + p.len() <= max {
            cur.extend(p);
            continue;
        }
        if !cur.is_empty() {
            push(&cur, &mut lines);
        }
        cur = p;
        while cur.len() > max {
            hard = true;
            push(&cur[..max], &mut lines);
            cur.drain(..max);
        }
    }
    if !cur.is_empty() {
        push(&cur, &mut lines);
    }
    (lines, hard)
}

/// One scale for all category labels. Preference order: two clean lines at a readable size (at
/// least half the base scale), then three lines with words split, then the same at smaller sizes;
/// at scale 1 labels are cut to three lines.
pub(crate) fn fit_labels(labels: &[String], max_w: i64, s: i64) -> (i64, Vec<Vec<String>>) {
    let h = (s + 1) / 2;
    for (lo, hi, n, split_ok) in [(h, s, 2, false), (h, s, 3, true), (1, h - 1, 2, false), (1, h - 1, 3, true)] {
        for sc in (lo..=hi).rev() {
            let wrapped: Vec<(Vec<String>, bool)> = labels.iter().map(|l| wrap(l, chars_fit(max_w, sc))).collect();
            if wrapped.iter().all(|(l, split)| l.len() <= n && (split_ok || !split)) {
                return (sc, wrapped.into_iter().map(|w| w.0).collect());
            }
        }
    }
    let mc = chars_fit(max_w, 1);
    let cut = |l: &String| {
        let mut l = wrap(l, mc).0;
        if l.len() > 3 {
            l.truncate(3);
            l[2] = format!("{}~", l[2].chars().take(mc.saturating_sub(1)).collect::<String>());
        }
        l
    };
    (1, labels.iter().map(cut).collect())
}

/// Everything the renderer places, computed once so tests can ask where a bar must be.
pub(crate) struct Layout {
    pub axis: Axis,
    pub left: i64,
    pub right: i64,
    ncat: usize,
    nser: usize,
    ticks: Vec<(f64, String)>,
    ylabel: (Vec<String>, i64),
    legend: Vec<(i64, i64, usize, String)>,
    cat_scale: i64,
    cat_lines: Vec<Vec<String>>,
}

impl Layout {
    /// Pixel columns [x0, x1) of the bar of series `j` in category `i`.
    pub(crate) fn bar_x(&self, i: usize, j: usize) -> (i64, i64) {
        let gw = (self.right - self.left) as f64 / self.ncat.max(1) as f64;
        let bw = gw * 0.8 / self.nser.max(1) as f64;
        let x = self.left as f64 + gw * (i as f64 + 0.1) + bw * j as f64;
        let x0 = (x + bw * 0.06).round() as i64;
        (x0, ((x + bw * 0.94).round() as i64).max(x0 + 1))
    }
}

impl BarChart {
    /// Drawable bars as (category, series, value, whisker); values past the last category are ignored.
    fn cells(&self) -> impl Iterator<Item = (usize, usize, f64, Option<f64>)> + '_ {
        let (n, log) = (self.categories.len(), self.log_y);
        self.series.iter().enumerate().flat_map(move |(j, s)| {
            s.values.iter().take(n).enumerate().filter(move |(_, v)| usable(**v, log)).map(move |(i, &v)| {
                let wk = s.whiskers.as_ref().and_then(|w| w.get(i).copied()).filter(|&w| usable(w, log));
                (i, j, v, wk)
            })
        })
    }

    /// Legend entries (x, y, series, name), centred row by row, and the number of rows used.
    fn legend(&self, w: i64, h: i64, y0: i64, s: i64) -> (Vec<(i64, i64, usize, String)>, i64) {
        let (m, ch, rh) = (3 * s, 8 * s, 10 * s);
        // A legend of hundreds of series must not push the plot off the image.
        let max_rows = (h / (4 * rh)).max(1);
        let (mut items, mut ends) = (Vec::new(), vec![m]);
        let (mut x, mut row) = (m, 0);
        for (j, ser) in self.series.iter().enumerate() {
            let name = truncate(&ser.name, chars_fit(w - 2 * m - ch - 3 * s, s));
            let iw = ch + 3 * s + text_width(&name, s);
            if x > m && x + iw > w - m {
                row += 1;
                x = m;
                ends.push(m);
            }
            if row >= max_rows {
                break;
            }
            items.push((x, y0 + row * rh, j, name));
            ends[row as usize] = x + iw;
            x += iw + 2 * ch;
        }
        for it in &mut items {
            it.0 += (w - m - ends[((it.1 - y0) / rh) as usize]) / 2;
        }
        let rows = items.last().map_or(0, |it| (it.1 - y0) / rh + 1);
        (items, rows)
    }

    /// `None` when nothing is drawable (no categories, no series, no finite or, on log, positive value).
    pub(crate) fn layout(&self, w: i64, h: i64) -> Option<Layout> {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (_, _, v, wk) in self.cells() {
            for x in std::iter::once(v).chain(wk) {
                lo = lo.min(x.clamp(-MAX_ABS, MAX_ABS));
                hi = hi.max(x.clamp(-MAX_ABS, MAX_ABS));
            }
        }
        if lo > hi {
            return None;
        }
        let s = text_scale(w, h);
        let (ch, m) = (8 * s, 3 * s);
        let mut y = m;
        if !fit_line(&self.title, w - 2 * m, s + 1).0.is_empty() {
            y += 8 * (s + 1) + 2 * s;
        }
        let (legend, rows) = self.legend(w, h, y, s);
        let top = y + rows * 10 * s + ch / 2;
        // Two lines at full size read better than one tiny line; units often make y labels long.
        let avail = h - top - 3 * ch;
        let ylabel = match wrap(&self.y_label, chars_fit(avail, s)) {
            (l, false) if l.len() <= 2 => (l, s),
            _ => {
                let (t, sc) = fit_line(&self.y_label, avail, s);
                (vec![t], sc)
            }
        };
        // Leave about three text heights between tick labels so they never touch.
        let target = ((h - top - 3 * ch) / (3 * ch)).clamp(2, 10) as usize;
        let tv = if self.log_y { log_ticks(lo, hi, target) } else { nice_ticks(lo.min(0.0), hi.max(0.0), target) };
        let step = if tv.len() >= 2 { tv[1] - tv[0] } else { 1.0 };
        let ticks: Vec<(f64, String)> =
            tv.iter().map(|&t| (t, fmt_tick(t, if self.log_y { t } else { step }))).collect();
        let tw = ticks.iter().map(|t| text_width(&t.1, s)).max().unwrap_or(0);
        let ylw = ylabel.0.len() as i64 * 9 * ylabel.1;
        let (left, right) = (m + ylw + tw + 4 * s, w - 1 - m);
        let ncat = self.categories.len();
        let gw = (right - left) / ncat.max(1) as i64;
        let (cat_scale, cat_lines) = fit_labels(&self.categories, gw - 2 * s, s);
        let nl = cat_lines.iter().map(Vec::len).max().unwrap_or(0) as i64;
        let bottom = h - 1 - m - nl * 9 * cat_scale - 2 * s;
        let (alo, ahi) = (tv.first().copied().unwrap_or(0.0), tv.last().copied().unwrap_or(1.0));
        let axis = Axis { lo: alo, hi: ahi, log: self.log_y, top, bottom };
        let nser = self.series.len();
        Some(Layout { axis, left, right, ncat, nser, ticks, ylabel, legend, cat_scale, cat_lines })
    }

    /// Renders the chart; sizes are clamped to 8192 px a side, and no input makes it panic.
    pub fn render(&self, width: u32, height: u32) -> RgbImage {
        let (w, h) = (width.min(MAX_DIM), height.min(MAX_DIM));
        let mut img = RgbImage::from_pixel(w, h, BG);
        let (w, h) = (w as i64, h as i64);
        let s = text_scale(w, h);
        let (title, ts) = fit_line(&self.title, w - 6 * s, s + 1);
        draw_text(&mut img, (w - text_width(&title, ts)) / 2, 3 * s, &title, ts, INK, false);
        let Some(l) = self.layout(w, h) else {
            let (msg, ms) = fit_line("no data", w, s);
            draw_text(&mut img, (w - text_width(&msg, ms)) / 2, h / 2 - 4 * ms, &msg, ms, INK, false);
            return img;
        };
        let (a, lw) = (l.axis, (s / 2).max(1));
        for (t, label) in &l.ticks {
            let r = a.row(*t).unwrap_or(a.bottom);
            fill(&mut img, l.left, r, l.right - l.left + 1, lw, GRID);
            fill(&mut img, l.left - 2 * s, r, 2 * s, lw, AXIS);
            draw_text(&mut img, l.left - 3 * s - text_width(label, s), r - 7 * s / 2, label, s, INK, false);
        }
        let base = a.row(a.base()).unwrap_or(a.bottom);
        for (i, j, v, wk) in self.cells() {
            let ((x0, x1), r) = (l.bar_x(i, j), a.row(v).unwrap_or(base));
            fill(&mut img, x0, r.min(base), x1 - x0, (r - base).abs() + 1, series_colour(j));
            if let Some(rw) = wk.and_then(|wv| a.row(wv)) {
                let (xm, cap) = ((x0 + x1) / 2, ((x1 - x0) / 4).max(1));
                fill(&mut img, xm - lw / 2, rw.min(r), lw, (r - rw).abs() + 1, WHISKER);
                fill(&mut img, xm - cap, rw, 2 * cap + 1, lw, WHISKER);
            }
        }
        fill(&mut img, l.left, a.top, lw, a.bottom - a.top + 1, AXIS);
        fill(&mut img, l.left, base, l.right - l.left + 1, lw, AXIS);
        let gw = (l.right - l.left) as f64 / l.ncat.max(1) as f64;
        let cs = l.cat_scale;
        for (i, lines) in l.cat_lines.iter().enumerate() {
            let cx = l.left + (gw * (i as f64 + 0.5)).round() as i64;
            for (k, line) in lines.iter().enumerate() {
                let y = a.bottom + 2 * s + k as i64 * 9 * cs;
                draw_text(&mut img, cx - text_width(line, cs) / 2, y, line, cs, INK, false);
            }
        }
        for (x, y, j, name) in &l.legend {
            fill(&mut img, *x, *y, 8 * s, 8 * s, series_colour(*j));
            draw_text(&mut img, x + 11 * s, y + s / 2, name, s, INK, false);
        }
        let ys = l.ylabel.1;
        for (k, yl) in l.ylabel.0.iter().enumerate() {
            let y = (a.top + a.bottom + text_width(yl, ys)) / 2;
            draw_text(&mut img, 3 * s + k as i64 * 9 * ys, y, yl, ys, INK, true);
        }
        img
    }
}

/// Text grows with the image so a 4000 px chart stays as readable as an 800 px one.
fn text_scale(w: i64, h: i64) -> i64 {
    ((w.min(h) as f64 / 280.0).round() as i64).max(1)
}

/// Clipped rectangle fill; everything drawn goes through here, so off-image shapes are harmless.
fn fill(img: &mut RgbImage, x: i64, y: i64, w: i64, h: i64, col: Rgb<u8>) {
    let (x1, y1) = (x.saturating_add(w).min(img.width() as i64), y.saturating_add(h).min(img.height() as i64));
    for yy in y.max(0)..y1 {
        for xx in x.max(0)..x1 {
            img.put_pixel(xx as u32, yy as u32, col);
        }
    }
}

/// Draws `text` with its top-left at (x, y); vertical text reads bottom-to-top with (x, y) its bottom-left.
pub(crate) fn draw_text(img: &mut RgbImage, x: i64, y: i64, text: &str, sc: i64, col: Rgb<u8>, vertical: bool) {
    for (k, c) in text.chars().enumerate() {
        for (r, bits) in glyph(c).iter().enumerate() {
            for cx in 0..5i64 {
                if bits >> (4 - cx) & 1 == 1 {
                    let (gx, gy) = (k as i64 * 6 * sc + cx * sc, r as i64 * sc);
                    let (px, py) = if vertical { (x + gy, y - gx - sc + 1) } else { (x + gx, y + gy) };
                    fill(img, px, py, sc, sc, col);
                }
            }
        }
    }
}

// Glyphs are 5 columns (bit 4 = leftmost) by 8 rows: rows 0-6 hold capitals and digits, row 7 descenders.
#[rustfmt::skip]
const FONT: [[u8; 8]; 95] = [
    [0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00], [0x04, 0x04, 0x04, 0x04, 0x04, 0x00, 0x04, 0x00], // ' ' '!'
    [0x0a, 0x0a, 0x0a, 0x00, 0x00, 0x00, 0x00, 0x00], [0x0a, 0x0a, 0x1f, 0x0a, 0x1f, 0x0a, 0x0a, 0x00], // '"' '#'
    [0x04, 0x0f, 0x14, 0x0e, 0x05, 0x1e, 0x04, 0x00], [0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03, 0x00], // '$' '%'
    [0x0c, 0x12, 0x14, 0x08, 0x15, 0x12, 0x0d, 0x00], [0x04, 0x04, 0x08, 0x00, 0x00, 0x00, 0x00, 0x00], // '&' "'"
    [0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02, 0x00], [0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08, 0x00], // '(' ')'
    [0x00, 0x04, 0x15, 0x0e, 0x15, 0x04, 0x00, 0x00], [0x00, 0x04, 0x04, 0x1f, 0x04, 0x04, 0x00, 0x00], // '*' '+'
    [0x00, 0x00, 0x00, 0x00, 0x00, 0x0c, 0x04, 0x08], [0x00, 0x00, 0x00, 0x1f, 0x00, 0x00, 0x00, 0x00], // ',' '-'
    [0x00, 0x00, 0x00, 0x00, 0x00, 0x0c, 0x0c, 0x00], [0x00, 0x01, 0x02, 0x04, 0x08, 0x10, 0x00, 0x00], // '.' '/'
    [0x0e, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0e, 0x00], [0x04, 0x0c, 0x04, 0x04, 0x04, 0x04, 0x0e, 0x00], // '0' '1'
    [0x0e, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1f, 0x00], [0x1f, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0e, 0x00], // '2' '3'
    [0x02, 0x06, 0x0a, 0x12, 0x1f, 0x02, 0x02, 0x00], [0x1f, 0x10, 0x1e, 0x01, 0x01, 0x11, 0x0e, 0x00], // '4' '5'
    [0x06, 0x08, 0x10, 0x1e, 0x11, 0x11, 0x0e, 0x00], [0x1f, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08, 0x00], // '6' '7'
    [0x0e, 0x11, 0x11, 0x0e, 0x11, 0x11, 0x0e, 0x00], [0x0e, 0x11, 0x11, 0x0f, 0x01, 0x02, 0x0c, 0x00], // '8' '9'
    [0x00, 0x0c, 0x0c, 0x00, 0x0c, 0x0c, 0x00, 0x00], [0x00, 0x0c, 0x0c, 0x00, 0x00, 0x0c, 0x04, 0x08], // ':' ';'
    [0x02, 0x04, 0x08, 0x10, 0x08, 0x04, 0x02, 0x00], [0x00, 0x00, 0x1f, 0x00, 0x1f, 0x00, 0x00, 0x00], // '<' '='
    [0x08, 0x04, 0x02, 0x01, 0x02, 0x04, 0x08, 0x00], [0x0e, 0x11, 0x01, 0x02, 0x04, 0x00, 0x04, 0x00], // '>' '?'
    [0x0e, 0x11, 0x01, 0x0d, 0x15, 0x15, 0x0e, 0x00], [0x0e, 0x11, 0x11, 0x1f, 0x11, 0x11, 0x11, 0x00], // '@' 'A'
    [0x1e, 0x11, 0x11, 0x1e, 0x11, 0x11, 0x1e, 0x00], [0x0e, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0e, 0x00], // 'B' 'C'
    [0x1c, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1c, 0x00], [0x1f, 0x10, 0x10, 0x1e, 0x10, 0x10, 0x1f, 0x00], // 'D' 'E'
    [0x1f, 0x10, 0x10, 0x1e, 0x10, 0x10, 0x10, 0x00], [0x0e, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0f, 0x00], // 'F' 'G'
    [0x11, 0x11, 0x11, 0x1f, 0x11, 0x11, 0x11, 0x00], [0x0e, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0e, 0x00], // 'H' 'I'
    [0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0c, 0x00], [0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11, 0x00], // 'J' 'K'
    [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1f, 0x00], [0x11, 0x1b, 0x15, 0x15, 0x11, 0x11, 0x11, 0x00], // 'L' 'M'
    [0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11, 0x00], [0x0e, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0e, 0x00], // 'N' 'O'
    [0x1e, 0x11, 0x11, 0x1e, 0x10, 0x10, 0x10, 0x00], [0x0e, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0d, 0x00], // 'P' 'Q'
    [0x1e, 0x11, 0x11, 0x1e, 0x14, 0x12, 0x11, 0x00], [0x0f, 0x10, 0x10, 0x0e, 0x01, 0x01, 0x1e, 0x00], // 'R' 'S'
    [0x1f, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04, 0x00], [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0e, 0x00], // 'T' 'U'
    [0x11, 0x11, 0x11, 0x11, 0x11, 0x0a, 0x04, 0x00], [0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0a, 0x00], // 'V' 'W'
    [0x11, 0x11, 0x0a, 0x04, 0x0a, 0x11, 0x11, 0x00], [0x11, 0x11, 0x11, 0x0a, 0x04, 0x04, 0x04, 0x00], // 'X' 'Y'
    [0x1f, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1f, 0x00], [0x0e, 0x08, 0x08, 0x08, 0x08, 0x08, 0x0e, 0x00], // 'Z' '['
    [0x00, 0x10, 0x08, 0x04, 0x02, 0x01, 0x00, 0x00], [0x0e, 0x02, 0x02, 0x02, 0x02, 0x02, 0x0e, 0x00], // '\\' ']'
    [0x04, 0x0a, 0x11, 0x00, 0x00, 0x00, 0x00, 0x00], [0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x1f, 0x00], // '^' '_'
    [0x08, 0x04, 0x02, 0x00, 0x00, 0x00, 0x00, 0x00], [0x00, 0x00, 0x0e, 0x01, 0x0f, 0x11, 0x0f, 0x00], // '`' 'a'
    [0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x1e, 0x00], [0x00, 0x00, 0x0e, 0x10, 0x10, 0x11, 0x0e, 0x00], // 'b' 'c'
    [0x01, 0x01, 0x0d, 0x13, 0x11, 0x11, 0x0f, 0x00], [0x00, 0x00, 0x0e, 0x11, 0x1f, 0x10, 0x0e, 0x00], // 'd' 'e'
    [0x06, 0x09, 0x08, 0x1c, 0x08, 0x08, 0x08, 0x00], [0x00, 0x00, 0x0f, 0x11, 0x11, 0x0f, 0x01, 0x0e], // 'f' 'g'
    [0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x11, 0x00], [0x04, 0x00, 0x0c, 0x04, 0x04, 0x04, 0x0e, 0x00], // 'h' 'i'
    [0x02, 0x00, 0x06, 0x02, 0x02, 0x02, 0x12, 0x0c], [0x10, 0x10, 0x12, 0x14, 0x18, 0x14, 0x12, 0x00], // 'j' 'k'
    [0x0c, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0e, 0x00], [0x00, 0x00, 0x1a, 0x15, 0x15, 0x15, 0x15, 0x00], // 'l' 'm'
    [0x00, 0x00, 0x16, 0x19, 0x11, 0x11, 0x11, 0x00], [0x00, 0x00, 0x0e, 0x11, 0x11, 0x11, 0x0e, 0x00], // 'n' 'o'
    [0x00, 0x00, 0x1e, 0x11, 0x11, 0x1e, 0x10, 0x10], [0x00, 0x00, 0x0f, 0x11, 0x11, 0x0f, 0x01, 0x01], // 'p' 'q'
    [0x00, 0x00, 0x16, 0x19, 0x10, 0x10, 0x10, 0x00], [0x00, 0x00, 0x0f, 0x10, 0x0e, 0x01, 0x1e, 0x00], // 'r' 's'
    [0x08, 0x08, 0x1c, 0x08, 0x08, 0x09, 0x06, 0x00], [0x00, 0x00, 0x11, 0x11, 0x11, 0x13, 0x0d, 0x00], // 't' 'u'
    [0x00, 0x00, 0x11, 0x11, 0x11, 0x0a, 0x04, 0x00], [0x00, 0x00, 0x11, 0x11, 0x15, 0x15, 0x0a, 0x00], // 'v' 'w'
    [0x00, 0x00, 0x11, 0x0a, 0x04, 0x0a, 0x11, 0x00], [0x00, 0x00, 0x11, 0x11, 0x11, 0x0f, 0x01, 0x0e], // 'x' 'y'
    [0x00, 0x00, 0x1f, 0x02, 0x04, 0x08, 0x1f, 0x00], [0x02, 0x04, 0x04, 0x08, 0x04, 0x04, 0x02, 0x00], // 'z' '{'
    [0x04, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04, 0x00], [0x08, 0x04, 0x04, 0x02, 0x04, 0x04, 0x08, 0x00], // '|' '}'
    [0x00, 0x00, 0x08, 0x15, 0x02, 0x00, 0x00, 0x00], // '~'
];

#[cfg(test)]
mod tests {
    use super::*;

    fn series(name: &str, values: &[f64], whiskers: Option<&[f64]>) -> Series {
        Series { name: name.into(), values: values.to_vec(), whiskers: whiskers.map(<[f64]>::to_vec) }
    }

    fn chart(cats: &[&str], series: Vec<Series>, log_y: bool) -> BarChart {
        let categories = cats.iter().map(|c| c.to_string()).collect();
        BarChart { title: "Frame time".into(), y_label: "GPU ms".into(), categories, series, log_y }
    }

    /// The bar's left column must be the series colour from the value's row down to the base row,
    /// and not just above the bar top; returns the image and layout for further checks.
    fn assert_bar(c: &BarChart, (w, h): (u32, u32), i: usize, j: usize, v: f64) -> (RgbImage, Layout) {
        let (img, l) = (c.render(w, h), c.layout(w as i64, h as i64).expect("layout"));
        let (x0, (top, base)) = (l.bar_x(i, j).0 as u32, (l.axis.row(v).unwrap(), l.axis.row(l.axis.base()).unwrap()));
        assert!(base - top > 20, "bar too short to test: {top}..{base}");
        for r in top..base {
            assert_eq!(*img.get_pixel(x0, r as u32), series_colour(j), "row {r}");
        }
        assert_ne!(*img.get_pixel(x0, (top - 2) as u32), series_colour(j));
        (img, l)
    }

    #[test]
    fn bars_and_whiskers_reach_the_mapped_rows() {
        let s = vec![series("compute", &[4.0, 7.5], Some(&[5.0, 9.0])), series("fragment", &[2.0, 3.0], None)];
        let c = chart(&["none", "ert"], s, false);
        assert_bar(&c, (800, 500), 0, 1, 2.0);
        let (img, l) = assert_bar(&c, (800, 500), 1, 0, 7.5);
        let a = l.axis;
        assert!(a.lo <= 0.0 && a.hi >= 9.0 && a.row(7.5).unwrap() < a.row(4.0).unwrap());
        // Pin the shared mapping itself, which a bar-vs-row check alone could not catch.
        assert_eq!((a.row(a.lo), a.row(a.hi)), (Some(a.bottom), Some(a.top)));
        assert!((a.row((a.lo + a.hi) / 2.0).unwrap() - (a.top + a.bottom) / 2).abs() <= 1);
        let (x0, x1) = l.bar_x(1, 0);
        assert_eq!(*img.get_pixel(((x0 + x1) / 2) as u32, (a.row(8.25).unwrap()) as u32), WHISKER);
    }

    #[test]
    fn log_axis_skips_non_positive_values() {
        let c = chart(&["a", "b", "c"], vec![series("s", &[-1.0, 0.0, 50.0], Some(&[0.0, -3.0, 80.0]))], true);
        let (_, l) = assert_bar(&c, (600, 400), 2, 0, 50.0);
        assert!(l.axis.row(0.0).is_none() && l.axis.row(-1.0).is_none());
        let a = l.axis;
        assert!(
            a.lo <= 50.0 && a.hi >= 80.0 && (a.row((a.lo * a.hi).sqrt()).unwrap() - (a.top + a.bottom) / 2).abs() <= 1
        );
        let all_bad = chart(&["a"], vec![series("s", &[0.0], None)], true);
        assert!(all_bad.layout(100, 100).is_none());
    }

    #[test]
    fn ticks_are_1_2_5_and_cover_the_range() {
        let cases = [(0.0, 7.3, 5), (0.0, 1.0, 4), (-3.2, 12.9, 6), (0.0, 4.2e-4, 5), (0.0, 98765.0, 8), (5.0, 5.0, 4)];
        for &(lo, hi, n) in cases.iter().chain(&[(0.0, 1e300, 3)]) {
            let t = nice_ticks(lo, hi, n);
            assert!(t.len() >= 2 && t.len() <= 2 * n + 2 && t[0] <= lo && *t.last().unwrap() >= hi, "{t:?}");
            let step = t[1] - t[0];
            let mant = step / 10f64.powf(step.log10().floor());
            assert!([1.0, 2.0, 5.0].iter().any(|m| (mant - m).abs() < 1e-6), "step {step}");
            assert!(t.windows(2).all(|p| ((p[1] - p[0]) - step).abs() <= step * 1e-6));
        }
        assert_eq!(log_ticks(2.8, 15.0, 8), vec![1.0, 2.0, 5.0, 10.0, 20.0]);
        let d = log_ticks(0.03, 4200.0, 4);
        assert!(d.len() <= 5 && d[0] <= 0.03 && *d.last().unwrap() >= 4200.0, "{d:?}");
        assert!(d.iter().all(|t| (t.log10() - t.log10().round()).abs() < 1e-9));
        assert!(log_ticks(1e-300, 1e300, 4).len() <= 5);
    }

    #[test]
    fn text_draws_dark_pixels_only_inside_its_box() {
        let mut img = RgbImage::from_pixel(60, 30, BG);
        draw_text(&mut img, 5, 5, "Ab9", 2, INK, false);
        let bw = text_width("Ab9", 2) as u32;
        let dark: Vec<(u32, u32)> =
            (0..60).flat_map(|x| (0..30).map(move |y| (x, y))).filter(|&(x, y)| img.get_pixel(x, y)[0] < 128).collect();
        assert!(dark.len() > 40);
        assert!(dark.iter().all(|&(x, y)| (5..5 + bw).contains(&x) && (5..5 + 16).contains(&y)));
        assert_eq!(glyph('\u{e9}'), glyph('?'));
    }

    #[test]
    fn degenerate_inputs_do_not_panic() {
        let (nan, inf, big) = (f64::NAN, f64::INFINITY, f64::MAX);
        let long = "an extremely long label that is much wider than any image could be ".repeat(20);
        let many: Vec<Series> = (0..20).map(|j| series(&format!("s{j}"), &[j as f64, -(j as f64)], None)).collect();
        let mut charts = vec![
            chart(&[], vec![series("a", &[1.0], None)], false),
            chart(&["a", "b"], vec![], false),
            chart(&["a", "b"], vec![series("a", &[nan, nan], Some(&[nan, nan]))], false),
            chart(&["a", "b"], vec![series("a", &[inf, -inf], Some(&[inf, 1.0]))], true),
            chart(&["a", "b"], vec![series("a", &[big, f64::MIN_POSITIVE], Some(&[big]))], true),
            chart(&["a", "b"], vec![series("a", &[big, -big], None)], false),
            chart(&["a", "b"], vec![series("a", &[0.0, 0.0], None), series("b", &[], None)], false),
            chart(&["x"; 3], many, false),
            chart(&[long.as_str(), "b\u{2603}"], vec![series(&long, &[1.0, 2.0, 3.0], Some(&[0.5]))], false),
            chart(&["a"], vec![series("a", &[1.0], None)], true),
        ];
        (charts[9].title, charts[9].y_label) = (long.clone(), long.clone());
        for c in &charts {
            for &(w, h) in &[(0, 0), (1, 1), (10, 10), (37, 500), (800, 500), (4000, 3000)] {
                let img = c.render(w, h);
                assert_eq!((img.width(), img.height()), (w, h));
            }
        }
        assert_eq!(charts[9].render(u32::MAX, 2).width(), MAX_DIM);
    }

    #[test]
    fn no_data_message_is_drawn() {
        let img = chart(&["a"], vec![series("a", &[f64::NAN], None)], false).render(400, 300);
        let centre = (120..280).flat_map(|x| (130..170).map(move |y| (x, y)));
        assert!(centre.filter(|&(x, y)| img.get_pixel(x, y)[0] < 128).count() > 30);
    }

    #[test]
    fn category_labels_fit_their_group() {
        let labels: Vec<String> = ["none", "nn-octant", "a_very_long_mode_name", "x"].map(String::from).to_vec();
        for &(max_w, s) in &[(120, 2), (60, 2), (20, 1), (3, 3), (0, 1), (300, 11)] {
            let (sc, lines) = fit_labels(&labels, max_w, s);
            assert!(lines.iter().all(|l| l.len() <= 3));
            assert!(lines.iter().flatten().all(|l| text_width(l, sc) <= max_w.max(0)), "{max_w}: {lines:?}");
        }
        assert_eq!(wrap("nn-octant", 5).0, vec!["nn-", "octan", "t"]);
        assert_eq!(fit_labels(&labels[..2], 80, 2).1[1], vec!["nn-", "octant"]);
        assert_eq!(series_colour(1), series_colour(1 + PALETTE.len()));
    }
}
