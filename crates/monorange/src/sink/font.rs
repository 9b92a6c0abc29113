//! Label text in a real TrueType font (DejaVu Sans Condensed Bold, embedded; its
//! licence is in `fonts/`), antialiased by `ab_glyph`'s coverage.

use std::sync::OnceLock;

use ab_glyph::{Font, FontRef, PxScale, ScaleFont};
use image::Rgb;

use crate::frame::RgbImage;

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
/// each pixel's coverage; pixels outside the image are skipped.
pub fn draw_text(image: &mut RgbImage, x: f32, y: f32, text: &str, px: f32, color: Rgb<u8>) {
    let Some(font) = font() else { return };
    let scaled = font.as_scaled(PxScale::from(px));
    let baseline = y + scaled.ascent();
    let (w, h) = (image.width() as i64, image.height() as i64);
    let mut caret = x;
    let mut previous = None;
    for ch in text.chars() {
        let id = font.glyph_id(ch);
        if let Some(p) = previous {
            caret += scaled.kern(p, id);
        }
        let glyph = id.with_scale_and_position(PxScale::from(px), ab_glyph::point(caret, baseline));
        caret += scaled.h_advance(id);
        previous = Some(id);
        let Some(outline) = font.outline_glyph(glyph) else {
            continue;
        };
        let bounds = outline.px_bounds();
        outline.draw(|gx, gy, coverage| {
            let px_x = bounds.min.x as i64 + i64::from(gx);
            let px_y = bounds.min.y as i64 + i64::from(gy);
            if px_x < 0 || px_y < 0 || px_x >= w || px_y >= h {
                return;
            }
            let c = coverage.clamp(0.0, 1.0);
            let p = image.get_pixel_mut(px_x as u32, px_y as u32);
            for k in 0..3 {
                p.0[k] = (f32::from(p.0[k]) * (1.0 - c) + f32::from(color.0[k]) * c).round() as u8;
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
