//! Fitting the regression forms to labelled boxes.

use crate::distance::regression::{RegressionForm, RegressionModel};
use crate::eval::dataset::Sample;
use crate::fit::ols::{ols, OlsFit};

/// The rows a form was fitted on, for the residual plots: each regressor's values,
/// the response (distance, or ln distance for the power forms) and the fitted values.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    /// A column per regressor, in the form's order.
    pub columns: Vec<Vec<f64>>,
    pub response: Vec<f64>,
    pub fitted: Vec<f64>,
}

impl Design {
    /// Response minus fitted value, row by row.
    pub fn residuals(&self) -> Vec<f64> {
        self.response.iter().zip(&self.fitted).map(|(y, f)| y - f).collect()
    }
}

/// A form, its fit and the rows it was fitted on.
#[derive(Debug, Clone)]
pub struct FormFit {
    pub form: RegressionForm,
    pub model: RegressionModel,
    pub fit: OlsFit,
    pub design: Design,
}

/// Fits `form` to the samples of `classes`, keeping the rows. Box sizes are taken
/// in pixels of the samples' median focal length (all of KITTI's are within 2 % of
/// 721.5 px). `None` when fewer rows than coefficients remain or the design is
/// degenerate.
pub fn fit_form(form: RegressionForm, samples: &[&Sample], classes: &[String]) -> Option<FormFit> {
    let rows: Vec<&&Sample> = samples
        .iter()
        .filter(|s| s.class.is_some_and(|c| classes.iter().any(|k| k == c)))
        .collect();
    if rows.is_empty() {
        return None;
    }
    let mut focals: Vec<f64> = rows.iter().map(|s| s.camera.fy).collect();
    focals.sort_by(f64::total_cmp);
    let focal_px = focals[focals.len() / 2];
    let k = form.regressor_names().len();
    let mut columns = vec![Vec::with_capacity(rows.len()); k];
    let mut y = Vec::with_capacity(rows.len());
    for s in &rows {
        let h = s.bbox.height_px() as f64 * focal_px / s.camera.fy;
        let w = s.bbox.width_px() as f64 * focal_px / s.camera.fx;
        for (col, v) in columns.iter_mut().zip(form.regressors(h, w)) {
            col.push(v);
        }
        y.push(if form.log_response() {
            s.distance_m.ln()
        } else {
            s.distance_m
        });
    }
    let fit = ols(form.regressor_names(), &columns, &y)?;
    let b = fit.estimates();
    let fitted = (0..y.len())
        .map(|i| b[0] + columns.iter().zip(&b[1..]).map(|(c, bj)| c[i] * bj).sum::<f64>())
        .collect();
    let model = RegressionModel {
        name: format!("fit-{}", form.as_str()),
        form,
        coefficients: fit.estimates(),
        focal_px,
        meters_per_unit: 1.0,
        classes: classes.to_vec(),
        residual_se_m: (!form.log_response()).then_some(fit.residual_se),
    };
    let design = Design {
        columns,
        response: y,
        fitted,
    };
    Some(FormFit {
        form,
        model,
        fit,
        design,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Camera;
    use crate::geometry::BBox;

    /// Seeded generator of boxes whose distance follows a known interaction model.
    fn synthetic(n: usize, b: [f64; 4], noise_m: f64, seed: u64) -> Vec<Sample> {
        let mut s = seed;
        let mut uniform = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let camera = Camera::from_hfov(1242, 375, 81.0).unwrap();
        (0..n)
            .map(|i| {
                let h = 20.0 + 150.0 * uniform();
                let w = h * (0.8 + 1.5 * uniform());
                // Box-Muller for Gaussian noise.
                let g = (-2.0 * uniform().max(1e-12).ln()).sqrt() * (2.0 * std::f64::consts::PI * uniform()).cos();
                let d = b[0] + b[1] * h + b[2] * w + b[3] * h * w + noise_m * g;
                let bbox = BBox::new(100.0, 100.0, 100.0 + w as f32, 100.0 + h as f32);
                Sample {
                    frame: Some(format!("{i:06}")),
                    ..Sample::car(i + 2, bbox, d, &camera)
                }
            })
            .collect()
    }

    #[test]
    fn recovers_known_coefficients_within_their_standard_errors() {
        let truth = [60.0, -0.2, -0.05, 0.0004];
        let samples = synthetic(2000, truth, 0.5, 42);
        let refs: Vec<&Sample> = samples.iter().collect();
        let FormFit { model, fit, design, .. } = fit_form(RegressionForm::Interaction, &refs, &["car".into()]).unwrap();
        for (c, t) in fit.coefficients.iter().zip(truth) {
            assert!(
                (c.estimate - t).abs() < 3.0 * c.std_error,
                "{} = {} ± {}, truth {t}",
                c.name,
                c.estimate,
                c.std_error
            );
        }
        assert!((fit.residual_se - 0.5).abs() < 0.05);
        assert_eq!(model.meters_per_unit, 1.0);
        // The rows kept for the plots: their residuals are the fit's.
        let r = design.residuals();
        let se = (r.iter().map(|e| e * e).sum::<f64>() / (r.len() - 4) as f64).sqrt();
        assert!((se - fit.residual_se).abs() < 1e-9, "{se} against {}", fit.residual_se);
        assert_eq!(design.columns.len(), 3);
        // Applied through the estimator, it reproduces the generating equation.
        let s = &samples[0];
        let (h, w) = (s.bbox.height_px() as f64, s.bbox.width_px() as f64);
        let expected = truth[0] + truth[1] * h + truth[2] * w + truth[3] * h * w;
        assert!((model.form.predict(&model.coefficients, h, w) - expected).abs() < 0.2);
    }

    #[test]
    fn power_form_fits_in_logs() {
        // d = 1000 / h exactly: ln d = ln 1000 - ln h.
        let camera = Camera::from_hfov(1242, 375, 81.0).unwrap();
        let samples: Vec<Sample> = (0..50)
            .map(|i| {
                let h = 20.0 + i as f64 * 3.0;
                Sample::car(i + 2, BBox::new(0.0, 0.0, 50.0, h as f32), 1000.0 / h, &camera)
            })
            .collect();
        let refs: Vec<&Sample> = samples.iter().collect();
        let fit = fit_form(RegressionForm::HeightPower, &refs, &["car".into()])
            .unwrap()
            .fit;
        let b = fit.estimates();
        assert!((b[0] - 1000f64.ln()).abs() < 1e-4 && (b[1] + 1.0).abs() < 1e-4, "{b:?}");
    }
}
