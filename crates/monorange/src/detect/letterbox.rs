//! Letterbox: scale an image to fit the network input keeping its aspect ratio, pad
//! the rest with grey (114, as the YOLO exports were trained), and remember the
//! transform so boxes can be mapped back to the original frame.

use fast_image_resize::images::{Image, ImageRef};
use fast_image_resize::{FilterType, PixelType, ResizeAlg, ResizeOptions, Resizer};

use super::input_size::InputSize;
use crate::error::{Error, Result};
use crate::geometry::BBox;
use crate::picture::{Picture, Pixels, RgbImage, Yuv420Image};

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
    /// The Y, U and V planes at the input's size, filled frame by frame.
    planes: [Option<Image<'static>>; 3],
    /// A chroma plane spread to the frame's size, when the input is not half of it.
    spread: Vec<u8>,
    /// A chroma plane's row sums, when it is.
    rows: Vec<u16>,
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
            planes: [None, None, None],
            spread: Vec::new(),
            rows: Vec::new(),
            // Sized by the first frame: a run keeps several letterboxers (the
            // detector's, the pipeline's, each source's) and fills only some.
            tensor: Vec::new(),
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

    /// Fills `self.tensor` from `picture` and returns the transform. A YUV frame is
    /// resized plane by plane and converted after, on the input's pixels (about a
    /// fifth of the frame's at 720p), never as a whole frame.
    pub fn apply(&mut self, picture: &Picture) -> Result<LetterboxTransform> {
        let (w, h) = self.imgsz.for_frame(picture.width(), picture.height());
        (self.dst_width, self.dst_height) = (w, h);
        self.tensor.resize(3 * w as usize * h as usize, PAD_VALUE);
        let t = LetterboxTransform::fit(picture.width(), picture.height(), self.dst_width, self.dst_height);
        match picture.pixels() {
            Pixels::Rgb(image) => self.fill_from_rgb(image, &t)?,
            Pixels::Yuv420(image) => self.fill_from_yuv(image, &t)?,
        }
        self.pad(&t);
        Ok(t)
    }

    fn fill_from_rgb(&mut self, image: &RgbImage, t: &LetterboxTransform) -> Result<()> {
        let (new_w, new_h) = t.inner_size();
        let src = ImageRef::new(image.width(), image.height(), image.as_raw(), PixelType::U8x3)
            .map_err(|e| Error::InvalidArgument(format!("letterbox source: {e}")))?;
        let dst = match &mut self.resized {
            Some(img) if img.width() == new_w && img.height() == new_h => img,
            slot => slot.insert(Image::new(new_w, new_h, PixelType::U8x3)),
        };
        self.resizer
            .resize(&src, dst, &resize_options())
            .map_err(|e| Error::InvalidArgument(format!("letterbox resize: {e}")))?;
        let plane = self.dst_width as usize * self.dst_height as usize;
        let inner_w = new_w as usize;
        let pixels = dst.buffer();
        let (r_plane, rest) = self.tensor.split_at_mut(plane);
        let (g_plane, b_plane) = rest.split_at_mut(plane);
        for (c, out) in [r_plane, g_plane, b_plane].into_iter().enumerate() {
            for (y, at) in inner_rows(t) {
                let row = &pixels[y * inner_w * 3..(y + 1) * inner_w * 3];
                for (o, rgb) in out[at..at + inner_w].iter_mut().zip(row.chunks_exact(3)) {
                    *o = rgb[c] as f32 * (1.0 / 255.0);
                }
            }
        }
        Ok(())
    }

    fn fill_from_yuv(&mut self, image: &Yuv420Image, t: &LetterboxTransform) -> Result<()> {
        let (new_w, new_h) = t.inner_size();
        let (cw, ch) = image.chroma_size();
        let (y_src, u_src, v_src) = image.planes();
        let sources = [
            (image.width(), image.height(), y_src),
            (cw as u32, ch as u32, u_src),
            (cw as u32, ch as u32, v_src),
        ];
        for (k, (slot, (w, h, plane))) in self.planes.iter_mut().zip(sources).enumerate() {
            let dst = match slot {
                Some(img) if img.width() == new_w && img.height() == new_h => img,
                slot => slot.insert(Image::new(new_w, new_h, PixelType::U8)),
            };
            if k > 0 && (w, h) == (new_w, new_h) {
                // Chroma already at the input's size (a frame halved, as 720p into
                // 384x640): the [1 6 1] / 8 smoothing that halving RGB gives it.
                halved_chroma(plane, w as usize, h as usize, &mut self.rows, dst.buffer_mut());
                continue;
            }
            if k == 0 && (w, h) == (2 * new_w, 2 * new_h) && new_w >= 2 && new_h >= 2 {
                // Luma exactly halved (720p into 384x640): the resizer's bilinear
                // kernel, [1 3 3 1] / 8 per direction, in a pass written for it.
                halved_plane(plane, w as usize, h as usize, &mut self.rows, dst.buffer_mut());
                continue;
            }
            let (w, h, plane) = if k == 0 {
                (w, h, plane)
            } else {
                // Other sizes: each sample spread over its pixels, then resized as the
                // luma is, which is what resizing the frame's RGB does to chroma.
                spread_chroma(plane, w as usize, image.width(), image.height(), &mut self.spread);
                (image.width(), image.height(), self.spread.as_slice())
            };
            let src = ImageRef::new(w, h, plane, PixelType::U8)
                .map_err(|e| Error::InvalidArgument(format!("letterbox source: {e}")))?;
            self.resizer
                .resize(&src, dst, &resize_options())
                .map_err(|e| Error::InvalidArgument(format!("letterbox resize: {e}")))?;
        }
        let plane_of = |k: usize| -> &[u8] { self.planes[k].as_ref().map_or(&[], |img| img.buffer()) };
        let (ys, us, vs) = (plane_of(0), plane_of(1), plane_of(2));
        // Coefficients scaled to [0, 1] output, offsets folded in: plain multiply-adds
        // over slices, which the compiler vectorises (table lookups would not).
        let [ys_k, rv, gu, gv, bu] = image.matrix().to_rgb_coefficients().map(|k| k / 255.0);
        let y0 = -16.0 * ys_k;
        let inner_w = new_w as usize;
        let plane = self.dst_width as usize * self.dst_height as usize;
        let (r_plane, rest) = self.tensor.split_at_mut(plane);
        let (g_plane, b_plane) = rest.split_at_mut(plane);
        for (y, at) in inner_rows(t) {
            let src = y * inner_w..(y + 1) * inner_w;
            let (yr, ur, vr) = (&ys[src.clone()], &us[src.clone()], &vs[src]);
            let r = &mut r_plane[at..at + inner_w];
            let g = &mut g_plane[at..at + inner_w];
            let b = &mut b_plane[at..at + inner_w];
            for x in 0..inner_w {
                let l = f32::from(yr[x]) * ys_k + y0;
                let (u, v) = (f32::from(ur[x]) - 128.0, f32::from(vr[x]) - 128.0);
                r[x] = (l + rv * v).clamp(0.0, 1.0);
                g[x] = (l + gu * u + gv * v).clamp(0.0, 1.0);
                b[x] = (l + bu * u).clamp(0.0, 1.0);
            }
        }
        Ok(())
    }

    /// Grey around the image: rows above and below, then each image row's sides.
    fn pad(&mut self, t: &LetterboxTransform) {
        let plane = self.dst_width as usize * self.dst_height as usize;
        let (dst_w, inner_w) = (self.dst_width as usize, t.inner_size().0 as usize);
        let (pad_y, new_h) = (t.pad_y as usize, t.inner_size().1 as usize);
        for out in self.tensor.chunks_exact_mut(plane) {
            out[..pad_y * dst_w].fill(PAD_VALUE);
            out[(pad_y + new_h) * dst_w..].fill(PAD_VALUE);
            for (y, at) in inner_rows(t) {
                let line = (y + pad_y) * dst_w;
                out[line..at].fill(PAD_VALUE);
                out[at + inner_w..line + dst_w].fill(PAD_VALUE);
            }
        }
    }
}

/// A chroma plane `cw` samples wide at the frame's size (`w` x `h`), each sample
/// repeated over its 2x2 pixels, into `out`.
fn spread_chroma(plane: &[u8], cw: usize, w: u32, h: u32, out: &mut Vec<u8>) {
    let (w, h) = (w as usize, h as usize);
    out.resize(w * h, 0);
    for (y, row) in out.chunks_exact_mut(w).enumerate() {
        let samples = &plane[(y / 2) * cw..(y / 2) * cw + cw];
        for (x, p) in row.iter_mut().enumerate() {
            *p = samples[x / 2];
        }
    }
}

/// A chroma plane (`w` x `h`) as halving the frame's RGB would leave it: the bilinear
/// halving of each 2x2 block of equal chroma weighs the sample by 6/8 and each
/// neighbour by 1/8, per direction (renormalised at the edges, as the resizer does).
/// Separable: rows first into `rows` (sums weighted 8 inside, 7 at the ends), then
/// columns.
fn halved_chroma(src: &[u8], w: usize, h: usize, rows: &mut Vec<u16>, dst: &mut [u8]) {
    rows.resize(w * h, 0);
    for (s, r) in src.chunks_exact(w).zip(rows.chunks_exact_mut(w)) {
        if w == 1 {
            r[0] = 8 * u16::from(s[0]);
            continue;
        }
        r[0] = 6 * u16::from(s[0]) + u16::from(s[1]);
        for x in 1..w - 1 {
            r[x] = u16::from(s[x - 1]) + 6 * u16::from(s[x]) + u16::from(s[x + 1]);
        }
        r[w - 1] = u16::from(s[w - 2]) + 6 * u16::from(s[w - 1]);
    }
    // Weights of the row sums: 8 inside, 7 at the ends (1 for a one-sample row: x8).
    let wx = |x: usize| -> u32 {
        if w > 1 && (x == 0 || x == w - 1) {
            7
        } else {
            8
        }
    };
    for y in 0..h {
        let (up, down) = (y.checked_sub(1), (y + 1 < h).then_some(y + 1));
        let wy = 6 + u32::from(up.is_some()) + u32::from(down.is_some());
        let row = |r: Option<usize>| r.map(|r| &rows[r * w..(r + 1) * w]);
        let (a, b, c) = (row(up), &rows[y * w..(y + 1) * w], row(down));
        let out = &mut dst[y * w..(y + 1) * w];
        let sum = |x: usize| a.map_or(0, |a| u32::from(a[x])) + 6 * u32::from(b[x]) + c.map_or(0, |c| u32::from(c[x]));
        if let (Some(a), Some(c), true) = (a, c, w > 2) {
            // Inside: weights 8 x 8.
            for x in 1..w - 1 {
                let s = u32::from(a[x]) + 6 * u32::from(b[x]) + u32::from(c[x]);
                out[x] = ((s + 32) >> 6) as u8;
            }
            for x in [0, w - 1] {
                out[x] = ((sum(x) + wx(x) * wy / 2) / (wx(x) * wy)) as u8;
            }
        } else {
            for (x, o) in out.iter_mut().enumerate() {
                *o = ((sum(x) + wx(x) * wy / 2) / (wx(x) * wy)) as u8;
            }
        }
    }
}

/// A plane (`w` x `h`, both even, at least 4) halved as a bilinear resize halves it:
/// each output pixel weighs its 4x4 source pixels [1 3 3 1] / 8 per direction,
/// renormalised where the kernel leaves the plane. Each output row sums its four
/// source rows into `sums` (weight 8, or 7 at the top and bottom), then pairs of
/// columns across.
fn halved_plane(src: &[u8], w: usize, h: usize, sums: &mut Vec<u16>, dst: &mut [u8]) {
    let (nw, nh) = (w / 2, h / 2);
    sums.resize(w, 0);
    let row = |r: usize| &src[r * w..(r + 1) * w];
    for y in 0..nh {
        let (b, c) = (row(2 * y), row(2 * y + 1));
        let (a, d) = (
            y.checked_sub(1).map(|_| row(2 * y - 1)),
            (2 * y + 2 < h).then(|| row(2 * y + 2)),
        );
        for ((s, &b), &c) in sums.iter_mut().zip(b).zip(c) {
            *s = 3 * (u16::from(b) + u16::from(c));
        }
        for edge in [a, d].into_iter().flatten() {
            for (s, &p) in sums.iter_mut().zip(edge) {
                *s += u16::from(p);
            }
        }
        let wy = 6 + u32::from(a.is_some()) + u32::from(d.is_some());
        let out = &mut dst[y * nw..(y + 1) * nw];
        let s = &sums[..];
        // Output x (inside) reads sums 2x - 1 .. 2x + 2: the pairs starting at 2x - 1 and 2x + 1.
        let pairs = s[1..w - 1].chunks_exact(2).zip(s[3..w - 1].chunks_exact(2));
        let inner = &mut out[1..nw - 1];
        if wy == 8 {
            for (o, (p, q)) in inner.iter_mut().zip(pairs) {
                // At most 64 x 255: fits 16 bits.
                let sum = p[0] + 3 * (p[1] + q[0]) + q[1];
                *o = ((sum + 32) >> 6) as u8;
            }
        } else {
            for (o, (p, q)) in inner.iter_mut().zip(pairs) {
                let sum = u32::from(p[0] + 3 * (p[1] + q[0]) + q[1]);
                *o = ((sum + 4 * wy) / (8 * wy)) as u8;
            }
        }
        let first = 3 * (u32::from(s[0]) + u32::from(s[1])) + u32::from(s[2]);
        let last = u32::from(s[w - 3]) + 3 * (u32::from(s[w - 2]) + u32::from(s[w - 1]));
        for (x, sum) in [(0, first), (nw - 1, last)] {
            out[x] = ((sum + 7 * wy / 2) / (7 * wy)) as u8;
        }
    }
}

/// The image's rows in the network input: (row, index of its first pixel).
fn inner_rows(t: &LetterboxTransform) -> impl Iterator<Item = (usize, usize)> {
    let (dst_w, pad_x, pad_y) = (t.dst_width as usize, t.pad_x as usize, t.pad_y as usize);
    (0..t.inner_size().1 as usize).map(move |y| (y, (y + pad_y) * dst_w + pad_x))
}

fn resize_options() -> ResizeOptions {
    ResizeOptions::new().resize_alg(ResizeAlg::Convolution(FilterType::Bilinear))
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
        let t = lb.apply(&image.into()).unwrap();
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
        let t = lb.apply(&RgbImage::new(2, 4).into()).unwrap();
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
        let t = lb.apply(&RgbImage::new(1242, 375).into()).unwrap();
        assert_eq!((t.dst_width, t.dst_height, t.input_hw()), (640, 224, (224, 640)));
        assert_eq!(lb.tensor.len(), 3 * 224 * 640);
        assert_eq!((t.pad_x, t.pad_y), (0.0, ((224 - 193) / 2) as f32));
        let b = BBox::new(100.0, 50.0, 300.0, 200.0);
        let back = t.to_original(&t.to_network(&b));
        assert!((back.y2 - 200.0).abs() < 1e-3 && (back.x1 - 100.0).abs() < 1e-3);
        let t = lb.apply(&RgbImage::new(1280, 720).into()).unwrap();
        assert_eq!((t.dst_width, t.dst_height), (640, 384));
        assert_eq!(lb.tensor.len(), 3 * 384 * 640);
    }

    #[test]
    fn a_plane_halved_by_hand_is_the_resizers_bilinear_halving() {
        for (w, h) in [(4, 4), (10, 6), (1280, 720)] {
            let src: Vec<u8> = (0..w * h).map(|i| ((i * 37 + i / w * 11) % 256) as u8).collect();
            let mut ours = vec![0u8; w * h / 4];
            halved_plane(&src, w, h, &mut Vec::new(), &mut ours);
            let from = ImageRef::new(w as u32, h as u32, &src, PixelType::U8).unwrap();
            let mut theirs = Image::new(w as u32 / 2, h as u32 / 2, PixelType::U8);
            Resizer::new().resize(&from, &mut theirs, &resize_options()).unwrap();
            let worst = ours.iter().zip(theirs.buffer()).map(|(a, b)| a.abs_diff(*b)).max();
            assert!(worst <= Some(1), "{w}x{h}: {worst:?} levels apart");
        }
    }

    #[test]
    fn yuv_planes_fill_the_input_as_their_rgb_does() {
        // A colourful frame as YUV, and the RGB a decoder would make of it.
        let rgb = RgbImage::from_fn(128, 72, |x, y| {
            image::Rgb([(x * 2) as u8, (y * 3) as u8, ((x * y) % 251) as u8])
        });
        let yuv = Yuv420Image::from_rgb(&rgb);
        let decoded = Picture::from(yuv.to_rgb());
        let planes = Picture::from(yuv);
        // Halved (the chroma planes are the input's size) and resized by another factor.
        for (w, h) in [(64, 64), (40, 40), (128, 96)] {
            let mut a = Letterboxer::new(w, h);
            let mut b = Letterboxer::new(w, h);
            assert_eq!(a.apply(&decoded).unwrap(), b.apply(&planes).unwrap());
            let diffs: Vec<f32> = a
                .tensor
                .iter()
                .zip(&b.tensor)
                .map(|(x, y)| (x - y).abs() * 255.0)
                .collect();
            let mean = diffs.iter().sum::<f32>() / diffs.len() as f32;
            let max = diffs.iter().copied().fold(0.0, f32::max);
            assert!(mean < 1.0 && max < 8.0, "{w}x{h}: mean {mean:.2}, max {max:.2} levels");
        }
    }

    #[test]
    fn a_letterboxer_holds_no_input_until_its_first_frame() {
        let mut lb = Letterboxer::from_imgsz(InputSize::Exact {
            height_px: 384,
            width_px: 640,
        });
        assert_eq!(lb.tensor.capacity(), 0);
        lb.apply(&RgbImage::new(64, 48).into()).unwrap();
        assert_eq!(lb.tensor.len(), 3 * 384 * 640);
    }

    #[test]
    fn tensor_holds_image_inside_padding() {
        let mut img = RgbImage::new(200, 100);
        for p in img.pixels_mut() {
            *p = image::Rgb([255, 0, 0]);
        }
        let mut lb = Letterboxer::new(64, 64);
        let t = lb.apply(&img.into()).unwrap();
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
