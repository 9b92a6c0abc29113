//! Scoring distance estimators: on labelled boxes (a CSV), or end to end on labelled
//! photos (a KITTI-layout folder), where the detector's own boxes are matched to the
//! labels and scored.

use std::collections::BTreeMap;
use std::path::PathBuf;

use crate::distance::{DistanceEstimator, EstimatorSpec};
use crate::error::{Error, Result};
use crate::eval::dataset::Sample;
use crate::eval::folds::{select, Fold};
use crate::eval::labelled_images::read_dir;
use crate::eval::metrics::Report;
use crate::eval::photos::{evaluate_photos, Recall};
use crate::eval::report::{estimator_tables, recall_table};
use crate::eval::score::score;
use crate::eval::self_calibrate::{self_calibrated, LABEL_CAR_HEIGHT_M};
use crate::pipeline::{load_detector, Plan};
use crate::settings::Settings;

/// What to score, on what.
#[derive(Debug, Clone)]
pub struct EvalRequest {
    /// A CSV of boxes with true distances, or a KITTI-layout folder of labelled photos.
    pub dataset: PathBuf,
    /// The estimators, side by side.
    pub estimators: Vec<EstimatorSpec>,
    /// A camera file for CSV rows without intrinsics.
    pub camera: Option<PathBuf>,
    /// Score only this fold (the one `fit` with the same fold left out).
    pub fold: Option<Fold>,
    /// IoU a detection needs with a label to be matched to it (photo folders).
    pub min_iou: f32,
    /// CSVs: each calibration's mount height and pitch from its own car boxes.
    pub self_calibrate: bool,
}

/// The figures of an evaluation.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// The estimators' names, in the order asked.
    pub names: Vec<String>,
    /// One report per estimator, in the same order.
    pub reports: Vec<Report>,
    /// Photo folders: how many labels of each class the detector found.
    pub recall: Option<BTreeMap<String, Recall>>,
    /// Rows (CSVs) or photos scored.
    pub scored: usize,
    /// What the reader should know: rows skipped, what self-calibration found.
    pub notes: Vec<String>,
}

/// Scores the request's estimators (with the class sizes of `settings`) on its
/// dataset; photo folders are detected with the detector of `settings`.
pub fn evaluate(settings: &Settings, request: &EvalRequest) -> Result<Evaluation> {
    let sizes = settings.distance.class_sizes();
    let estimators: Vec<Box<dyn DistanceEstimator>> = request
        .estimators
        .iter()
        .map(|spec| spec.build(&sizes))
        .collect::<Result<_>>()?;
    let names = request.estimators.iter().map(ToString::to_string).collect();
    let path = &request.dataset;
    let mut notes = Vec::new();
    let (reports, recall, scored) = if path.is_dir() {
        let photos = read_dir(path)?;
        let photos = select(&photos, request.fold, true);
        if photos.is_empty() {
            return Err(Error::TooLittleData(format!(
                "{}: no photos in the fold",
                path.display()
            )));
        }
        let mut detector = load_detector(&settings.detector, &Plan::for_detector(settings).detector)?;
        let merge = settings.detector.merge_riders;
        let e = evaluate_photos(&mut detector, &photos, &estimators, request.min_iou, merge)?;
        (e.reports, Some(e.recall), e.photos)
    } else {
        let dataset = super::load_dataset(path, request.camera.as_deref())?;
        notes.extend(dataset.skipped_summary());
        let selected = select(&dataset.samples, request.fold, true);
        if selected.is_empty() {
            return Err(Error::TooLittleData(format!("{}: no rows to score", path.display())));
        }
        let calibrated = request.self_calibrate.then(|| {
            let (samples, found) = self_calibrated(&selected, LABEL_CAR_HEIGHT_M);
            notes.extend(found);
            samples
        });
        let samples: Vec<&Sample> = match &calibrated {
            Some(owned) => owned.iter().collect(),
            None => selected,
        };
        let reports = estimators.iter().map(|e| score(e.as_ref(), &samples)).collect();
        (reports, None, samples.len())
    };
    Ok(Evaluation {
        names,
        reports,
        recall,
        scored,
        notes,
    })
}

impl Evaluation {
    /// The figures as the JSON of `eval --json`: the dataset, the fold, each
    /// estimator's report by name, and for photo folders the detection's recall at
    /// `conf`, the detector's threshold.
    pub fn to_json(&self, request: &EvalRequest, conf: f64) -> serde_json::Value {
        let by_name: BTreeMap<&String, &Report> = self.names.iter().zip(&self.reports).collect();
        let fold = request.fold;
        let mut json = serde_json::json!({
            "dataset": request.dataset.display().to_string(),
            "fold": fold.map(|f| format!("{}/{}", f.k, f.n)),
            "group_by": fold.map(|f| f.group),
            "estimators": by_name,
        });
        if let Some(recall) = &self.recall {
            json["detection"] = serde_json::json!({ "min_iou": request.min_iou, "conf": conf, "by_class": recall });
        }
        json
    }

    /// The figures as text tables: what was scored, the recall of photo folders, and
    /// each estimator's errors by class and distance band.
    pub fn to_text(&self, request: &EvalRequest) -> String {
        let fold_note = request
            .fold
            .map(|f| format!(" (fold {}/{} by {})", f.k, f.n, f.group))
            .unwrap_or_default();
        let name = request.dataset.display();
        let mut out = match &self.recall {
            None => format!("{name}: {} rows scored{fold_note}\n", self.scored),
            Some(recall) => format!(
                "{name}: {} photos{fold_note}; distances scored on detector boxes matched at IoU >= {}\n\n{}",
                self.scored,
                request.min_iou,
                recall_table(recall)
            ),
        };
        out.push_str(&estimator_tables(&self.names, &self.reports));
        out
    }
}
