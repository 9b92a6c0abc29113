//! Filled rectangles on a frame, clipped to it: the boxes, tags and banners the
//! drawn video is made of.

use image::Rgb;

use crate::frame::RgbImage;

/// Fills `[x1, x2) x [y1, y2)` with `color`, the part inside the image.
pub(super) fn fill_rect(image: &mut RgbImage, x1: i64, y1: i64, x2: i64, y2: i64, color: Rgb<u8>) {
    let (w, h) = (image.width() as i64, image.height() as i64);
    for y in y1.max(0)..y2.min(h) {
        for x in x1.max(0)..x2.min(w) {
            image.put_pixel(x as u32, y as u32, color);
        }
    }
}
