//! `monorange fit`: fit a distance model to labelled boxes.

use std::path::PathBuf;

use anyhow::{bail, Context};
use clap::Args;
use monorange::distance::model_file::{save, StoredModel};
use monorange::distance::RegressionForm;
use monorange::fit::learn::{train, LearnParams};
use monorange::fit::ols::OlsFit;
use monorange::fit::regress::fit_form;

use super::{load_dataset, select_fold};
use crate::args::parse_fold;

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
    /// Leave fold K of N out of the fit (frames grouped in blocks of 100 ids), e.g. 0/5;
    /// `monorange eval --fold 0/5` then scores the rows left out.
    #[arg(long, value_name = "K/N")]
    pub fold: Option<String>,
    /// Boosting rounds of the learned form.
    #[arg(long, default_value_t = LearnParams::default().iterations)]
    pub iterations: usize,
    /// Tree depth of the learned form.
    #[arg(long, default_value_t = LearnParams::default().max_depth)]
    pub max_depth: usize,
    /// Detector-like jittered copies of each box for the learned form (0: none).
    #[arg(long, default_value_t = LearnParams::default().augment_copies)]
    pub augment: usize,
    /// Learning rate of the learned form.
    #[arg(long, default_value_t = LearnParams::default().learning_rate)]
    pub learning_rate: f32,
}

fn stars(p: f64) -> &'static str {
    match p {
        p if p < 0.001 => "***",
        p if p < 0.01 => "**",
        p if p < 0.05 => "*",
        _ => "",
    }
}

/// A p value as text; below what a double can resolve, say so.
fn p_text(p: f64) -> String {
    if p < 1e-16 {
        "< 1e-16".to_string()
    } else {
        format!("= {p:.3e}")
    }
}

fn print_fit(form: RegressionForm, fit: &OlsFit) {
    println!("Form: {}    ({} observations)", form.equation(), fit.n);
    println!(
        "{:<14} {:>14} {:>12} {:>9} {:>9}",
        "term", "coefficient", "std. error", "t", "P>|t|"
    );
    for c in &fit.coefficients {
        println!(
            "{:<14} {:>14.7} {:>12.7} {:>9.2} {:>9.4} {}",
            c.name,
            c.estimate,
            c.std_error,
            c.t,
            c.p,
            stars(c.p)
        );
    }
    println!(
        "R² = {:.4}   adjusted R² = {:.4}   residual std. error = {:.4}   F = {:.1} (p {})",
        fit.r2,
        fit.adj_r2,
        fit.residual_se,
        fit.f,
        p_text(fit.f_p)
    );
    if let Some(bp) = fit.breusch_pagan {
        let verdict = if bp.p < 0.05 {
            "heteroskedastic: standard errors are optimistic"
        } else {
            "no evidence of heteroskedasticity"
        };
        println!(
            "Breusch–Pagan: LM = {:.1}, df = {}, p {} ({verdict})",
            bp.lm,
            bp.df,
            p_text(bp.p)
        );
    }
    if !fit.vif.is_empty() {
        let vifs: Vec<String> = fit.vif.iter().map(|(n, v)| format!("{n} {v:.1}")).collect();
        println!("VIF: {} (above 10: strong multicollinearity)", vifs.join(", "));
    }
}

pub fn fit(args: FitArgs) -> anyhow::Result<std::process::ExitCode> {
    let dataset = load_dataset(&args.dataset, args.camera.as_deref())?;
    let fold = args.fold.as_deref().map(parse_fold).transpose()?;
    let samples = select_fold(&dataset.samples, fold, false);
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
        args.fold
            .as_ref()
            .map(|f| format!(" without fold {f}"))
            .unwrap_or_default()
    );

    if args.form == "learned" {
        let out = args
            .out
            .as_ref()
            .context("--form learned needs --out FILE for the trained model")?;
        let params = LearnParams {
            iterations: args.iterations,
            learning_rate: args.learning_rate,
            max_depth: args.max_depth,
            augment_copies: args.augment,
            ..LearnParams::default()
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
        let mut fits: Vec<(RegressionForm, OlsFit)> = RegressionForm::ALL
            .into_iter()
            .filter_map(|form| fit_form(form, &samples, &classes).map(|(_, f)| (form, f)))
            .collect();
        anyhow::ensure!(
            !fits.is_empty(),
            "no form could be fitted (too few rows of class {})",
            args.classes
        );
        fits.sort_by(|a, b| b.1.adj_r2.total_cmp(&a.1.adj_r2));
        println!("Forms ranked by adjusted R² ({} rows of {})", fits[0].1.n, args.classes);
        println!(
            "{:<14} {:<32} {:>8} {:>8} {:>10} {:>9}",
            "form", "equation", "R²", "adj. R²", "resid. SE", "BP p"
        );
        for (form, f) in &fits {
            let bp = f.breusch_pagan.map(|b| format!("{:.1e}", b.p)).unwrap_or_default();
            println!(
                "{:<14} {:<32} {:>8.4} {:>8.4} {:>10.4} {:>9}",
                form.name(),
                form.equation(),
                f.r2,
                f.adj_r2,
                f.residual_se,
                bp
            );
        }
        println!("(R² of the power forms is on ln distance, of the others on distance: compare within a kind.)");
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
    print_fit(form, &fit);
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
