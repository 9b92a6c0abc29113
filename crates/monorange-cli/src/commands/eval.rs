//! `monorange eval`: score distance estimators on labelled boxes (a CSV), or end to
//! end on labelled photos (a KITTI-layout folder): detect, match detections to the
//! labels, and score the distances of the detector's own boxes.

use std::collections::BTreeMap;
use std::path::PathBuf;

use clap::Args;
use monorange::distance::{DistanceEstimator, EstimatorSpec};
use monorange::eval::dataset::fold_of;
use monorange::eval::labelled_images::read_dir;
use monorange::eval::metrics::{Metrics, Report, RANGE_BANDS};
use monorange::eval::photos::{evaluate_photos, Recall};
use monorange::eval::score::score;
use monorange::pipeline::load_detector;

use super::{load_dataset, select_fold};
use crate::args::{parse_fold, settings, DetectorArgs};

#[derive(Args, Debug)]
pub struct EvalArgs {
    /// A CSV of boxes with true distances (the KITTI layout, or class,x1,y1,x2,y2,distance_m),
    /// or a folder of labelled photos in the KITTI layout (image_2/, label_2/, calib/),
    /// which is scored end to end on the detector's boxes.
    pub dataset: PathBuf,
    /// Estimator names or model files to score, side by side (repeatable) [default: learned].
    #[arg(long = "estimator", value_name = "NAME|FILE")]
    pub estimators: Vec<String>,
    /// Camera for CSVs without intrinsics columns.
    #[arg(long)]
    pub camera: Option<PathBuf>,
    /// Score only fold K of N (frames grouped in blocks of 100 ids), e.g. 0/5: the rows
    /// that `monorange fit --fold 0/5` left out.
    #[arg(long, value_name = "K/N")]
    pub fold: Option<String>,
    /// The detector, for photo folders.
    #[command(flatten)]
    pub detector: DetectorArgs,
    /// Minimum detection score for photo folders [default: as run].
    #[arg(long)]
    pub conf: Option<f64>,
    /// IoU a detection needs with a label to be matched to it.
    #[arg(long, default_value_t = 0.5)]
    pub min_iou: f32,
    /// Print the figures as JSON.
    #[arg(long)]
    pub json: bool,
}

fn row(name: &str, m: Option<&Metrics>, coverage: &str) -> String {
    match m {
        Some(m) => format!(
            "{name:<26} {:>6} {coverage:>7} {:>6.3} {:>6.3} {:>6.3} {:>7.3} {:>7.3} {:>7.2} {:>7.3} {:>6.2}",
            m.n, m.delta1, m.delta2, m.delta3, m.abs_rel, m.sq_rel, m.rmse, m.rmse_log, m.mae
        ),
        None => format!("{name:<26} {:>6} {coverage:>7}", 0),
    }
}

const HEADER: &str =
    "estimator                       n   cover  d<1.25 d<1.56 d<1.95  AbsRel   SqRel    RMSE RMSElog    MAE";

pub fn eval(args: EvalArgs) -> anyhow::Result<std::process::ExitCode> {
    let fold = args.fold.as_deref().map(parse_fold).transpose()?;
    let names = if args.estimators.is_empty() {
        vec![EstimatorSpec::default().to_string()]
    } else {
        args.estimators.clone()
    };
    let (settings, _) = settings(None, |s, f| {
        args.detector.apply(s, f)?;
        f.set(&mut s.detector.conf, "detector.conf", "conf", &args.conf);
        Ok(())
    })?;
    let sizes = settings.distance.class_sizes();
    let mut estimators: Vec<Box<dyn DistanceEstimator>> = Vec::new();
    for name in &names {
        let spec: EstimatorSpec = name.parse().map_err(|e: String| anyhow::anyhow!("--estimator {e}"))?;
        estimators.push(spec.build(&sizes)?);
    }

    let (reports, recall, rows) = if args.dataset.is_dir() {
        let photos: Vec<_> = read_dir(&args.dataset)?
            .into_iter()
            .filter(|p| fold.is_none_or(|(k, n)| fold_of(&p.frame, n) == k))
            .collect();
        anyhow::ensure!(
            !photos.is_empty(),
            "{}: no photos in fold {:?}",
            args.dataset.display(),
            args.fold
        );
        let mut detector = load_detector(&settings.detector)?;
        let e = evaluate_photos(&mut detector, &photos, &estimators, args.min_iou)?;
        (e.reports, Some(e.recall), e.photos)
    } else {
        let dataset = load_dataset(&args.dataset, args.camera.as_deref())?;
        let samples = select_fold(&dataset.samples, fold, true);
        anyhow::ensure!(!samples.is_empty(), "{}: no rows to score", args.dataset.display());
        let reports: Vec<Report> = estimators.iter().map(|e| score(e.as_ref(), &samples)).collect();
        (reports, None, samples.len())
    };

    if args.json {
        let by_name: BTreeMap<&String, &Report> = names.iter().zip(&reports).collect();
        let mut json = serde_json::json!({
            "dataset": args.dataset.display().to_string(),
            "fold": args.fold,
            "estimators": by_name,
        });
        if let Some(recall) = &recall {
            json["detection"] =
                serde_json::json!({ "min_iou": args.min_iou, "conf": settings.detector.conf, "by_class": recall });
        }
        println!("{}", serde_json::to_string_pretty(&json)?);
        return Ok(std::process::ExitCode::SUCCESS);
    }
    let fold_note = args.fold.as_ref().map(|f| format!(" (fold {f})")).unwrap_or_default();
    match &recall {
        None => println!("{}: {rows} rows scored{fold_note}", args.dataset.display()),
        Some(recall) => {
            println!(
                "{}: {rows} photos{fold_note}; distances scored on detector boxes matched at IoU >= {}",
                args.dataset.display(),
                args.min_iou
            );
            println!("\nDetected (matched / labelled; clear = not truncated, not occluded, >= 25 px tall)");
            for (class, r) in recall {
                let r: &Recall = r;
                println!(
                    "  {class:<15} all {:>3}/{:<3}  clear {:>3}/{:<3}",
                    r.matched, r.labelled, r.clear_matched, r.clear_labelled
                );
            }
        }
    }
    print_tables(&names, &reports);
    Ok(std::process::ExitCode::SUCCESS)
}

fn print_tables(names: &[String], reports: &[Report]) {
    let coverage = |r: &Report| format!("{:.0}%", 100.0 * r.estimated as f64 / r.scored.max(1) as f64);
    println!("\nAll objects\n{HEADER}");
    for (name, r) in names.iter().zip(reports) {
        println!("{}", row(name, r.overall.as_ref(), &coverage(r)));
    }
    println!("\nNon-truncated, fully visible objects\n{HEADER}");
    for (name, r) in names.iter().zip(reports) {
        println!("{}", row(name, r.clean.overall.as_ref(), ""));
    }
    let classes: std::collections::BTreeSet<&String> = reports.iter().flat_map(|r| r.by_class.keys()).collect();
    let class_keys: Vec<String> = classes.iter().map(|s| s.to_string()).collect();
    let band_keys: Vec<String> = RANGE_BANDS.iter().map(|b| b.0.to_string()).collect();
    for (title, keys, by_class) in [
        ("AbsRel / d<1.25 (n) by class, all objects", class_keys, true),
        (
            "AbsRel / d<1.25 (n) by true distance in metres, all objects",
            band_keys,
            false,
        ),
    ] {
        println!("\n{title}");
        print!("{:<26}", "estimator");
        for k in &keys {
            print!(" {k:>19}");
        }
        println!();
        for (name, r) in names.iter().zip(reports) {
            let table = if by_class { &r.by_class } else { &r.by_range };
            print!("{name:<26}");
            for k in &keys {
                match table.get(k) {
                    Some(m) => print!(" {:>19}", format!("{:.3}/{:.2} ({})", m.abs_rel, m.delta1, m.n)),
                    None => print!(" {:>19}", "-"),
                }
            }
            println!();
        }
    }
}
