//! `monorange bench`: detector latency per stage, and the whole pipeline on a video,
//! for each installed runtime and precision, measured in one run so the figures can
//! be compared as ratios.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use monorange::backend::Precision;
use monorange::camera::{CameraModel, DEFAULT_HFOV_DEG};
use monorange::distance::{estimator_from_spec, ClassSizes, DistanceEstimator, DEFAULT_ESTIMATOR};
use monorange::engine::{Engine, LatencyHistogram, LatencySummary, StageSummary};
use monorange::pipeline::Event;
use monorange::sink::{JsonLines, Sink, VideoEncoder};
use monorange::source::{FrameSource, VideoSource};
use monorange::{assets, Detector, DetectorConfig, Pipeline};
use serde::Serialize;

use super::detector::{load_detector, BACKENDS};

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
    preprocess: LatencySummary,
    inference: LatencySummary,
    postprocess: LatencySummary,
    total: LatencySummary,
    frames_per_s: f64,
}

#[derive(Debug, Serialize)]
struct PipelineResult {
    backend: String,
    precision: String,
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

fn combos(args: &BenchArgs) -> anyhow::Result<Vec<(&'static str, Precision)>> {
    let openvino_installed = assets::openvino_library().is_ok_and(|p| p.exists());
    let backends: Vec<&'static str> = match args.backend.as_str() {
        "all" if openvino_installed => vec!["openvino", "onnxruntime"],
        "all" => vec!["onnxruntime"],
        "openvino" => vec!["openvino"],
        "onnxruntime" => vec!["onnxruntime"],
        other => anyhow::bail!("unknown --backend '{other}'; available: all, {BACKENDS}"),
    };
    let precisions: Vec<Precision> = match args.precision.as_str() {
        "all" => vec![Precision::F32, Precision::Bf16],
        p => vec![Precision::parse(p)
            .with_context(|| format!("unknown --precision '{p}'; available: all, auto, f32, bf16"))?],
    };
    let mut out = Vec::new();
    for b in backends {
        for &p in &precisions {
            // ONNX Runtime runs this model in f32 only.
            if b == "onnxruntime" && p == Precision::Bf16 {
                continue;
            }
            out.push((b, if b == "onnxruntime" { Precision::F32 } else { p }));
        }
    }
    out.dedup();
    Ok(out)
}

pub fn bench(args: BenchArgs) -> anyhow::Result<ExitCode> {
    if !args.compare_precision.is_empty() {
        return super::precision::compare(&args.compare_precision, args.model.as_deref(), args.json);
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
    let model = match &args.model {
        Some(m) => m.clone(),
        None => assets::default_model()?,
    };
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
        let mut detector = load_detector(
            Some(&model),
            Some(backend),
            precision,
            args.threads,
            DetectorConfig::default(),
        )?;
        let precision_name = if backend == "openvino" { precision.name() } else { "f32" };
        let (mut pre, mut inf, mut post, mut total) = Default::default();
        for i in 0..args.warmup + args.iterations {
            let t0 = Instant::now();
            let transform = detector.preprocess(&frame)?;
            let t1 = Instant::now();
            detector.infer()?;
            let t2 = Instant::now();
            let _ = detector.postprocess(&transform);
            let t3 = Instant::now();
            if i >= args.warmup {
                let rec = |h: &mut LatencyHistogram, d| h.record(d);
                rec(&mut pre, t1 - t0);
                rec(&mut inf, t2 - t1);
                rec(&mut post, t3 - t2);
                rec(&mut total, t3 - t0);
            }
        }
        let total_s: LatencySummary = total.summary();
        if !args.json {
            eprintln!(
                "bench: detector {backend}/{precision_name}: {:.1} ms median",
                total_s.median_ms
            );
        }
        report.detector.push(DetectorResult {
            backend: backend.into(),
            precision: precision_name.into(),
            preprocess: pre.summary(),
            inference: inf.summary(),
            postprocess: post.summary(),
            total: total_s,
            frames_per_s: 1000.0 / total_s.mean_ms.max(1e-9),
        });
        if !args.detector_only {
            report
                .pipeline
                .push(run_pipeline(&args, &video, detector, backend, precision_name)?);
            if args.sequential {
                let detector = load_detector(
                    Some(&model),
                    Some(backend),
                    precision,
                    args.threads,
                    DetectorConfig::default(),
                )?;
                report.pipeline.push(run_sequential(
                    &args,
                    &video,
                    Box::new(detector),
                    backend,
                    precision_name,
                )?);
            }
        }
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_report(&report);
    }
    Ok(ExitCode::SUCCESS)
}

/// A frame source that stops after `limit` frames (0: never).
struct Limited {
    inner: Box<dyn FrameSource + Send>,
    left: u64,
    limited: bool,
}

impl FrameSource for Limited {
    fn next_frame(&mut self) -> monorange::Result<Option<monorange::Frame>> {
        if self.limited && self.left == 0 {
            return Ok(None);
        }
        self.left = self.left.saturating_sub(1);
        self.inner.next_frame()
    }
    fn recycle(&mut self, image: monorange::source::RgbImage) {
        self.inner.recycle(image);
    }
}

fn limited(video: &std::path::Path, frames: u64) -> anyhow::Result<Limited> {
    Ok(Limited {
        inner: Box::new(VideoSource::open(video)?),
        left: frames,
        limited: frames > 0,
    })
}

type BenchStages = (Box<dyn DistanceEstimator>, CameraModel, [Box<dyn Sink + Send>; 2]);

/// What both pipeline runs share: the default estimator, a field-of-view camera, and
/// the sinks of `run --out VIDEO --json FILE` writing into `dir`.
fn bench_stages(dir: &std::path::Path) -> anyhow::Result<BenchStages> {
    let estimator = estimator_from_spec(DEFAULT_ESTIMATOR, &ClassSizes::default())?;
    let camera = CameraModel::FieldOfView {
        hfov_deg: DEFAULT_HFOV_DEG,
    };
    let sinks: [Box<dyn Sink + Send>; 2] = [
        Box::new(VideoEncoder::to_file(&dir.join("bench.mp4"))),
        Box::new(JsonLines::create(&dir.join("bench.jsonl"))?),
    ];
    Ok((estimator, camera, sinks))
}

/// The whole pipeline, as `run --out VIDEO --json FILE` does it: decode, detect,
/// measure, draw, encode and write JSON.
fn run_pipeline(
    args: &BenchArgs,
    video: &std::path::Path,
    detector: monorange::YoloDetector<Box<dyn monorange::backend::Backend>>,
    backend: &str,
    precision: &str,
) -> anyhow::Result<PipelineResult> {
    let out = tempfile::tempdir()?;
    let (estimator, camera, [video_sink, json_sink]) = bench_stages(out.path())?;
    let mut engine = Engine::new(detector, estimator, camera)
        .with_sink(video_sink)
        .with_sink(json_sink);
    let mut rss_300 = None;
    let mut frames = 0u64;
    let mut on_event = |e: Event| {
        if let Event::Frame { .. } = e {
            frames += 1;
            if frames == 300 {
                rss_300 = memory_mb("VmRSS:");
            }
        }
    };
    let started = Instant::now();
    let outcome = engine.run(Box::new(limited(video, args.frames)?), &mut on_event);
    let finished = engine.finish();
    let wall_s = started.elapsed().as_secs_f64();
    let stats = outcome?;
    finished?;
    if !args.json {
        eprintln!(
            "bench: pipeline {backend}/{precision}: {} frames in {wall_s:.1} s",
            stats.run.frames
        );
    }
    Ok(PipelineResult {
        backend: backend.into(),
        precision: precision.into(),
        mode: "pipelined",
        frames: stats.run.frames,
        wall_s,
        frames_per_s: stats.run.frames as f64 / wall_s,
        stages: Some(stats.stages.summary()),
        rss_mb_after_300_frames: rss_300,
        peak_rss_mb: memory_mb("VmHWM:"),
    })
}

/// The same work on one thread, stage after stage: the baseline of the pipelining.
fn run_sequential(
    args: &BenchArgs,
    video: &std::path::Path,
    detector: Box<dyn Detector + Send>,
    backend: &str,
    precision: &str,
) -> anyhow::Result<PipelineResult> {
    let out = tempfile::tempdir()?;
    let (estimator, camera, [video_sink, json_sink]) = bench_stages(out.path())?;
    let mut pipeline = Pipeline::new(detector, estimator, camera)
        .with_sink(video_sink)
        .with_sink(json_sink);
    let mut source = limited(video, args.frames)?;
    let started = Instant::now();
    let stats = pipeline.run(&mut source, &mut |_| {})?;
    let wall_s = started.elapsed().as_secs_f64();
    Ok(PipelineResult {
        backend: backend.into(),
        precision: precision.into(),
        mode: "sequential",
        frames: stats.frames,
        wall_s,
        frames_per_s: stats.frames as f64 / wall_s,
        stages: None,
        rss_mb_after_300_frames: None,
        peak_rss_mb: None,
    })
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
        println!(
            "{:<22} {:>20} {:>20} {:>20} {:>20} {:>8.1}",
            format!("{}/{}", d.backend, d.precision),
            cell(&d.preprocess),
            cell(&d.inference),
            cell(&d.postprocess),
            cell(&d.total),
            d.frames_per_s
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
