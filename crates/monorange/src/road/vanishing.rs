//! The camera's aim and the road's scale read off one frame's paint in the image
//! itself, so that nothing about the camera's mount need be known.
//!
//! A ray that meets a flat road at `(x, z)` from a camera `H` up meets a road one
//! metre below at `(x1, z1) = (x, z) / H`. A lane boundary `x = c0 + c1 z + c2 z²`
//! is then `x1 = c0 / H + c1 z1 + (c2 H) z1²`: in those unit coordinates all the
//! boundaries share their heading `c1` and bend `c2 H` and differ by their offset
//! alone, but only at the camera's true pitch; at another pitch the parallel lines
//! fan out in proportion to their offsets, which no shared term can absorb. So the
//! pitch is the one that makes the lines parallel, the shared heading at the camera
//! is the yaw, and our lane's two offsets give its width per metre of camera
//! height, which a lane-width prior turns into a height.
//!
//! The lines are found in the image: paint is a narrow band brighter than the road
//! on both sides of it, as in the bird's-eye view, at a width that grows towards
//! the bottom of the image (read in the luma, which a video's frames carry as
//! decoded: a conversion per pixel would cost more than the rest); a Hough vote groups the bands into straight lines near
//! the car, each then followed up the image as a curve.

use nalgebra::{DMatrix, DVector};

use super::birdseye::paint_level;
use crate::camera::Camera;
use crate::geometry::BBox;
use crate::picture::{Picture, Pixels};

/// Every how many image rows the paint is read.
const ROW_STEP: usize = 2;
/// How far either side of a pixel the road is read, per row below the top row
/// read, plus [`MIN_SIDE_PX`]: past a line's width for a camera 1 m up or more.
const SIDE_PER_ROW: f64 = 0.2;
const MIN_SIDE_PX: f64 = 3.0;
/// Paint stands this many levels above the road on each side ...
const MIN_CONTRAST: i32 = 20;
/// ... and this share of the road's brightness.
const MIN_CONTRAST_SHARE: f64 = 0.12;
/// Without an estimate yet, rows from this share of the image height below the
/// principal point are read (a dashcam may look a few degrees up) ...
const FIRST_TOP_SHARE: f64 = 0.02;
/// ... with one, from this share below its horizon (about 40 m ahead).
const TOP_BELOW_HORIZON_SHARE: f64 = 0.045;
/// Hough cells: angle from the vertical, degrees, and column at the bottom, pixels.
const HOUGH_MAX_DEG: i32 = 78;
const HOUGH_STEP_DEG: i32 = 2;
const HOUGH_BIN_PX: f64 = 10.0;
/// At most this many lines are followed.
const MAX_LINES: usize = 6;
/// A line needs this many points ...
const MIN_LINE_POINTS: usize = 12;
/// ... over this share of the rows read.
const MIN_LINE_SPAN: f64 = 0.15;
/// A point belongs to a line within this many pixels, plus a share of its depth
/// below the top row (paint is wider near the car).
const GATHER_PX: f64 = 2.5;
const GATHER_PER_ROW: f64 = 0.03;
/// The pitch is searched this far either side of where the straight lines meet,
/// degrees, in coarse and fine steps.
const PITCH_SEARCH_DEG: f64 = 2.0;
const COARSE_STEP_DEG: f64 = 0.1;
const FINE_HALF_DEG: f64 = 0.15;
const FINE_STEP_DEG: f64 = 0.01;
/// A line whose points lie farther than this from the road fitted to all, pixels
/// RMS (and twice the typical line's), is not a line of the road.
const LINE_RMS_PX: f64 = 2.5;
/// Lines of the road pass this share of the image width from their vanishing point.
const VANISHING_SHARE: f64 = 0.03;
/// A view whose lines fit worse than this, pixels RMS, is not used.
const MAX_RMS_PX: f64 = 4.0;
/// Yaw beyond this is not a camera aimed down a road, degrees.
const MAX_YAW_DEG: f64 = 15.0;
/// Pitch beyond this is not a dashcam's, degrees.
const MAX_PITCH_DEG: f64 = 12.0;

/// What one frame's paint says about the camera.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadView {
    /// Downward tilt of the optical axis, degrees (the camera file's convention).
    pub pitch_deg: f64,
    /// The camera's axis turned right of the road's direction at the car, degrees.
    pub yaw_deg: f64,
    /// The gap between the nearest lines either side of the camera over the
    /// camera's height: our lane's width (or two lanes', where one was missed).
    pub ego_gap: Option<f64>,
    /// The lines it was read from.
    pub lines: usize,
    /// How far their points lie from the fitted road, pixels RMS.
    pub rms_px: f64,
}

/// The scratch a frame reuses.
#[derive(Debug, Default)]
pub struct ViewFinder {
    prefix: Vec<i32>,
    /// Paint centres `(u, v)`.
    points: Vec<[f64; 2]>,
    /// Each point's Hough cell at each angle.
    cells: Vec<u32>,
    votes: Vec<u32>,
}

/// A line found in the image: its points.
#[derive(Debug, Clone)]
struct ImageLine {
    points: Vec<[f64; 2]>,
}

impl ViewFinder {
    /// The camera as the paint of `image` shows it, seen through `camera`'s
    /// intrinsics, with `occluders` (vehicles) hiding the road; `horizon_row` is
    /// the latest estimate's, if any. `None` when fewer than two lines were found
    /// or they do not make a road.
    pub fn view(
        &mut self,
        image: &Picture,
        camera: &Camera,
        occluders: &[BBox],
        horizon_row: Option<f64>,
    ) -> Option<RoadView> {
        let h = f64::from(image.height());
        let top = match horizon_row {
            Some(r) => r + TOP_BELOW_HORIZON_SHARE * h,
            None => camera.cy + FIRST_TOP_SHARE * h,
        };
        let top = top.clamp(0.0, h - 20.0);
        self.find_points(image, top, occluders);
        let bottom = h - 2.0;
        let lines = self.group(image.width(), top, bottom);
        if lines.len() < 2 {
            return None;
        }
        fit_view(camera, &lines, bottom)
    }

    /// The centres of the narrow bright bands along every row read.
    fn find_points(&mut self, image: &Picture, top: f64, occluders: &[BBox]) {
        self.points.clear();
        let (w, h) = (image.width() as usize, image.height() as usize);
        let first = top.ceil() as usize;
        for v in (first..h.saturating_sub(1)).step_by(ROW_STEP) {
            // How bright as paint each pixel of the row is (white and yellow both).
            self.prefix.clear();
            self.prefix.push(0);
            let mut sum = 0i32;
            match image.pixels() {
                Pixels::Yuv420(yuv) => {
                    let (luma, u_plane, _) = yuv.planes();
                    let chroma = &u_plane[(v / 2) * w.div_ceil(2)..];
                    for (u, &y) in luma[v * w..(v + 1) * w].iter().enumerate() {
                        sum += paint_of_yuv(y, chroma[u / 2]);
                        self.prefix.push(sum);
                    }
                }
                Pixels::Rgb(rgb) => {
                    for p in rgb.as_raw()[v * w * 3..(v + 1) * w * 3].chunks_exact(3) {
                        sum += i32::from(paint_level([p[0], p[1], p[2]]));
                        self.prefix.push(sum);
                    }
                }
            }
            let side = (MIN_SIDE_PX + SIDE_PER_ROW * (v - first) as f64).min(0.05 * w as f64) as usize;
            let half = (side / 3).max(1);
            let prefix = &self.prefix;
            // Sums over windows of `n` pixels: compared as sums, no division per pixel.
            let n = 2 * half as i32 + 1;
            let window = |c: usize| prefix[c + half + 1] - prefix[c - half];
            let (min_sum, share) = (MIN_CONTRAST * n, (MIN_CONTRAST_SHARE * 1024.0) as i32);
            let mut run: Option<(usize, f64, f64)> = None;
            let lo = side + half;
            let hi = w.saturating_sub(side + half + 1);
            for u in lo..hi.max(lo) {
                let (centre, left, right) = (window(u), window(u - side), window(u + side));
                let contrast = (centre - left).min(centre - right);
                let needed = min_sum.max((left.max(right) * share) >> 10);
                if contrast >= needed {
                    let r = run.get_or_insert((u, 0.0, 0.0));
                    r.1 += f64::from(contrast) * u as f64;
                    r.2 += f64::from(contrast);
                    continue;
                }
                if let Some((start, su, sw)) = run.take() {
                    let (cu, cv) = (su / sw, v as f64);
                    let narrow = (u - start) as f64 <= 1.5 * side as f64;
                    let seen = !occluders
                        .iter()
                        .any(|b| super::marking::inside(b, cu as f32, cv as f32));
                    if narrow && seen {
                        self.points.push([cu, cv]);
                    }
                }
            }
        }
    }

    /// The points grouped into lines: the strongest straight lines of a Hough vote,
    /// each followed up the image by a curve through the points near it.
    fn group(&mut self, width: u32, top: f64, bottom: f64) -> Vec<ImageLine> {
        let w = f64::from(width);
        let (u_min, bins) = (-2.0 * w, (5.0 * w / HOUGH_BIN_PX) as usize + 1);
        let angles: Vec<f64> = (-HOUGH_MAX_DEG..=HOUGH_MAX_DEG)
            .step_by(HOUGH_STEP_DEG as usize)
            .map(|d| f64::from(d).to_radians().tan())
            .collect();
        let gather = |v: f64| GATHER_PX + GATHER_PER_ROW * (v - top);
        let mut free: Vec<bool> = vec![true; self.points.len()];
        let mut lines = Vec::new();
        // Each point's cell at each angle, kept so that a line's points can take
        // their votes back without voting again.
        let cells = angles.len();
        self.cells.clear();
        for p in &self.points {
            self.cells.extend(angles.iter().enumerate().map(|(a, slope)| {
                let bin = ((p[0] - slope * (p[1] - bottom) - u_min) / HOUGH_BIN_PX).round();
                if bin >= 0.0 && (bin as usize) < bins {
                    (a * bins + bin as usize) as u32
                } else {
                    u32::MAX
                }
            }));
        }
        self.votes.clear();
        self.votes.resize(angles.len() * bins, 0);
        for &c in self.cells.iter().filter(|&&c| c != u32::MAX) {
            self.votes[c as usize] += 1;
        }
        for _ in 0..MAX_LINES {
            let Some((best, &n)) = self.votes.iter().enumerate().max_by_key(|(_, v)| **v) else {
                break;
            };
            if (n as usize) < MIN_LINE_POINTS {
                break;
            }
            let (a, bin) = (best / bins, best % bins);
            let mut coeffs = [u_min + bin as f64 * HOUGH_BIN_PX, angles[a], 0.0];
            let mut members: Vec<usize> = Vec::new();
            // Straight first, then a curve once the points reach far enough up.
            for quadratic in [false, false, true, true] {
                members = (0..self.points.len())
                    .filter(|&i| free[i])
                    .filter(|&i| {
                        let [u, v] = self.points[i];
                        (u - curve_u(&coeffs, v - bottom)).abs() <= gather(v)
                    })
                    .collect();
                let pts: Vec<[f64; 2]> = members.iter().map(|&i| self.points[i]).collect();
                match fit_curve(&pts, bottom, quadratic) {
                    Some(c) => coeffs = c,
                    None => break,
                }
            }
            for &i in &members {
                free[i] = false;
                for &c in self.cells[i * cells..(i + 1) * cells]
                    .iter()
                    .filter(|&&c| c != u32::MAX)
                {
                    self.votes[c as usize] -= 1;
                }
            }
            if members.is_empty() {
                // A peak whose line gathers nothing: its voters vote there no more, so
                // it is not found again, and none of them takes that vote back later.
                let emptied = best as u32;
                self.cells
                    .iter_mut()
                    .filter(|c| **c == emptied)
                    .for_each(|c| *c = u32::MAX);
                self.votes[best] = 0;
            }
            let (lo, hi) = members
                .iter()
                .map(|&i| self.points[i][1])
                .fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
            if members.len() >= MIN_LINE_POINTS && hi - lo >= MIN_LINE_SPAN * (bottom - top) {
                lines.push(ImageLine {
                    points: members.iter().map(|&i| self.points[i]).collect(),
                });
            }
        }
        lines
    }
}

/// [`paint_level`] from a pixel's luma and blue-difference chroma: the brightness
/// (video range stretched to full) plus how much less blue than grey it is, twice,
/// which is what lifts yellow paint off pale concrete (in luma alone it nearly
/// vanishes there).
fn paint_of_yuv(y: u8, u: u8) -> i32 {
    let bright = (i32::from(y) - 16) * 255 / 219;
    let yellow = 2 * (128 - i32::from(u)).max(0);
    (bright + yellow).clamp(0, 255)
}

/// `u` of a curve at `t = v - v_ref`.
fn curve_u(c: &[f64; 3], t: f64) -> f64 {
    c[0] + t * (c[1] + t * c[2])
}

/// `u(v)` through `points` by least squares: a straight line, or a quadratic when
/// asked and the points span enough rows for one.
fn fit_curve(points: &[[f64; 2]], v_ref: f64, quadratic: bool) -> Option<[f64; 3]> {
    if points.len() < 3 {
        return None;
    }
    let (lo, hi) = points
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p[1]), b.max(p[1])));
    let k = if quadratic && hi - lo > 40.0 { 3 } else { 2 };
    let mut n = DMatrix::<f64>::zeros(k, k);
    let mut y = DVector::<f64>::zeros(k);
    for p in points {
        let t = p[1] - v_ref;
        let j = [1.0, t, t * t];
        for a in 0..k {
            y[a] += j[a] * p[0];
            for b in 0..k {
                n[(a, b)] += j[a] * j[b];
            }
        }
    }
    let x = solve(n, y)?;
    Some([x[0], x[1], if k == 3 { x[2] } else { 0.0 }])
}

/// The solution of `n x = y` (LU with partial pivoting); `None` for a matrix
/// with a pivot near zero (points too few or too alike for the fit).
fn solve(n: DMatrix<f64>, y: DVector<f64>) -> Option<DVector<f64>> {
    let lu = n.lu();
    if lu.u().diagonal().iter().any(|p| p.abs() < 1e-12) {
        return None;
    }
    lu.solve(&y).filter(|x| x.iter().all(|v| v.is_finite()))
}

/// The road that fits `lines` best: the pitch searched around where their near
/// parts meet, the shared heading and bend and each line's offset by least squares
/// at each pitch. A line that does not run with the others (a car's edge, the
/// bonnet's rim) is dropped, the worst first, and the road fitted again.
fn fit_view(camera: &Camera, lines: &[ImageLine], bottom: f64) -> Option<RoadView> {
    // Each line's straight near part (a bend curves the far part) and its points.
    let mut kept: Vec<([f64; 3], Vec<[f64; 2]>)> = lines
        .iter()
        .filter_map(|l| {
            let (lo, hi) = l
                .points
                .iter()
                .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p[1]), b.max(p[1])));
            let lower: Vec<[f64; 2]> = l.points.iter().copied().filter(|p| p[1] >= (lo + hi) / 2.0).collect();
            let near = fit_curve(if lower.len() >= 5 { &lower } else { &l.points }, bottom, false)?;
            Some((near, l.points.clone()))
        })
        .collect();
    keep_through_vanishing_point(&mut kept, bottom, f64::from(camera.width));
    loop {
        let (pitch, fit, sets) = fit_lines(camera, &kept, bottom)?;
        let line_rms: Vec<f64> = fit.residuals_px.iter().map(|r| rms(r)).collect();
        let mut sorted = line_rms.clone();
        sorted.sort_by(f64::total_cmp);
        let typical = sorted[sorted.len() / 2];
        let (worst, &worst_rms) = line_rms.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1))?;
        if worst_rms > LINE_RMS_PX.max(2.0 * typical) && kept.len() > 2 {
            kept.remove(sets[worst]);
            continue;
        }
        let yaw_deg = (-fit.heading).atan().to_degrees();
        if fit.rms_px > MAX_RMS_PX || yaw_deg.abs() > MAX_YAW_DEG {
            return None;
        }
        // Our lane's gap, across the road: the nearest lines either side of the
        // camera (two lanes where one of ours was not found; a shoulder or a kerb
        // beside a lane would be no lane's width at all).
        let across = 1.0 / (1.0 + fit.heading * fit.heading).sqrt();
        let left = fit.offsets.iter().copied().filter(|b| *b < 0.0).reduce(f64::max);
        let right = fit.offsets.iter().copied().filter(|b| *b > 0.0).reduce(f64::min);
        return Some(RoadView {
            pitch_deg: pitch,
            yaw_deg,
            ego_gap: left.zip(right).map(|(l, r)| (r - l) * across),
            lines: fit.offsets.len(),
            rms_px: fit.rms_px,
        });
    }
}

/// Keeps the lines that meet where most of the road's lines meet: the crossing of
/// two lines that most other lines' near parts (weighed by their points) pass
/// within [`VANISHING_SHARE`] of the image width. The road's lines, its edges and
/// kerbs all run to one point; trees, poles and a car's edges do not.
fn keep_through_vanishing_point(kept: &mut Vec<([f64; 3], Vec<[f64; 2]>)>, bottom: f64, width: f64) {
    let tol = VANISHING_SHARE * width;
    let through = |line: &[f64; 3], [u, v]: [f64; 2]| (line[0] + line[1] * (v - bottom) - u).abs() <= tol;
    let mut best: Option<(usize, [f64; 2])> = None;
    for (i, (a, _)) in kept.iter().enumerate() {
        for (b, _) in &kept[i + 1..] {
            let slope_gap = a[1] - b[1];
            if slope_gap.abs() <= 0.2 {
                continue;
            }
            let t = (b[0] - a[0]) / slope_gap;
            let point = [a[0] + a[1] * t, bottom + t];
            let support: usize = kept
                .iter()
                .filter(|(l, _)| through(l, point))
                .map(|(_, p)| p.len())
                .sum();
            if best.is_none_or(|(s, _)| support > s) {
                best = Some((support, point));
            }
        }
    }
    if let Some((_, point)) = best {
        kept.retain(|(l, _)| through(l, point));
    }
}

/// The RMS of residuals.
fn rms(r: &[f64]) -> f64 {
    (r.iter().map(|v| v * v).sum::<f64>() / r.len().max(1) as f64).sqrt()
}

/// The best pitch for the lines `kept` (their near parts and points), the fit at
/// it, and which of `kept` each of the fit's lines is.
fn fit_lines(camera: &Camera, kept: &[([f64; 3], Vec<[f64; 2]>)], bottom: f64) -> Option<(f64, Fit, Vec<usize>)> {
    // Where the near parts meet: the median of the pairs' crossings.
    let mut crossings = Vec::new();
    for (i, (a, _)) in kept.iter().enumerate() {
        for (b, _) in &kept[i + 1..] {
            let slope_gap = a[1] - b[1];
            if slope_gap.abs() > 0.2 {
                crossings.push(bottom + (b[0] - a[0]) / slope_gap);
            }
        }
    }
    if crossings.is_empty() {
        return None;
    }
    crossings.sort_by(f64::total_cmp);
    let horizon0 = crossings[crossings.len() / 2];
    let pitch0 = ((camera.cy - horizon0) / camera.fy).atan().to_degrees();
    if pitch0.abs() > MAX_PITCH_DEG {
        return None;
    }
    // Only rows below the lowest horizon searched, so every pitch sees the same points.
    let lowest = camera.cy - camera.fy * (pitch0 - PITCH_SEARCH_DEG).to_radians().tan() + 4.0;
    let mut which: Vec<usize> = Vec::new();
    let mut sets: Vec<Vec<[f64; 2]>> = Vec::new();
    for (i, (_, points)) in kept.iter().enumerate() {
        let below: Vec<[f64; 2]> = points.iter().copied().filter(|p| p[1] > lowest).collect();
        if below.len() >= MIN_LINE_POINTS / 2 {
            which.push(i);
            sets.push(below);
        }
    }
    if sets.len() < 2 {
        return None;
    }
    let search = |sets: &[Vec<[f64; 2]>], from: f64, to: f64, step: f64| -> Option<(f64, Fit)> {
        let steps = ((to - from) / step).round() as usize;
        (0..=steps)
            .filter_map(|k| {
                let pitch = from + k as f64 * step;
                fit_at(camera, sets, pitch).map(|f| (pitch, f))
            })
            .min_by(|a, b| a.1.cost.total_cmp(&b.1.cost))
    };
    let (coarse, fit) = search(
        &sets,
        pitch0 - PITCH_SEARCH_DEG,
        pitch0 + PITCH_SEARCH_DEG,
        COARSE_STEP_DEG,
    )?;
    // Points far from the fitted road (a stray mark taken into a line) go.
    let limit = (3.0 * fit.rms_px).max(2.0);
    for (set, residuals) in sets.iter_mut().zip(&fit.residuals_px) {
        let mut keep = residuals.iter().map(|r| r.abs() <= limit);
        set.retain(|_| keep.next().unwrap_or(false));
    }
    let mut k = 0;
    sets.retain(|s| {
        let enough = s.len() >= MIN_LINE_POINTS / 2;
        if !enough {
            which.remove(k);
        } else {
            k += 1;
        }
        enough
    });
    if sets.len() < 2 {
        return None;
    }
    let (pitch, fit) = search(&sets, coarse - FINE_HALF_DEG, coarse + FINE_HALF_DEG, FINE_STEP_DEG)?;
    Some((pitch, fit, which))
}

/// The road fitted at one pitch.
struct Fit {
    /// Weighted squared residuals, pixels², over the points.
    cost: f64,
    rms_px: f64,
    /// `c1`, shared.
    heading: f64,
    /// Each line's `c0 / H`.
    offsets: Vec<f64>,
    /// Each point's residual, pixels, by line.
    residuals_px: Vec<Vec<f64>>,
}

/// The lines' points on a road one metre below a camera at `pitch_deg`, and the
/// road `x1 = b_k + c1 z1 + c2 z1²` through them, with residuals weighed as pixels.
fn fit_at(camera: &Camera, sets: &[Vec<[f64; 2]>], pitch_deg: f64) -> Option<Fit> {
    let mut unit = camera.clone();
    unit.mount_height_m = Some(1.0);
    unit.pitch_deg = Some(pitch_deg);
    let k = sets.len() + 2;
    let mut n = DMatrix::<f64>::zeros(k, k);
    let mut y = DVector::<f64>::zeros(k);
    let mut ground: Vec<Vec<(f64, f64, f64)>> = Vec::with_capacity(sets.len());
    for (line, set) in sets.iter().enumerate() {
        let mut g = Vec::with_capacity(set.len());
        for p in set {
            let Some(q) = unit.ground_point(p[0], p[1], 1e-3) else {
                continue;
            };
            // A metre across at depth z1 is fx / z1 pixels.
            let w = (camera.fx / q.z_m).powi(2);
            let j = [(0, q.z_m), (1, q.z_m * q.z_m), (2 + line, 1.0)];
            for &(a, ja) in &j {
                y[a] += w * ja * q.x_m;
                for &(b, jb) in &j {
                    n[(a, b)] += w * ja * jb;
                }
            }
            g.push((q.x_m, q.z_m, w));
        }
        ground.push(g);
    }
    let x = solve(n, y)?;
    let (mut cost, mut count) = (0.0, 0usize);
    let residuals_px = ground
        .iter()
        .enumerate()
        .map(|(line, g)| {
            g.iter()
                .map(|&(x1, z1, w)| {
                    let r = x1 - (x[2 + line] + z1 * (x[0] + z1 * x[1]));
                    cost += w * r * r;
                    count += 1;
                    r * w.sqrt()
                })
                .collect()
        })
        .collect();
    Some(Fit {
        cost,
        rms_px: (cost / count.max(1) as f64).sqrt(),
        heading: x[0],
        offsets: x.as_slice()[2..].to_vec(),
        residuals_px,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::road::synthetic::Road;

    fn view_of(road: &Road) -> Option<RoadView> {
        let mut camera = road.camera.clone();
        camera.mount_height_m = None;
        camera.pitch_deg = None;
        let occluders: Vec<BBox> = road.car_boxes().into_iter().map(|(b, _, _)| b).collect();
        ViewFinder::default().view(&road.render().into(), &camera, &occluders, None)
    }

    #[test]
    fn one_frame_of_a_straight_road_gives_the_pitch_the_yaw_and_the_width_per_height() {
        let mut road = Road::straight();
        road.camera.pitch_deg = Some(2.0);
        road.heading_rad = 2f64.to_radians();
        // A dash of our left line in view, between 6 and 9 m.
        road.travelled_m = 6.0;
        let v = view_of(&road).expect("a view");
        eprintln!("{v:?}");
        assert!((v.pitch_deg - 2.0).abs() < 0.3, "{v:?}");
        assert!((v.yaw_deg - 2.0).abs() < 0.3, "{v:?}");
        let w = v.ego_gap.expect("our lane's width");
        assert!((w - 3.6 / 1.3).abs() / (3.6 / 1.3) < 0.05, "{v:?}");
    }

    #[test]
    fn a_single_line_or_an_empty_road_gives_no_view() {
        let mut road = Road::straight();
        road.lines.clear();
        assert!(view_of(&road).is_none());
        road.lines = vec![Road::straight().lines[2]];
        assert!(view_of(&road).is_none());
    }
}

#[cfg(test)]
mod vote_tests {
    use super::*;

    /// Two columns of paint 8 px apart near the top rows, where a line gathers points
    /// within less than half a Hough bin: the peak they share gathers none of them
    /// and is emptied, and then lines through each column take their points. Each
    /// point takes its votes back once, from the emptied peak too (the votes
    /// underflowed there before the fix, a panic seen on a live stream's frames).
    #[test]
    fn a_peak_that_gathers_nothing_leaves_its_points_votes_consistent() {
        let (w, top, bottom) = (640u32, 200.0, 360.0);
        let u_min = -2.0 * f64::from(w);
        let centre = u_min + HOUGH_BIN_PX * 150.0;
        for offset in [3.0, 3.5, 4.0, 4.5] {
            let mut finder = ViewFinder::default();
            for k in 0..20 {
                let v = top + f64::from(k) * 2.0;
                finder.points.push([centre - offset, v]);
                finder.points.push([centre + offset, v]);
            }
            let lines = finder.group(w, top, bottom);
            assert!(lines.len() <= MAX_LINES);
            assert!(finder.votes.iter().all(|&v| v < 1000), "votes wrapped: {offset}");
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(512))]
        /// Lines through any paint, however scattered and bent.
        #[test]
        fn grouping_any_points_never_underflows_the_votes(
            points in proptest::collection::vec((0.0f64..640.0, 200.0f64..360.0), 0..160),
            lines in proptest::collection::vec((0.0f64..640.0, -2.0f64..2.0, -0.02f64..0.02, 5u32..40), 0..8),
        ) {
            let mut finder = ViewFinder {
                points: points.iter().map(|&(u, v)| [u, v]).collect(),
                ..ViewFinder::default()
            };
            for &(u0, slope, bend, n) in &lines {
                for k in 0..n {
                    let v = 360.0 - f64::from(k) * 4.0;
                    let d = v - 360.0;
                    finder.points.push([u0 + slope * d + bend * d * d, v]);
                }
            }
            let found = finder.group(640, 200.0, 360.0);
            proptest::prop_assert!(found.len() <= MAX_LINES);
        }
    }
}
