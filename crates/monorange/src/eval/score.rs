//! Scoring estimators on labelled boxes.

use std::sync::Arc;

use super::dataset::Sample;
use super::folds::day_label;
use super::metrics::{Report, Scored};
use crate::distance::DistanceEstimator;
use crate::frame::Detection;

/// A detection standing for a labelled box: score 1, the mapped detector class.
pub fn detection_of(sample: &Sample, class: &'static str) -> Detection {
    Detection {
        bbox: sample.bbox,
        score: 1.0,
        class_id: 0,
        class_name: Arc::from(class),
    }
}

/// |estimated − true| position right of the axis, metres, where both are known.
pub fn lateral_error_m(
    sample: &Sample,
    detection: &Detection,
    estimate: Option<&crate::frame::Distance>,
    camera: &crate::camera::Camera,
) -> Option<f64> {
    let x_m = sample.x_m?;
    let estimated = crate::road::bearing(camera, detection).position(estimate?);
    Some((estimated.x_m - x_m).abs())
}

/// Scores `estimator` on every sample of a detector class, each with its own camera.
/// Samples of unscored classes (KITTI's Tram and Misc) are left out.
pub fn score(estimator: &dyn DistanceEstimator, samples: &[&Sample]) -> Report {
    let items: Vec<Scored> = samples
        .iter()
        .filter_map(|s| {
            let class = s.class?;
            let detection = detection_of(s, class);
            let estimate = estimator.estimate(&detection, &s.camera);
            Some(Scored {
                frame: s.frame.clone(),
                day: Some(day_label(&s.camera)),
                bbox: s.bbox,
                sigma_m: estimate.as_ref().and_then(|d| d.sigma_m),
                class: s.dataset_class.clone(),
                truth_m: s.distance_m,
                estimate_m: estimate.as_ref().map(|d| d.meters),
                clean: s.is_clean(),
                lateral_error_m: lateral_error_m(s, &detection, estimate.as_ref(), &s.camera),
            })
        })
        .collect();
    Report::of(items)
}
