//! Text for PNG figures, drawn glyph by glyph at the right place.
//!
//! plotters 0.3.7 draws each glyph of an `ab_glyph` font from the pen position without the
//! glyph's left side bearing, so a letter with a wide bearing lands too far left and words come
//! out as "sm all" or "on e". [`GlyphFix`] wraps a backend and draws text itself: every glyph is
//! placed at its pen position (advance plus kerning, as plotters measures it) and rasterised at
//! its real pixel bounds. Anchoring, rotation and the vertical placement stay plotters' own, so
//! the layout of a figure is unchanged; only the letters sit where the font says.
//!
//! The same wrapper draws lines wider than a pixel itself, at constant width ([`super::lines`]).

use ab_glyph::{point, Font, FontRef, ScaleFont};
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingBackend, DrawingErrorKind,
};

/// A drawing backend whose text is drawn with `font`; everything else goes to `inner`.
pub struct GlyphFix<'f, B> {
    inner: B,
    font: FontRef<'f>,
}

impl<'f, B: DrawingBackend> GlyphFix<'f, B> {
    /// Wrap `inner`; `font_bytes` must be the font registered with plotters for the figure's
    /// text, so that text sizes measured by plotters match what is drawn.
    pub fn new(inner: B, font_bytes: &'f [u8]) -> Result<Self, ab_glyph::InvalidFont> {
        Ok(GlyphFix {
            inner,
            font: FontRef::try_from_slice(font_bytes)?,
        })
    }

    /// The pixels of `text` at font size `size` (pixels per em, as plotters' `size`), with the
    /// pen starting at x = 0 and the baseline at y = size / 2 (plotters' placement): (x, y,
    /// coverage in 0..=1).
    pub fn text_pixels(&self, text: &str, size: f32) -> Vec<(i32, i32, f32)> {
        let font = self.font.as_scaled(size);
        let baseline = size / 2.0;
        let mut pixels = Vec::new();
        let mut pen_x = 0.0f32;
        let mut prev = None;
        for c in text.chars() {
            let id = font.glyph_id(c);
            if let Some(p) = prev {
                pen_x += font.kern(p, id);
            }
            prev = Some(id);
            let glyph = id.with_scale_and_position(font.scale(), point(pen_x, baseline));
            if let Some(outline) = font.outline_glyph(glyph) {
                // `draw` counts from the glyph's pixel bounds, which include its bearing.
                let min = outline.px_bounds().min;
                let (x0, y0) = (min.x as i32, min.y as i32);
                outline.draw(|x, y, a| pixels.push((x0 + x as i32, y0 + y as i32, a)));
            }
            pen_x += font.h_advance(id);
        }
        pixels
    }
}

impl<B: DrawingBackend> DrawingBackend for GlyphFix<'_, B> {
    type ErrorType = B::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }

    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.ensure_prepared()
    }

    fn present(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.present()
    }

    fn draw_pixel(
        &mut self,
        point: BackendCoord,
        color: BackendColor,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_pixel(point, color)
    }

    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_line(from, to, style)
    }

    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_rect(upper_left, bottom_right, style, fill)
    }

    /// Lines wider than one pixel are drawn here, at constant width and anti-aliased
    /// ([`super::lines`]); plotters' own make steep segments thin.
    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let width = style.stroke_width();
        if width <= 1 {
            return self.inner.draw_path(path, style);
        }
        let points: Vec<BackendCoord> = path.into_iter().collect();
        let color = style.color();
        for (x, y, coverage) in super::lines::stroke_pixels(&points, width as f64, self.get_size())
        {
            let ink = BackendColor {
                alpha: color.alpha * coverage as f64,
                rgb: color.rgb,
            };
            self.inner.draw_pixel((x, y), ink)?;
        }
        Ok(())
    }

    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_circle(center, radius, style, fill)
    }

    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.fill_polygon(vert, style)
    }

    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.blit_bitmap(pos, size, src)
    }

    /// plotters' own `draw_text` (same layout box, anchor and rotation), with the glyphs of
    /// [`GlyphFix::text_pixels`].
    fn draw_text<S: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &S,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let color = style.color();
        if color.alpha == 0.0 {
            return Ok(());
        }
        let ((min_x, min_y), (max_x, max_y)) = style
            .layout_box(text)
            .map_err(|e| DrawingErrorKind::FontError(Box::new(e)))?;
        let (width, height) = (max_x - min_x, max_y - min_y);
        let dx = match style.anchor().h_pos {
            HPos::Left => 0,
            HPos::Right => -width,
            HPos::Center => -width / 2,
        };
        let dy = match style.anchor().v_pos {
            VPos::Top => 0,
            VPos::Center => -height / 2,
            VPos::Bottom => -height,
        };
        let trans = style.transform();
        let (w, h) = self.get_size();
        for (x, y, coverage) in self.text_pixels(text, style.size() as f32) {
            let (x, y) = trans.transform(x + dx - min_x, y + dy - min_y);
            let (x, y) = (pos.0 + x, pos.1 + y);
            if x >= 0 && x < w as i32 && y >= 0 && y < h as i32 {
                self.inner.draw_pixel((x, y), color.mix(coverage as f64))?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use plotters::prelude::BitMapBackend;

    static FONT_BYTES: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

    /// Columns that hold any ink, in order.
    fn inked_columns(pixels: &[(i32, i32, f32)]) -> Vec<i32> {
        let mut cols: Vec<i32> = pixels.iter().filter(|p| p.2 > 0.25).map(|p| p.0).collect();
        cols.sort_unstable();
        cols.dedup();
        cols
    }

    /// Widths of the blank gaps between runs of inked columns.
    fn gaps(cols: &[i32]) -> Vec<i32> {
        cols.windows(2)
            .filter(|w| w[1] - w[0] > 1)
            .map(|w| w[1] - w[0] - 1)
            .collect()
    }

    fn fixer() -> GlyphFix<'static, BitMapBackend<'static>> {
        // The backend is never drawn on here; a 1x1 buffer leaked for the test's lifetime.
        let buf: &'static mut [u8] = Box::leak(vec![0u8; 3].into_boxed_slice());
        GlyphFix::new(BitMapBackend::with_buffer(buf, (1, 1)), FONT_BYTES).unwrap()
    }

    #[test]
    fn a_glyph_starts_after_its_left_bearing() {
        let fix = fixer();
        let size = 40.0;
        let font = fix.font.as_scaled(size);
        let lsb = font.h_side_bearing(font.glyph_id('n'));
        assert!(
            lsb > 2.0,
            "'n' should have a visible bearing at 40 px: {lsb}"
        );
        let first = inked_columns(&fix.text_pixels("n", size))[0];
        assert!(
            (first as f32 - lsb).abs() <= 1.0,
            "ink starts at {first}, bearing {lsb}"
        );
    }

    #[test]
    fn letters_of_a_word_are_evenly_spaced() {
        // Drawn at the legend's size (15), where "one" came out as "on e". The gaps between the
        // letters must be the font's own: right bearing of one plus left bearing of the next.
        let fix = fixer();
        let size = 15.0;
        let font = fix.font.as_scaled(size);
        let metric_gap = |a: char, b: char| {
            let (ga, gb) = (font.glyph_id(a), font.glyph_id(b));
            let bounds_a = font
                .outline_glyph(ga.with_scale(size))
                .map(|o| o.px_bounds())
                .unwrap();
            // Right bearing of a: advance minus the ink's right edge.
            font.h_advance(ga) - bounds_a.max.x + font.h_side_bearing(gb) + font.kern(ga, gb)
        };
        let drawn = gaps(&inked_columns(&fix.text_pixels("one", size)));
        assert_eq!(drawn.len(), 2, "three separate letters expected: {drawn:?}");
        for (gap, (a, b)) in drawn.iter().zip([('o', 'n'), ('n', 'e')]) {
            let want = metric_gap(a, b);
            assert!(
                (*gap as f32 - want).abs() <= 1.5,
                "gap {a}{b}: drawn {gap} px, font says {want:.2}"
            );
        }
        // And the two gaps differ by at most one pixel: no letter stands apart.
        assert!((drawn[0] - drawn[1]).abs() <= 1, "{drawn:?}");
    }
}
