//! `monorange fit`: fit a distance model to labelled boxes.

use std::path::PathBuf;

use anyhow::{bail, Context};
use clap::Args;
use monorange::distance::model_file::{save, StoredModel};
use monorange::distance::RegressionForm;
use monorange::fit::learn::{train, LearnParams};
use monorange::fit::regress::fit_form;
use monorange::fit::report::{fit_table, rank_forms, ranking_table};

use monorange::eval::folds::select;

use super::{load_dataset, FoldArgs};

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
    /// Learning rate of the learned form.
    #[arg(long, default_value_t = LearnParams::default().learning_rate)]
    pub learning_rate: f32,
}

pub fn fit(args: FitArgs) -> anyhow::Result<std::process::ExitCode> {
    let dataset = load_dataset(&args.dataset, args.camera.as_deref())?;
    let fold = args.folds.fold()?;
    let samples = select(&dataset.samples, fold, false);
    anyhow::ensure!(!samples.is_empty(), "{}: no rows to fit", args.dataset.display());
    let classes: Vec<String> = args
        .classes
        .split(',')
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .collect();
    let trained_on = format!(
        "{}{}",
        args.dataset.file_name().and_then(|n| n.to_str()).unwrap_or("dataset"),
        fold.map(|f| format!(" without fold {}/{} by {}", f.k, f.n, f.group))
            .unwrap_or_default()
    );

    if args.form == "learned" {
        let out = args
            .out
            .as_ref()
            .context("--form learned needs --out FILE for the trained model")?;
        let defaults = LearnParams::default();
        let params = LearnParams {
            iterations: args.iterations,
            learning_rate: args.learning_rate,
            max_depth: args.max_depth,
            augment_copies: args.augment,
            leave_out: if args.with_rig_position {
                Vec::new()
            } else {
                defaults.leave_out.clone()
            },
            monotone_size: !args.with_rig_position,
            ground_cue: !args.without_ground_cue,
            ..defaults
        };
        let started = std::time::Instant::now();
        let model = train(&samples, &params, "learned", &trained_on)?;
        println!(
            "trained on {} rows in {:.1} s ({trained_on})",
            samples.len(),
            started.elapsed().as_secs_f64()
        );
        for (class, s) in &model.log_sigma_by_class {
            println!("  {class}: held-out spread of ln(true/estimate) = {s:.3}");
        }
        save(out, &StoredModel::Learned(model))?;
        println!("wrote {}", out.display());
        return Ok(std::process::ExitCode::SUCCESS);
    }

    if args.form == "all" {
        let fits = rank_forms(&samples, &classes);
        anyhow::ensure!(
            !fits.is_empty(),
            "no form could be fitted (too few rows of class {})",
            args.classes
        );
        print!("{}", ranking_table(&fits, &classes));
        return Ok(std::process::ExitCode::SUCCESS);
    }

    let Some(form) = RegressionForm::from_name(&args.form) else {
        bail!(
            "unknown --form '{}'; known: linear, interaction, height-power, width-power, inverse, learned, all",
            args.form
        );
    };
    let (model, fit) = fit_form(form, &samples, &classes).with_context(|| {
        format!(
            "cannot fit {} (too few rows of class {}, or a degenerate design)",
            form.name(),
            args.classes
        )
    })?;
    print!("{}", fit_table(form, &fit));
    println!(
        "Box sizes in pixels of a {:.1} px focal length; distance in metres.",
        model.focal_px
    );
    if let Some(out) = &args.out {
        save(out, &StoredModel::Regression(model))?;
        println!("wrote {}", out.display());
    }
    Ok(std::process::ExitCode::SUCCESS)
}
