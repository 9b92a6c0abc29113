//! `monorange bench`: detector latency per stage, and the whole pipeline on a video,
//! for each installed runtime and precision, measured in one run so the figures can
//! be compared as ratios.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use monorange::tasks::{compare_precision, precision_json, precision_text, run_bench, BenchPlan};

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
        flag!(f.set_path, s.detector.model, &args.model);
        flag!(f.set, s.detector.threads, &args.threads);
        Ok(())
    })?;
    if args.config.printed(&settings, &[]) {
        return Ok(ExitCode::SUCCESS);
    }
    if !args.compare_precision.is_empty() {
        let r = compare_precision(&args.compare_precision, &settings.detector)?;
        match args.json {
            true => println!("{}", serde_json::to_string_pretty(&precision_json(&r))?),
            false => print!("{}", precision_text(&r)),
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
