//! `monorange eval`: score distance estimators on labelled boxes (a CSV), or end to
//! end on labelled photos (a KITTI-layout folder): detect, match detections to the
//! labels, and score the distances of the detector's own boxes.

use std::collections::BTreeMap;
use std::path::PathBuf;

use clap::Args;
use monorange::distance::{DistanceEstimator, EstimatorSpec};
use monorange::eval::dataset::Sample;
use monorange::eval::folds::{assign, select};
use monorange::eval::labelled_images::read_dir;
use monorange::eval::metrics::Report;
use monorange::eval::photos::evaluate_photos;
use monorange::eval::report::{estimator_tables, recall_table};
use monorange::eval::score::score;
use monorange::fit::mount::{self_calibrated, LABEL_CAR_HEIGHT_M};
use monorange::pipeline::load_detector;

use super::{load_dataset, FoldArgs};
use crate::args::{settings, DetectorArgs};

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
    /// Score only the rows of one fold: those `monorange fit` with the same flags left out.
    #[command(flatten)]
    pub folds: FoldArgs,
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
    /// CSVs: estimate each calibration's camera height and pitch from its own car
    /// boxes (no distances), as `calibrate --video` does for a drive, instead of
    /// assuming KITTI's 1.65 m and a level camera.
    #[arg(long)]
    pub self_calibrate: bool,
}

pub fn eval(args: EvalArgs) -> anyhow::Result<std::process::ExitCode> {
    let fold = args.folds.fold()?;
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
        let photos: Vec<_> = read_dir(&args.dataset)?.into_iter().collect();
        let photos: Vec<_> = match fold {
            None => photos,
            Some(f) => {
                let folds = assign(
                    photos.iter().map(|p| (Some(p.frame.as_str()), 0, &p.camera)),
                    f.group,
                    f.n,
                );
                photos
                    .into_iter()
                    .zip(folds)
                    .filter(|(_, k)| *k == f.k)
                    .map(|(p, _)| p)
                    .collect()
            }
        };
        anyhow::ensure!(
            !photos.is_empty(),
            "{}: no photos in fold {:?}",
            args.dataset.display(),
            args.folds.fold
        );
        let mut detector = load_detector(&settings.detector)?;
        let e = evaluate_photos(&mut detector, &photos, &estimators, args.min_iou)?;
        (e.reports, Some(e.recall), e.photos)
    } else {
        let dataset = load_dataset(&args.dataset, args.camera.as_deref())?;
        let selected = select(&dataset.samples, fold, true);
        anyhow::ensure!(!selected.is_empty(), "{}: no rows to score", args.dataset.display());
        let calibrated = args.self_calibrate.then(|| {
            let (samples, notes) = self_calibrated(&selected, LABEL_CAR_HEIGHT_M);
            for note in notes {
                eprintln!("monorange: {note}");
            }
            samples
        });
        let samples: Vec<&Sample> = match &calibrated {
            Some(owned) => owned.iter().collect(),
            None => selected,
        };
        let reports: Vec<Report> = estimators.iter().map(|e| score(e.as_ref(), &samples)).collect();
        (reports, None, samples.len())
    };

    if args.json {
        let by_name: BTreeMap<&String, &Report> = names.iter().zip(&reports).collect();
        let mut json = serde_json::json!({
            "dataset": args.dataset.display().to_string(),
            "fold": args.folds.fold,
            "group_by": fold.map(|f| f.group),
            "estimators": by_name,
        });
        if let Some(recall) = &recall {
            json["detection"] =
                serde_json::json!({ "min_iou": args.min_iou, "conf": settings.detector.conf, "by_class": recall });
        }
        println!("{}", serde_json::to_string_pretty(&json)?);
        return Ok(std::process::ExitCode::SUCCESS);
    }
    let fold_note = fold
        .map(|f| format!(" (fold {}/{} by {})", f.k, f.n, f.group))
        .unwrap_or_default();
    match &recall {
        None => println!("{}: {rows} rows scored{fold_note}", args.dataset.display()),
        Some(recall) => {
            println!(
                "{}: {rows} photos{fold_note}; distances scored on detector boxes matched at IoU >= {}",
                args.dataset.display(),
                args.min_iou
            );
            print!("\n{}", recall_table(recall));
        }
    }
    print!("{}", estimator_tables(&names, &reports));
    Ok(std::process::ExitCode::SUCCESS)
}
