//! Scoring estimators on labelled boxes.

use std::sync::Arc;

use super::dataset::Sample;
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

/// Scores `estimator` on every sample of a detector class, each with its own camera.
/// Samples of unscored classes (KITTI's Tram and Misc) are left out.
pub fn score(estimator: &dyn DistanceEstimator, samples: &[&Sample]) -> Report {
    let items: Vec<Scored> = samples
        .iter()
        .filter_map(|s| {
            let class = s.class?;
            let estimate_m = estimator.estimate(&detection_of(s, class), &s.camera).map(|d| d.meters);
            Some(Scored {
                class: s.dataset_class.clone(),
                truth_m: s.distance_m,
                estimate_m,
                clean: s.is_clean(),
            })
        })
        .collect();
    Report::of(&items)
}
