//! The road seen from above: a grid of cells in metres (x across, z ahead) and, for
//! each, the image pixel it projects to through the camera's height and pitch.
//!
//! The grid is a lookup table built once per camera, not a warp per frame: a frame
//! then costs one read per cell (a few tenths of a millisecond), where a projective
//! warp of the whole image (`imageproc`'s `warp`) would redo the projection and an
//! interpolation for every cell of every frame.

use crate::camera::Camera;
use crate::picture::{Picture, Pixels, Yuv420Image};

/// Across the road, metres either side of the camera: two lanes each way, and a
/// curve of 150 m radius bending our lane's boundary 3 m aside at 30 m.
pub const HALF_WIDTH_M: f64 = 11.0;
/// Cell size across, metres: a third of a painted line's width.
pub const CELL_X_M: f64 = 0.05;
/// Cell size ahead, metres.
pub const CELL_Z_M: f64 = 0.25;
/// The nearest road the grid starts at, metres (nearer, the bonnet hides it).
pub const NEAR_M: f64 = 4.0;
/// The farthest, metres: beyond it a line is a pixel wide and a quadratic strays.
pub const FAR_M: f64 = 50.0;
/// Rows closer to the horizon than this, radians, are left out (the road there is
/// too foreshortened to measure).
const MIN_ANGLE_RAD: f64 = 0.01;
/// Marks a cell that is not in the image.
const OUTSIDE: u32 = u32::MAX;

/// The grid and its pixels for one camera.
#[derive(Debug, Clone)]
pub struct BirdsEye {
    /// Image width, pixels.
    width: u32,
    /// Cells across.
    pub cols: usize,
    /// Cells ahead.
    pub rows: usize,
    /// `z` of the first row, metres.
    pub z0_m: f64,
    /// Image pixel of each cell (`v * width + u`), row by row, or [`OUTSIDE`].
    pixel: Vec<u32>,
    /// The chroma sample of each cell's pixel in a YUV 4:2:0 frame.
    chroma: Vec<u32>,
}

impl BirdsEye {
    /// The grid for `camera`, or why there is none.
    pub fn new(camera: &Camera) -> Result<BirdsEye, String> {
        if camera.mount_height_m.is_none() {
            return Err(
                "the camera's height above the road is unknown (give it in the camera file, \
                        or use calibrate --video or --self-calibrate)"
                    .into(),
            );
        }
        // The nearest road the image shows: its bottom row.
        let bottom = camera
            .ground_point(camera.cx, camera.height as f64 - 1.0, MIN_ANGLE_RAD)
            .map(|g| g.z_m)
            .ok_or("the camera looks above the road")?;
        let z0_m = NEAR_M.max((bottom / CELL_Z_M).ceil() * CELL_Z_M);
        let horizon_far = camera.mount_height_m.unwrap_or(1.0) / MIN_ANGLE_RAD.tan();
        let far_m = FAR_M.min(horizon_far);
        if far_m <= z0_m + 10.0 {
            return Err(format!(
                "the image shows too little road ({z0_m:.0} to {far_m:.0} m ahead)"
            ));
        }
        let rows = ((far_m - z0_m) / CELL_Z_M) as usize + 1;
        let cols = (2.0 * HALF_WIDTH_M / CELL_X_M) as usize + 1;
        let (w, h) = (camera.width as f64, camera.height as f64);
        let mut pixel = Vec::with_capacity(rows * cols);
        for r in 0..rows {
            let z = z0_m + r as f64 * CELL_Z_M;
            for c in 0..cols {
                let x = -HALF_WIDTH_M + c as f64 * CELL_X_M;
                let p = camera
                    .road_pixel(x, z)
                    .filter(|[u, v]| (0.0..w).contains(u) && (0.0..h).contains(v));
                pixel.push(p.map_or(OUTSIDE, |[u, v]| v as u32 * camera.width + u as u32));
            }
        }
        let chroma_w = camera.width.div_ceil(2);
        let chroma = pixel
            .iter()
            .map(|&p| {
                let (u, v) = (p % camera.width, p / camera.width);
                if p == OUTSIDE {
                    0
                } else {
                    (v / 2) * chroma_w + u / 2
                }
            })
            .collect();
        Ok(BirdsEye {
            width: camera.width,
            cols,
            rows,
            z0_m,
            pixel,
            chroma,
        })
    }

    /// `z` of row `r`, metres.
    pub fn z_m(&self, r: usize) -> f64 {
        self.z0_m + r as f64 * CELL_Z_M
    }

    /// `x` of column `c`, metres.
    pub fn x_m(c: usize) -> f64 {
        -HALF_WIDTH_M + c as f64 * CELL_X_M
    }

    /// The column nearest `x_m`, when on the grid.
    pub fn col(&self, x_m: f64) -> Option<usize> {
        let c = ((x_m + HALF_WIDTH_M) / CELL_X_M).round();
        (c >= 0.0 && (c as usize) < self.cols).then_some(c as usize)
    }

    /// The image pixel `(u, v)` of a cell, when it is in the image.
    pub fn pixel(&self, r: usize, c: usize) -> Option<(u32, u32)> {
        let p = self.pixel[r * self.cols + c];
        (p != OUTSIDE).then(|| (p % self.width, p / self.width))
    }

    /// The brightness of painted lines in every cell: the mean of red and green, in
    /// which white and yellow paint are both bright (blue would hide yellow), plus
    /// how much yellower than grey the cell is, so that yellow paint stands out on
    /// pale concrete too. Cells outside the image get `None`.
    pub fn sample(&self, image: &Picture, out: &mut Vec<Option<u8>>) {
        let paint = paint_level;
        out.clear();
        match image.pixels() {
            Pixels::Rgb(rgb) => {
                let raw = rgb.as_raw();
                out.extend(self.pixel.iter().map(|&p| {
                    let i = p as usize * 3;
                    (p != OUTSIDE).then(|| paint([raw[i], raw[i + 1], raw[i + 2]]))
                }));
            }
            Pixels::Yuv420(yuv) => self.sample_planes(yuv, out),
        }
    }

    /// [`Self::sample`] of YUV planes: the cells' samples are gathered a block at a
    /// time and converted together in 16-bit fixed point, which the compiler
    /// vectorises (a float conversion per cell cost twice the RGB path). It is
    /// `ColorMatrix::rgb_of` within one level.
    fn sample_planes(&self, yuv: &Yuv420Image, out: &mut Vec<Option<u8>>) {
        const BLOCK: usize = 64;
        const ONE: f32 = 65536.0;
        let ((luma, u_plane, v_plane), m) = (yuv.planes(), yuv.matrix());
        let [ys, rv, gu, gv, bu] = m.to_rgb_coefficients().map(|k| (k * ONE).round() as i32);
        let level = |c: i32| ((c + (1 << 15)) >> 16).clamp(0, 255) as u16;
        let (mut y, mut u, mut v) = ([0i32; BLOCK], [0i32; BLOCK], [0i32; BLOCK]);
        let mut painted = [0u8; BLOCK];
        for (pixels, chroma) in self.pixel.chunks(BLOCK).zip(self.chroma.chunks(BLOCK)) {
            for (i, (&p, &c)) in pixels.iter().zip(chroma).enumerate() {
                // Cells outside the image read pixel 0 and are dropped below.
                let p = if p == OUTSIDE { 0 } else { p as usize };
                y[i] = i32::from(luma[p]);
                u[i] = i32::from(u_plane[c as usize]);
                v[i] = i32::from(v_plane[c as usize]);
            }
            for i in 0..BLOCK {
                let (l, u, v) = (ys * (y[i] - 16), u[i] - 128, v[i] - 128);
                let (r, g, b) = (level(l + rv * v), level(l + gu * u + gv * v), level(l + bu * u));
                let red_green = (r + g) / 2;
                let yellow = red_green.saturating_sub(b);
                painted[i] = (red_green + yellow).min(255) as u8;
            }
            out.extend(
                pixels
                    .iter()
                    .zip(painted)
                    .map(|(&p, paint)| (p != OUTSIDE).then_some(paint)),
            );
        }
    }
}

/// How bright a pixel is as paint: the mean of red and green, in which white and
/// yellow paint are both bright, plus how much yellower than grey it is.
pub fn paint_level([r, g, b]: [u8; 3]) -> u8 {
    let red_green = (u16::from(r) + u16::from(g)) / 2;
    let yellow = red_green.saturating_sub(u16::from(b));
    (red_green + yellow).min(255) as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_cell_looks_at_the_pixel_of_its_road_point() {
        let mut camera = Camera::centred(1280, 720, 1000.0);
        camera.mount_height_m = Some(1.3);
        camera.pitch_deg = Some(1.0);
        let grid = BirdsEye::new(&camera).unwrap();
        assert!(grid.z0_m >= NEAR_M && grid.z_m(grid.rows - 1) <= FAR_M + 1e-9);
        let r = ((20.0 - grid.z0_m) / CELL_Z_M).round() as usize;
        let c = grid.col(1.5).unwrap();
        let (u, v) = grid.pixel(r, c).unwrap();
        let [pu, pv] = camera.road_pixel(1.5, grid.z_m(r)).unwrap();
        assert_eq!((u, v), (pu as u32, pv as u32));
        // 11 m to the side at the nearest row is outside a 1280 px image at f = 1000.
        assert!(grid.pixel(0, 0).is_none());
        // The planes give every cell what converting each cell's pixel to RGB gives.
        let mut rgb = image::RgbImage::new(1280, 720);
        for (i, px) in rgb.pixels_mut().enumerate() {
            let i = i as u32;
            *px = image::Rgb([(i * 7 % 251) as u8, (i * 13 % 253) as u8, (i / 1280 % 256) as u8]);
        }
        let yuv = Yuv420Image::from_rgb(&rgb);
        let mut cells = Vec::new();
        grid.sample(&Picture::from(yuv.clone()), &mut cells);
        let mut seen = 0;
        for (i, cell) in cells.iter().enumerate() {
            let expected = grid.pixel(i / grid.cols, i % grid.cols).map(|(u, v)| {
                let [r, g, b] = yuv.rgb_at(u, v);
                let red_green = (u16::from(r) + u16::from(g)) / 2;
                (red_green + red_green.saturating_sub(u16::from(b))).min(255) as u8
            });
            let near = cell.zip(expected).is_some_and(|(a, b)| a.abs_diff(b) <= 1);
            assert!(near || *cell == expected, "cell {i}: {cell:?}, not {expected:?}");
            seen += usize::from(expected.is_some());
        }
        assert!(seen > cells.len() / 4, "{seen} of {} cells in the image", cells.len());
        camera.mount_height_m = None;
        assert!(BirdsEye::new(&camera).unwrap_err().contains("height"));
    }
}
