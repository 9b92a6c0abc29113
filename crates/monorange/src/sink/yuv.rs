//! RGB to YUV 4:2:0 (BT.601, limited range: what ffmpeg makes of RGB for H.264 by
//! default), so that the encoder is handed half the bytes and no conversion of its
//! own: ffmpeg's costs 2.7 ms of CPU per 720p frame, on the cores inference needs.

/// Fills `out` with the Y plane, then U, then V, of the even-sized top-left part of
/// `rgb` (`width` x `height` pixels, 3 bytes each); returns that size.
pub fn rgb_to_yuv420p(rgb: &[u8], width: u32, height: u32, out: &mut Vec<u8>) -> (u32, u32) {
    let (w, h) = ((width & !1) as usize, (height & !1) as usize);
    let stride = width as usize * 3;
    out.clear();
    out.resize(w * h * 3 / 2, 0);
    let (y_plane, chroma) = out.split_at_mut(w * h);
    let (u_plane, v_plane) = chroma.split_at_mut(w * h / 4);
    for y in 0..h {
        let row = &rgb[y * stride..y * stride + w * 3];
        for (dst, px) in y_plane[y * w..(y + 1) * w].iter_mut().zip(row.chunks_exact(3)) {
            let (r, g, b) = (i32::from(px[0]), i32::from(px[1]), i32::from(px[2]));
            *dst = (((66 * r + 129 * g + 25 * b + 128) >> 8) + 16) as u8;
        }
    }
    for cy in 0..h / 2 {
        let top = &rgb[2 * cy * stride..];
        let bottom = &rgb[(2 * cy + 1) * stride..];
        for cx in 0..w / 2 {
            let at = |row: &[u8], x: usize, c: usize| i32::from(row[x * 3 + c]);
            let sum = |c: usize| {
                at(top, 2 * cx, c) + at(top, 2 * cx + 1, c) + at(bottom, 2 * cx, c) + at(bottom, 2 * cx + 1, c)
            };
            let (r, g, b) = ((sum(0) + 2) >> 2, (sum(1) + 2) >> 2, (sum(2) + 2) >> 2);
            u_plane[cy * (w / 2) + cx] = (((-38 * r - 74 * g + 112 * b + 128) >> 8) + 128) as u8;
            v_plane[cy * (w / 2) + cx] = (((112 * r - 94 * g - 18 * b + 128) >> 8) + 128) as u8;
        }
    }
    (w as u32, h as u32)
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
}
