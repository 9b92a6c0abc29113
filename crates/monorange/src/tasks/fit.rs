//! Fitting distance models to labelled boxes: a regression form with its full
//! statistics, every form ranked by adjusted R², or the learned form.

use std::path::PathBuf;

use crate::distance::model_file::{save, StoredModel};
use crate::distance::RegressionForm;
use crate::error::{Error, Result};
use crate::eval::folds::{select, Fold};
use crate::fit::learn::{train, LearnParams};
use crate::fit::regress::{fit_form, FormFit};
use crate::fit::report::{fit_table, rank_forms, ranking_table};

/// Which model to fit.
#[derive(Debug, Clone)]
pub enum FitForm {
    /// One regression form.
    Regression(RegressionForm),
    /// Every regression form, ranked (nothing is written).
    All,
    /// The learned form (boosted trees), with its options.
    Learned(LearnParams),
}

impl FitForm {
    /// A form's name (`all`, `learned` or a regression form), the learned one with `params`.
    pub fn parse(name: &str, params: LearnParams) -> Result<FitForm> {
        match name {
            "all" => Ok(FitForm::All),
            "learned" => Ok(FitForm::Learned(params)),
            other => other.parse().map(FitForm::Regression).map_err(|_| {
                Error::setting(
                    "form",
                    format!(
                        "unknown form '{other}'; known: {}, learned, all",
                        RegressionForm::NAMES.join(", ")
                    ),
                )
            }),
        }
    }
}

/// The learned form's options as the command line gives them.
#[derive(Debug, Clone)]
pub struct LearnedOptions {
    /// Boosting rounds.
    pub iterations: usize,
    /// Learning rate.
    pub learning_rate: f32,
    /// Tree depth.
    pub max_depth: usize,
    /// Jittered copies of each box.
    pub augment_copies: usize,
    /// Train with the rig-specific features (see [`LearnParams::with_rig_position`]).
    pub with_rig_position: bool,
    /// Estimate with the trees alone, never with the ground-contact cue.
    pub without_ground_cue: bool,
}

impl From<&LearnedOptions> for LearnParams {
    fn from(o: &LearnedOptions) -> LearnParams {
        let params = LearnParams {
            iterations: o.iterations,
            learning_rate: o.learning_rate,
            max_depth: o.max_depth,
            augment_copies: o.augment_copies,
            ground_cue: !o.without_ground_cue,
            ..LearnParams::default()
        };
        if o.with_rig_position {
            params.with_rig_position()
        } else {
            params
        }
    }
}

/// What to fit, on what.
#[derive(Debug, Clone)]
pub struct FitRequest {
    /// A CSV of boxes with true distances.
    pub dataset: PathBuf,
    /// A camera file for rows without intrinsics.
    pub camera: Option<PathBuf>,
    /// Leave this fold out of the fit.
    pub fold: Option<Fold>,
    /// The model.
    pub form: FitForm,
    /// Detector classes a regression form is fitted on.
    pub classes: Vec<String>,
    /// Where the model file goes (needed for the learned form).
    pub out: Option<PathBuf>,
}

/// What was fitted.
#[derive(Debug, Clone)]
pub enum FitOutcome {
    /// A regression form: the model (written when the request had an output), its
    /// statistics and the rows it was fitted on.
    Regression(Box<FormFit>),
    /// Every form that could be fitted, best adjusted R² first.
    Ranked(Vec<FormFit>),
    /// The learned model, written to the request's output.
    Learned {
        /// Rows trained on.
        rows: usize,
        /// Training time, seconds.
        seconds: f64,
        /// What it was trained on: the dataset and the fold left out.
        trained_on: String,
        /// Held-out spread of ln(true / estimate) by class.
        log_sigma_by_class: std::collections::BTreeMap<String, f64>,
    },
}

/// Fits the request's model on its dataset outside its fold, and writes it to the
/// request's output when there is one. Returns the outcome and what the reader
/// should know about the rows.
pub fn fit(request: &FitRequest) -> Result<(FitOutcome, Vec<String>)> {
    let path = &request.dataset;
    let dataset = super::load_dataset(path, request.camera.as_deref())?;
    let notes: Vec<String> = dataset.skipped_summary().into_iter().collect();
    let samples = select(&dataset.samples, request.fold, false);
    if samples.is_empty() {
        return Err(Error::TooLittleData(format!("{}: no rows to fit", path.display())));
    }
    let classes = request.classes.join(",");
    let outcome = match &request.form {
        FitForm::Learned(params) => {
            let out = request
                .out
                .as_ref()
                .ok_or_else(|| Error::setting("out", "the learned form needs a file for the trained model"))?;
            let trained_on = format!(
                "{}{}",
                path.file_name().and_then(|n| n.to_str()).unwrap_or("dataset"),
                request
                    .fold
                    .map(|f| format!(" without fold {}/{} by {}", f.k, f.n, f.group))
                    .unwrap_or_default()
            );
            let started = std::time::Instant::now();
            let model = train(&samples, params, "learned", &trained_on)?;
            let outcome = FitOutcome::Learned {
                rows: samples.len(),
                seconds: started.elapsed().as_secs_f64(),
                trained_on,
                log_sigma_by_class: model.log_sigma_by_class.clone(),
            };
            save(out, &StoredModel::Learned(model))?;
            outcome
        }
        FitForm::All => {
            let fits = rank_forms(&samples, &request.classes);
            if fits.is_empty() {
                return Err(Error::TooLittleData(format!(
                    "no form could be fitted (too few rows of class {classes})"
                )));
            }
            FitOutcome::Ranked(fits)
        }
        FitForm::Regression(form) => {
            let fitted = fit_form(*form, &samples, &request.classes).ok_or_else(|| {
                Error::TooLittleData(format!(
                    "cannot fit {form} (too few rows of class {classes}, or a degenerate design)"
                ))
            })?;
            if let Some(out) = &request.out {
                save(out, &StoredModel::Regression(fitted.model.clone()))?;
            }
            FitOutcome::Regression(Box::new(fitted))
        }
    };
    Ok((outcome, notes))
}

impl FitOutcome {
    /// The page of `fit --report`: each regression form's tables and residual plots
    /// (the ranking first for several); `text` is what the command printed. The
    /// learned form has no coefficients or residuals to draw: `eval --report` is its page.
    pub fn report_page(&self, title: &str, text: &str) -> std::result::Result<String, String> {
        match self {
            FitOutcome::Regression(f) => crate::fit::page::html(title, std::slice::from_ref(f), text),
            FitOutcome::Ranked(fits) => crate::fit::page::html(title, fits, text),
            FitOutcome::Learned { .. } => Err("the learned form has no coefficients or residuals to draw: \
                 score it with eval --report"
                .into()),
        }
    }

    /// What was fitted, as text: the learned model's held-out spreads, the ranking
    /// of the forms, or one form's coefficients with their statistics.
    pub fn to_text(&self, classes: &[String]) -> String {
        match self {
            FitOutcome::Learned {
                rows,
                seconds,
                trained_on,
                log_sigma_by_class,
            } => {
                let mut out = format!("trained on {rows} rows in {seconds:.1} s ({trained_on})\n");
                for (class, s) in log_sigma_by_class {
                    out.push_str(&format!("  {class}: held-out spread of ln(true/estimate) = {s:.3}\n"));
                }
                out
            }
            FitOutcome::Ranked(fits) => ranking_table(fits, classes),
            FitOutcome::Regression(f) => format!(
                "{}Box sizes in pixels of a {:.1} px focal length; distance in metres.\n",
                fit_table(f.form, &f.fit),
                f.model.focal_px
            ),
        }
    }
}
