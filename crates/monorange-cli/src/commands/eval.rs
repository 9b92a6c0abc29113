//! `monorange eval`: score distance estimators on labelled boxes (a CSV), or end to
//! end on labelled photos (a KITTI-layout folder): detect, match detections to the
//! labels, and score the distances of the detector's own boxes.

use std::path::PathBuf;

use clap::Args;
use monorange::distance::EstimatorSpec;
use monorange::tasks::{evaluate, EvalRequest};

use super::extra::{failed, write_page};
use crate::args::{dataset_error, settings, ConfigArgs, DetectorArgs, FoldArgs};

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
    #[command(flatten)]
    pub config: ConfigArgs,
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
    /// Also write every scored object, one CSV row per estimator and object (box,
    /// truth, estimate, its spread), for error analysis and plots of one's own.
    #[arg(long, value_name = "FILE")]
    pub objects: Option<PathBuf>,
    /// Also write the figures as a page to look at, DIR/index.html: estimate against
    /// truth by class, AbsRel by distance band, the log error's distribution, and
    /// whether the reported one-sigma spreads hold (plots inline as SVG).
    #[arg(long, value_name = "DIR")]
    pub report: Option<PathBuf>,
}

pub fn eval(args: EvalArgs) -> anyhow::Result<std::process::ExitCode> {
    let fold = args.folds.fold()?;
    let (settings, flags) = settings(args.config.config.as_deref(), |s, f| {
        args.detector.apply(s, f)?;
        flag!(f.set, s.detector.conf, &args.conf);
        Ok(())
    })?;
    if args.config.printed(&settings, &[]) {
        return Ok(std::process::ExitCode::SUCCESS);
    }
    let estimators = if args.estimators.is_empty() {
        vec![EstimatorSpec::default()]
    } else {
        let parse = |n: &String| n.parse().map_err(|e: String| anyhow::anyhow!("--estimator {e}"));
        args.estimators.iter().map(parse).collect::<anyhow::Result<_>>()?
    };
    let request = EvalRequest {
        dataset: args.dataset.clone(),
        estimators,
        camera: args.camera.clone(),
        fold,
        min_iou: args.min_iou,
        self_calibrate: args.self_calibrate,
    };
    let e = evaluate(&settings, &request).map_err(|e| match e {
        e @ monorange::Error::Setting { .. } => flags.explain(e),
        e => dataset_error(e, args.camera.is_some()),
    })?;
    for note in &e.notes {
        eprintln!("monorange: {note}");
    }
    let objects_failed = args.objects.as_ref().is_some_and(|path| {
        let written = std::fs::File::create(path)
            .map(std::io::BufWriter::new)
            .and_then(|file| monorange::eval::write_objects_csv(file, &e.names, &e.reports));
        failed("--objects", path, written.map_err(|e| e.to_string()))
    });
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&e.to_json(&request, settings.detector.conf))?
        );
    } else {
        print!("{}", e.to_text(&request));
    }
    let report_failed = args.report.as_ref().is_some_and(|dir| {
        let title = format!("monorange eval: {}", args.dataset.display());
        let page = monorange::eval::report_page(&title, &e.names, &e.reports, &e.to_text(&request));
        failed("--report", dir, page.and_then(|page| write_page(dir, &page)))
    });
    Ok(if objects_failed || report_failed {
        std::process::ExitCode::FAILURE
    } else {
        std::process::ExitCode::SUCCESS
    })
}
