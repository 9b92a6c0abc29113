//! From marks to lines: where the boundaries are expected (the filter's curves) or,
//! failing that, where marks pile up near the car, a window follows each line away
//! from the camera; the curve is then fitted to the marks near it, and its paint
//! read along it says solid or dashed.

use super::birdseye::{BirdsEye, CELL_Z_M};
use super::curve::{fit_robust, Curve};
use super::marking::Marks;
use crate::frame::LineKind;

/// A seed needs this many marks in the near stretch.
const MIN_SEED_MARKS: f64 = 6.0;
/// The near stretch seeds are looked for in, metres beyond the grid's first row.
const SEED_STRETCH_M: f64 = 14.0;
/// Two boundaries closer than this are one, metres (lanes are 2.5 m or more).
const MIN_SEPARATION_M: f64 = 1.2;
/// The search window: its length ahead and its half-width, metres.
const WINDOW_LEN_M: f64 = 2.0;
const WINDOW_HALF_M: f64 = 0.45;
/// A window holds paint when it has this many marks (paint across its 2 m gives 8).
const MIN_WINDOW_MARKS: usize = 3;
/// A window that has seen no paint for this far gives up, metres (a dash gap is 9–12 m).
const MAX_GAP_M: f64 = 16.0;
/// Marks within this of a curve belong to it, metres.
const GATHER_M: f64 = 0.25;
/// A boundary needs this much paint, metres of rows with a mark.
const MIN_PAINT_M: f64 = 2.0;
/// ... and this long a stretch of road between its nearest and farthest mark, metres.
const MIN_SPAN_M: f64 = 4.0;
/// Lines ahead turn at most this much across the camera's axis (14 degrees: more
/// than a lane change, less than a junction), metres per metre ...
const MAX_HEADING: f64 = 0.25;
/// ... and bend at most this much, `c2` per metre (a radius of 80 m).
const MAX_BEND_PER_M: f64 = 1.0 / 160.0;
/// Seeds are looked for this far to either side, metres.
const SEED_REACH_M: f64 = 8.0;
/// A gap in the paint this long makes a line dashed, metres.
const DASH_GAP_M: f64 = 1.5;
/// Paint this long over the visible stretch is full support for the confidence, metres.
const FULL_SUPPORT_M: f64 = 12.0;

/// A boundary as one frame saw it.
#[derive(Debug, Clone, PartialEq)]
pub struct Observed {
    /// The fitted curve.
    pub curve: Curve,
    /// Nearest and farthest mark, metres.
    pub z_range_m: [f64; 2],
    /// Solid or dashed, from this frame's paint.
    pub kind: LineKind,
    /// 0 to 1, from the paint's length and the fit.
    pub confidence: f64,
}

/// The boundaries in `marks`: first along each `expected` curve, then from seeds
/// away from those. `hidden(row, x)` says a stretch of a line is behind a vehicle.
pub fn find_boundaries(
    grid: &BirdsEye,
    marks: &Marks,
    expected: &[Curve],
    hidden: &dyn Fn(usize, f64) -> bool,
) -> Vec<Observed> {
    let mut found: Vec<Observed> = Vec::new();
    let points: Vec<(f64, f64)> = marks.points.iter().map(|p| (grid.z_m(p.row), p.x_m)).collect();
    for prior in expected {
        // Where the filter expects it, within its own spread.
        let gate = |z: f64| (2.5 * prior.x_sd_at(z)).clamp(0.3, 0.8);
        let near: Vec<(f64, f64)> = points
            .iter()
            .copied()
            .filter(|&(z, x)| (x - prior.x_at(z)).abs() <= gate(z))
            .collect();
        if let Some(o) = refine(grid, marks, &points, fit_robust(&near, Some(prior)), None, hidden) {
            push_distinct(&mut found, o);
        }
    }
    // The road's shape: the surest line so far, or the strongest seed's line. The
    // others are looked for parallel to it.
    let surest = |found: &[Observed]| {
        found
            .iter()
            .max_by(|a, b| a.confidence.total_cmp(&b.confidence))
            .map(|o| o.curve)
    };
    let mut shape = surest(&found);
    if shape.is_none() {
        if let Some(&seed) = seeds(grid, &points, None).first() {
            if let Some(o) = refine(grid, marks, &points, follow(grid, &points, seed, None), None, hidden) {
                push_distinct(&mut found, o);
                shape = surest(&found);
            }
        }
    }
    for seed in seeds(grid, &points, shape.as_ref()) {
        let start = grid.z0_m;
        if found
            .iter()
            .any(|o| (o.curve.x_at(start) - seed).abs() < MIN_SEPARATION_M)
        {
            continue;
        }
        let curve = follow(grid, &points, seed, shape.as_ref());
        if let Some(o) = refine(grid, marks, &points, curve, shape.as_ref(), hidden) {
            push_distinct(&mut found, o);
        }
    }
    found
}

/// Keeps `o` unless a boundary already found is the same line.
fn push_distinct(found: &mut Vec<Observed>, o: Observed) {
    let z = o.z_range_m[0].max(10.0);
    if let Some(same) = found
        .iter_mut()
        .find(|f| (f.curve.x_at(z) - o.curve.x_at(z)).abs() < MIN_SEPARATION_M)
    {
        if o.confidence > same.confidence {
            *same = o;
        }
        return;
    }
    found.push(o);
}

/// Where marks pile up across the near stretch, as `x` at the grid's first row: a
/// histogram in 0.1 m bins, smoothed, its peaks strongest first. With the road's
/// `shape`, each mark is first moved along it to that row, so a bend does not
/// smear the peaks.
fn seeds(grid: &BirdsEye, points: &[(f64, f64)], shape: Option<&Curve>) -> Vec<f64> {
    let back = |z: f64| shape.map_or(0.0, |s| s.x_at(z) - s.x_at(grid.z0_m));
    const BIN_M: f64 = 0.1;
    let bins = (2.0 * SEED_REACH_M / BIN_M) as usize + 1;
    let mut hist = vec![0.0f64; bins];
    for &(z, x) in points {
        let x = x - back(z);
        if z < grid.z0_m + SEED_STRETCH_M && x.abs() <= SEED_REACH_M {
            hist[((x + SEED_REACH_M) / BIN_M).round() as usize] += 1.0;
        }
    }
    // Smoothed over ±0.3 m: a curve or a lane change tilts the near stretch.
    let kernel = [1.0, 2.0, 3.0, 4.0, 3.0, 2.0, 1.0];
    let smooth: Vec<f64> = (0..bins)
        .map(|i| {
            kernel
                .iter()
                .enumerate()
                .filter_map(|(k, w)| (i + k).checked_sub(3).and_then(|j| hist.get(j)).map(|h| h * w))
                .sum::<f64>()
                / 4.0
        })
        .collect();
    let mut peaks: Vec<(f64, f64)> = (1..bins.saturating_sub(1))
        .filter(|&i| smooth[i] >= MIN_SEED_MARKS && smooth[i] >= smooth[i - 1] && smooth[i] > smooth[i + 1])
        .map(|i| (smooth[i], -SEED_REACH_M + i as f64 * BIN_M))
        .collect();
    peaks.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut kept: Vec<f64> = Vec::new();
    for (_, x) in peaks {
        if kept.iter().all(|k| (k - x).abs() >= MIN_SEPARATION_M) {
            kept.push(x);
        }
    }
    kept
}

/// A window from the seed at `x0` (at the grid's first row) away from the camera,
/// re-aimed by the paint it has passed, until the paint runs out; the curve through
/// what it passed. Each window that holds paint gives one point, the median of its
/// marks, so a stray mark (noise, a crack) cannot steer it. Beside a line already
/// found, the window runs parallel to it.
fn follow(grid: &BirdsEye, points: &[(f64, f64)], x0: f64, shape: Option<&Curve>) -> Option<Curve> {
    let far = grid.z_m(grid.rows - 1);
    let mut centres: Vec<(f64, f64)> = Vec::new();
    let mut curve: Option<Curve> = shape.map(|s| {
        let mut c = *s;
        c.coeffs[0] += x0 - s.x_at(grid.z0_m);
        c
    });
    let mut z = grid.z0_m;
    let mut last_paint = z;
    while z < far && z - last_paint <= MAX_GAP_M {
        let centre = |zz: f64| curve.map_or(x0, |c| c.x_at(zz));
        let mut inside: Vec<(f64, f64)> = points
            .iter()
            .copied()
            .filter(|&(pz, px)| pz >= z && pz < z + WINDOW_LEN_M && (px - centre(pz)).abs() <= WINDOW_HALF_M)
            .collect();
        if inside.len() >= MIN_WINDOW_MARKS {
            inside.sort_by(|a, b| (a.1 - centre(a.0)).total_cmp(&(b.1 - centre(b.0))));
            centres.push(inside[inside.len() / 2]);
            last_paint = z + WINDOW_LEN_M;
            curve = fit_robust(&centres, shape).or(curve);
        }
        z += WINDOW_LEN_M;
    }
    curve.filter(|_| !centres.is_empty())
}

/// The curve refitted to the marks near it, read for its paint; `None` when too
/// little paint is near it to be a line.
fn refine(
    grid: &BirdsEye,
    marks: &Marks,
    points: &[(f64, f64)],
    curve: Option<Curve>,
    parallel: Option<&Curve>,
    hidden: &dyn Fn(usize, f64) -> bool,
) -> Option<Observed> {
    let mut curve = curve?;
    let mut near: Vec<(f64, f64)> = Vec::new();
    for _ in 0..2 {
        near = points
            .iter()
            .copied()
            .filter(|&(z, x)| (x - curve.x_at(z)).abs() <= GATHER_M)
            .collect();
        curve = fit_robust(&near, parallel)?;
    }
    if curve.coeffs[1].abs() > MAX_HEADING || curve.coeffs[2].abs() > MAX_BEND_PER_M {
        return None;
    }
    let (z_min, z_max) = near
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &(z, _)| (a.min(z), b.max(z)));
    let paint = read_paint(grid, marks, &curve, &near, (z_min, z_max), hidden);
    if paint.painted_m < MIN_PAINT_M || z_max - z_min < MIN_SPAN_M {
        return None;
    }
    let rms = (near.iter().map(|&(z, x)| (x - curve.x_at(z)).powi(2)).sum::<f64>() / near.len() as f64).sqrt();
    let confidence = (paint.painted_m / FULL_SUPPORT_M).min(1.0) * (-rms / 0.15).exp();
    Some(Observed {
        curve,
        z_range_m: [z_min, z_max],
        kind: paint.kind(),
        confidence,
    })
}

/// Solid or dashed is read this near, metres: farther, a gap of 9 m is a few
/// pixel rows that blur shut in a compressed video.
const KIND_FAR_M: f64 = 30.0;

/// The paint along a curve: which rows of the visible, unhidden road carry a mark
/// (all of them for the confidence; the near ones for solid or dashed).
struct Paint {
    painted_m: f64,
    near_painted_m: f64,
    near_visible_m: f64,
    longest_gap_m: f64,
    gaps: usize,
}

impl Paint {
    fn kind(&self) -> LineKind {
        // A dashed line is mostly gaps; a solid one with a short break (worn paint,
        // a car's shadow) is still solid.
        let share = self.near_painted_m / self.near_visible_m.max(1e-9);
        if share < 0.6 && (self.gaps >= 2 || self.longest_gap_m >= 2.0 * DASH_GAP_M) {
            LineKind::Dashed
        } else {
            LineKind::Solid
        }
    }
}

fn read_paint(
    grid: &BirdsEye,
    marks: &Marks,
    curve: &Curve,
    near: &[(f64, f64)],
    (z_min, z_max): (f64, f64),
    hidden: &dyn Fn(usize, f64) -> bool,
) -> Paint {
    let mut painted_rows = vec![false; grid.rows];
    for &(z, _) in near {
        let r = ((z - grid.z0_m) / CELL_Z_M).round() as usize;
        if let Some(p) = painted_rows.get_mut(r) {
            *p = true;
        }
    }
    let mut paint = Paint {
        painted_m: 0.0,
        near_painted_m: 0.0,
        near_visible_m: 0.0,
        longest_gap_m: 0.0,
        gaps: 0,
    };
    let mut gap_m = 0.0;
    let mut seen_paint = false;
    for (r, painted) in painted_rows.iter().enumerate() {
        let z = grid.z_m(r);
        if z < z_min || z > z_max {
            continue;
        }
        let x = curve.x_at(z);
        let visible = marks.visible_m[r].is_some_and(|(a, b)| x > a + 0.3 && x < b - 0.3);
        if !visible || hidden(r, x) {
            continue;
        }
        if *painted {
            paint.painted_m += CELL_Z_M;
        }
        if z > KIND_FAR_M {
            continue;
        }
        paint.near_visible_m += CELL_Z_M;
        if *painted {
            paint.near_painted_m += CELL_Z_M;
            if seen_paint && gap_m >= DASH_GAP_M {
                paint.gaps += 1;
            }
            paint.longest_gap_m = paint.longest_gap_m.max(if seen_paint { gap_m } else { 0.0 });
            gap_m = 0.0;
            seen_paint = true;
        } else {
            gap_m += CELL_Z_M;
        }
    }
    paint
}
