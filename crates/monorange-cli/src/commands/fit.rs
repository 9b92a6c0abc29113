//! `monorange fit`: fit a distance model to labelled boxes.

use std::path::PathBuf;

use clap::Args;
use monorange::fit::LearnParams;
use monorange::settings::class_list;
use monorange::tasks::{fit, FitForm, FitRequest, LearnedOptions};

use super::extra::{failed, write_page};
use crate::args::{dataset_error, Flags, FoldArgs};

#[derive(Args, Debug)]
pub struct FitArgs {
    /// A CSV of boxes with true distances (the KITTI layout, or class,x1,y1,x2,y2,distance_m).
    pub dataset: PathBuf,
    /// linear, interaction, height-power, width-power, inverse, learned, or `all` (every
    /// regression form, ranked by adjusted R²).
    #[arg(long)]
    pub form: String,
    /// Write the fitted model here (JSON); `--estimator FILE` reads it.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Detector classes to fit a regression form on (comma-separated) [default: car].
    #[arg(long, default_value = "car")]
    pub classes: String,
    /// Camera for CSVs without intrinsics columns.
    #[arg(long)]
    pub camera: Option<PathBuf>,
    /// Leave one fold out of the fit; `monorange eval` with the same flags scores it.
    #[command(flatten)]
    pub folds: FoldArgs,
    /// Boosting rounds of the learned form.
    #[arg(long, default_value_t = LearnParams::default().iterations)]
    pub iterations: usize,
    /// Tree depth of the learned form.
    #[arg(long, default_value_t = LearnParams::default().max_depth)]
    pub max_depth: usize,
    /// Detector-like jittered copies of each box for the learned form (0: none).
    #[arg(long, default_value_t = LearnParams::default().augment_copies)]
    pub augment: usize,
    /// Train the learned form as before: with the boxes' vertical positions (which
    /// encode one rig's pitch and height and do not transfer to another recording
    /// day; see the README) and without the monotonic size constraint.
    #[arg(long)]
    pub with_rig_position: bool,
    /// Learned form: estimate with the trees alone, never combined with the
    /// ground-contact cue (which needs the camera's mount height).
    #[arg(long)]
    pub without_ground_cue: bool,
    /// Also write the fit as a page to look at, DIR/index.html: each regression
    /// form's coefficients with their standard errors and its residuals plotted
    /// against the fitted values and each regressor (with `--form all`, the ranking too).
    #[arg(long, value_name = "DIR")]
    pub report: Option<PathBuf>,
    /// Learning rate of the learned form.
    #[arg(long, default_value_t = LearnParams::default().learning_rate)]
    pub learning_rate: f32,
}

pub fn fit_command(args: FitArgs) -> anyhow::Result<std::process::ExitCode> {
    let learned = LearnedOptions {
        iterations: args.iterations,
        learning_rate: args.learning_rate,
        max_depth: args.max_depth,
        augment_copies: args.augment,
        with_rig_position: args.with_rig_position,
        without_ground_cue: args.without_ground_cue,
    };
    let mut flags = Flags::default();
    flags.note("form", "form", &args.form);
    let form = FitForm::parse(&args.form, LearnParams::from(&learned)).map_err(|e| flags.explain(e))?;
    if matches!(form, FitForm::Learned(_)) {
        anyhow::ensure!(
            args.out.is_some(),
            "--form learned needs --out FILE for the trained model"
        );
        anyhow::ensure!(
            args.report.is_none(),
            "--report draws a regression's coefficients and residuals, which --form learned has not: score the model with eval --report"
        );
    }
    let request = FitRequest {
        dataset: args.dataset.clone(),
        camera: args.camera.clone(),
        fold: args.folds.fold()?,
        form,
        classes: class_list(&args.classes),
        out: args.out.clone(),
    };
    let (outcome, notes) = fit(&request).map_err(|e| dataset_error(e, args.camera.is_some()))?;
    for note in notes {
        eprintln!("monorange: {note}");
    }
    let text = outcome.to_text(&request.classes);
    print!("{text}");
    if let Some(out) = request.out.as_ref().filter(|_| !matches!(request.form, FitForm::All)) {
        println!("wrote {}", out.display());
    }
    if let Some(dir) = &args.report {
        let title = format!("monorange fit: {} ({})", args.dataset.display(), args.form);
        let page = outcome.report_page(&title, &text);
        // The fit is printed (and its model written) before: the work is not lost.
        if failed("--report", dir, page.and_then(|page| write_page(dir, &page))) {
            return Ok(std::process::ExitCode::FAILURE);
        }
    }
    Ok(std::process::ExitCode::SUCCESS)
}
