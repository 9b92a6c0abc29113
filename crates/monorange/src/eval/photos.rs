//! End-to-end evaluation on labelled photos: detect, match the detector's boxes to
//! the labels one-to-one, and score each estimator on the matched detector boxes
//! (not the labels' boxes: detector boxes are tighter, and that is what users get).

use std::collections::BTreeMap;

use serde::Serialize;

use super::dataset::Sample;
use super::folds::day_label;
use super::labelled_images::LabelledImage;
use super::metrics::{Report, Scored};
use super::score::lateral_error_m;
use crate::detect::Detector;
use crate::distance::DistanceEstimator;
use crate::error::Result;
use crate::geometry::match_boxes;
use crate::source::{FrameSource, ImageFiles};

/// How many labelled objects of a class the detector found.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Recall {
    /// Labels of the class.
    pub labelled: usize,
    /// Labels matched by a detection.
    pub matched: usize,
    /// Labels that are not truncated, not occluded and at least 25 px tall.
    pub clear_labelled: usize,
    /// Clear labels matched by a detection.
    pub clear_matched: usize,
}

/// Labels a detector should find: fully visible and at least this tall.
pub const CLEAR_MIN_HEIGHT_PX: f32 = 25.0;

fn is_clear(s: &Sample) -> bool {
    s.is_clean() && s.bbox.height_px() >= CLEAR_MIN_HEIGHT_PX
}

/// What an end-to-end evaluation found.
#[derive(Debug, Clone)]
pub struct PhotoEvaluation {
    /// One report per estimator, in the order given.
    pub reports: Vec<Report>,
    /// By the dataset's class names.
    pub recall: BTreeMap<String, Recall>,
    pub photos: usize,
}

/// Detects on every photo (riders merged with their machines when `merge_riders`),
/// matches detections to labels at `min_iou`, and scores every estimator on the
/// matched detections.
pub fn evaluate_photos(
    detector: &mut dyn Detector,
    photos: &[&LabelledImage],
    estimators: &[Box<dyn DistanceEstimator>],
    min_iou: f32,
    merge_riders: bool,
) -> Result<PhotoEvaluation> {
    let mut scored: Vec<Vec<Scored>> = vec![Vec::new(); estimators.len()];
    let mut recall: BTreeMap<String, Recall> = BTreeMap::new();
    for photo in photos {
        let Some(frame) = ImageFiles::new(vec![photo.image.clone()]).next_frame()? else {
            continue;
        };
        let camera = photo.camera_for(frame.width(), frame.height());
        let detections = detector.detect(&frame)?;
        let detections = match merge_riders {
            true => crate::detect::merge_riders(detections),
            false => detections,
        };
        let det_boxes: Vec<_> = detections.iter().map(|d| d.bbox).collect();
        let label_boxes: Vec<_> = photo.labels.iter().map(|s| s.bbox).collect();
        let matches = match_boxes(&det_boxes, &label_boxes, min_iou);
        for (l, label) in photo.labels.iter().enumerate() {
            let r = recall.entry(label.dataset_class.clone()).or_default();
            let found = matches.iter().find(|(_, ml)| *ml == l);
            r.labelled += 1;
            r.matched += found.is_some() as usize;
            if is_clear(label) {
                r.clear_labelled += 1;
                r.clear_matched += found.is_some() as usize;
            }
            let (Some(&(d, _)), Some(_)) = (found, label.class) else {
                continue;
            };
            for (e, estimator) in estimators.iter().enumerate() {
                let estimate = estimator.estimate(&detections[d], &camera);
                scored[e].push(Scored {
                    frame: label.frame.clone(),
                    day: Some(day_label(&camera)),
                    bbox: detections[d].bbox,
                    sigma_m: estimate.as_ref().and_then(|x| x.sigma_m),
                    class: label.dataset_class.clone(),
                    truth_m: label.distance_m,
                    estimate_m: estimate.as_ref().map(|x| x.meters),
                    clean: label.is_clean(),
                    lateral_error_m: lateral_error_m(label, &detections[d], estimate.as_ref(), &camera),
                });
            }
        }
    }
    Ok(PhotoEvaluation {
        reports: scored.into_iter().map(Report::of).collect(),
        recall,
        photos: photos.len(),
    })
}
