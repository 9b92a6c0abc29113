//! A line fit that a tenth of wild points do not move.

use crate::stats::{median, Rng};

/// `(slope, intercept)` of y on x: Theil–Sen over (at most) 10,000 pairs, then least
/// squares over the points within three robust standard deviations of the line, so
/// that a tenth of wild points (an occluded bottom, a parked truck) do not move it.
/// (Huber weights, tried first, bias the slope by 2 % here: the spread of car
/// heights makes the scatter grow along the line.)
pub(super) fn robust_line(points: &[(f64, f64)]) -> (f64, f64) {
    const MAX_PAIRS: usize = 10_000;
    let n = points.len();
    let slope_of = |i: usize, j: usize| {
        let dx = points[j].0 - points[i].0;
        (dx.abs() > 1e-9).then(|| (points[j].1 - points[i].1) / dx)
    };
    let mut slopes: Vec<f64> = if n * n.saturating_sub(1) / 2 <= MAX_PAIRS {
        (0..n)
            .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
            .filter_map(|(i, j)| slope_of(i, j))
            .collect()
    } else {
        let mut rng = Rng::new(n as u64);
        let mut pick = || ((rng.uniform() * n as f64) as usize).min(n - 1);
        (0..MAX_PAIRS).filter_map(|_| slope_of(pick(), pick())).collect()
    };
    if slopes.is_empty() {
        return (0.0, median(&mut points.iter().map(|p| p.1).collect::<Vec<_>>()));
    }
    let mut slope = median(&mut slopes);
    let mut intercept = median(&mut points.iter().map(|p| p.1 - slope * p.0).collect::<Vec<_>>());
    for _ in 0..10 {
        let mut residuals: Vec<f64> = points.iter().map(|p| (p.1 - slope * p.0 - intercept).abs()).collect();
        let scale = (1.4826 * median(&mut residuals)).max(0.5);
        let c = 3.0 * scale;
        let (mut sw, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for &(x, y) in points {
            let r = (y - slope * x - intercept).abs();
            let w = if r <= c { 1.0 } else { 0.0 };
            sw += w;
            sx += w * x;
            sy += w * y;
            sxx += w * x * x;
            sxy += w * x * y;
        }
        let det = sw * sxx - sx * sx;
        if det.abs() < 1e-12 {
            break;
        }
        slope = (sw * sxy - sx * sy) / det;
        intercept = (sy - slope * sx) / sw;
    }
    (slope, intercept)
}
