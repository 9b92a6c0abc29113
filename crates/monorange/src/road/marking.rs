//! Painted lines picked out of the bird's-eye view: along each row, a narrow band
//! brighter than the road on *both* sides at a line's width. The two-sided test is
//! what lets a shadow's edge, a kerb or the side of a car go by: each is brighter
//! on one side only.

use super::birdseye::BirdsEye;
use crate::geometry::BBox;

/// How far either side of a cell the road is read, cells (0.25 m: past the edge of
/// a line up to 0.3 m wide).
const SIDE_CELLS: usize = 5;
/// The widest run of bright cells that is still a line, cells (0.45 m).
const MAX_RUN_CELLS: usize = 9;
/// A line must stand this many grey levels above the road on each side ...
const MIN_CONTRAST: i16 = 30;
/// ... and this share of the road's own brightness (in sunlight the road is bright
/// and its texture contrasts more).
const MIN_CONTRAST_SHARE: f32 = 0.12;

/// A piece of paint on the road.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarkPoint {
    /// Right of the camera, metres.
    pub x_m: f64,
    /// Row of the grid.
    pub row: usize,
}

/// The marks of a frame, row by row, and where each row can see the road.
#[derive(Debug, Clone, Default)]
pub struct Marks {
    /// Every mark, nearest row first.
    pub points: Vec<MarkPoint>,
    /// For each row, the range of `x` the image shows, metres (`None`: none).
    pub visible_m: Vec<Option<(f64, f64)>>,
    /// Scratch: the means of three cells around each cell of a row ([`NO_MEAN`]
    /// where one is outside the image), so that each is summed once, not thrice.
    means: Vec<i16>,
}

/// A mean of three cells that is not there: one of them is outside the image.
const NO_MEAN: i16 = -1;

/// The marks in a sampled grid. Cells inside `occluders` (vehicles, people) are not
/// road and give none.
pub fn find_marks(grid: &BirdsEye, cells: &[Option<u8>], occluders: &[BBox], marks: &mut Marks) {
    marks.points.clear();
    marks.visible_m.clear();
    let cols = grid.cols;
    for r in 0..grid.rows {
        let row = &cells[r * cols..(r + 1) * cols];
        let first = row.iter().position(Option::is_some);
        let last = row.iter().rposition(Option::is_some);
        marks
            .visible_m
            .push(first.zip(last).map(|(a, b)| (BirdsEye::x_m(a), BirdsEye::x_m(b))));
        let (Some(first), Some(last)) = (first, last) else {
            continue;
        };
        means_of_three(row, &mut marks.means);
        let mut run: Option<(usize, f64, f64)> = None; // start, sum of x·w, sum of w
        for c in first + SIDE_CELLS + 1..last.saturating_sub(SIDE_CELLS) {
            let contrast = ridge(&marks.means, c);
            if let Some(k) = contrast {
                let w = f64::from(k);
                let r0 = run.get_or_insert((c, 0.0, 0.0));
                r0.1 += w * BirdsEye::x_m(c);
                r0.2 += w;
                continue;
            }
            if let Some((start, sx, sw)) = run.take() {
                if c - start <= MAX_RUN_CELLS {
                    marks.points.push(MarkPoint { x_m: sx / sw, row: r });
                }
            }
        }
    }
    if !occluders.is_empty() {
        marks.points.retain(|p| !hidden(grid, p.row, p.x_m, occluders));
    }
}

/// Whether the road at row `r`, `x_m` across, is behind one of `occluders` in the image.
pub fn hidden(grid: &BirdsEye, r: usize, x_m: f64, occluders: &[BBox]) -> bool {
    grid.col(x_m)
        .and_then(|c| grid.pixel(r, c))
        .is_some_and(|(u, v)| occluders.iter().any(|b| inside(b, u as f32, v as f32)))
}

/// Whether the pixel `(u, v)` is inside `b`.
pub fn inside(b: &BBox, u: f32, v: f32) -> bool {
    u >= b.x1 && u <= b.x2 && v >= b.y1 && v <= b.y2
}

/// `means[k]`: the mean of cells `k - 1 ..= k + 1` of `row`, or [`NO_MEAN`].
fn means_of_three(row: &[Option<u8>], means: &mut Vec<i16>) {
    means.clear();
    means.resize(row.len(), NO_MEAN);
    for (m, w) in means[1..].iter_mut().zip(row.windows(3)) {
        if let [Some(a), Some(b), Some(c)] = *w {
            // Means of three cells (0.15 m): the paint's width, and a third of the noise.
            *m = (i16::from(a) + i16::from(b) + i16::from(c)) / 3;
        }
    }
}

/// How much cell `c` stands above the road on both sides, when it does enough to
/// be paint; `means` are the row's [`means_of_three`].
fn ridge(means: &[i16], c: usize) -> Option<i16> {
    let mean = |k: usize| (means[k] != NO_MEAN).then_some(means[k]);
    let centre = mean(c)?;
    let left = mean(c - SIDE_CELLS)?;
    let right = mean(c + SIDE_CELLS)?;
    let contrast = (centre - left).min(centre - right);
    let road = f32::from(left.max(right));
    let needed = MIN_CONTRAST.max((road * MIN_CONTRAST_SHARE) as i16);
    (contrast >= needed).then_some(contrast)
}

/// Cells across a painted line of `width_m`.
#[cfg(test)]
pub fn cells_across(width_m: f64) -> usize {
    (width_m / super::birdseye::CELL_X_M).round() as usize
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Camera;

    #[test]
    fn a_line_is_a_mark_and_a_shadow_edge_or_a_wide_bright_patch_is_not() {
        let mut camera = Camera::centred(1280, 720, 1000.0);
        camera.mount_height_m = Some(1.3);
        let grid = BirdsEye::new(&camera).unwrap();
        let mut cells: Vec<Option<u8>> = vec![Some(90); grid.rows * grid.cols];
        let r = 40;
        let row = &mut cells[r * grid.cols..(r + 1) * grid.cols];
        // A 0.15 m line at x = -1.8 m.
        let c = grid.col(-1.8).unwrap();
        for v in &mut row[c - 1..=c + 1] {
            *v = Some(200);
        }
        // A shadow from x = 1 m on: darker to the right, an edge but no ridge.
        let s = grid.col(1.0).unwrap();
        for v in &mut row[s..] {
            *v = Some(40);
        }
        // A white car's side, 1.5 m wide, at x = -6 m.
        let w = grid.col(-6.0).unwrap();
        for v in &mut row[w..w + cells_across(1.5)] {
            *v = Some(230);
        }
        let mut marks = Marks::default();
        find_marks(&grid, &cells, &[], &mut marks);
        assert_eq!(marks.points.len(), 1, "{:?}", marks.points);
        assert!((marks.points[0].x_m + 1.8).abs() < 0.03 && marks.points[0].row == r);
        // The same line hidden behind a car's box gives nothing.
        let (u, v) = grid.pixel(r, c).unwrap();
        let car = BBox::new(u as f32 - 50.0, v as f32 - 50.0, u as f32 + 50.0, v as f32 + 5.0);
        find_marks(&grid, &cells, &[car], &mut marks);
        assert!(marks.points.is_empty());
    }
}
