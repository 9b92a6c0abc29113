//! Text from the public-domain 8x8 bitmap font of the `font8x8` crate, scaled by
//! whole pixels: crisp at any frame size and no font file to ship.

use font8x8::UnicodeFonts;
use image::Rgb;

use crate::frame::RgbImage;

pub const GLYPH_PX: u32 = 8;

/// Width of `text` in pixels at `scale`.
pub fn text_width(text: &str, scale: u32) -> u32 {
    text.chars().count() as u32 * GLYPH_PX * scale
}

/// Draws `text` with its top-left corner at (x, y); pixels outside the image are skipped.
pub fn draw_text(image: &mut RgbImage, x: i64, y: i64, text: &str, scale: u32, color: Rgb<u8>) {
    let (w, h) = (image.width() as i64, image.height() as i64);
    let s = scale as i64;
    for (i, ch) in text.chars().enumerate() {
        let glyph = font8x8::BASIC_FONTS.get(ch).unwrap_or([0; 8]);
        let gx = x + i as i64 * GLYPH_PX as i64 * s;
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..8i64 {
                if bits & (1 << col) == 0 {
                    continue;
                }
                for dy in 0..s {
                    for dx in 0..s {
                        let px = gx + col * s + dx;
                        let py = y + row as i64 * s + dy;
                        if px >= 0 && py >= 0 && px < w && py < h {
                            image.put_pixel(px as u32, py as u32, color);
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_inside_and_clips_outside() {
        let mut img = RgbImage::new(40, 20);
        draw_text(&mut img, 0, 0, "A", 2, Rgb([255, 255, 255]));
        assert!(img.pixels().any(|p| p.0 == [255, 255, 255]));
        // Off the image: no panic.
        draw_text(&mut img, -100, 15, "WWW", 3, Rgb([255, 0, 0]));
        assert_eq!(text_width("abc", 2), 48);
    }
}
