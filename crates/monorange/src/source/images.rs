//! Still images read with the `image` crate.

use std::path::PathBuf;

use super::{Frame, FrameSource, RgbImage, SourceKind};
use crate::error::{Error, Result};

/// A JPEG ends with its end-of-image marker; a file cut short does not (a decoder
/// would fill the missing part with grey). Allow a little padding after it.
fn jpeg_is_truncated(bytes: &[u8]) -> bool {
    if !bytes.starts_with(&[0xFF, 0xD8]) {
        return false;
    }
    let tail = &bytes[bytes.len().saturating_sub(4096)..];
    !tail.windows(2).any(|w| w == [0xFF, 0xD9])
}

/// The largest decoded image accepted: a 100-megapixel photo in 16-bit RGBA.
const MAX_DECODED_BYTES: u64 = 800 << 20;

/// Decodes an image file's bytes strictly, upright by its EXIF orientation.
pub fn decode_image(bytes: &[u8]) -> std::result::Result<RgbImage, String> {
    decode_image_within(bytes, u64::MAX)
}

/// [`decode_image`], refusing from the header alone an image of more than
/// `max_pixels` pixels (a server's bound: a small file may declare a huge image).
pub fn decode_image_within(bytes: &[u8], max_pixels: u64) -> std::result::Result<RgbImage, String> {
    use image::ImageDecoder;
    if jpeg_is_truncated(bytes) {
        return Err("truncated JPEG: the file ends before its end-of-image marker".into());
    }
    let reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| e.to_string())?;
    let mut decoder = reader.into_decoder().map_err(|e| e.to_string())?;
    // A forged header can declare any size: refuse what would not fit in memory
    // before allocating it (the decoders check only their own limits).
    decoder
        .set_limits(image::Limits::default())
        .map_err(|e| e.to_string())?;
    let (w, h) = decoder.dimensions();
    if u64::from(w) * u64::from(h) > max_pixels {
        return Err(format!(
            "the image declares {w}x{h} pixels, over the limit of {max_pixels} pixels"
        ));
    }
    if decoder.total_bytes() > MAX_DECODED_BYTES {
        return Err(format!(
            "the file declares {w}x{h} pixels, over the limit of {} MiB decoded",
            MAX_DECODED_BYTES >> 20
        ));
    }
    let orientation = decoder
        .orientation()
        .unwrap_or(image::metadata::Orientation::NoTransforms);
    let mut image = image::DynamicImage::from_decoder(decoder).map_err(|e| e.to_string())?;
    image.apply_orientation(orientation);
    // No copy when the image is RGB already.
    Ok(image.into_rgb8())
}

/// A list of image files, one frame each.
pub struct ImageFiles {
    paths: Vec<PathBuf>,
    next: usize,
}

impl ImageFiles {
    /// Reads these images in order.
    pub fn new(paths: Vec<PathBuf>) -> Self {
        ImageFiles { paths, next: 0 }
    }
}

impl FrameSource for ImageFiles {
    fn next_frame(&mut self) -> Result<Option<Frame>> {
        let Some(path) = self.paths.get(self.next).cloned() else {
            return Ok(None);
        };
        self.next += 1;
        let bytes = std::fs::read(&path).map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => Error::NotFound { path: path.clone() },
            _ => Error::io(&path, e),
        })?;
        let image = decode_image(&bytes).map_err(|reason| Error::Image {
            path: path.clone(),
            reason,
        })?;
        Ok(Some(Frame {
            image: image.into(),
            source: path.display().to_string(),
            index: 0,
            ts_ms: 0.0,
            kind: SourceKind::Image,
        }))
    }

    fn len_hint(&self) -> Option<u64> {
        Some((self.paths.len() - self.next) as u64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn encoded(format: image::ImageFormat) -> Vec<u8> {
        let mut out = std::io::Cursor::new(Vec::new());
        let img = image::RgbImage::from_fn(16, 12, |x, y| image::Rgb([x as u8 * 16, y as u8 * 20, 7]));
        img.write_to(&mut out, format).unwrap();
        out.into_inner()
    }

    /// A 95-byte BMP whose header declares 16 x 14,352,396 pixels: found by the fuzz
    /// test, it aborted the process asking for 30 GB before the fix.
    #[test]
    fn a_header_declaring_gigabytes_is_refused_not_allocated() {
        let err = decode_image(include_bytes!("testdata/bmp-declares-30gb.bin")).unwrap_err();
        assert!(err.to_lowercase().contains("limit"), "{err}");
    }

    #[test]
    fn a_pixel_limit_refuses_from_the_header_and_lets_smaller_images_through() {
        let png = encoded(image::ImageFormat::Png);
        let err = decode_image_within(&png, 16 * 12 - 1).unwrap_err();
        assert!(err.contains("16x12") && err.contains("limit"), "{err}");
        assert_eq!(decode_image_within(&png, 16 * 12).unwrap().dimensions(), (16, 12));
    }

    proptest::proptest! {
        #[test]
        fn fuzz_image_headers_never_panic(bytes in crate::fuzz::bytes_like(&[
            &encoded(image::ImageFormat::Png),
            &encoded(image::ImageFormat::Jpeg),
            &encoded(image::ImageFormat::Bmp),
            &encoded(image::ImageFormat::Tiff),
            &encoded(image::ImageFormat::WebP),
        ])) {
            // A forged header that declares gigabytes is refused, not allocated (see
            // `a_header_declaring_gigabytes_is_refused_not_allocated`).
            if let Ok(img) = decode_image(&bytes) {
                proptest::prop_assert!(img.width() > 0 && img.height() > 0);
            }
        }
    }

    #[test]
    fn corrupt_image_is_an_error_and_the_next_one_still_loads() {
        let dir = tempfile::tempdir().unwrap();
        let bad = dir.path().join("bad.png");
        let good = dir.path().join("good.png");
        std::fs::write(&bad, b"not a png").unwrap();
        image::RgbImage::new(4, 3).save(&good).unwrap();
        let mut src = ImageFiles::new(vec![bad.clone(), good]);
        let err = src.next_frame().unwrap_err().to_string();
        assert!(err.contains("bad.png") && err.contains("not a readable image"), "{err}");
        let frame = src.next_frame().unwrap().unwrap();
        assert_eq!((frame.width(), frame.height()), (4, 3));
        assert!(src.next_frame().unwrap().is_none());
    }
}
