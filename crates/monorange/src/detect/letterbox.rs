//! Letterbox: scale an image to fit the network input keeping its aspect ratio, pad
//! the rest with grey (114, as the YOLO exports were trained), and remember the
//! transform so boxes can be mapped back to the original frame.

use fast_image_resize::images::{Image, ImageRef};
use fast_image_resize::{FilterType, PixelType, ResizeAlg, ResizeOptions, Resizer};

use super::input_size::InputSize;
use crate::error::{Error, Result};
use crate::frame::RgbImage;
use crate::geometry::BBox;

const PAD_VALUE: f32 = 114.0 / 255.0;

/// Maps network-input pixels back to original-frame pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LetterboxTransform {
    /// Network pixels per original pixel.
    pub scale: f32,
    /// Left padding, network pixels.
    pub pad_x: f32,
    /// Top padding, network pixels.
    pub pad_y: f32,
    /// The frame's width, pixels.
    pub src_width: u32,
    /// The frame's height, pixels.
    pub src_height: u32,
    /// The network input this transform fills, in pixels.
    pub dst_width: u32,
    /// The network input's height, pixels.
    pub dst_height: u32,
}

impl LetterboxTransform {
    /// The transform for fitting `src` into `dst` (width, height).
    pub fn fit(src_width: u32, src_height: u32, dst_width: u32, dst_height: u32) -> Self {
        let scale = (dst_width as f32 / src_width as f32).min(dst_height as f32 / src_height as f32);
        let (new_w, new_h) = Self::scaled_size(src_width, src_height, scale);
        LetterboxTransform {
            scale,
            pad_x: ((dst_width - new_w) / 2) as f32,
            pad_y: ((dst_height - new_h) / 2) as f32,
            src_width,
            src_height,
            dst_width,
            dst_height,
        }
    }

    /// The network input's (height, width), as a model's input shape orders them.
    pub fn input_hw(&self) -> (usize, usize) {
        (self.dst_height as usize, self.dst_width as usize)
    }

    fn scaled_size(w: u32, h: u32, scale: f32) -> (u32, u32) {
        (
            ((w as f32 * scale).round() as u32).max(1),
            ((h as f32 * scale).round() as u32).max(1),
        )
    }

    /// Size of the resized image inside the padding.
    pub fn inner_size(&self) -> (u32, u32) {
        Self::scaled_size(self.src_width, self.src_height, self.scale)
    }

    /// Original-frame box of a network-input box, clamped to the frame.
    pub fn to_original(&self, b: &BBox) -> BBox {
        BBox::new(
            (b.x1 - self.pad_x) / self.scale,
            (b.y1 - self.pad_y) / self.scale,
            (b.x2 - self.pad_x) / self.scale,
            (b.y2 - self.pad_y) / self.scale,
        )
        .clamped(self.src_width, self.src_height)
    }

    /// Network-input box of an original-frame box (the inverse of `to_original`).
    pub fn to_network(&self, b: &BBox) -> BBox {
        BBox::new(
            b.x1 * self.scale + self.pad_x,
            b.y1 * self.scale + self.pad_y,
            b.x2 * self.scale + self.pad_x,
            b.y2 * self.scale + self.pad_y,
        )
    }
}

/// Reusable letterbox buffers: one per detector, so the frame loop does not allocate
/// (until the frame size, and with it a fitted input size, changes).
pub struct Letterboxer {
    imgsz: InputSize,
    dst_width: u32,
    dst_height: u32,
    resizer: Resizer,
    resized: Option<Image<'static>>,
    /// The network input, CHW f32 in [0, 1].
    pub tensor: Vec<f32>,
}

impl Letterboxer {
    /// Into an input of exactly this size.
    pub fn new(dst_width: u32, dst_height: u32) -> Self {
        Self::from_imgsz(InputSize::Exact {
            height_px: dst_height,
            width_px: dst_width,
        })
    }

    /// Into an input sized by the `imgsz` rule, frame by frame.
    pub fn from_imgsz(imgsz: InputSize) -> Self {
        // Before the first frame: the size of a 16:9 one.
        let (dst_width, dst_height) = imgsz.for_frame(1920, 1080);
        Letterboxer {
            imgsz,
            dst_width,
            dst_height,
            resizer: Resizer::new(),
            resized: None,
            tensor: vec![PAD_VALUE; 3 * dst_width as usize * dst_height as usize],
        }
    }

    /// The network input size of the last frame, width x height.
    pub fn dst_size(&self) -> (u32, u32) {
        (self.dst_width, self.dst_height)
    }

    /// The `imgsz` rule that sizes the input.
    pub fn imgsz(&self) -> InputSize {
        self.imgsz
    }

    /// Fills `self.tensor` from `image` and returns the transform.
    pub fn apply(&mut self, image: &RgbImage) -> Result<LetterboxTransform> {
        let (w, h) = self.imgsz.for_frame(image.width(), image.height());
        if (w, h) != (self.dst_width, self.dst_height) {
            (self.dst_width, self.dst_height) = (w, h);
            self.tensor.resize(3 * w as usize * h as usize, PAD_VALUE);
        }
        let t = LetterboxTransform::fit(image.width(), image.height(), self.dst_width, self.dst_height);
        let (new_w, new_h) = t.inner_size();
        let src = ImageRef::new(image.width(), image.height(), image.as_raw(), PixelType::U8x3)
            .map_err(|e| Error::InvalidArgument(format!("letterbox source: {e}")))?;
        let dst = match &mut self.resized {
            Some(img) if img.width() == new_w && img.height() == new_h => img,
            slot => slot.insert(Image::new(new_w, new_h, PixelType::U8x3)),
        };
        let options = ResizeOptions::new().resize_alg(ResizeAlg::Convolution(FilterType::Bilinear));
        self.resizer
            .resize(&src, dst, &options)
            .map_err(|e| Error::InvalidArgument(format!("letterbox resize: {e}")))?;

        let plane = self.dst_width as usize * self.dst_height as usize;
        let (pad_x, pad_y) = (t.pad_x as usize, t.pad_y as usize);
        let (dst_w, inner_w) = (self.dst_width as usize, new_w as usize);
        let pixels = dst.buffer();
        let (r_plane, rest) = self.tensor.split_at_mut(plane);
        let (g_plane, b_plane) = rest.split_at_mut(plane);
        for (c, out) in [r_plane, g_plane, b_plane].into_iter().enumerate() {
            // Padding rows above and below, then each image row with its side padding.
            out[..pad_y * dst_w].fill(PAD_VALUE);
            out[(pad_y + new_h as usize) * dst_w..].fill(PAD_VALUE);
            for (y, row) in pixels.chunks_exact(inner_w * 3).enumerate() {
                let line = &mut out[(y + pad_y) * dst_w..(y + pad_y + 1) * dst_w];
                let (left, rest) = line.split_at_mut(pad_x);
                let (inner, right) = rest.split_at_mut(inner_w);
                left.fill(PAD_VALUE);
                right.fill(PAD_VALUE);
                for (o, rgb) in inner.iter_mut().zip(row.chunks_exact(3)) {
                    *o = rgb[c] as f32 * (1.0 / 255.0);
                }
            }
        }
        Ok(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn kitti_frame_fits_width() {
        let t = LetterboxTransform::fit(1242, 375, 640, 640);
        assert!((t.scale - 640.0 / 1242.0).abs() < 1e-6);
        assert_eq!(t.pad_x, 0.0);
        assert_eq!(t.inner_size(), (640, 193));
        assert_eq!(t.pad_y, ((640 - 193) / 2) as f32);
    }

    #[test]
    fn the_tensor_holds_the_scaled_image_in_planes_with_grey_padding() {
        // A 4x2 image into an 8x8 input: scale 2, 8x4 inner, 2 rows of padding above.
        let mut image = RgbImage::new(4, 2);
        for p in image.pixels_mut() {
            *p = image::Rgb([255, 0, 51]);
        }
        let mut lb = Letterboxer::new(8, 8);
        let t = lb.apply(&image).unwrap();
        assert_eq!((t.pad_x, t.pad_y, t.inner_size()), (0.0, 2.0, (8, 4)));
        let at = |lb: &Letterboxer, c: usize, x: usize, y: usize| lb.tensor[c * 64 + y * 8 + x];
        for x in 0..8 {
            for y in [0, 1, 6, 7] {
                assert_eq!(at(&lb, 0, x, y), PAD_VALUE);
                assert_eq!(at(&lb, 2, x, y), PAD_VALUE);
            }
            for y in 2..6 {
                assert!((at(&lb, 0, x, y) - 1.0).abs() < 1e-6);
                assert!(at(&lb, 1, x, y).abs() < 1e-6);
                assert!((at(&lb, 2, x, y) - 0.2).abs() < 1e-6);
            }
        }
        // A second, taller image reuses the buffers and leaves no stale pixels.
        let t = lb.apply(&RgbImage::new(2, 4)).unwrap();
        assert_eq!((t.pad_x, t.pad_y), (2.0, 0.0));
        assert_eq!(at(&lb, 0, 0, 3), PAD_VALUE);
        assert_eq!(at(&lb, 0, 3, 3), 0.0);
    }

    proptest! {
        #[test]
        fn inverse_is_identity(
            w in 16u32..4000, h in 16u32..4000,
            x in 0f32..1.0, y in 0f32..1.0, bw in 0f32..1.0, bh in 0f32..1.0,
        ) {
            let t = LetterboxTransform::fit(w, h, 640, 640);
            let x1 = x * w as f32;
            let y1 = y * h as f32;
            let b = BBox::new(x1, y1, x1 + bw * (w as f32 - x1), y1 + bh * (h as f32 - y1));
            let back = t.to_original(&t.to_network(&b));
            let tol = 1e-3 * w.max(h) as f32;
            prop_assert!((back.x1 - b.x1).abs() < tol && (back.y1 - b.y1).abs() < tol);
            prop_assert!((back.x2 - b.x2).abs() < tol && (back.y2 - b.y2).abs() < tol);
        }
    }

    #[test]
    fn a_fitted_input_follows_each_frame_and_maps_boxes_back() {
        let mut lb = Letterboxer::from_imgsz(InputSize::Fit { long_side_px: 640 });
        let t = lb.apply(&RgbImage::new(1242, 375)).unwrap();
        assert_eq!((t.dst_width, t.dst_height, t.input_hw()), (640, 224, (224, 640)));
        assert_eq!(lb.tensor.len(), 3 * 224 * 640);
        assert_eq!((t.pad_x, t.pad_y), (0.0, ((224 - 193) / 2) as f32));
        let b = BBox::new(100.0, 50.0, 300.0, 200.0);
        let back = t.to_original(&t.to_network(&b));
        assert!((back.y2 - 200.0).abs() < 1e-3 && (back.x1 - 100.0).abs() < 1e-3);
        let t = lb.apply(&RgbImage::new(1280, 720)).unwrap();
        assert_eq!((t.dst_width, t.dst_height), (640, 384));
        assert_eq!(lb.tensor.len(), 3 * 384 * 640);
    }

    #[test]
    fn tensor_holds_image_inside_padding() {
        let mut img = RgbImage::new(200, 100);
        for p in img.pixels_mut() {
            *p = image::Rgb([255, 0, 0]);
        }
        let mut lb = Letterboxer::new(64, 64);
        let t = lb.apply(&img).unwrap();
        assert_eq!(t.inner_size(), (64, 32));
        let plane = 64 * 64;
        // Top padding row is grey, centre is red.
        assert!((lb.tensor[0] - PAD_VALUE).abs() < 1e-6);
        let centre = 32 * 64 + 32;
        assert!((lb.tensor[centre] - 1.0).abs() < 1e-6);
        assert!(lb.tensor[plane + centre].abs() < 1e-6);
        assert!(lb.tensor[2 * plane + centre].abs() < 1e-6);
    }
}
