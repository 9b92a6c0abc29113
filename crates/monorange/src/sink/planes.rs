//! A frame drawn on, as the even-sized 4:2:0 planes x264 takes: the annotated video
//! and the event clips draw the same way.

use super::{draw_frame, FrameResult};
use crate::frame::Frame;
use crate::picture::{rgb_to_yuv420p, ColorMatrix, RgbImage, Yuv420Image};

/// Buffers for drawing frames of one size, kept from frame to frame.
pub(super) struct DrawnPlanes {
    width: u32,
    height: u32,
    matrix: ColorMatrix,
    /// The frame drawn on, as YUV planes, and its even-sized part when it is odd.
    drawn: Yuv420Image,
    even: Yuv420Image,
    /// The frame drawn on as RGB, for frames that came as RGB (made when first needed).
    scratch: Option<RgbImage>,
    /// The planes that go to the encoder, for those frames.
    yuv: Vec<u8>,
    /// Which buffer holds the last frame drawn.
    last: Option<Drawn>,
}

/// The buffer a drawn frame ended in.
#[derive(Debug, Clone, Copy)]
enum Drawn {
    Yuv,
    EvenYuv,
    FromRgb,
}

impl DrawnPlanes {
    /// Buffers for frames of `frame`'s size and colours.
    pub(super) fn for_frame(frame: &Frame) -> Self {
        let (w, h) = (frame.width(), frame.height());
        // The planes keep the source's colours (RGB frames are converted in BT.601):
        // the file says which, so that players do not guess from the frame size.
        let matrix = frame.image.yuv().map_or(ColorMatrix::Bt601, Yuv420Image::matrix);
        DrawnPlanes {
            width: w,
            height: h,
            matrix,
            drawn: Yuv420Image::from_pixel(w, h, [0, 0, 0], matrix),
            even: Yuv420Image::from_pixel(w & !1, h & !1, [0, 0, 0], matrix),
            scratch: None,
            yuv: Vec::new(),
            last: None,
        }
    }

    /// The last frame drawn, as [`Self::draw`] gave it.
    pub(super) fn last(&self) -> Option<&[u8]> {
        Some(match self.last? {
            Drawn::Yuv => self.drawn.as_raw(),
            Drawn::EvenYuv => self.even.as_raw(),
            Drawn::FromRgb => &self.yuv,
        })
    }

    /// The encoded size: yuv420p needs even dimensions, so the odd pixel, if any, is cut.
    pub(super) fn even_size(&self) -> (u32, u32) {
        (self.width & !1, self.height & !1)
    }

    /// The colours the planes are in.
    pub(super) fn matrix(&self) -> ColorMatrix {
        self.matrix
    }

    /// `frame` with `result` drawn on it, as packed planes of [`Self::even_size`]; a
    /// frame of another size is letterboxed into it.
    pub(super) fn draw(&mut self, frame: &Frame, result: &FrameResult) -> &[u8] {
        let (w, h) = (self.width, self.height);
        let same_size = (frame.width(), frame.height()) == (w, h);
        match frame.image.yuv() {
            Some(yuv) if same_size => {
                yuv.crop_into(w, h, &mut self.drawn);
                draw_frame(&mut self.drawn, result);
                if w % 2 == 0 && h % 2 == 0 {
                    self.last = Some(Drawn::Yuv);
                    self.drawn.as_raw()
                } else {
                    self.drawn.crop_into(w & !1, h & !1, &mut self.even);
                    self.last = Some(Drawn::EvenYuv);
                    self.even.as_raw()
                }
            }
            _ => {
                let scratch = self.scratch.get_or_insert_with(|| RgbImage::new(w, h));
                if same_size {
                    scratch.copy_from_slice(frame.image.rgb().as_raw());
                    draw_frame(scratch, result);
                } else {
                    // A frame of another size (another input into the same file): drawn
                    // at its own size, then letterboxed into the video's.
                    let mut drawn = frame.image.rgb().clone();
                    draw_frame(&mut drawn, result);
                    letterbox_into(&drawn, scratch);
                }
                rgb_to_yuv420p(scratch.as_raw(), w, h, &mut self.yuv);
                self.last = Some(Drawn::FromRgb);
                &self.yuv
            }
        }
    }
}

/// Scales `src` to fit inside `dst`, keeping its aspect ratio, centred on black.
fn letterbox_into(src: &RgbImage, dst: &mut RgbImage) {
    let scale = (dst.width() as f64 / src.width() as f64).min(dst.height() as f64 / src.height() as f64);
    let w = ((src.width() as f64 * scale).round() as u32).clamp(1, dst.width());
    let h = ((src.height() as f64 * scale).round() as u32).clamp(1, dst.height());
    let scaled = image::imageops::resize(src, w, h, image::imageops::FilterType::Triangle);
    for p in dst.pixels_mut() {
        *p = image::Rgb([0, 0, 0]);
    }
    let (x0, y0) = ((dst.width() - w) / 2, (dst.height() - h) / 2);
    image::imageops::replace(dst, &scaled, i64::from(x0), i64::from(y0));
}
