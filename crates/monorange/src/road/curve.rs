//! A lane boundary as a curve on the road, `x = c0 + c1 z + c2 z²`, fitted to
//! marks by weighted least squares with weak priors on heading and curvature, so a
//! short stretch of paint gives a straight line rather than a wild bend.

/// How far a mark's centre strays from the line, metres.
const MARK_SD_M: f64 = 0.06;
/// Prior spread of a boundary's heading, metres per metre (about 17 degrees).
const HEADING_PRIOR_SD: f64 = 0.3;
/// Prior spread of `c2`, per metre: half the curvature of a 170 m radius.
const CURVATURE_PRIOR_SD: f64 = 0.003;
/// The same beside a line already found: lanes run parallel, so a neighbour shares
/// its heading and bend but for a little.
const PARALLEL_HEADING_SD: f64 = 0.03;
const PARALLEL_CURVATURE_SD: f64 = 0.000_8;

/// Three coefficients and their covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Curve {
    /// `[c0, c1, c2]`.
    pub coeffs: [f64; 3],
    /// Their covariance.
    pub cov: [[f64; 3]; 3],
}

impl Curve {
    /// Metres right of the camera at `z_m`.
    pub fn x_at(&self, z_m: f64) -> f64 {
        let [c0, c1, c2] = self.coeffs;
        c0 + z_m * (c1 + z_m * c2)
    }

    /// The curve `width_m` to the right of this one (left if negative), parallel
    /// to it at the camera: moved across by the width over its heading's cosine.
    pub fn beside(&self, width_m: f64) -> Curve {
        let mut c = *self;
        c.coeffs[0] += width_m * (1.0 + c.coeffs[1].powi(2)).sqrt();
        c
    }

    /// One standard deviation of [`Curve::x_at`], metres.
    pub fn x_sd_at(&self, z_m: f64) -> f64 {
        let j = [1.0, z_m, z_m * z_m];
        let mut v = 0.0;
        for (a, ja) in j.iter().enumerate() {
            for (b, jb) in j.iter().enumerate() {
                v += ja * self.cov[a][b] * jb;
            }
        }
        v.max(0.0).sqrt()
    }
}

/// The curve through `points` (`(z, x)` in metres, each with a weight of 1 for a
/// mark that fits as well as paint does), or `None` for fewer than two. With a
/// `parallel` line, its heading and bend are the prior.
pub fn fit(points: &[(f64, f64, f64)], parallel: Option<&Curve>) -> Option<Curve> {
    if points.len() < 2 {
        return None;
    }
    let info = 1.0 / (MARK_SD_M * MARK_SD_M);
    let mut n = [[0.0f64; 3]; 3];
    let mut y = [0.0f64; 3];
    for &(z, x, w) in points {
        let j = [1.0, z, z * z];
        for a in 0..3 {
            y[a] += w * info * j[a] * x;
            for b in 0..3 {
                n[a][b] += w * info * j[a] * j[b];
            }
        }
    }
    let (mean, sd) = match parallel {
        Some(p) => ([p.coeffs[1], p.coeffs[2]], [PARALLEL_HEADING_SD, PARALLEL_CURVATURE_SD]),
        None => ([0.0, 0.0], [HEADING_PRIOR_SD, CURVATURE_PRIOR_SD]),
    };
    for k in 0..2 {
        let prior_info = 1.0 / (sd[k] * sd[k]);
        n[k + 1][k + 1] += prior_info;
        y[k + 1] += prior_info * mean[k];
    }
    let cov = invert(&n)?;
    let mut coeffs = [0.0; 3];
    for (a, c) in coeffs.iter_mut().enumerate() {
        *c = (0..3).map(|b| cov[a][b] * y[b]).sum();
    }
    Some(Curve { coeffs, cov })
}

/// The same, robustly: refitted twice with the marks far from the curve weighed
/// down (Huber at two spreads), so a stray mark does not bend it.
pub fn fit_robust(points: &[(f64, f64)], parallel: Option<&Curve>) -> Option<Curve> {
    let mut weighted: Vec<(f64, f64, f64)> = points.iter().map(|&(z, x)| (z, x, 1.0)).collect();
    let mut curve = fit(&weighted, parallel)?;
    for _ in 0..2 {
        for p in &mut weighted {
            let r = (p.1 - curve.x_at(p.0)).abs();
            p.2 = if r <= 2.0 * MARK_SD_M { 1.0 } else { 2.0 * MARK_SD_M / r };
        }
        curve = fit(&weighted, parallel)?;
    }
    Some(curve)
}

/// The inverse of a symmetric 3x3 matrix, when it has one.
pub fn invert(m: &[[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let c = |r0: usize, r1: usize, c0: usize, c1: usize| m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0];
    let cof = [
        [c(1, 2, 1, 2), -c(1, 2, 0, 2), c(1, 2, 0, 1)],
        [-c(0, 2, 1, 2), c(0, 2, 0, 2), -c(0, 2, 0, 1)],
        [c(0, 1, 1, 2), -c(0, 1, 0, 2), c(0, 1, 0, 1)],
    ];
    let det = m[0][0] * cof[0][0] + m[0][1] * cof[0][1] + m[0][2] * cof[0][2];
    if !det.is_finite() || det.abs() < 1e-300 {
        return None;
    }
    // The inverse is the transposed cofactors over the determinant.
    let mut inv = [[0.0; 3]; 3];
    for (r, row) in inv.iter_mut().enumerate() {
        for (k, v) in row.iter_mut().enumerate() {
            *v = cof[k][r] / det;
        }
    }
    Some(inv)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_quadratic_is_recovered_and_a_stray_mark_does_not_bend_it() {
        let truth = |z: f64| 1.8 + 0.02 * z + 0.002 * z * z;
        let mut points: Vec<(f64, f64)> = (0..80).map(|i| 5.0 + i as f64 * 0.5).map(|z| (z, truth(z))).collect();
        points.push((20.0, truth(20.0) + 1.5));
        let c = fit_robust(&points, None).unwrap();
        for z in [10.0, 20.0, 30.0, 40.0] {
            assert!((c.x_at(z) - truth(z)).abs() < 0.03, "{z}: {}", c.x_at(z));
        }
        assert!(c.x_sd_at(20.0) < 0.02);
        // Two metres of paint: a straight line, not a bend.
        let short: Vec<(f64, f64)> = (0..8).map(|i| (6.0 + i as f64 * 0.25, -1.7)).collect();
        let s = fit_robust(&short, None).unwrap();
        assert!(
            s.coeffs[2].abs() < 1e-4 && (s.x_at(30.0) + 1.7).abs() < 0.2,
            "{:?}",
            s.coeffs
        );
        assert!(fit(&[(5.0, 1.0, 1.0)], None).is_none());
        // The same two metres beside a line on a bend take its bend.
        let bend = fit_robust(&points, None).unwrap();
        let beside = fit_robust(&short, Some(&bend)).unwrap();
        assert!((beside.coeffs[2] - 0.002).abs() < 2e-4, "{:?}", beside.coeffs);
    }

    #[test]
    fn the_inverse_times_the_matrix_is_the_identity() {
        let m = [[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]];
        let inv = invert(&m).unwrap();
        for (r, row) in m.iter().enumerate() {
            for k in 0..3 {
                let v: f64 = row.iter().zip(&inv).map(|(a, inv_row)| a * inv_row[k]).sum();
                assert!((v - if r == k { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
    }
}
