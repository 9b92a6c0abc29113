//! `monorange bench`: detector latency per stage, and the whole pipeline on a video,
//! for each installed runtime and precision, measured in one run so the figures can
//! be compared as ratios.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;
use monorange::backend::{BackendChoice, Precision};
use monorange::detect::timing::{time_detector, DetectorTiming};
use monorange::eval::precision::compare_detections;
use monorange::latency::LatencySummary;
use monorange::pipeline::{load_detector, Event, StageSummary};
use monorange::settings::{DetectorSettings, Schedule};
use monorange::source::{FrameSource, VideoSource};
use monorange::{assets, Detector, Input, Pipeline, Settings};
use serde::Serialize;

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
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Detector model (ONNX). Default: the installed yolov12n.onnx.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Instead of timing: run these photos (files or folders) through OpenVINO in f32
    /// and in bf16 and report how much the detections differ.
    #[arg(long = "compare-precision", value_name = "PHOTO", num_args = 1..)]
    pub compare_precision: Vec<PathBuf>,
    /// Print the results as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Serialize)]
struct DetectorResult {
    backend: String,
    precision: String,
    #[serde(flatten)]
    timing: DetectorTiming,
}

#[derive(Debug, Serialize)]
struct PipelineResult {
    backend: String,
    precision: String,
    /// `pipelined` (the threaded schedule) or `sequential`.
    mode: &'static str,
    frames: u64,
    wall_s: f64,
    frames_per_s: f64,
    stages: Option<StageSummary>,
    rss_mb_after_300_frames: Option<f64>,
    peak_rss_mb: Option<f64>,
}

#[derive(Debug, Serialize)]
struct BenchReport {
    video: String,
    width: u32,
    height: u32,
    video_fps: f64,
    cpu_threads: usize,
    detector: Vec<DetectorResult>,
    pipeline: Vec<PipelineResult>,
}

/// Resident memory of this process (`VmRSS`) or its peak (`VmHWM`), MiB.
fn memory_mb(field: &str) -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with(field))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

fn combos(args: &BenchArgs) -> anyhow::Result<Vec<(BackendChoice, Precision)>> {
    let backends: Vec<BackendChoice> = match args.backend.as_str() {
        "all" if BackendChoice::Auto.resolve() == BackendChoice::OpenVino => {
            vec![BackendChoice::OpenVino, BackendChoice::OnnxRuntime]
        }
        "all" => vec![BackendChoice::OnnxRuntime],
        other => match other.parse::<BackendChoice>() {
            Ok(b @ (BackendChoice::OpenVino | BackendChoice::OnnxRuntime)) => vec![b],
            _ => anyhow::bail!("--backend {other}: bench measures all, openvino or onnxruntime"),
        },
    };
    let precisions: Vec<Precision> = match args.precision.as_str() {
        "all" => vec![Precision::F32, Precision::Bf16],
        p => vec![p.parse().map_err(|e: String| anyhow::anyhow!("--precision {e}"))?],
    };
    let mut out = Vec::new();
    for b in backends {
        for &p in &precisions {
            // ONNX Runtime runs this model in f32 only.
            let p = if b == BackendChoice::OpenVino {
                p
            } else {
                Precision::F32
            };
            if !out.contains(&(b, p)) {
                out.push((b, p));
            }
        }
    }
    Ok(out)
}

pub fn bench(args: BenchArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(args.iterations > 0, "--iterations 0: time at least one iteration");
    if !args.compare_precision.is_empty() {
        return compare_precision(&args);
    }
    let video = match &args.video {
        Some(v) => v.clone(),
        None => {
            let bundled = assets::fixtures_dir().map(|d| d.join("udacity/test_video.mp4"));
            bundled.filter(|p| p.exists()).context("give a video to benchmark on")?
        }
    };
    let mut first = VideoSource::open(&video)?;
    let info = first.info().clone();
    let frame = first
        .next_frame()?
        .with_context(|| format!("{}: no frames", video.display()))?;
    drop(first);
    let mut report = BenchReport {
        video: video.display().to_string(),
        width: info.width,
        height: info.height,
        video_fps: info.fps,
        cpu_threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
        detector: Vec::new(),
        pipeline: Vec::new(),
    };
    for (backend, precision) in combos(&args)? {
        let detector = DetectorSettings {
            model: args.model.clone(),
            backend,
            precision,
            threads: args.threads,
            ..DetectorSettings::default()
        };
        let timing = time_detector(&mut load_detector(&detector)?, &frame, args.warmup, args.iterations)?;
        if !args.json {
            eprintln!(
                "bench: detector {backend}/{precision}: {:.1} ms median",
                timing.total.median_ms
            );
        }
        report.detector.push(DetectorResult {
            backend: backend.to_string(),
            precision: precision.to_string(),
            timing,
        });
        if args.detector_only {
            continue;
        }
        let mut schedules = vec![Schedule::Threaded];
        if args.sequential {
            schedules.push(Schedule::Sequential);
        }
        for schedule in schedules {
            let p = run_pipeline(&args, &video, &detector, schedule)?;
            if !args.json {
                eprintln!(
                    "bench: pipeline {backend}/{precision} {schedule}: {} frames in {:.1} s",
                    p.frames, p.wall_s
                );
            }
            report.pipeline.push(p);
        }
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_report(&report);
    }
    Ok(ExitCode::SUCCESS)
}

/// The whole pipeline, as `run VIDEO --out VIDEO --json FILE` does it: decode, detect,
/// measure, draw, encode and write JSON.
fn run_pipeline(
    args: &BenchArgs,
    video: &Path,
    detector: &DetectorSettings,
    schedule: Schedule,
) -> anyhow::Result<PipelineResult> {
    let out = tempfile::tempdir()?;
    let mut settings = Settings {
        detector: detector.clone(),
        ..Settings::default()
    };
    settings.run.schedule = schedule;
    settings.run.max_frames = args.frames;
    settings.output.out = Some(out.path().join("bench.mp4"));
    settings.output.json = Some(out.path().join("bench.jsonl"));
    let mut pipeline = Pipeline::from_settings(&settings)?;
    let (mut frames, mut rss_300) = (0u64, None);
    let stats = pipeline.run(&[Input::Video(video.to_path_buf())], &mut |e| {
        if let Event::Frame { .. } = e {
            frames += 1;
            if frames == 300 {
                rss_300 = memory_mb("VmRSS:");
            }
        }
    })?;
    let wall_s = stats.wall.as_secs_f64();
    let threaded = schedule == Schedule::Threaded;
    Ok(PipelineResult {
        backend: detector.backend.to_string(),
        precision: detector.precision.to_string(),
        mode: if threaded { "pipelined" } else { "sequential" },
        frames: stats.frames,
        wall_s,
        frames_per_s: stats.frames as f64 / wall_s.max(1e-9),
        stages: threaded.then(|| stats.stages.summary()),
        rss_mb_after_300_frames: rss_300.filter(|_| threaded),
        peak_rss_mb: memory_mb("VmHWM:").filter(|_| threaded),
    })
}

/// Runs the photos (files or folders) through OpenVINO in f32 and in bf16 and
/// reports how much the detections differ.
fn compare_precision(args: &BenchArgs) -> anyhow::Result<ExitCode> {
    let detect_all = |precision: Precision| -> anyhow::Result<Vec<Vec<monorange::Detection>>> {
        let mut detector = load_detector(&DetectorSettings {
            model: args.model.clone(),
            backend: BackendChoice::OpenVino,
            precision,
            ..DetectorSettings::default()
        })?;
        let mut out = Vec::new();
        for p in &args.compare_precision {
            let mut source = Input::from_path(p)?.open()?;
            while let Some(frame) = source.next_frame()? {
                out.push(detector.detect(&frame)?);
            }
        }
        Ok(out)
    };
    let r = compare_detections(&detect_all(Precision::F32)?, &detect_all(Precision::Bf16)?);
    if args.json {
        let mut j = serde_json::to_value(&r)?;
        // The names of the first reports: f32 is the reference, bf16 the other.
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
    Ok(ExitCode::SUCCESS)
}

fn print_report(r: &BenchReport) {
    println!(
        "{}: {}x{} at {:.2} FPS; {} CPU threads",
        r.video, r.width, r.height, r.video_fps, r.cpu_threads
    );
    println!(
        "\nDetector at {}x{} input, one frame at a time (ms: median / p90 / p99)",
        640, 640
    );
    println!(
        "{:<22} {:>20} {:>20} {:>20} {:>20} {:>8}",
        "backend", "pre-process", "inference", "post-process", "total", "FPS"
    );
    let cell = |s: &LatencySummary| format!("{:.2} / {:.2} / {:.2}", s.median_ms, s.p90_ms, s.p99_ms);
    for d in &r.detector {
        let t = &d.timing;
        println!(
            "{:<22} {:>20} {:>20} {:>20} {:>20} {:>8.1}",
            format!("{}/{}", d.backend, d.precision),
            cell(&t.preprocess),
            cell(&t.inference),
            cell(&t.postprocess),
            cell(&t.total),
            t.frames_per_s
        );
    }
    if r.pipeline.is_empty() {
        return;
    }
    println!("\nWhole pipeline: decode -> detect -> distance -> annotate -> encode (+ JSON)");
    println!(
        "{:<22} {:<11} {:>7} {:>8} {:>8}   per-stage median ms (decode, pre, infer, post, sinks)   RSS MiB",
        "backend", "mode", "frames", "wall s", "FPS"
    );
    for p in &r.pipeline {
        let stages = p
            .stages
            .as_ref()
            .map(|s| {
                format!(
                    "{:.1}, {:.1}, {:.1}, {:.2}, {:.1}",
                    s.decode.median_ms,
                    s.preprocess.median_ms,
                    s.inference.median_ms,
                    s.postprocess.median_ms,
                    s.sinks.median_ms
                )
            })
            .unwrap_or_default();
        let rss = match (p.rss_mb_after_300_frames, p.peak_rss_mb) {
            (Some(a), Some(b)) => format!("{a:.0} at 300 frames, peak {b:.0}"),
            (None, Some(b)) => format!("peak {b:.0}"),
            _ => String::new(),
        };
        println!(
            "{:<22} {:<11} {:>7} {:>8.2} {:>8.1}   {:<52} {rss}",
            format!("{}/{}", p.backend, p.precision),
            p.mode,
            p.frames,
            p.wall_s,
            p.frames_per_s,
            stages
        );
    }
}
