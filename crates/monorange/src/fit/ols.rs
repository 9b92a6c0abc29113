//! Ordinary least squares with the diagnostics a statistics package prints:
//! coefficients with standard errors, t and p values, R², adjusted R², residual
//! standard error, the F test, a Breusch–Pagan test for heteroskedasticity and
//! variance inflation factors for multicollinearity. The linear algebra is
//! nalgebra's (QR for the fit, its inverse for the covariance); the t, F and χ²
//! distributions are statrs's.

use nalgebra::{DMatrix, DVector};
use serde::Serialize;
use statrs::distribution::{ChiSquared, ContinuousCDF, FisherSnedecor, StudentsT};

/// One coefficient's row of the table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Coefficient {
    pub name: String,
    pub estimate: f64,
    pub std_error: f64,
    pub t: f64,
    pub p: f64,
}

/// Breusch–Pagan test: regress the squared residuals on the regressors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BreuschPagan {
    /// n x R² of the auxiliary regression.
    pub lm: f64,
    pub df: usize,
    pub p: f64,
}

/// An ordinary least-squares fit with its statistics.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OlsFit {
    /// Intercept first, then one per regressor.
    pub coefficients: Vec<Coefficient>,
    /// Observations.
    pub n: usize,
    /// R².
    pub r2: f64,
    /// Adjusted R².
    pub adj_r2: f64,
    /// Residual standard error.
    pub residual_se: f64,
    /// F statistic.
    pub f: f64,
    /// P-value of the F statistic.
    pub f_p: f64,
    /// Breusch–Pagan test for heteroscedasticity, when it can be computed.
    pub breusch_pagan: Option<BreuschPagan>,
    /// Variance inflation factor per regressor (not the intercept), in column order.
    pub vif: Vec<(String, f64)>,
}

impl OlsFit {
    /// The coefficients' estimates, intercept first.
    pub fn estimates(&self) -> Vec<f64> {
        self.coefficients.iter().map(|c| c.estimate).collect()
    }
}

/// Solves y = X b by QR; `None` when X does not have full column rank.
fn solve(x: &DMatrix<f64>, y: &DVector<f64>) -> Option<DVector<f64>> {
    let qr = x.clone().qr();
    let r = qr.r();
    let scale = r.diagonal().iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if r.diagonal().iter().any(|v| v.abs() <= 1e-10 * scale.max(1e-300)) {
        return None;
    }
    let qty = qr.q().transpose() * y;
    r.solve_upper_triangular(&qty)
}

fn r_squared(y: &DVector<f64>, fitted: &DVector<f64>) -> f64 {
    let mean = y.mean();
    let ss_tot: f64 = y.iter().map(|v| (v - mean).powi(2)).sum();
    let ss_res: f64 = y.iter().zip(fitted.iter()).map(|(a, b)| (a - b).powi(2)).sum();
    if ss_tot > 0.0 {
        1.0 - ss_res / ss_tot
    } else {
        0.0
    }
}

/// Fits `y` on the columns of `x` plus an intercept (named `const`).
/// `names` names the columns of `x`. Returns `None` for a rank-deficient design or
/// too few rows.
pub fn ols(names: &[&str], columns: &[Vec<f64>], y: &[f64]) -> Option<OlsFit> {
    let n = y.len();
    let k = columns.len();
    let p = k + 1;
    if n <= p || columns.iter().any(|c| c.len() != n) {
        return None;
    }
    let design =
        |cols: &[&Vec<f64>]| DMatrix::from_fn(n, cols.len() + 1, |i, j| if j == 0 { 1.0 } else { cols[j - 1][i] });
    let all: Vec<&Vec<f64>> = columns.iter().collect();
    let x = design(&all);
    let yv = DVector::from_column_slice(y);
    let beta = solve(&x, &yv)?;
    let fitted = &x * &beta;
    let resid = &yv - &fitted;
    let rss: f64 = resid.iter().map(|e| e * e).sum();
    let dof = (n - p) as f64;
    let sigma2 = rss / dof;
    let xtx_inv = (x.transpose() * &x).try_inverse()?;
    let tdist = StudentsT::new(0.0, 1.0, dof).ok()?;
    let mut coef_names = vec!["const".to_string()];
    coef_names.extend(names.iter().map(|s| s.to_string()));
    let coefficients = (0..p)
        .map(|j| {
            let se = (sigma2 * xtx_inv[(j, j)]).max(0.0).sqrt();
            let t = if se > 0.0 { beta[j] / se } else { f64::INFINITY };
            let pv = if t.is_finite() {
                2.0 * (1.0 - tdist.cdf(t.abs()))
            } else {
                0.0
            };
            Coefficient {
                name: coef_names[j].clone(),
                estimate: beta[j],
                std_error: se,
                t,
                p: pv,
            }
        })
        .collect();
    let r2 = r_squared(&yv, &fitted);
    let adj_r2 = 1.0 - (1.0 - r2) * (n as f64 - 1.0) / dof;
    let (f, f_p) = if k > 0 && r2 < 1.0 {
        let f = (r2 / k as f64) / ((1.0 - r2) / dof);
        let fp = FisherSnedecor::new(k as f64, dof)
            .map(|d| 1.0 - d.cdf(f))
            .unwrap_or(f64::NAN);
        (f, fp)
    } else {
        (f64::INFINITY, 0.0)
    };

    // Breusch–Pagan (Koenker's n·R² form) on the same regressors.
    let breusch_pagan = if k > 0 {
        let e2 = DVector::from_iterator(n, resid.iter().map(|e| e * e));
        solve(&x, &e2).and_then(|g| {
            let aux_r2 = r_squared(&e2, &(&x * g));
            let lm = n as f64 * aux_r2;
            let p = ChiSquared::new(k as f64).ok().map(|d| 1.0 - d.cdf(lm))?;
            Some(BreuschPagan { lm, df: k, p })
        })
    } else {
        None
    };

    // VIF_j = 1 / (1 − R²_j), R²_j from regressing column j on the others.
    let vif = if k > 1 {
        (0..k)
            .map(|j| {
                let others: Vec<&Vec<f64>> = (0..k).filter(|&i| i != j).map(|i| &columns[i]).collect();
                let xo = design(&others);
                let yj = DVector::from_column_slice(&columns[j]);
                let v = solve(&xo, &yj)
                    .map(|g| 1.0 / (1.0 - r_squared(&yj, &(&xo * g))).max(1e-12))
                    .unwrap_or(f64::INFINITY);
                (names[j].to_string(), v)
            })
            .collect()
    } else {
        Vec::new()
    };

    Some(OlsFit {
        coefficients,
        n,
        r2,
        adj_r2,
        residual_se: sigma2.sqrt(),
        f,
        f_p,
        breusch_pagan,
        vif,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_line_is_recovered() {
        let x: Vec<f64> = (0..10).map(|i| i as f64).collect();
        let y: Vec<f64> = x.iter().map(|v| 3.0 + 2.0 * v).collect();
        let fit = ols(&["x"], &[x], &y).unwrap();
        let b = fit.estimates();
        assert!((b[0] - 3.0).abs() < 1e-9 && (b[1] - 2.0).abs() < 1e-9);
        assert!((fit.r2 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn matches_a_hand_computed_regression() {
        // x = 1..5, y = 2, 4, 5, 4, 5: slope 0.6, intercept 2.2, R² = 0.6,
        // residual SE = sqrt(2.4 / 3), SE(slope) = sqrt(0.8 / 10).
        let fit = ols(&["x"], &[vec![1.0, 2.0, 3.0, 4.0, 5.0]], &[2.0, 4.0, 5.0, 4.0, 5.0]).unwrap();
        let slope = &fit.coefficients[1];
        assert!((slope.estimate - 0.6).abs() < 1e-12);
        assert!((fit.coefficients[0].estimate - 2.2).abs() < 1e-12);
        assert!((fit.r2 - 0.6).abs() < 1e-12);
        assert!((fit.adj_r2 - (1.0 - 0.4 * 4.0 / 3.0)).abs() < 1e-12);
        assert!((fit.residual_se - (0.8f64).sqrt()).abs() < 1e-12);
        assert!((slope.std_error - (0.08f64).sqrt()).abs() < 1e-12);
        // t = 0.6 / 0.2828 = 2.1213 with 3 dof: two-sided p = 0.1240 (tables).
        assert!((slope.t - 2.121320).abs() < 1e-5);
        assert!((slope.p - 0.1240).abs() < 5e-4, "{}", slope.p);
    }

    #[test]
    fn rank_deficient_design_is_refused() {
        let x = vec![1.0, 2.0, 3.0, 4.0];
        assert!(ols(
            &["a", "b"],
            &[x.clone(), x.iter().map(|v| 2.0 * v).collect()],
            &[1.0, 2.0, 3.0, 5.0]
        )
        .is_none());
    }

    #[test]
    fn collinear_regressors_have_large_vif_and_heteroskedasticity_is_detected() {
        // Deterministic pseudo-noise.
        let mut s = 1u64;
        let mut noise = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        let a: Vec<f64> = (0..400).map(|i| i as f64 / 10.0).collect();
        let b: Vec<f64> = a.iter().map(|v| v + 0.05 * noise()).collect();
        let y: Vec<f64> = a.iter().map(|v| 1.0 + v + v * noise()).collect();
        let fit = ols(&["a", "b"], &[a, b], &y).unwrap();
        assert!(fit.vif.iter().all(|(_, v)| *v > 100.0), "{:?}", fit.vif);
        let bp = fit.breusch_pagan.unwrap();
        assert!(bp.p < 0.01, "{bp:?}");
    }
}
