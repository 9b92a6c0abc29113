//! Training the learned estimator from labelled boxes.

use std::collections::BTreeMap;

use forust_ml::objective::ObjectiveType;
use forust_ml::{GradientBooster, Matrix};

use super::augment::Jitter;
use crate::distance::learned::{
    anchor_sizes, features, sigma_band, touches_a_border, FeatureMask, FeatureRow, LearnedEstimator, LearnedModel,
    SliceSigmas, FEATURE_NAMES, N_FEATURES, RIG_SPECIFIC_FEATURES, SCALE_VARIANT_FEATURES,
};
use crate::distance::trees::{CompactTree, TreeEnsemble, LEAF};
use crate::error::{Error, Result};
use crate::eval::dataset::{fold_of, Sample};
use crate::eval::folds::calibration_key;
use crate::stats::Rng;

/// Booster settings. The defaults (50 trees of depth 5 at rate 0.3) are small on
/// purpose: larger ensembles scored no better held out by drive or by recording day,
/// at several times the cost a box, because the features' constraints, not the trees'
/// capacity, set the error (the book's accuracy results have the comparison).
#[derive(Debug, Clone)]
pub struct LearnParams {
    /// Boosting rounds.
    pub iterations: usize,
    /// Learning rate.
    pub learning_rate: f32,
    /// Tree depth.
    pub max_depth: usize,
    /// Seed of the jitter and the held-out split.
    pub seed: u64,
    /// Detector-like jittered copies added per labelled box (0: label boxes only).
    pub augment_copies: usize,
    /// How the jittered copies move the edges.
    pub jitter: Jitter,
    /// Features to train without (default: `RIG_SPECIFIC_FEATURES`).
    pub leave_out: Vec<String>,
    /// Features to train without for boxes clear of the frame's edges (default:
    /// `SCALE_VARIANT_FEATURES`).
    pub leave_out_when_whole: Vec<String>,
    /// Constrain the trees so that, other things equal, a taller box is never
    /// farther (see `monotone_size_constraints`).
    pub monotone_size: bool,
    /// Whether the model combines its trees with the ground-contact cue.
    pub ground_cue: bool,
}

impl Default for LearnParams {
    fn default() -> Self {
        LearnParams {
            iterations: 50,
            learning_rate: 0.3,
            max_depth: 5,
            seed: 7,
            augment_copies: 3,
            jitter: Jitter::default(),
            leave_out: RIG_SPECIFIC_FEATURES.iter().map(|s| s.to_string()).collect(),
            leave_out_when_whole: SCALE_VARIANT_FEATURES.iter().map(|s| s.to_string()).collect(),
            monotone_size: true,
            ground_cue: true,
        }
    }
}

impl LearnParams {
    /// The trainer as before the transfer work: with the boxes' vertical positions
    /// (which encode one rig's pitch and height) and without the monotonic size
    /// constraint.
    pub fn with_rig_position(mut self) -> Self {
        self.leave_out.clear();
        self.leave_out_when_whole.clear();
        self.monotone_size = false;
        self
    }
}

struct Table {
    rows: Vec<FeatureRow>,
    target: Vec<f64>,
    classes: Vec<&'static str>,
    frames: Vec<String>,
    calibrations: Vec<(i64, i64, i64)>,
    truth_m: Vec<f64>,
}

fn table(samples: &[&Sample], params: &LearnParams) -> Table {
    let anchors = anchor_sizes();
    let mut t = Table {
        rows: Vec::new(),
        target: Vec::new(),
        classes: Vec::new(),
        frames: Vec::new(),
        calibrations: Vec::new(),
        truth_m: Vec::new(),
    };
    let mut rng = Rng::new(params.seed);
    for s in samples {
        let Some(class) = s.class else { continue };
        for copy in 0..=params.augment_copies {
            let bbox = match copy {
                0 => s.bbox,
                _ => params.jitter.apply(
                    &s.bbox,
                    s.occluded.unwrap_or(0),
                    (s.camera.width, s.camera.height),
                    &mut rng,
                ),
            };
            let Some(row) = features(&bbox, class, &s.camera, &anchors) else {
                continue;
            };
            t.target.push(s.distance_m.ln() - row[0]);
            t.rows.push(row);
            t.classes.push(class);
            t.frames.push(s.frame.clone().unwrap_or_else(|| s.line.to_string()));
            t.calibrations.push(calibration_key(&s.camera));
            t.truth_m.push(s.distance_m);
        }
    }
    t
}

/// The trained booster in the compact form the estimator reads.
fn compact(booster: &GradientBooster) -> TreeEnsemble {
    let trees = booster
        .trees
        .iter()
        .map(|t| {
            let n = t.nodes.len();
            let mut c = CompactTree {
                feature: Vec::with_capacity(n),
                threshold: Vec::with_capacity(n),
                left: Vec::with_capacity(n),
                right: Vec::with_capacity(n),
                missing: Vec::with_capacity(n),
                value: Vec::with_capacity(n),
            };
            for node in &t.nodes {
                c.feature
                    .push(if node.is_leaf { LEAF } else { node.split_feature as u16 });
                c.threshold.push(if node.is_leaf { 0.0 } else { node.split_value });
                c.left.push(node.left_child as u32);
                c.right.push(node.right_child as u32);
                c.missing.push(node.missing_node as u32);
                c.value.push(node.weight_value);
            }
            c
        })
        .collect();
    TreeEnsemble {
        base_score: booster.base_score,
        trees,
    }
}

/// The prediction is ln(pinhole) + trees, and the pinhole term already falls as the
/// box grows; the trees may not undo that: they may only rise with the pinhole
/// estimate (feature 0) and fall with the height (1). With the features that move
/// when a box is scaled about its bottom left out (`SCALE_VARIANT_FEATURES`), and the
/// aspect unchanged by the scaling: a box of a class scaled up is never farther.
fn monotone_size_constraints() -> forust_ml::constraints::ConstraintMap {
    use forust_ml::constraints::Constraint;
    [(0, Constraint::Positive), (1, Constraint::Negative)]
        .into_iter()
        .collect()
}

fn fit_booster(rows: &[FeatureRow], target: &[f64], params: &LearnParams) -> Result<TreeEnsemble> {
    let n = rows.len();
    let mut data = Vec::with_capacity(n * N_FEATURES);
    for c in 0..N_FEATURES {
        data.extend(rows.iter().map(|r| r[c]));
    }
    let mut booster = GradientBooster::default()
        .set_objective_type(ObjectiveType::SquaredLoss)
        .set_initialize_base_score(true)
        .set_iterations(params.iterations)
        .set_learning_rate(params.learning_rate)
        .set_max_depth(params.max_depth)
        .set_seed(params.seed)
        .set_parallel(true)
        .set_monotone_constraints(params.monotone_size.then(monotone_size_constraints));
    booster
        .fit_unweighted(&Matrix::new(&data, n, N_FEATURES), target, None)
        .map_err(|e| Error::InvalidArgument(format!("training failed: {e}")))?;
    Ok(compact(&booster))
}

/// Which rows the probe model for the uncertainties leaves out: every recording day
/// but the largest where there are several (so the spreads are those of a day the
/// trees have not seen, as a user's camera is), else a fifth of the frames.
fn probe_holdout(t: &Table) -> Vec<bool> {
    let mut days: BTreeMap<(i64, i64, i64), usize> = BTreeMap::new();
    for c in &t.calibrations {
        *days.entry(*c).or_default() += 1;
    }
    match days.iter().max_by_key(|(_, n)| **n) {
        Some((largest, _)) if days.len() > 1 => t.calibrations.iter().map(|c| c != largest).collect(),
        _ => t.frames.iter().map(|f| fold_of(f, 5) == 0).collect(),
    }
}

/// Held-out boxes a slice needs for its own spread.
const MIN_SLICE_ROWS: usize = 30;

/// Trains on `samples` (rows of unscored classes are left out). The uncertainties
/// come from a probe model trained without some rows (see `probe_holdout`) and
/// scored on them; the returned model is then trained on everything.
pub fn train(samples: &[&Sample], params: &LearnParams, name: &str, trained_on: &str) -> Result<LearnedModel> {
    let mut t = table(samples, params);
    let left_out = params.leave_out.clone();
    let left_out_when_whole = params.leave_out_when_whole.clone();
    let mask = FeatureMask::new(&left_out, &left_out_when_whole);
    for row in &mut t.rows {
        mask.apply(row);
    }
    if t.rows.len() < 50 {
        return Err(Error::InvalidArgument(format!(
            "the learned form needs at least 50 usable rows, got {}",
            t.rows.len()
        )));
    }
    let holdout = probe_holdout(&t);
    let pick = |keep: bool| -> (Vec<FeatureRow>, Vec<f64>) {
        t.rows
            .iter()
            .zip(&t.target)
            .zip(&holdout)
            .filter(|(_, h)| **h == keep)
            .map(|((r, y), _)| (*r, *y))
            .unzip()
    };
    let (train_rows, train_y) = pick(false);
    let mut log_sigma_by_class = BTreeMap::new();
    let mut log_sigma_by_slice = BTreeMap::new();
    if !train_rows.is_empty() && holdout.iter().any(|h| *h) {
        let probe = LearnedEstimator::new(LearnedModel {
            name: name.into(),
            feature_names: vec![],
            log_sigma_by_class: BTreeMap::new(),
            trained_on: String::new(),
            left_out: left_out.clone(),
            left_out_when_whole: left_out_when_whole.clone(),
            log_sigma_by_slice: BTreeMap::new(),
            ground_cue: false,
            trees: fit_booster(&train_rows, &train_y, params)?,
        })
        .map_err(|e| Error::InvalidArgument(format!("training made invalid trees: {e}")))?;
        // Scored on the held-out label boxes and their jittered copies alike: the
        // spread then covers detector boxes too.
        let mut by_class: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
        let mut by_slice: BTreeMap<(&str, bool, usize), Vec<f64>> = BTreeMap::new();
        for i in (0..t.rows.len()).filter(|&i| holdout[i]) {
            let estimate_m = probe.predict(&t.rows[i]);
            let error = (t.truth_m[i] / estimate_m).ln();
            let cut = touches_a_border(&t.rows[i]);
            by_class.entry(t.classes[i]).or_default().push(error);
            by_slice
                .entry((t.classes[i], cut, sigma_band(estimate_m)))
                .or_default()
                .push(error);
        }
        for (class, logs) in by_class {
            let n = logs.len() as f64;
            let mean = logs.iter().sum::<f64>() / n;
            let var = logs.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
            log_sigma_by_class.insert(class.to_string(), var.sqrt());
        }
        // Root mean square, bias included: on a day it has not seen, the trees' bias
        // is part of their error.
        for ((class, cut, band), logs) in by_slice {
            if logs.len() < MIN_SLICE_ROWS {
                continue;
            }
            let rms = (logs.iter().map(|v| v * v).sum::<f64>() / logs.len() as f64).sqrt();
            let slice: &mut SliceSigmas = log_sigma_by_slice.entry(class.to_string()).or_default();
            if cut {
                slice.cut[band] = rms;
            } else {
                slice.whole[band] = rms;
            }
        }
    }
    Ok(LearnedModel {
        name: name.into(),
        feature_names: FEATURE_NAMES.iter().map(|s| s.to_string()).collect(),
        log_sigma_by_class,
        trained_on: trained_on.into(),
        left_out,
        left_out_when_whole,
        log_sigma_by_slice,
        ground_cue: params.ground_cue,
        trees: fit_booster(&t.rows, &t.target, params)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::distance::trees::Forest;

    #[test]
    fn compact_trees_predict_what_the_booster_predicts() {
        let mut s = 3u64;
        let mut uniform = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let n = 500;
        let rows: Vec<FeatureRow> = (0..n).map(|_| std::array::from_fn(|_| uniform())).collect();
        let y: Vec<f64> = rows.iter().map(|r| (3.0 * r[1]).sin() + r[2] * r[3]).collect();
        let mut data = Vec::new();
        for c in 0..N_FEATURES {
            data.extend(rows.iter().map(|r| r[c]));
        }
        let mut booster = GradientBooster::default()
            .set_objective_type(ObjectiveType::SquaredLoss)
            .set_iterations(40)
            .set_parallel(false);
        booster
            .fit_unweighted(&Matrix::new(&data, n, N_FEATURES), &y, None)
            .unwrap();
        let reference = booster.predict(&Matrix::new(&data, n, N_FEATURES), false);
        let compacted = compact(&booster);
        compacted.validate(N_FEATURES).unwrap();
        let ours = Forest::new(&compacted).unwrap();
        for (r, want) in rows.iter().zip(reference) {
            assert!((ours.predict(r) - want).abs() < 1e-9);
        }
    }
}
