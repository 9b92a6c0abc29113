//! Regression of distance on box height and width: the first seed paper's family
//! (linear, with the height x width interaction term, power laws) plus an inverse
//! form that is triangle similarity with fitted constants.
//!
//! A model is fitted in the pixels of one camera. To apply it to another camera the
//! box is converted to the size it would have through the model's lens,
//! `size_model = size_px x focal_px(model) / focal_px(camera)`.

use serde::{Deserialize, Serialize};

use super::{Distance, DistanceEstimator};
use crate::camera::Camera;
use crate::frame::{Detection, DistanceMethod};

named_enum! {
    /// The functional forms `monorange fit` knows. `h` and `w` are box height and
    /// width in the model's pixels.
    pub enum RegressionForm("regression form") {
        /// d = b0 + b1 h + b2 w  (Table I, models 1 to 3)
        Linear = "linear",
        /// d = b0 + b1 h + b2 w + b3 h w  (equation 2; Table I, models 4 to 6)
        Interaction = "interaction",
        /// ln d = b0 + b1 ln h, i.e. d = e^b0 h^b1  (the paper's height approach)
        HeightPower = "height-power",
        /// ln d = b0 + b1 ln w  (the paper's width approach)
        WidthPower = "width-power",
        /// d = b0 + b1 / h + b2 / w  (triangle similarity on both sizes, constants fitted)
        Inverse = "inverse",
    }
}

impl RegressionForm {
    /// The equation, for tables.
    pub fn equation(&self) -> &'static str {
        match self {
            RegressionForm::Linear => "d = b0 + b1 h + b2 w",
            RegressionForm::Interaction => "d = b0 + b1 h + b2 w + b3 h w",
            RegressionForm::HeightPower => "ln d = b0 + b1 ln h",
            RegressionForm::WidthPower => "ln d = b0 + b1 ln w",
            RegressionForm::Inverse => "d = b0 + b1/h + b2/w",
        }
    }

    /// Names of the regressors (without the intercept).
    pub fn regressor_names(&self) -> &'static [&'static str] {
        match self {
            RegressionForm::Linear => &["height", "width"],
            RegressionForm::Interaction => &["height", "width", "height*width"],
            RegressionForm::HeightPower => &["ln(height)"],
            RegressionForm::WidthPower => &["ln(width)"],
            RegressionForm::Inverse => &["1/height", "1/width"],
        }
    }

    /// Regressor values for one box.
    pub fn regressors(&self, h: f64, w: f64) -> Vec<f64> {
        match self {
            RegressionForm::Linear => vec![h, w],
            RegressionForm::Interaction => vec![h, w, h * w],
            RegressionForm::HeightPower => vec![h.ln()],
            RegressionForm::WidthPower => vec![w.ln()],
            RegressionForm::Inverse => vec![1.0 / h, 1.0 / w],
        }
    }

    /// Whether the response is ln d rather than d.
    pub fn log_response(&self) -> bool {
        matches!(self, RegressionForm::HeightPower | RegressionForm::WidthPower)
    }

    /// The model's distance, in its own unit.
    pub fn predict(&self, coefficients: &[f64], h: f64, w: f64) -> f64 {
        let x = self.regressors(h, w);
        let lin = coefficients.first().copied().unwrap_or(0.0)
            + x.iter()
                .zip(coefficients.iter().skip(1))
                .map(|(a, b)| a * b)
                .sum::<f64>();
        if self.log_response() {
            lin.exp()
        } else {
            lin
        }
    }
}

/// A fitted (or printed) regression model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RegressionModel {
    /// The model's name in reports.
    pub name: String,
    /// The functional form.
    pub form: RegressionForm,
    /// Intercept first, then one per regressor.
    pub coefficients: Vec<f64>,
    /// Focal length of the pixels the model was fitted in.
    pub focal_px: f64,
    /// Metres per unit of the model's distance (0.01 for centimetres).
    pub meters_per_unit: f64,
    /// Detector classes the model applies to.
    pub classes: Vec<String>,
    /// Residual standard error in metres, where known.
    #[serde(default)]
    pub residual_se_m: Option<f64>,
}

/// Focal length of the first paper's camera in its own pixels: a 29 mm-equivalent
/// lens (36 mm film width) on a 4032-pixel-wide 12 MP sensor.
pub const PAPER_FOCAL_PX: f64 = 4032.0 * 29.0 / 36.0;

impl RegressionModel {
    /// A model printed in the first seed paper: box sizes in pixels of its 12 MP
    /// photos, distance in centimetres (the paper prints no units; these are the ones
    /// its coefficients fit), cars only.
    fn paper(name: &str, form: RegressionForm, coefficients: Vec<f64>) -> Self {
        RegressionModel {
            name: name.to_string(),
            form,
            coefficients,
            focal_px: PAPER_FOCAL_PX,
            meters_per_unit: 0.01,
            classes: vec!["car".into()],
            residual_se_m: None,
        }
    }

    /// The six models of the paper's Table I, as printed. Model 6 is equation (2).
    /// Model 3 is printed as `0.72318(510160 w + 0.983821) + 0.1863(72085.6 h +
    /// 0.691721) + 159.7768` and is expanded here into its linear coefficients.
    pub fn paper_table1(model: u8) -> Option<Self> {
        use RegressionForm::{Interaction, Linear};
        let name = format!("paper-t1-m{model}");
        Some(match model {
            1 => Self::paper(&name, Linear, vec![1618.83, -0.5369597, -0.2773714]),
            2 => Self::paper(&name, Linear, vec![1546.7, -0.634, -0.0801]),
            3 => Self::paper(
                &name,
                Linear,
                vec![
                    0.72318 * 0.983821 + 0.1863 * 0.691721 + 159.7768,
                    0.1863 * 72085.6,
                    0.72318 * 510160.0,
                ],
            ),
            4 => Self::paper(&name, Interaction, vec![2048.0, -1.312, -0.6160, 0.000490]),
            5 => Self::paper(&name, Interaction, vec![1951.751, -1.106, -0.4893, 0.00032]),
            6 => Self::paper(&name, Interaction, vec![2021.256, -1.276714, -0.6042361, 0.0004751]),
            _ => return None,
        })
    }

    /// Equation (2) of the paper: Table I's model 6.
    pub fn paper_equation_2() -> Self {
        let mut m =
            Self::paper_table1(6).unwrap_or_else(|| Self::paper("paper-eq2", RegressionForm::Interaction, vec![]));
        m.name = "paper-eq2".into();
        m
    }

    /// Box height and width converted to the model's pixels.
    pub fn model_pixels(&self, det: &Detection, camera: &Camera) -> (f64, f64) {
        (
            det.bbox.height_px() as f64 * self.focal_px / camera.fy,
            det.bbox.width_px() as f64 * self.focal_px / camera.fx,
        )
    }
}

impl DistanceEstimator for RegressionModel {
    fn name(&self) -> &str {
        &self.name
    }

    fn estimate(&self, det: &Detection, camera: &Camera) -> Option<Distance> {
        if !self.classes.iter().any(|c| c == &*det.class_name) {
            return None;
        }
        let (h, w) = self.model_pixels(det, camera);
        if h <= 0.0 || w <= 0.0 {
            return None;
        }
        let meters = self.form.predict(&self.coefficients, h, w) * self.meters_per_unit;
        (meters.is_finite() && meters > 0.0).then_some(Distance {
            meters,
            sigma_m: self.residual_se_m,
            method: DistanceMethod::Regression,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::BBox;
    use std::sync::Arc;

    fn eval(model: &RegressionModel, h: f64, w: f64) -> f64 {
        model.form.predict(&model.coefficients, h, w)
    }

    #[test]
    fn equation_2_reproduces_the_printed_coefficients() {
        let m = RegressionModel::paper_equation_2();
        assert_eq!(eval(&m, 0.0, 0.0), 2021.256);
        assert!((eval(&m, 1.0, 0.0) - (2021.256 - 1.276714)).abs() < 1e-9);
        assert!((eval(&m, 0.0, 1.0) - (2021.256 - 0.6042361)).abs() < 1e-9);
        let interaction = eval(&m, 1.0, 1.0) - eval(&m, 1.0, 0.0) - eval(&m, 0.0, 1.0) + eval(&m, 0.0, 0.0);
        assert!((interaction - 0.0004751).abs() < 1e-12);
        // 2021.256 - 1.276714*1000 - 0.6042361*1500 + 0.0004751*1000*1500
        assert!((eval(&m, 1000.0, 1500.0) - 550.83785).abs() < 1e-9);
    }

    #[test]
    fn table_1_presets_reproduce_the_printed_numbers() {
        let at = |k: u8, h: f64, w: f64| eval(&RegressionModel::paper_table1(k).unwrap(), h, w);
        assert!((at(1, 100.0, 200.0) - (1618.83 - 53.69597 - 55.47428)).abs() < 1e-9);
        assert!((at(2, 100.0, 200.0) - (1546.7 - 63.4 - 16.02)).abs() < 1e-9);
        let m3 = 0.72318 * (510160.0 * 0.01 + 0.983821) + 0.1863 * (72085.6 * 0.02 + 0.691721) + 159.7768;
        assert!((at(3, 0.02, 0.01) - m3).abs() < 1e-9);
        assert!((at(4, 100.0, 200.0) - (2048.0 - 131.2 - 123.2 + 9.8)).abs() < 1e-9);
        assert!((at(5, 100.0, 200.0) - (1951.751 - 110.6 - 97.86 + 6.4)).abs() < 1e-9);
        assert!((at(6, 100.0, 200.0) - (2021.256 - 127.6714 - 120.84722 + 9.502)).abs() < 1e-9);
        assert!(RegressionModel::paper_table1(7).is_none());
    }

    #[test]
    fn paper_models_take_boxes_through_the_paper_lens() {
        let m = RegressionModel::paper_equation_2();
        let cam = Camera::from_hfov(4032, 3024, 2.0 * (18.0f64 / 29.0).atan().to_degrees()).unwrap();
        assert!((cam.fx - PAPER_FOCAL_PX).abs() < 1e-6);
        let det = Detection {
            bbox: BBox::new(0.0, 0.0, 1500.0, 1000.0),
            score: 1.0,
            class_id: 2,
            class_name: Arc::from("car"),
        };
        let d = m.estimate(&det, &cam).unwrap();
        assert!((d.meters - 5.5083785).abs() < 1e-3, "{d:?}");
        let person = Detection {
            class_name: Arc::from("person"),
            ..det
        };
        assert!(m.estimate(&person, &cam).is_none());
    }
}
