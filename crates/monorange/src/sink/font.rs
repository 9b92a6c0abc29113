//! Label text in a real TrueType font (DejaVu Sans Condensed Bold, embedded; its
//! licence is in `fonts/`), antialiased by `ab_glyph`'s coverage.

use std::sync::OnceLock;

use ab_glyph::{Font, FontRef, PxScale, ScaleFont};
use image::Rgb;

use super::canvas::Canvas;

const FONT_BYTES: &[u8] = include_bytes!("../../fonts/DejaVuSansCondensed-Bold.ttf");

fn font() -> Option<&'static FontRef<'static>> {
    static FONT: OnceLock<Option<FontRef<'static>>> = OnceLock::new();
    FONT.get_or_init(|| FontRef::try_from_slice(FONT_BYTES).ok()).as_ref()
}

/// Width of `text` in pixels at a height of `px`.
pub fn text_width(text: &str, px: f32) -> f32 {
    let Some(font) = font() else { return 0.0 };
    let scaled = font.as_scaled(PxScale::from(px));
    let mut width = 0.0;
    let mut previous = None;
    for ch in text.chars() {
        let id = font.glyph_id(ch);
        if let Some(p) = previous {
            width += scaled.kern(p, id);
        }
        width += scaled.h_advance(id);
        previous = Some(id);
    }
    width
}

/// Height of a line of text at `px`: ascent to descent.
pub fn line_height(px: f32) -> f32 {
    font().map_or(px, |f| {
        let s = f.as_scaled(PxScale::from(px));
        s.ascent() - s.descent()
    })
}

/// Draws `text` with the top-left of its line box at (x, y), blending `color` by
/// each pixel's coverage; pixels outside the canvas are skipped. The glyphs' coverage
/// is gathered into one mask first, so that a chroma sample two glyphs share is
/// blended once.
pub fn draw_text<C: Canvas + ?Sized>(canvas: &mut C, x: f32, y: f32, text: &str, px: f32, color: Rgb<u8>) {
    let Some(font) = font() else { return };
    let scaled = font.as_scaled(PxScale::from(px));
    let baseline = y + scaled.ascent();
    let mut caret = x;
    let mut previous = None;
    let mut glyphs = Vec::new();
    for ch in text.chars() {
        let id = font.glyph_id(ch);
        if let Some(p) = previous {
            caret += scaled.kern(p, id);
        }
        let glyph = id.with_scale_and_position(PxScale::from(px), ab_glyph::point(caret, baseline));
        caret += scaled.h_advance(id);
        previous = Some(id);
        glyphs.extend(font.outline_glyph(glyph));
    }
    let Some((x0, y0, x1, y1)) = glyphs
        .iter()
        .map(|g| g.px_bounds())
        .fold(None::<(i64, i64, i64, i64)>, |acc, b| {
            let (bx0, by0, bx1, by1) = (b.min.x as i64, b.min.y as i64, b.max.x as i64, b.max.y as i64);
            Some(match acc {
                None => (bx0, by0, bx1, by1),
                Some((a0, b0, a1, b1)) => (a0.min(bx0), b0.min(by0), a1.max(bx1), b1.max(by1)),
            })
        })
    else {
        return;
    };
    let mask_w = (x1 - x0).max(0) as usize;
    MASK.with_borrow_mut(|mask| {
        mask.clear();
        mask.resize(mask_w * (y1 - y0).max(0) as usize, 0.0);
        for g in &glyphs {
            let b = g.px_bounds();
            let (gx0, gy0) = (b.min.x as i64 - x0, b.min.y as i64 - y0);
            g.draw(|gx, gy, coverage| {
                let (mx, my) = (gx0 + i64::from(gx), gy0 + i64::from(gy));
                if mx < 0 || my < 0 || mx as usize >= mask_w {
                    return;
                }
                if let Some(m) = mask.get_mut(my as usize * mask_w + mx as usize) {
                    // Overlapping glyphs cover as two blends one over the other would.
                    *m = 1.0 - (1.0 - *m) * (1.0 - coverage.clamp(0.0, 1.0));
                }
            });
        }
        canvas.blend_coverage(x0, y0, mask, mask_w, color);
    });
}

thread_local! {
    /// The coverage of the text being drawn, reused from label to label.
    static MASK: std::cell::RefCell<Vec<f32>> = const { std::cell::RefCell::new(Vec::new()) };
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::picture::RgbImage;

    #[test]
    fn text_is_drawn_inside_and_clipped_outside() {
        let mut img = RgbImage::new(120, 30);
        draw_text(&mut img, 2.0, 2.0, "car 12.3 m", 18.0, Rgb([255, 255, 255]));
        let lit = img.pixels().filter(|p| p.0[0] > 128).count();
        assert!(lit > 50, "{lit}");
        assert!(text_width("car 12.3 m", 18.0) > text_width("car", 18.0));
        assert!(line_height(18.0) >= 18.0);
        // Off the image: nothing drawn, no panic.
        let mut small = RgbImage::new(4, 4);
        draw_text(&mut small, -50.0, -50.0, "far away", 30.0, Rgb([255, 0, 0]));
        draw_text(&mut small, 3.0, 3.0, "edge", 30.0, Rgb([255, 0, 0]));
    }
}
