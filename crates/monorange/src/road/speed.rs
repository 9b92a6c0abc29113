//! Our own speed from the dashes sliding past, where no speed feed is given. Along
//! the nearest dashed line the road from above holds a profile of paint and gaps;
//! from one frame to the next it moves towards the camera by our speed times the
//! frame's interval. The shift that best lines the two profiles up (normalised
//! cross-correlation, refined between cells by a parabola) is one frame's speed,
//! and the median of the last second's is the estimate, its spread from theirs.
//! A shift is only read where the dashes are well seen: paint and gaps both in the
//! window, a clear peak, and less than half a dash period per frame (below about
//! 300 km/h at 25 frames a second, so no dash is taken for the next).

use std::collections::VecDeque;

use super::birdseye::{BirdsEye, CELL_X_M, CELL_Z_M};
use super::lane_filter::KeptLine;
use crate::frame::{EgoSpeedReading, LineKind};

/// The profile is read this far ahead, metres: farther, a dash is a few pixels.
const PROFILE_FAR_M: f64 = 30.0;
/// Across the line, metres either side of its centre: its paint, whatever its width.
const ACROSS_M: f64 = 0.15;
/// The same line in two frames sits this close at the camera, metres.
const SAME_LINE_M: f64 = 0.5;
/// The fastest speed read, metres per second (216 km/h).
const MAX_SPEED_MPS: f64 = 60.0;
/// A shift is taken only at this correlation or more.
const MIN_CORRELATION: f64 = 0.6;
/// Rows of paint and rows of gap the window needs, each.
const MIN_ROWS_EACH: usize = 6;
/// The estimate is the median of this many frames' speeds (a second at 25 FPS).
const WINDOW: usize = 25;
/// It is given once this many have been read.
const MIN_READINGS: usize = 5;

/// The speed reader of one drive.
#[derive(Debug, Default)]
pub struct DashSpeed {
    /// The last frame's time, its line at the camera (x, metres) and its profile.
    last: Option<(f64, f64, Vec<Option<f64>>)>,
    speeds: VecDeque<f64>,
}

impl DashSpeed {
    /// Forgets the drive (a new source).
    pub fn reset(&mut self) {
        *self = DashSpeed::default();
    }

    /// Reads this frame's dashes (`cells` sampled on `grid`) at `ts_s`; the estimate so far.
    pub fn observe(
        &mut self,
        ts_s: f64,
        grid: &BirdsEye,
        cells: &[Option<u8>],
        lines: &[KeptLine],
    ) -> Option<EgoSpeedReading> {
        let line = lines
            .iter()
            .filter(|l| l.kind() == LineKind::Dashed && l.missed == 0)
            .min_by(|a, b| a.curve.x_at(0.0).abs().total_cmp(&b.curve.x_at(0.0).abs()));
        let now = line.map(|l| (l.curve.x_at(0.0), profile(grid, cells, l)));
        if let (Some((t0, x0, before)), Some((x, after))) = (&self.last, &now) {
            let dt = ts_s - t0;
            if dt > 0.0 && (x - x0).abs() < SAME_LINE_M {
                if let Some(shift_m) = shift(before, after, (MAX_SPEED_MPS * dt / CELL_Z_M).ceil() as usize) {
                    self.speeds.push_back(shift_m / dt);
                    if self.speeds.len() > WINDOW {
                        self.speeds.pop_front();
                    }
                }
            }
        }
        self.last = now.map(|(x, p)| (ts_s, x, p));
        self.estimate()
    }

    /// The mean of the recent speeds near their median (a shift read a cell off
    /// averages out; one read a dash off does not count), and its standard error.
    fn estimate(&self) -> Option<EgoSpeedReading> {
        if self.speeds.len() < MIN_READINGS {
            return None;
        }
        let mut v: Vec<f64> = self.speeds.iter().copied().collect();
        let median = crate::stats::median(&mut v);
        let near: Vec<f64> = v
            .iter()
            .copied()
            .filter(|s| (s - median).abs() <= 0.2 * median.abs() + 1.0)
            .collect();
        let n = near.len() as f64;
        let mean = near.iter().sum::<f64>() / n;
        let var = near.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
        Some(EgoSpeedReading {
            mps: mean,
            sigma_mps: (var / n).sqrt().max(0.05),
        })
    }
}

/// The paint along `line`, a value per grid row out to [`PROFILE_FAR_M`]: the
/// brightest cell across it, `None` off the image.
fn profile(grid: &BirdsEye, cells: &[Option<u8>], line: &KeptLine) -> Vec<Option<f64>> {
    let half = (ACROSS_M / CELL_X_M).round() as i64;
    (0..grid.rows)
        .take_while(|&r| grid.z_m(r) <= PROFILE_FAR_M)
        .map(|r| {
            let c = grid.col(line.curve.x_at(grid.z_m(r)))? as i64;
            (c - half..=c + half)
                .filter(|&k| k >= 0 && (k as usize) < grid.cols)
                .filter_map(|k| cells[r * grid.cols + k as usize])
                .max()
                .map(f64::from)
        })
        .collect()
}

/// How far `after` has moved towards the camera from `before`, metres, trying
/// shifts up to `max_rows`; `None` where the dashes do not say.
fn shift(before: &[Option<f64>], after: &[Option<f64>], max_rows: usize) -> Option<f64> {
    let seen: Vec<f64> = after.iter().flatten().copied().collect();
    if seen.len() < 2 * MIN_ROWS_EACH {
        return None;
    }
    // Paint and gap apart by the middle of the brightness range.
    let (lo, hi) = seen
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    let mid = (lo + hi) / 2.0;
    let paint = seen.iter().filter(|&&v| v > mid).count();
    if hi - lo < 30.0 || paint < MIN_ROWS_EACH || seen.len() - paint < MIN_ROWS_EACH {
        return None;
    }
    // p_after(r) = p_before(r + k): a dash at row r + k a frame ago is at r now.
    let score = |k: usize| -> Option<f64> {
        let pairs: Vec<(f64, f64)> = (0..after.len())
            .filter_map(|r| Some((after[r]?, (*before.get(r + k)?)?)))
            .collect();
        if pairs.len() < 2 * MIN_ROWS_EACH {
            return None;
        }
        let n = pairs.len() as f64;
        let (ma, mb) = pairs.iter().fold((0.0, 0.0), |(a, b), p| (a + p.0 / n, b + p.1 / n));
        let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
        for (a, b) in &pairs {
            sab += (a - ma) * (b - mb);
            saa += (a - ma).powi(2);
            sbb += (b - mb).powi(2);
        }
        (saa > 0.0 && sbb > 0.0).then(|| sab / (saa * sbb).sqrt())
    };
    let scores: Vec<Option<f64>> = (0..=max_rows).map(score).collect();
    let (best, peak) = scores
        .iter()
        .enumerate()
        .filter_map(|(k, s)| s.map(|s| (k, s)))
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    if peak < MIN_CORRELATION {
        return None;
    }
    // Between cells: the parabola through the peak and its neighbours.
    let at = |k: Option<usize>| k.and_then(|k| scores.get(k).copied().flatten());
    let offset = match (at(best.checked_sub(1)), at(Some(best + 1))) {
        (Some(l), Some(r)) if l + r - 2.0 * peak < 0.0 => (0.5 * (l - r) / (l + r - 2.0 * peak)).clamp(-0.5, 0.5),
        _ => 0.0,
    };
    Some((best as f64 + offset) * CELL_Z_M)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A dash profile of 3 m every 12 m, moved `moved_m` towards the camera, its
    /// edges blurred over `blur_m` as a camera's are.
    fn dashes(moved_m: f64, rows: usize, blur_m: f64) -> Vec<Option<f64>> {
        (0..rows)
            .map(|r| {
                let z = (4.0 + r as f64 * CELL_Z_M + moved_m).rem_euclid(12.0);
                // Distance into the nearest dash (positive) or out of it (negative), metres.
                let inside = if z < 7.5 { z.min(3.0 - z) } else { z - 12.0 };
                let paint = if blur_m > 0.0 {
                    (0.5 + inside / blur_m).clamp(0.0, 1.0)
                } else {
                    f64::from(u8::from(z < 3.0))
                };
                Some(60.0 + 140.0 * paint)
            })
            .collect()
    }

    #[test]
    fn the_shift_of_a_dash_profile_is_found_to_a_cell_and_between_cells_when_blurred() {
        for moved in [0.0, 0.5, 1.0, 1.3, 2.2] {
            let got = shift(&dashes(0.0, 104, 0.0), &dashes(moved, 104, 0.0), 12).unwrap();
            assert!(
                (got - moved).abs() <= CELL_Z_M + 1e-9,
                "sharp, moved {moved}: got {got}"
            );
            let got = shift(&dashes(0.0, 104, 0.6), &dashes(moved, 104, 0.6), 12).unwrap();
            assert!((got - moved).abs() <= 0.1, "blurred, moved {moved}: got {got}");
        }
    }

    #[test]
    fn a_solid_or_empty_profile_says_nothing() {
        let flat = vec![Some(200.0); 104];
        assert_eq!(shift(&flat, &flat, 12), None);
        let empty = vec![None; 104];
        assert_eq!(shift(&empty, &empty, 12), None);
    }
}
