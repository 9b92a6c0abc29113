//! What drawing needs of a frame, for RGB images and YUV 4:2:0 planes alike:
//! opaque rectangles (boxes, tags, banners, line dots), blended row spans (the lane
//! fill) and coverage masks (antialiased text). On YUV each shape writes the Y plane
//! per pixel and each chroma sample once, with the share of its 2x2 pixels the
//! shape covers, which is what drawing on RGB and converting after gives.

use image::Rgb;

use crate::picture::{RgbImage, Yuv420Image};

/// A frame to draw on; every shape is clipped to it.
pub trait Canvas {
    /// Width, pixels.
    fn width(&self) -> u32;
    /// Height, pixels.
    fn height(&self) -> u32;
    /// Paints `[x1, x2) x [y1, y2)` with `color`.
    fn fill_rect(&mut self, x1: i64, y1: i64, x2: i64, y2: i64, color: Rgb<u8>);
    /// Blends `alpha` of `color` into row `y`, pixels `x1..=x2`.
    fn blend_span(&mut self, y: i64, x1: i64, x2: i64, color: [f32; 3], alpha: f32);
    /// Blends `color` into the pixels under `mask`, a coverage (0 to 1) per pixel,
    /// `mask_w` a row, its top-left pixel at (`x0`, `y0`).
    fn blend_coverage(&mut self, x0: i64, y0: i64, mask: &[f32], mask_w: usize, color: Rgb<u8>);
}

/// `[a, b)` clipped to `[0, n)`.
fn clip(a: i64, b: i64, n: u32) -> std::ops::Range<usize> {
    let (a, b) = (a.clamp(0, i64::from(n)), b.clamp(0, i64::from(n)));
    a as usize..b.max(a) as usize
}

impl Canvas for RgbImage {
    fn width(&self) -> u32 {
        self.dimensions().0
    }

    fn height(&self) -> u32 {
        self.dimensions().1
    }

    fn fill_rect(&mut self, x1: i64, y1: i64, x2: i64, y2: i64, color: Rgb<u8>) {
        let (w, h) = self.dimensions();
        let (cols, rows) = (clip(x1, x2, w), clip(y1, y2, h));
        let stride = w as usize * 3;
        let buf: &mut [u8] = self;
        for y in rows {
            let row = &mut buf[y * stride..(y + 1) * stride];
            for px in row[cols.start * 3..cols.end * 3].chunks_exact_mut(3) {
                px.copy_from_slice(&color.0);
            }
        }
    }

    fn blend_span(&mut self, y: i64, x1: i64, x2: i64, color: [f32; 3], alpha: f32) {
        let (w, h) = self.dimensions();
        if y < 0 || y >= i64::from(h) {
            return;
        }
        for x in clip(x1, x2 + 1, w) {
            let p = self.get_pixel_mut(x as u32, y as u32);
            for (c, f) in p.0.iter_mut().zip(color) {
                *c = (f32::from(*c) * (1.0 - alpha) + f * alpha) as u8;
            }
        }
    }

    fn blend_coverage(&mut self, x0: i64, y0: i64, mask: &[f32], mask_w: usize, color: Rgb<u8>) {
        let (w, h) = self.dimensions();
        let mask_h = mask.len() / mask_w.max(1);
        for y in clip(y0, y0 + mask_h as i64, h) {
            let m_row = (y as i64 - y0) as usize * mask_w;
            for x in clip(x0, x0 + mask_w as i64, w) {
                let c = mask[m_row + (x as i64 - x0) as usize];
                if c <= 0.0 {
                    continue;
                }
                let p = self.get_pixel_mut(x as u32, y as u32);
                for k in 0..3 {
                    p.0[k] = (f32::from(p.0[k]) * (1.0 - c) + f32::from(color.0[k]) * c).round() as u8;
                }
            }
        }
    }
}

/// `p` moved `a` of the way to `to`, rounded (values are never negative, so adding
/// a half and truncating rounds, without a call to `roundf` per pixel).
#[inline]
fn lerp(p: &mut u8, to: f32, a: f32) {
    *p = (f32::from(*p) * (1.0 - a) + to * a + 0.5) as u8;
}

/// The pixels of `range` (clipped to `[0, n)`) that chroma sample `c` covers, and
/// how many pixels it covers in all.
fn shared(c: usize, range: &std::ops::Range<usize>, n: u32) -> (usize, usize) {
    let (lo, hi) = (2 * c, (2 * c + 2).min(n as usize));
    (hi.min(range.end).saturating_sub(lo.max(range.start)), hi - lo)
}

impl Canvas for Yuv420Image {
    fn width(&self) -> u32 {
        Yuv420Image::width(self)
    }

    fn height(&self) -> u32 {
        Yuv420Image::height(self)
    }

    fn fill_rect(&mut self, x1: i64, y1: i64, x2: i64, y2: i64, color: Rgb<u8>) {
        let (w, h) = (Yuv420Image::width(self), Yuv420Image::height(self));
        let (cols, rows) = (clip(x1, x2, w), clip(y1, y2, h));
        if cols.is_empty() || rows.is_empty() {
            return;
        }
        let [yc, uc, vc] = self.matrix().yuv_of(color.0);
        let (cw, _) = self.chroma_size();
        let (ys, us, vs) = self.planes_mut();
        for y in rows.clone() {
            ys[y * w as usize + cols.start..y * w as usize + cols.end].fill(yc);
        }
        for cy in rows.start / 2..rows.end.div_ceil(2) {
            let (in_rows, block_rows) = shared(cy, &rows, h);
            for cx in cols.start / 2..cols.end.div_ceil(2) {
                let (in_cols, block_cols) = shared(cx, &cols, w);
                let share = (in_rows * in_cols) as f32 / (block_rows * block_cols) as f32;
                let i = cy * cw + cx;
                if share >= 1.0 {
                    (us[i], vs[i]) = (uc, vc);
                } else {
                    lerp(&mut us[i], f32::from(uc), share);
                    lerp(&mut vs[i], f32::from(vc), share);
                }
            }
        }
    }

    fn blend_span(&mut self, y: i64, x1: i64, x2: i64, color: [f32; 3], alpha: f32) {
        let (w, h) = (Yuv420Image::width(self), Yuv420Image::height(self));
        if y < 0 || y >= i64::from(h) {
            return;
        }
        let cols = clip(x1, x2 + 1, w);
        let [yc, uc, vc] = self.matrix().yuv_f32(color);
        let (cw, _) = self.chroma_size();
        let (ys, us, vs) = self.planes_mut();
        let y = y as usize;
        for x in cols.clone() {
            lerp(&mut ys[y * w as usize + x], yc, alpha);
        }
        // A fill spans rows in pairs: its chroma is blended once, on the pair's even row.
        if y.is_multiple_of(2) && !cols.is_empty() {
            for cx in cols.start / 2..cols.end.div_ceil(2) {
                let (inside, all) = shared(cx, &cols, w);
                let a = alpha * inside as f32 / all as f32;
                lerp(&mut us[y / 2 * cw + cx], uc, a);
                lerp(&mut vs[y / 2 * cw + cx], vc, a);
            }
        }
    }

    fn blend_coverage(&mut self, x0: i64, y0: i64, mask: &[f32], mask_w: usize, color: Rgb<u8>) {
        let (w, h) = (Yuv420Image::width(self), Yuv420Image::height(self));
        let mask_h = mask.len() / mask_w.max(1);
        let (cols, rows) = (clip(x0, x0 + mask_w as i64, w), clip(y0, y0 + mask_h as i64, h));
        if cols.is_empty() || rows.is_empty() {
            return;
        }
        let [yc, uc, vc] = self.matrix().yuv_f32(color.0.map(f32::from));
        let (cw, _) = self.chroma_size();
        let (ys, us, vs) = self.planes_mut();
        let at = |x: usize, y: usize| mask[(y as i64 - y0) as usize * mask_w + (x as i64 - x0) as usize];
        for y in rows.clone() {
            for x in cols.clone() {
                let c = at(x, y);
                if c > 0.0 {
                    lerp(&mut ys[y * w as usize + x], yc, c);
                }
            }
        }
        for cy in rows.start / 2..rows.end.div_ceil(2) {
            for cx in cols.start / 2..cols.end.div_ceil(2) {
                let (mut sum, mut pixels) = (0.0, 0);
                for y in 2 * cy..(2 * cy + 2).min(h as usize) {
                    for x in 2 * cx..(2 * cx + 2).min(w as usize) {
                        pixels += 1;
                        if rows.contains(&y) && cols.contains(&x) {
                            sum += at(x, y);
                        }
                    }
                }
                let share = sum / pixels as f32;
                if share > 0.0 {
                    lerp(&mut us[cy * cw + cx], uc, share);
                    lerp(&mut vs[cy * cw + cx], vc, share);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::picture::rgb_to_yuv420p;

    /// PSNR of two byte buffers, dB.
    fn psnr(a: &[u8], b: &[u8]) -> f64 {
        let mse = a
            .iter()
            .zip(b)
            .map(|(&x, &y)| (f64::from(x) - f64::from(y)).powi(2))
            .sum::<f64>()
            / a.len() as f64;
        10.0 * (255.0f64.powi(2) / mse.max(1e-12)).log10()
    }

    /// The same shapes on an RGB image converted after and straight on YUV planes.
    fn both(draw: impl Fn(&mut dyn Canvas)) -> (Vec<u8>, Vec<u8>) {
        let background = RgbImage::from_fn(40, 30, |x, y| Rgb([(x * 6) as u8, (y * 8) as u8, 90]));
        let mut rgb = background.clone();
        draw(&mut rgb);
        let mut converted = Vec::new();
        rgb_to_yuv420p(rgb.as_raw(), 40, 30, &mut converted);
        let mut yuv = Yuv420Image::from_rgb(&background);
        draw(&mut yuv);
        (converted, yuv.into_raw())
    }

    #[test]
    fn shapes_on_yuv_planes_match_shapes_drawn_on_rgb_and_converted() {
        // Odd edges, so that chroma samples are shared between shape and background.
        let (a, b) = both(|c| {
            c.fill_rect(3, 5, 17, 6, Rgb([0, 200, 255]));
            c.fill_rect(-4, 21, 9, 40, Rgb([255, 0, 0]));
        });
        assert!(psnr(&a, &b) > 45.0, "{:.1} dB", psnr(&a, &b));
        let (a, b) = both(|c| {
            for y in 4..20 {
                c.blend_span(y, 5 + y / 3, 30 - y / 4, [0.0, 230.0, 120.0], 0.25);
            }
        });
        assert!(psnr(&a, &b) > 40.0, "{:.1} dB", psnr(&a, &b));
        let mask: Vec<f32> = (0..15 * 9).map(|i| ((i % 15) as f32 / 14.0).powi(2)).collect();
        let (a, b) = both(|c| c.blend_coverage(7, 3, &mask, 15, Rgb([255, 255, 255])));
        assert!(psnr(&a, &b) > 40.0, "{:.1} dB", psnr(&a, &b));
    }

    #[test]
    fn a_rectangle_covering_whole_chroma_samples_takes_their_colour_exactly() {
        let m = crate::picture::ColorMatrix::Bt709;
        let mut yuv = Yuv420Image::from_pixel(8, 8, [0, 0, 0], m);
        yuv.fill_rect(2, 2, 6, 6, Rgb([255, 0, 0]));
        assert_eq!(
            yuv.rgb_at(3, 3),
            Yuv420Image::from_pixel(2, 2, [255, 0, 0], m).rgb_at(0, 0)
        );
        let red = yuv.rgb_at(3, 3);
        assert!(red[0] >= 250 && red[1] <= 4 && red[2] <= 4, "{red:?}");
        assert_eq!(yuv.rgb_at(1, 1), [0, 0, 0]);
        // Off the frame: nothing drawn, no panic.
        yuv.fill_rect(-10, -10, -1, 50, Rgb([255, 0, 0]));
        yuv.blend_span(100, 0, 5, [1.0; 3], 0.5);
        yuv.blend_coverage(6, 6, &[1.0; 16], 4, Rgb([0, 255, 0]));
    }
}
