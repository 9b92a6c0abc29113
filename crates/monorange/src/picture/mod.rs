//! A frame's pixels as its source gave them: planar YUV 4:2:0 from video (what
//! decoders and encoders speak, half the bytes of RGB), or RGB from image files.
//! Stages read what they need: the letterbox and the video encoder the YUV planes,
//! image files and JPEGs RGB, which is made from the planes once, on the first ask,
//! and shared by every output that asks after.

mod yuv;

use std::sync::OnceLock;

pub use yuv::{rgb_to_yuv420p, ColorMatrix, Yuv420Image};

/// An RGB image with 8 bits per channel.
pub type RgbImage = image::RgbImage;

named_enum! {
    /// What video is decoded to: planar YUV, which the letterbox and the video
    /// encoder read as they are, or RGB for every frame (the slower path, kept to
    /// check the other against).
    #[derive(Default)]
    pub enum PixelFormat("pixel format") {
        /// YUV 4:2:0, half the bytes of RGB.
        #[default]
        Yuv420p = "yuv420p" | "yuv",
        /// 8-bit RGB.
        Rgb24 = "rgb24" | "rgb",
    }
}

impl PixelFormat {
    /// Bytes of one `width` x `height` frame in this format.
    pub fn frame_bytes(self, width: u32, height: u32) -> usize {
        match self {
            PixelFormat::Yuv420p => Yuv420Image::byte_len(width, height),
            PixelFormat::Rgb24 => width as usize * height as usize * 3,
        }
    }
}

/// The pixels as decoded.
#[derive(Debug, Clone, PartialEq)]
pub enum Pixels {
    /// Interleaved RGB.
    Rgb(RgbImage),
    /// Planar YUV 4:2:0.
    Yuv420(Yuv420Image),
}

/// A frame's pixels, with the RGB made from them when some output needed it.
#[derive(Debug, Clone)]
pub struct Picture {
    pixels: Pixels,
    rgb: OnceLock<RgbImage>,
}

impl Picture {
    /// Width, pixels.
    pub fn width(&self) -> u32 {
        match &self.pixels {
            Pixels::Rgb(i) => i.width(),
            Pixels::Yuv420(i) => i.width(),
        }
    }

    /// Height, pixels.
    pub fn height(&self) -> u32 {
        match &self.pixels {
            Pixels::Rgb(i) => i.height(),
            Pixels::Yuv420(i) => i.height(),
        }
    }

    /// The pixels as decoded.
    pub fn pixels(&self) -> &Pixels {
        &self.pixels
    }

    /// The YUV planes, when the frame came as YUV.
    pub fn yuv(&self) -> Option<&Yuv420Image> {
        match &self.pixels {
            Pixels::Yuv420(i) => Some(i),
            Pixels::Rgb(_) => None,
        }
    }

    /// The frame in RGB: as decoded, or converted from YUV on the first call.
    pub fn rgb(&self) -> &RgbImage {
        match &self.pixels {
            Pixels::Rgb(i) => i,
            Pixels::Yuv420(i) => self.rgb.get_or_init(|| i.to_rgb()),
        }
    }

    /// Whether the frame is RGB now: decoded so, or converted by an earlier call to
    /// [`Picture::rgb`].
    pub fn has_rgb(&self) -> bool {
        matches!(self.pixels, Pixels::Rgb(_)) || self.rgb.get().is_some()
    }

    /// The RGB of the pixel at (`x`, `y`), inside the frame.
    #[inline]
    pub fn rgb_at(&self, x: u32, y: u32) -> [u8; 3] {
        match &self.pixels {
            Pixels::Rgb(i) => i.get_pixel(x, y).0,
            Pixels::Yuv420(i) => i.rgb_at(x, y),
        }
    }

    /// The decoded pixels, for their buffer to be reused.
    pub fn into_pixels(self) -> Pixels {
        self.pixels
    }
}

impl From<RgbImage> for Picture {
    fn from(image: RgbImage) -> Self {
        Picture {
            pixels: Pixels::Rgb(image),
            rgb: OnceLock::new(),
        }
    }
}

impl From<Yuv420Image> for Picture {
    fn from(image: Yuv420Image) -> Self {
        Picture {
            pixels: Pixels::Yuv420(image),
            rgb: OnceLock::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rgb_is_made_from_yuv_once_and_only_when_asked() {
        let picture = Picture::from(Yuv420Image::from_pixel(6, 4, [0, 200, 255], ColorMatrix::Bt709));
        assert_eq!((picture.width(), picture.height()), (6, 4));
        assert!(!picture.has_rgb());
        let first = picture.rgb() as *const RgbImage;
        assert!(picture.has_rgb());
        assert_eq!(
            first,
            picture.rgb() as *const RgbImage,
            "the same image, not a second conversion"
        );
        assert_eq!(picture.rgb().get_pixel(5, 3).0, picture.rgb_at(5, 3));
        let rgb = Picture::from(RgbImage::from_pixel(3, 3, image::Rgb([9, 8, 7])));
        assert!(rgb.has_rgb() && rgb.yuv().is_none());
        assert_eq!(rgb.rgb_at(2, 2), [9, 8, 7]);
    }
}
