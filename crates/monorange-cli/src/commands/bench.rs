//! `monorange bench`: detector latency per stage, and the whole pipeline on a video,
//! for each installed runtime and precision, measured in one run so the figures can
//! be compared as ratios.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use monorange::tasks::bench::{compare_precision, run_bench, BenchPlan};

use crate::args::{settings, ConfigArgs, Flags};

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Video for the pipeline benchmark (its first frame also feeds the detector
    /// benchmark) [default: the bundled 720p dashcam clip].
    pub video: Option<PathBuf>,
    /// Runtimes to measure: all (every installed one), openvino, onnxruntime.
    #[arg(long, default_value = "all")]
    pub backend: String,
    /// Precisions to measure on OpenVINO: all, f32, bf16, auto.
    #[arg(long, default_value = "all")]
    pub precision: String,
    /// Detector benchmark: timed iterations after warm-up.
    #[arg(long, default_value_t = 100)]
    pub iterations: usize,
    /// Untimed iterations first (caches, thread pools, lazy compilation).
    #[arg(long, default_value_t = 10)]
    pub warmup: usize,
    /// Pipeline benchmark: at most this many frames of the video (0: all).
    #[arg(long, default_value_t = 0)]
    pub frames: u64,
    /// Skip the pipeline benchmark.
    #[arg(long)]
    pub detector_only: bool,
    /// Also run the pipeline sequentially (one thread, no overlap) as a baseline.
    #[arg(long)]
    pub sequential: bool,
    /// Inference threads (0: the runtime's choice, one per core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Detector input sizes, comma-separated (see `run --imgsz`); the pipeline runs at
    /// the first and the last.
    #[arg(long, value_name = "LIST", default_value = "640x640,640")]
    pub imgsz: String,
    /// Detector model (ONNX). Default: the installed yolov12n.onnx.
    #[arg(long)]
    pub model: Option<PathBuf>,
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Instead of timing: run these photos (files or folders) through OpenVINO in f32
    /// and in bf16 and report how much the detections differ.
    #[arg(long = "compare-precision", value_name = "PHOTO", num_args = 1..)]
    pub compare_precision: Vec<PathBuf>,
    /// Print the results as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn bench(args: BenchArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(args.iterations > 0, "--iterations 0: time at least one iteration");
    let (settings, _) = settings(args.config.config.as_deref(), |s, f| {
        if let Some(m) = &args.model {
            f.note("detector.model", "model", &m.display());
            s.detector.model = Some(m.clone());
        }
        f.set(&mut s.detector.threads, "detector.threads", "threads", &args.threads);
        Ok(())
    })?;
    if args.config.printed(&settings, &[]) {
        return Ok(ExitCode::SUCCESS);
    }
    if !args.compare_precision.is_empty() {
        let r = compare_precision(&args.compare_precision, &settings.detector)?;
        if args.json {
            let mut j = serde_json::to_value(&r)?;
            // The reference run is f32, the other bf16.
            j["f32_detections"] = r.reference_detections.into();
            j["bf16_detections"] = r.other_detections.into();
            println!("{}", serde_json::to_string_pretty(&j)?);
        } else {
            println!(
                "{} photos: f32 {} detections, bf16 {}; {} matched (IoU >= 0.5, same class), {} changed class",
                r.photos, r.reference_detections, r.other_detections, r.matched, r.class_changed
            );
            println!(
                "score |delta|: mean {:.4}, max {:.4};  box IoU: mean {:.4}, min {:.4};  largest edge move: mean {:.2} px, max {:.2} px",
                r.mean_abs_score_delta, r.max_abs_score_delta, r.mean_iou, r.min_iou, r.mean_edge_delta_px, r.max_edge_delta_px
            );
        }
        return Ok(ExitCode::SUCCESS);
    }
    let mut flags = Flags::default();
    flags.note("backend", "backend", &args.backend);
    flags.note("precision", "precision", &args.precision);
    flags.note("imgsz", "imgsz", &args.imgsz);
    let plan = BenchPlan::new(
        &settings,
        args.video.clone(),
        &args.backend,
        &args.precision,
        &args.imgsz,
    )
    .map_err(|e| flags.explain(e))?;
    let plan = BenchPlan {
        warmup: args.warmup,
        iterations: args.iterations,
        frames: args.frames,
        detector_only: args.detector_only,
        sequential: args.sequential,
        ..plan
    };
    let quiet = args.json;
    let report = run_bench(&plan, &mut |line| {
        if !quiet {
            eprintln!("bench: {line}");
        }
    })?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{report}");
    }
    Ok(ExitCode::SUCCESS)
}
