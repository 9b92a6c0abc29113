//! Planar YUV 4:2:0 frames (I420: what ffmpeg decodes video to and x264 encodes
//! from), in limited range with the colour matrix the video states (BT.709 for most
//! HD video, BT.601 for SD and for video that states none, as ffmpeg assumes), and
//! conversions from and to RGB in the same colours.

use super::RgbImage;

named_enum! {
    /// The matrix between RGB and YUV, as a video's `color_space` names it.
    #[derive(Default)]
    pub enum ColorMatrix("colour matrix") {
        /// ITU-R BT.601 (SD video, and video that states no matrix).
        #[default]
        Bt601 = "smpte170m" | "bt470bg" | "bt601",
        /// ITU-R BT.709 (HD video).
        Bt709 = "bt709",
        /// ITU-R BT.2020, non-constant luminance.
        Bt2020 = "bt2020nc" | "bt2020c",
        /// SMPTE 240M.
        Smpte240 = "smpte240m",
        /// FCC 73.682.
        Fcc = "fcc",
    }
}

impl ColorMatrix {
    /// The matrix ffmpeg uses for a stream tagged `color_space` (BT.601 for none).
    pub fn from_tag(tag: &str) -> ColorMatrix {
        tag.parse().unwrap_or_default()
    }

    /// The luma weights of red and blue.
    fn kr_kb(self) -> (f32, f32) {
        match self {
            ColorMatrix::Bt601 => (0.299, 0.114),
            ColorMatrix::Bt709 => (0.2126, 0.0722),
            ColorMatrix::Bt2020 => (0.2627, 0.0593),
            ColorMatrix::Smpte240 => (0.212, 0.087),
            ColorMatrix::Fcc => (0.30, 0.11),
        }
    }

    /// Limited-range YUV to RGB (0..=255): R = y' + rv v', G = y' + gu u' + gv v',
    /// B = y' + bu u', with y' = ys (Y - 16), u' = U - 128, v' = V - 128.
    pub fn to_rgb_coefficients(self) -> [f32; 5] {
        let (kr, kb) = self.kr_kb();
        let kg = 1.0 - kr - kb;
        let c = 255.0 / 224.0;
        [
            255.0 / 219.0,
            c * 2.0 * (1.0 - kr),
            -c * 2.0 * (1.0 - kb) * kb / kg,
            -c * 2.0 * (1.0 - kr) * kr / kg,
            c * 2.0 * (1.0 - kb),
        ]
    }

    /// The limited-range Y, U, V of an RGB colour (0 to 255 each), unrounded.
    pub fn yuv_f32(self, [r, g, b]: [f32; 3]) -> [f32; 3] {
        let (kr, kb) = self.kr_kb();
        let y = kr * r + (1.0 - kr - kb) * g + kb * b;
        [
            16.0 + y * 219.0 / 255.0,
            128.0 + (b - y) / (2.0 * (1.0 - kb)) * 224.0 / 255.0,
            128.0 + (r - y) / (2.0 * (1.0 - kr)) * 224.0 / 255.0,
        ]
    }

    /// The limited-range Y, U, V of an RGB colour.
    pub fn yuv_of(self, rgb: [u8; 3]) -> [u8; 3] {
        self.yuv_f32(rgb.map(f32::from))
            .map(|c| (c + 0.5).clamp(0.0, 255.0) as u8)
    }

    /// The RGB of a Y, U, V triple, clipped to 0..=255.
    #[inline]
    pub fn rgb_of(self, y: u8, u: u8, v: u8) -> [u8; 3] {
        let [ys, rv, gu, gv, bu] = self.to_rgb_coefficients();
        let (l, u, v) = (ys * (f32::from(y) - 16.0), f32::from(u) - 128.0, f32::from(v) - 128.0);
        [l + rv * v, l + gu * u + gv * v, l + bu * u].map(|c| (c + 0.5).clamp(0.0, 255.0) as u8)
    }
}

/// A frame as a Y plane of `width` x `height`, then U and V planes of
/// `ceil(width / 2)` x `ceil(height / 2)`, each row packed.
#[derive(Debug, Clone, PartialEq)]
pub struct Yuv420Image {
    width: u32,
    height: u32,
    data: Vec<u8>,
    matrix: ColorMatrix,
}

fn luma(r: i32, g: i32, b: i32) -> u8 {
    (((66 * r + 129 * g + 25 * b + 128) >> 8) + 16) as u8
}

fn chroma_u(r: i32, g: i32, b: i32) -> u8 {
    (((-38 * r - 74 * g + 112 * b + 128) >> 8) + 128) as u8
}

fn chroma_v(r: i32, g: i32, b: i32) -> u8 {
    (((112 * r - 94 * g - 18 * b + 128) >> 8) + 128) as u8
}

impl Yuv420Image {
    /// Bytes of a frame of this size.
    pub fn byte_len(width: u32, height: u32) -> usize {
        let (cw, ch) = chroma_dims(width, height);
        width as usize * height as usize + 2 * cw * ch
    }

    /// Width and height of the Y, U and V planes of a `width` x `height` frame, in the
    /// order they are packed.
    pub fn plane_dims(width: u32, height: u32) -> [(usize, usize); 3] {
        let chroma = chroma_dims(width, height);
        [(width as usize, height as usize), chroma, chroma]
    }

    /// A frame from its packed planes, in `matrix`'s colours; `None` when `data` is
    /// not [`Self::byte_len`] long.
    pub fn from_raw(width: u32, height: u32, data: Vec<u8>, matrix: ColorMatrix) -> Option<Self> {
        (width > 0 && height > 0 && data.len() == Self::byte_len(width, height)).then_some(Yuv420Image {
            width,
            height,
            data,
            matrix,
        })
    }

    /// A frame of one colour.
    pub fn from_pixel(width: u32, height: u32, rgb: [u8; 3], matrix: ColorMatrix) -> Self {
        let [y, u, v] = matrix.yuv_of(rgb);
        let luma = width as usize * height as usize;
        let mut data = vec![y; Self::byte_len(width, height)];
        let chroma = (data.len() - luma) / 2;
        data[luma..luma + chroma].fill(u);
        data[luma + chroma..].fill(v);
        Yuv420Image {
            width,
            height,
            data,
            matrix,
        }
    }

    /// The RGB image in BT.601 colours (each chroma sample averaged over its pixels).
    pub fn from_rgb(rgb: &RgbImage) -> Self {
        let (w, h) = rgb.dimensions();
        let mut data = Vec::new();
        rgb_to_yuv420(rgb.as_raw(), w, (w, h), &mut data);
        Yuv420Image {
            width: w,
            height: h,
            data,
            matrix: ColorMatrix::Bt601,
        }
    }

    /// The colour matrix of the planes.
    pub fn matrix(&self) -> ColorMatrix {
        self.matrix
    }

    /// Width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Width and height of the U and V planes.
    pub fn chroma_size(&self) -> (usize, usize) {
        chroma_dims(self.width, self.height)
    }

    /// The packed planes.
    pub fn as_raw(&self) -> &[u8] {
        &self.data
    }

    /// The buffer, for reuse.
    pub fn into_raw(self) -> Vec<u8> {
        self.data
    }

    /// The Y, U and V planes.
    pub fn planes(&self) -> (&[u8], &[u8], &[u8]) {
        let luma = self.width as usize * self.height as usize;
        let (y, chroma) = self.data.split_at(luma);
        let (u, v) = chroma.split_at(chroma.len() / 2);
        (y, u, v)
    }

    /// The Y, U and V planes, to draw on.
    pub fn planes_mut(&mut self) -> (&mut [u8], &mut [u8], &mut [u8]) {
        let luma = self.width as usize * self.height as usize;
        let (y, chroma) = self.data.split_at_mut(luma);
        let half = chroma.len() / 2;
        let (u, v) = chroma.split_at_mut(half);
        (y, u, v)
    }

    /// The RGB of the pixel at (`x`, `y`), which must be inside the frame.
    #[inline]
    pub fn rgb_at(&self, x: u32, y: u32) -> [u8; 3] {
        let (cw, _) = self.chroma_size();
        let (luma, u, v) = self.planes();
        let c = (y / 2) as usize * cw + (x / 2) as usize;
        self.matrix.rgb_of(luma[(y * self.width + x) as usize], u[c], v[c])
    }

    /// The whole frame in RGB, each chroma sample spread over its 2x2 pixels (as
    /// ffmpeg converts when asked for rgb24).
    pub fn to_rgb(&self) -> RgbImage {
        let (w, h) = (self.width as usize, self.height as usize);
        let (cw, _) = self.chroma_size();
        let (luma, us, vs) = self.planes();
        // 16-bit fixed point: a chroma sample's three terms once for its two pixels
        // of a row.
        let [ys_k, rv, gu, gv, bu] = self.matrix.to_rgb_coefficients().map(|k| (k * 65536.0).round() as i32);
        let mut out = vec![0u8; w * h * 3];
        let clip = |x: i32| (x >> 16).clamp(0, 255) as u8;
        // A chroma sample's red, green and blue terms, rounding included.
        let terms = |u: u8, v: u8| {
            let (u, v) = (i32::from(u) - 128, i32::from(v) - 128);
            (rv * v + 32768, gu * u + gv * v + 32768, bu * u + 32768)
        };
        let pixel = |px: &mut [u8], l: u8, (dr, dg, db): (i32, i32, i32)| {
            let l = ys_k * (i32::from(l) - 16);
            px[0] = clip(l + dr);
            px[1] = clip(l + dg);
            px[2] = clip(l + db);
        };
        for (y, row) in out.chunks_exact_mut(w * 3).enumerate() {
            let ys = &luma[y * w..(y + 1) * w];
            let (ur, vr) = (&us[(y / 2) * cw..(y / 2 + 1) * cw], &vs[(y / 2) * cw..(y / 2 + 1) * cw]);
            let pairs = row
                .chunks_exact_mut(6)
                .zip(ys.chunks_exact(2))
                .zip(ur.iter().zip(vr.iter()));
            for ((px, l), (&u, &v)) in pairs {
                let t = terms(u, v);
                pixel(&mut px[..3], l[0], t);
                pixel(&mut px[3..], l[1], t);
            }
            if w % 2 == 1 {
                pixel(&mut row[(w - 1) * 3..], ys[w - 1], terms(ur[cw - 1], vr[cw - 1]));
            }
        }
        RgbImage::from_raw(self.width, self.height, out).unwrap_or_default()
    }

    /// Encoders of 4:2:0 take whole chroma samples only: both sides even, not zero.
    pub fn require_even_size(width: u32, height: u32) -> Result<(), String> {
        if width == 0 || height == 0 || width % 2 == 1 || height % 2 == 1 {
            return Err(format!("H.264 in 4:2:0 needs an even size, not {width}x{height}"));
        }
        Ok(())
    }

    /// The top-left `width` x `height` part (even sizes, for encoders) into `out`,
    /// reusing its buffer.
    pub fn crop_into(&self, width: u32, height: u32, out: &mut Yuv420Image) {
        let (w, h) = (width.min(self.width), height.min(self.height));
        out.width = w;
        out.height = h;
        out.matrix = self.matrix;
        out.data.resize(Self::byte_len(w, h), 0);
        if (w, h) == (self.width, self.height) {
            out.data.copy_from_slice(&self.data);
            return;
        }
        let (sw, (scw, _)) = (self.width as usize, self.chroma_size());
        let (dcw, dch) = chroma_dims(w, h);
        let (sy, su, sv) = self.planes();
        let (dy, du, dv) = out.planes_mut();
        for (r, row) in dy.chunks_exact_mut(w as usize).enumerate() {
            row.copy_from_slice(&sy[r * sw..r * sw + w as usize]);
        }
        for (src, dst) in [(su, du), (sv, dv)] {
            for (r, row) in dst.chunks_exact_mut(dcw).take(dch).enumerate() {
                row.copy_from_slice(&src[r * scw..r * scw + dcw]);
            }
        }
    }
}

/// Chroma plane width and height of a frame.
fn chroma_dims(width: u32, height: u32) -> (usize, usize) {
    (width.div_ceil(2) as usize, height.div_ceil(2) as usize)
}

/// Fills `out` with the planes of the top-left `size` (width, height) of `rgb`, an
/// image `stride_px` pixels wide; a chroma sample is the mean of its pixels.
fn rgb_to_yuv420(rgb: &[u8], stride_px: u32, (width, height): (u32, u32), out: &mut Vec<u8>) {
    let (w, h, stride) = (width as usize, height as usize, stride_px as usize * 3);
    let (cw, ch) = chroma_dims(width, height);
    out.clear();
    out.resize(w * h + 2 * cw * ch, 0);
    let (y_plane, chroma) = out.split_at_mut(w * h);
    let (u_plane, v_plane) = chroma.split_at_mut(cw * ch);
    for y in 0..h {
        let row = &rgb[y * stride..y * stride + w * 3];
        for (dst, px) in y_plane[y * w..(y + 1) * w].iter_mut().zip(row.chunks_exact(3)) {
            *dst = luma(i32::from(px[0]), i32::from(px[1]), i32::from(px[2]));
        }
    }
    for cy in 0..ch {
        let rows = [2 * cy, (2 * cy + 1).min(h - 1)];
        for cx in 0..cw {
            let cols = [2 * cx, (2 * cx + 1).min(w - 1)];
            let mut sum = [0i32; 3];
            for r in rows {
                for c in cols {
                    let px = &rgb[r * stride + c * 3..r * stride + c * 3 + 3];
                    for k in 0..3 {
                        sum[k] += i32::from(px[k]);
                    }
                }
            }
            let [r, g, b] = sum.map(|s| (s + 2) >> 2);
            u_plane[cy * cw + cx] = chroma_u(r, g, b);
            v_plane[cy * cw + cx] = chroma_v(r, g, b);
        }
    }
}

/// Fills `out` with the Y plane, then U, then V, of the even-sized top-left part of
/// `rgb` (`width` x `height` pixels, 3 bytes each); returns that size.
pub fn rgb_to_yuv420p(rgb: &[u8], width: u32, height: u32, out: &mut Vec<u8>) -> (u32, u32) {
    let (w, h) = (width & !1, height & !1);
    rgb_to_yuv420(rgb, width, (w, h), out);
    (w, h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn primaries_and_greys_take_their_bt601_limited_range_values() {
        // 2x2 blocks of white, black, red and grey in a 4x4 image; odd sizes are cut.
        let colours = [[255u8, 255, 255], [0, 0, 0], [255, 0, 0], [128, 128, 128]];
        let mut rgb = vec![0u8; 5 * 5 * 3];
        for y in 0..4 {
            for x in 0..4 {
                let c = colours[(y / 2) * 2 + x / 2];
                rgb[(y * 5 + x) * 3..(y * 5 + x) * 3 + 3].copy_from_slice(&c);
            }
        }
        let mut out = Vec::new();
        assert_eq!(rgb_to_yuv420p(&rgb, 5, 5, &mut out), (4, 4));
        assert_eq!(out.len(), 16 + 4 + 4);
        let (y, u, v) = (&out[..16], &out[16..20], &out[20..]);
        assert_eq!((y[0], y[2], y[8], y[10]), (235, 16, 82, 126));
        assert_eq!((u[0], v[0]), (128, 128)); // white
        assert_eq!((u[1], v[1]), (128, 128)); // black
        assert_eq!((u[2], v[2]), (90, 240)); // red
        assert_eq!((u[3], v[3]), (128, 128)); // grey
    }

    #[test]
    fn rgb_survives_the_round_trip_within_the_rounding_of_limited_range() {
        for m in ColorMatrix::ALL.iter().copied() {
            for rgb in [
                [0u8, 0, 0],
                [255, 255, 255],
                [255, 0, 0],
                [0, 200, 255],
                [114, 114, 114],
                [30, 140, 60],
            ] {
                let [y, u, v] = m.yuv_of(rgb);
                let back = m.rgb_of(y, u, v);
                for k in 0..3 {
                    assert!(
                        (i32::from(back[k]) - i32::from(rgb[k])).abs() <= 3,
                        "{m}: {rgb:?} -> {back:?}"
                    );
                }
            }
        }
        // BT.601's integer forward conversion and the matrix's agree to a level.
        let mut out = Vec::new();
        rgb_to_yuv420p(&[255, 0, 0, 255, 0, 0, 255, 0, 0, 255, 0, 0], 2, 2, &mut out);
        let exact = ColorMatrix::Bt601.yuv_of([255, 0, 0]);
        for (a, b) in [out[0], out[4], out[5]].into_iter().zip(exact) {
            assert!(a.abs_diff(b) <= 1, "{out:?} vs {exact:?}");
        }
        // HD video's matrix gives another red than SD's from the same planes.
        assert_ne!(
            ColorMatrix::Bt709.rgb_of(82, 90, 240),
            ColorMatrix::Bt601.rgb_of(82, 90, 240)
        );
        assert_eq!(ColorMatrix::from_tag("bt709"), ColorMatrix::Bt709);
        assert_eq!(ColorMatrix::from_tag("unknown"), ColorMatrix::Bt601);
    }

    #[test]
    fn odd_sized_frames_keep_their_last_row_and_column_and_crop_to_even() {
        // 5x3: chroma planes of 3x2; the last column's and row's samples cover fewer pixels.
        let rgb = RgbImage::from_fn(5, 3, |x, y| {
            image::Rgb(if x == 4 || y == 2 { [255, 0, 0] } else { [0, 0, 255] })
        });
        let yuv = Yuv420Image::from_rgb(&rgb);
        assert_eq!(yuv.as_raw().len(), Yuv420Image::byte_len(5, 3));
        assert_eq!(Yuv420Image::byte_len(5, 3), 15 + 2 * 6);
        assert_eq!(yuv.chroma_size(), (3, 2));
        let red = Yuv420Image::from_rgb(&RgbImage::from_pixel(1, 1, image::Rgb([255, 0, 0])));
        let (_, u, v) = yuv.planes();
        assert_eq!(
            (u[2], v[2]),
            (red.planes().1[0], red.planes().2[0]),
            "the last column is red alone"
        );
        assert_eq!(yuv.rgb_at(4, 2), red.rgb_at(0, 0));
        let back = yuv.to_rgb();
        assert_eq!(back.dimensions(), (5, 3));
        assert_eq!(back.get_pixel(4, 0).0, yuv.rgb_at(4, 0));
        let mut even = Yuv420Image::from_pixel(2, 2, [0, 0, 0], ColorMatrix::Bt709);
        yuv.crop_into(4, 2, &mut even);
        assert_eq!((even.width(), even.height(), even.chroma_size()), (4, 2, (2, 1)));
        assert_eq!(even.rgb_at(3, 1), yuv.rgb_at(3, 1));
        assert_eq!(even.matrix(), ColorMatrix::Bt601);
        assert_eq!(even.planes().1, &u[..2]);
    }
}
