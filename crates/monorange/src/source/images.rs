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

/// What decoding one image may cost: its pixels, and the memory it takes at its
/// peak (the decoder's buffer at the file's bit depth and channels, the 8-bit RGB
/// copy, and the rotated copy an EXIF orientation asks for).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DecodeLimits {
    /// Pixels, from the header.
    pub max_pixels: u64,
    /// Bytes held at once while decoding.
    pub max_bytes: u64,
}

impl Default for DecodeLimits {
    /// A 100-megapixel photo in 16-bit RGBA, and no bound on pixels beyond it.
    fn default() -> Self {
        DecodeLimits {
            max_pixels: u64::MAX,
            max_bytes: 800 << 20,
        }
    }
}

/// Bytes held at once while an image of `w`x`h` is decoded into upright 8-bit RGB:
/// the decoder's own buffer (`decoded_bytes`) with the RGB copy made from it, then
/// (the decoder's buffer gone) the RGB image with its rotated copy.
pub fn decode_peak_bytes(w: u32, h: u32, decoded_bytes: u64, already_rgb8: bool, rotated: bool) -> u64 {
    let rgb = u64::from(w) * u64::from(h) * 3;
    let converting = decoded_bytes + if already_rgb8 { 0 } else { rgb };
    let rotating = if rotated { 2 * rgb } else { rgb };
    converting.max(rotating)
}

/// Decodes an image file's bytes strictly, upright by its EXIF orientation.
pub fn decode_image(bytes: &[u8]) -> std::result::Result<RgbImage, String> {
    decode_image_within(bytes, DecodeLimits::default())
}

/// [`decode_image`], refusing from the header alone an image over `limits` (a
/// server's bound: a small file may declare a huge image, or a deep one).
pub fn decode_image_within(bytes: &[u8], limits: DecodeLimits) -> std::result::Result<RgbImage, String> {
    use image::metadata::Orientation;
    use image::ImageDecoder;
    if jpeg_is_truncated(bytes) {
        return Err("truncated JPEG: the file ends before its end-of-image marker".into());
    }
    let reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| e.to_string())?;
    let mut decoder = reader.into_decoder().map_err(|e| e.to_string())?;
    // A forged header can declare any size: refuse what would not fit before
    // allocating it; the decoders' own allocations are held to the same bound.
    let mut decoder_limits = image::Limits::default();
    decoder_limits.max_alloc = Some(limits.max_bytes);
    decoder.set_limits(decoder_limits).map_err(|e| e.to_string())?;
    let (w, h) = decoder.dimensions();
    if u64::from(w) * u64::from(h) > limits.max_pixels {
        return Err(format!(
            "the image declares {w}x{h} pixels, over the limit of {} pixels",
            limits.max_pixels
        ));
    }
    let orientation = decoder.orientation().unwrap_or(Orientation::NoTransforms);
    let rotated = !matches!(
        orientation,
        Orientation::NoTransforms | Orientation::Rotate180 | Orientation::FlipHorizontal | Orientation::FlipVertical
    );
    let rgb8 = decoder.color_type() == image::ColorType::Rgb8;
    let peak = decode_peak_bytes(w, h, decoder.total_bytes(), rgb8, rotated);
    if peak > limits.max_bytes {
        return Err(format!(
            "the image declares {w}x{h} pixels of {:?}{}: decoding it would take {} MiB, over the limit of {} MiB",
            decoder.color_type(),
            if rotated { ", rotated" } else { "" },
            peak.div_ceil(1 << 20),
            limits.max_bytes >> 20
        ));
    }
    let image = image::DynamicImage::from_decoder(decoder).map_err(|e| e.to_string())?;
    // To 8-bit RGB first (no copy when it is already), so the rotation copies three
    // bytes a pixel rather than up to eight.
    let mut image = image::DynamicImage::ImageRgb8(image.into_rgb8());
    image.apply_orientation(orientation);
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

    fn pixels(max_pixels: u64) -> DecodeLimits {
        DecodeLimits {
            max_pixels,
            ..DecodeLimits::default()
        }
    }

    #[test]
    fn a_pixel_limit_refuses_from_the_header_and_lets_smaller_images_through() {
        let png = encoded(image::ImageFormat::Png);
        let err = decode_image_within(&png, pixels(16 * 12 - 1)).unwrap_err();
        assert!(err.contains("16x12") && err.contains("limit"), "{err}");
        assert_eq!(
            decode_image_within(&png, pixels(16 * 12)).unwrap().dimensions(),
            (16, 12)
        );
    }

    /// A 16-bit RGBA PNG, `w`x`h`, with an EXIF orientation chunk when `exif` is set.
    fn deep_png(w: u32, h: u32, exif: Option<u16>) -> Vec<u8> {
        let img = image::ImageBuffer::<image::Rgba<u16>, _>::from_fn(w, h, |x, y| {
            image::Rgba([x as u16 * 600, y as u16 * 500, 7, u16::MAX])
        });
        let mut out = std::io::Cursor::new(Vec::new());
        img.write_to(&mut out, image::ImageFormat::Png).unwrap();
        let png = out.into_inner();
        let Some(orientation) = exif else { return png };
        // An eXIf chunk (a little-endian TIFF header and one Orientation entry) after
        // IHDR, where readers look for it.
        let mut tiff = b"II*\0\x08\0\0\0\x01\0\x12\x01\x03\0\x01\0\0\0".to_vec();
        tiff.extend_from_slice(&orientation.to_le_bytes());
        tiff.extend_from_slice(&[0, 0, 0, 0, 0, 0]);
        let mut chunk = (tiff.len() as u32).to_be_bytes().to_vec();
        let typed: Vec<u8> = b"eXIf".iter().chain(&tiff).copied().collect();
        chunk.extend_from_slice(&typed);
        chunk.extend_from_slice(&crc32(&typed).to_be_bytes());
        let after_ihdr = 8 + 25;
        [&png[..after_ihdr], &chunk, &png[after_ihdr..]].concat()
    }

    fn crc32(bytes: &[u8]) -> u32 {
        let mut crc = !0u32;
        for &b in bytes {
            crc ^= u32::from(b);
            for _ in 0..8 {
                crc = if crc & 1 == 1 {
                    (crc >> 1) ^ 0xEDB8_8320
                } else {
                    crc >> 1
                };
            }
        }
        !crc
    }

    #[test]
    fn the_byte_bound_counts_bit_depth_channels_and_the_rotated_copy() {
        // 8 bytes a pixel to decode, then 3 for the RGB copy: 11 at the peak; a
        // rotation after the conversion holds two RGB copies (6), so no more.
        assert_eq!(decode_peak_bytes(100, 10, 8000, false, false), 11_000);
        assert_eq!(decode_peak_bytes(100, 10, 8000, false, true), 11_000);
        // An 8-bit RGB image is its own copy; rotated, it is held twice.
        assert_eq!(decode_peak_bytes(100, 10, 3000, true, false), 3000);
        assert_eq!(decode_peak_bytes(100, 10, 3000, true, true), 6000);

        let (w, h) = (64, 48);
        let rotated = deep_png(w, h, Some(6));
        let upright = decode_image_within(&rotated, DecodeLimits::default()).unwrap();
        assert_eq!(upright.dimensions(), (h, w), "EXIF orientation 6 turns it");
        let peak = u64::from(w * h) * 11;
        let within = DecodeLimits {
            max_pixels: u64::from(w * h),
            max_bytes: peak,
        };
        assert!(decode_image_within(&rotated, within).is_ok());
        let err = decode_image_within(
            &rotated,
            DecodeLimits {
                max_bytes: peak - 1,
                ..within
            },
        )
        .unwrap_err();
        assert!(
            err.contains("64x48") && err.contains("Rgba16") && err.contains("limit"),
            "{err}"
        );
        // The same pixels in 8-bit RGB take less than a quarter of that.
        let small = DecodeLimits {
            max_bytes: peak / 3,
            ..within
        };
        let rgb = image::RgbImage::from_fn(w, h, |x, _| image::Rgb([x as u8, 0, 0]));
        let mut jpeg = std::io::Cursor::new(Vec::new());
        rgb.write_to(&mut jpeg, image::ImageFormat::Png).unwrap();
        assert!(decode_image_within(&jpeg.into_inner(), small).is_ok());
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
