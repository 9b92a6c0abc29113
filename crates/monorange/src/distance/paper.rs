//! The first seed paper's equation (2), exactly as printed:
//!
//! `Distance = 2021.256 − 1.276714·height − 0.6042361·width + 0.0004751·height·width`
//!
//! It was fitted with STATA on about a hundred photos of cars from one phone camera
//! (29 mm-equivalent lens, 12 MP). The paper does not print its units; the sizes of
//! its coefficients fit box sizes in pixels of the 4032 x 3024 photos and a distance
//! in centimetres (its figures show 0.75 m to 4 m). To apply it to another camera we
//! convert the box to the size it would have through the paper's lens,
//! `size_paper = size_px x PAPER_FOCAL_PX / focal_px`, and read the result as
//! centimetres. The fit covers cars a few metres away; where the equation gives zero
//! or less (boxes outside its data) there is no estimate.

use super::{Distance, DistanceEstimator};
use crate::camera::Camera;
use crate::detect::Detection;

/// Focal length of the paper's camera in its own pixels: 29 mm-equivalent lens
/// (36 mm film width) on a 4032-pixel-wide sensor.
pub const PAPER_FOCAL_PX: f64 = 4032.0 * 29.0 / 36.0;

/// Evaluates equation (2) on box sizes in the paper's pixels; the result is in the
/// paper's unit (centimetres).
pub fn equation_2(height_px: f64, width_px: f64) -> f64 {
    2021.256 - 1.276714 * height_px - 0.6042361 * width_px + 0.0004751 * height_px * width_px
}

/// Equation (2) as an estimator for cars.
#[derive(Debug, Clone, Copy, Default)]
pub struct PaperEquation2;

impl DistanceEstimator for PaperEquation2 {
    fn name(&self) -> &str {
        "paper-eq2"
    }

    fn estimate(&self, det: &Detection, camera: &Camera) -> Option<Distance> {
        if &*det.class_name != "car" {
            return None;
        }
        let h = det.bbox.height_px() as f64 * PAPER_FOCAL_PX / camera.fy;
        let w = det.bbox.width_px() as f64 * PAPER_FOCAL_PX / camera.fx;
        let cm = equation_2(h, w);
        (cm > 0.0).then(|| Distance {
            meters: cm / 100.0,
            sigma_m: None,
            method: "paper-eq2",
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equation_matches_the_printed_coefficients() {
        assert_eq!(equation_2(0.0, 0.0), 2021.256);
        // Each coefficient read back through finite differences.
        assert!((equation_2(1.0, 0.0) - 2021.256 + 1.276714).abs() < 1e-9);
        assert!((equation_2(0.0, 1.0) - 2021.256 + 0.6042361).abs() < 1e-9);
        let interaction = equation_2(1.0, 1.0) - equation_2(1.0, 0.0) - equation_2(0.0, 1.0) + equation_2(0.0, 0.0);
        assert!((interaction - 0.0004751).abs() < 1e-12);
        // A 1000 x 1500 px box: 2021.256 - 1276.714 - 906.35415 + 712.65 = 550.83785
        assert!((equation_2(1000.0, 1500.0) - 550.83785).abs() < 1e-9);
    }
}
