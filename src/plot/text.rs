//! The charts' drawing backend: plotters' `BitMapBackend` with the text drawn by ab_glyph from the
//! embedded DejaVu Sans, each glyph at its own bearing and advance.
//!
//! plotters' own `ab_glyph` text (0.3.7) places every glyph's ink box at the pen position,
//! dropping the glyph's left side bearing, so narrow letters drift ("l lvm") and measured widths
//! differ from drawn ones; this backend lays text out as the font says and measures it the
//! same way, so labels centre and right-align exactly. No system font is looked up.

use ab_glyph::{point, Font, FontRef, GlyphId, PxScaleFont, ScaleFont};
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingBackend, DrawingErrorKind};
use plotters_bitmap::{BitMapBackend, BitMapBackendError};

const FONT_BYTES: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// The embedded font, parsed once; None if the bytes are not a font (a broken build).
pub fn font() -> Option<&'static FontRef<'static>> {
    static FONT: std::sync::OnceLock<Option<FontRef<'static>>> = std::sync::OnceLock::new();
    FONT.get_or_init(|| FontRef::try_from_slice(FONT_BYTES).ok()).as_ref()
}

/// `BitMapBackend` drawing its text with `font`; `size` in a text style is the line height in pixels.
pub struct Backend<'a> {
    inner: BitMapBackend<'a>,
    font: &'static FontRef<'static>,
}

impl<'a> Backend<'a> {
    pub fn new(buf: &'a mut [u8], size: (u32, u32), font: &'static FontRef<'static>) -> Backend<'a> {
        Backend { inner: BitMapBackend::with_buffer(buf, size), font }
    }

    /// The pen advances (kerning included) of `text`, and its width.
    fn layout(&self, size: f64, text: &str) -> (PxScaleFont<&'static FontRef<'static>>, Vec<(GlyphId, f32)>, f32) {
        let sf = self.font.as_scaled(size.max(1.0) as f32);
        let (mut caret, mut prev, mut glyphs) = (0f32, None::<GlyphId>, Vec::new());
        for c in text.chars() {
            let id = sf.glyph_id(c);
            if let Some(p) = prev {
                caret += sf.kern(p, id);
            }
            glyphs.push((id, caret));
            caret += sf.h_advance(id);
            prev = Some(id);
        }
        (sf, glyphs, caret)
    }
}

impl DrawingBackend for Backend<'_> {
    type ErrorType = BitMapBackendError;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }

    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<BitMapBackendError>> {
        self.inner.ensure_prepared()
    }

    fn present(&mut self) -> Result<(), DrawingErrorKind<BitMapBackendError>> {
        self.inner.present()
    }

    fn draw_pixel(&mut self, point: BackendCoord, color: BackendColor) -> Result<(), DrawingErrorKind<BitMapBackendError>> {
        self.inner.draw_pixel(point, color)
    }

    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<BitMapBackendError>> {
        self.inner.draw_line(from, to, style)
    }

    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<BitMapBackendError>> {
        self.inner.draw_rect(upper_left, bottom_right, style, fill)
    }

    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<BitMapBackendError>> {
        self.inner.blit_bitmap(pos, size, src)
    }

    /// The advance width and the line height (ascent - descent), before any rotation.
    fn estimate_text_size<S: BackendTextStyle>(
        &self,
        text: &str,
        style: &S,
    ) -> Result<(u32, u32), DrawingErrorKind<BitMapBackendError>> {
        let (sf, _, width) = self.layout(style.size(), text);
        Ok((width.ceil() as u32, (sf.ascent() - sf.descent()).ceil() as u32))
    }

    /// As plotters' default: the anchor picks a point of the text's box (advance width by line
    /// height), the transform rotates the text about it.
    fn draw_text<S: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &S,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<BitMapBackendError>> {
        let color = style.color();
        if color.alpha == 0.0 {
            return Ok(());
        }
        let (sf, glyphs, width) = self.layout(style.size(), text);
        let height = sf.ascent() - sf.descent();
        let anchor = style.anchor();
        let dx = match anchor.h_pos {
            HPos::Left => 0.0,
            HPos::Right => -width,
            HPos::Center => -width / 2.0,
        };
        let dy = match anchor.v_pos {
            VPos::Top => 0.0,
            VPos::Center => -height / 2.0,
            VPos::Bottom => -height,
        };
        let trans = style.transform();
        let mut ink = Vec::new();
        for (id, x) in glyphs {
            let glyph = id.with_scale_and_position(sf.scale(), point(x + dx, sf.ascent() + dy));
            let Some(outline) = self.font.outline_glyph(glyph) else { continue };
            let b = outline.px_bounds();
            outline.draw(|gx, gy, coverage| {
                if coverage > 0.0 {
                    let (tx, ty) = trans.transform(b.min.x as i32 + gx as i32, b.min.y as i32 + gy as i32);
                    ink.push(((pos.0 + tx, pos.1 + ty), coverage.min(1.0)));
                }
            });
        }
        for (p, coverage) in ink {
            self.inner.draw_pixel(p, BackendColor { alpha: color.alpha * coverage as f64, rgb: color.rgb })?;
        }
        Ok(())
    }
}
