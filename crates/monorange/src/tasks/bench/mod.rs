//! Benchmarks measured in one run, so that figures compare as ratios: each
//! detector step per runtime and precision, and the whole pipeline of `run VIDEO
//! --out VIDEO --json FILE` under each schedule.

mod precision;

use std::fmt;
use std::path::PathBuf;

use serde::Serialize;

use crate::backend::{BackendChoice, Precision};
use crate::detect::timing::{time_detector, DetectorTiming};
use crate::detect::Detector;
use crate::detect::InputSize;
use crate::error::{Error, Result};
use crate::frame::Detection;
use crate::latency::LatencySummary;
use crate::pipeline::{load_detector, load_detector_cached, DetectorPlan, Event, Pipeline, Plan, StageSummary};
use crate::settings::{CameraSettings, DetectorSettings, RoadSettings, Schedule, Settings};
use crate::source::{FrameSource, Input, VideoSource};
use precision::compare_detections;
pub use precision::PrecisionReport;

/// What to measure.
#[derive(Debug, Clone)]
pub struct BenchPlan {
    /// The video of the pipeline runs; its first frame feeds the detector runs.
    pub video: PathBuf,
    /// The detector every run starts from (model, threads, classes, thresholds);
    /// each run sets its runtime, precision, input size and requests.
    pub detector: DetectorSettings,
    /// The camera the whole pipeline measures with (its height lets it find lanes).
    pub camera: CameraSettings,
    /// Whether the pipeline finds lanes.
    pub road: RoadSettings,
    /// Runtimes and precisions, in order.
    pub combos: Vec<(BackendChoice, Precision)>,
    /// Untimed detector iterations first.
    pub warmup: usize,
    /// Timed detector iterations.
    pub iterations: usize,
    /// Pipeline: at most this many frames of the video (0: all).
    pub frames: u64,
    /// Skip the pipeline runs.
    pub detector_only: bool,
    /// Also the sequential schedule, the baseline of the threaded one.
    pub sequential: bool,
    /// Detector input sizes (`imgsz` values), in order; the pipeline runs at the
    /// first and the last.
    pub imgsz: Vec<InputSize>,
}

#[derive(Debug, Serialize)]
pub struct DetectorResult {
    pub backend: String,
    pub precision: String,
    /// The size asked for (`--imgsz`) and the network input it gave for the frame.
    pub imgsz: String,
    pub input: String,
    #[serde(flatten)]
    pub timing: DetectorTiming,
}

/// From nothing to the first frame's detections.
#[derive(Debug, Serialize)]
pub struct StartupResult {
    pub backend: String,
    pub precision: String,
    pub input: String,
    /// With an empty cache: the model rewritten and compiled.
    pub cold_ms: f64,
    /// With the cache the cold start filled.
    pub cached_ms: f64,
}

#[derive(Debug, Serialize)]
pub struct PipelineResult {
    pub backend: String,
    pub precision: String,
    /// `pipelined` (the threaded schedule) or `sequential`.
    pub mode: &'static str,
    /// What it wrote: `video+json` (`--out` and `--json`) or `json`.
    pub outputs: &'static str,
    pub imgsz: String,
    /// Inferences in flight.
    pub requests: usize,
    pub frames: u64,
    pub wall_s: f64,
    pub frames_per_s: f64,
    pub stages: Option<StageSummary>,
    pub rss_mb_after_300_frames: Option<f64>,
    pub peak_rss_mb: Option<f64>,
}

/// Every measurement of one benchmark run.
#[derive(Debug, Serialize)]
pub struct BenchReport {
    /// The video.
    pub video: String,
    /// Its width, pixels.
    pub width: u32,
    /// Its height, pixels.
    pub height: u32,
    /// Its frame rate.
    pub video_fps: f64,
    /// CPU threads of this machine.
    pub cpu_threads: usize,
    /// Start-up times.
    pub startup: Vec<StartupResult>,
    /// Detector latencies.
    pub detector: Vec<DetectorResult>,
    /// Pipeline throughputs.
    pub pipeline: Vec<PipelineResult>,
}

impl BenchPlan {
    /// The plan for `settings`' detector on `video` (the bundled dashcam clip when
    /// none), over the runtimes `backend` and precisions `precision` name (`all`, or
    /// one) at the comma-separated input sizes `imgsz`; one warm-up and one timed
    /// iteration until the caller says more.
    pub fn new(
        settings: &Settings,
        video: Option<PathBuf>,
        backend: &str,
        precision: &str,
        imgsz: &str,
    ) -> Result<BenchPlan> {
        let mut camera = settings.camera.clone();
        let video = match video {
            Some(v) => v,
            None => {
                let clip = crate::assets::fixtures_dir()
                    .map(|d| d.join("udacity/test_video.mp4"))
                    .filter(|p| p.exists())
                    .ok_or_else(|| Error::InvalidArgument("give a video to benchmark on".into()))?;
                // The bundled clip comes with its camera, so that lanes are found too.
                if camera.file.is_none() {
                    camera.file = Some(clip.with_file_name("test_video.camera.toml"));
                }
                clip
            }
        };
        let imgsz = imgsz
            .split(',')
            .map(|s| {
                s.trim()
                    .parse()
                    .map_err(|e: String| Error::setting("imgsz", format!("{}: {e}", s.trim())))
            })
            .collect::<Result<_>>()?;
        Ok(BenchPlan {
            video,
            detector: settings.detector.clone(),
            camera,
            road: settings.road.clone(),
            combos: combos(backend, precision)?,
            warmup: 1,
            iterations: 1,
            frames: 0,
            detector_only: false,
            sequential: false,
            imgsz,
        })
    }
}

/// Resident memory of this process (`VmRSS`) or its peak (`VmHWM`), MiB.
pub fn memory_mb(field: &str) -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with(field))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// The runtimes and precisions that `backend` and `precision` name: `all`, or one.
/// ONNX Runtime runs this model in f32 only.
pub fn combos(backend: &str, precision: &str) -> Result<Vec<(BackendChoice, Precision)>> {
    let backends: Vec<BackendChoice> = match backend {
        "all" if BackendChoice::Auto.resolve() == BackendChoice::OpenVino => {
            vec![BackendChoice::OpenVino, BackendChoice::OnnxRuntime]
        }
        "all" => vec![BackendChoice::OnnxRuntime],
        other => match other.parse::<BackendChoice>() {
            Ok(b @ (BackendChoice::OpenVino | BackendChoice::OnnxRuntime)) => vec![b],
            _ => {
                return Err(Error::setting(
                    "backend",
                    format!("{other}: bench measures all, openvino or onnxruntime"),
                ))
            }
        },
    };
    let precisions: Vec<Precision> = match precision {
        "all" => vec![Precision::F32, Precision::Bf16],
        p => vec![p.parse().map_err(|e: String| Error::setting("precision", e))?],
    };
    let mut out = Vec::new();
    for b in backends {
        for &p in &precisions {
            let p = match (b, p) {
                (BackendChoice::OpenVino, p) => p,
                (_, Precision::Bf16) if precision != "all" => {
                    return Err(Error::setting(
                        "precision",
                        format!("bf16 needs the openvino backend; {b} runs this model in f32"),
                    ))
                }
                _ => Precision::F32,
            };
            if !out.contains(&(b, p)) {
                out.push((b, p));
            }
        }
    }
    Ok(out)
}

/// Runs the plan; `progress` hears a line per measurement.
pub fn run_bench(plan: &BenchPlan, progress: &mut dyn FnMut(String)) -> Result<BenchReport> {
    let mut first = VideoSource::open(&plan.video)?;
    let info = first.info().clone();
    let frame = first.next_frame()?.ok_or_else(|| Error::Video {
        path: plan.video.clone(),
        reason: "no frames".into(),
    })?;
    drop(first);
    let mut report = BenchReport {
        video: plan.video.display().to_string(),
        width: info.width,
        height: info.height,
        video_fps: info.fps,
        cpu_threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
        startup: Vec::new(),
        detector: Vec::new(),
        pipeline: Vec::new(),
    };
    for &(backend, precision) in &plan.combos {
        let base = DetectorSettings {
            backend,
            precision,
            ..plan.detector.clone()
        };
        let fitted = DetectorSettings {
            imgsz: plan.imgsz.last().copied().unwrap_or_default(),
            ..base.clone()
        };
        let startup = time_startup(&fitted, &frame)?;
        progress(format!(
            "start-up {backend}/{precision} at {}: {:.0} ms cold, {:.0} ms cached",
            startup.input, startup.cold_ms, startup.cached_ms
        ));
        report.startup.push(startup);
        for &imgsz in &plan.imgsz {
            let detector = DetectorSettings { imgsz, ..base.clone() };
            let (w, h) = imgsz.for_frame(frame.width(), frame.height());
            let timing = time_detector(
                &mut load_detector(&detector, &frame_by_frame(&detector))?,
                &frame,
                plan.warmup,
                plan.iterations,
            )?;
            progress(format!(
                "detector {backend}/{precision} at {h}x{w}: {:.1} ms median",
                timing.total.median_ms
            ));
            report.detector.push(DetectorResult {
                backend: backend.to_string(),
                precision: precision.to_string(),
                imgsz: imgsz.to_string(),
                input: format!("{h}x{w}"),
                timing,
            });
        }
        if plan.detector_only {
            continue;
        }
        let mut runs = Vec::new();
        let mut sizes: Vec<InputSize> = plan
            .imgsz
            .first()
            .into_iter()
            .chain(plan.imgsz.last())
            .copied()
            .collect();
        sizes.dedup();
        let in_flight: &[usize] = if backend.resolve() == BackendChoice::OpenVino {
            &[1, 2, 4]
        } else {
            &[1]
        };
        for &imgsz in &sizes {
            for &requests in in_flight {
                runs.push((Schedule::Threaded, imgsz, requests, true));
            }
            if plan.sequential {
                runs.push((Schedule::Sequential, imgsz, 1, true));
            }
        }
        // JSON alone, as a fleet's analytics run it, with the most in flight.
        if let (Some(&imgsz), Some(&requests)) = (sizes.last(), in_flight.last()) {
            runs.push((Schedule::Threaded, imgsz, requests, false));
        }
        for (schedule, imgsz, requests, video) in runs {
            let detector = DetectorSettings {
                imgsz,
                requests,
                ..base.clone()
            };
            let p = run_pipeline(plan, &detector, schedule, video)?;
            progress(format!(
                "pipeline {backend}/{precision} {schedule} --imgsz {imgsz}, {requests} in flight, {}: {} frames in {:.1} s",
                p.outputs, p.frames, p.wall_s
            ));
            report.pipeline.push(p);
        }
    }
    Ok(report)
}

/// Start-up to the first frame's detections, with an empty model cache and then
/// with the cache that start filled.
fn time_startup(detector: &DetectorSettings, frame: &crate::frame::Frame) -> Result<StartupResult> {
    let cache = ScratchDir::new("cache")?;
    let once = || -> Result<f64> {
        let t0 = std::time::Instant::now();
        let mut d = load_detector_cached(detector, &frame_by_frame(detector), Some(cache.0.clone()))?;
        d.detect(frame)?;
        Ok(t0.elapsed().as_secs_f64() * 1000.0)
    };
    let cold_ms = once()?;
    let cached_ms = once()?;
    let (w, h) = detector.imgsz.for_frame(frame.width(), frame.height());
    Ok(StartupResult {
        backend: detector.backend.to_string(),
        precision: detector.precision.to_string(),
        input: format!("{h}x{w}"),
        cold_ms,
        cached_ms,
    })
}

/// The whole pipeline, as `run VIDEO --out VIDEO --json FILE` does it: decode, detect,
/// measure, draw, encode and write JSON; without `video`, JSON only.
fn run_pipeline(
    plan: &BenchPlan,
    detector: &DetectorSettings,
    schedule: Schedule,
    video: bool,
) -> Result<PipelineResult> {
    let out = ScratchDir::new("run")?;
    let mut settings = Settings {
        detector: detector.clone(),
        camera: plan.camera.clone(),
        road: plan.road.clone(),
        ..Settings::default()
    };
    settings.run.schedule = schedule;
    settings.run.max_frames = plan.frames;
    settings.output.out = video.then(|| out.0.join("bench.mp4"));
    settings.output.json = Some(out.0.join("bench.jsonl"));
    let inputs = [Input::Video(plan.video.clone())];
    let mut pipeline = Pipeline::builder(&settings).for_inputs(&inputs).build()?;
    let (mut frames, mut rss_300) = (0u64, None);
    let stats = pipeline.run(&inputs, &mut |e| {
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
        outputs: if video { "video+json" } else { "json" },
        imgsz: detector.imgsz.to_string(),
        requests: pipeline.plan().detector.requests,
        frames: stats.frames,
        wall_s,
        frames_per_s: stats.frames as f64 / wall_s.max(1e-9),
        stages: threaded.then(|| stats.stages.summary()),
        rss_mb_after_300_frames: rss_300.filter(|_| threaded),
        peak_rss_mb: memory_mb("VmHWM:").filter(|_| threaded),
    })
}

/// The plan of a detector run frame by frame, outside the frame loop.
fn frame_by_frame(detector: &DetectorSettings) -> DetectorPlan {
    let settings = Settings {
        detector: detector.clone(),
        ..Settings::default()
    };
    Plan::for_detector(&settings).detector
}

/// A folder for the benchmark's outputs, removed afterwards.
struct ScratchDir(PathBuf);

impl ScratchDir {
    fn new(name: &str) -> Result<Self> {
        let dir = std::env::temp_dir().join(format!("monorange-bench-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
        Ok(ScratchDir(dir))
    }
}

impl Drop for ScratchDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A [`compare_precision`] report as JSON, its reference run named f32 and the other bf16.
pub fn precision_json(r: &PrecisionReport) -> serde_json::Value {
    let mut j = serde_json::to_value(r).unwrap_or_default();
    j["f32_detections"] = r.reference_detections.into();
    j["bf16_detections"] = r.other_detections.into();
    j
}

/// A [`compare_precision`] report as two lines of text.
pub fn precision_text(r: &PrecisionReport) -> String {
    format!(
        "{} photos: f32 {} detections, bf16 {}; {} matched (IoU >= 0.5, same class), {} changed class\n\
         score |delta|: mean {:.4}, max {:.4};  box IoU: mean {:.4}, min {:.4};  largest edge move: mean {:.2} px, max {:.2} px\n",
        r.photos,
        r.reference_detections,
        r.other_detections,
        r.matched,
        r.class_changed,
        r.mean_abs_score_delta,
        r.max_abs_score_delta,
        r.mean_iou,
        r.min_iou,
        r.mean_edge_delta_px,
        r.max_edge_delta_px
    )
}

/// Runs the photos (files or folders) through OpenVINO in f32 and in bf16 and
/// reports how much the detections differ.
pub fn compare_precision(photos: &[PathBuf], detector: &DetectorSettings) -> Result<PrecisionReport> {
    let detect_all = |precision: Precision| -> Result<Vec<Vec<Detection>>> {
        let settings = DetectorSettings {
            backend: BackendChoice::OpenVino,
            precision,
            ..detector.clone()
        };
        let mut detector = load_detector(&settings, &frame_by_frame(&settings))?;
        let mut out = Vec::new();
        for p in photos {
            let mut source = Input::from_path(p)?.open()?;
            while let Some(frame) = source.next_frame()? {
                out.push(detector.detect(&frame)?);
            }
        }
        Ok(out)
    };
    Ok(compare_detections(
        &detect_all(Precision::F32)?,
        &detect_all(Precision::Bf16)?,
    ))
}

impl fmt::Display for BenchReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let r = self;
        writeln!(
            f,
            "{}: {}x{} at {:.2} FPS; {} CPU threads",
            r.video, r.width, r.height, r.video_fps, r.cpu_threads
        )?;
        writeln!(f, "\nStart-up to the first detections (ms): empty cache / cached")?;
        for s in &r.startup {
            writeln!(
                f,
                "{:<22} {:>9} {:>8.0} / {:.0}",
                format!("{}/{}", s.backend, s.precision),
                s.input,
                s.cold_ms,
                s.cached_ms
            )?;
        }
        writeln!(f, "\nDetector, one frame at a time (ms: median / p90 / p99)")?;
        writeln!(
            f,
            "{:<22} {:>9} {:>20} {:>20} {:>20} {:>20} {:>8}",
            "backend", "input", "pre-process", "inference", "post-process", "total", "FPS"
        )?;
        let cell = |s: &LatencySummary| format!("{:.2} / {:.2} / {:.2}", s.median_ms, s.p90_ms, s.p99_ms);
        for d in &r.detector {
            let t = &d.timing;
            writeln!(
                f,
                "{:<22} {:>9} {:>20} {:>20} {:>20} {:>20} {:>8.1}",
                format!("{}/{}", d.backend, d.precision),
                d.input,
                cell(&t.preprocess),
                cell(&t.inference),
                cell(&t.postprocess),
                cell(&t.total),
                t.frames_per_s
            )?;
        }
        if r.pipeline.is_empty() {
            return Ok(());
        }
        writeln!(
            f,
            "\nWhole pipeline: decode -> detect -> distance -> annotate -> encode (+ JSON)"
        )?;
        writeln!(
            f,
            "{:<22} {:<11} {:<10} {:>7} {:>9} {:>7} {:>8} {:>8}   per-stage median ms (decode, pre, infer, post [lanes], sinks)   RSS MiB",
            "backend", "mode", "outputs", "imgsz", "in flight", "frames", "wall s", "FPS"
        )?;
        for p in &r.pipeline {
            let stages = p
                .stages
                .as_ref()
                .map(|s| {
                    format!(
                        "{:.1}, {:.1}, {:.1}, {:.2} [{:.2}], {:.1}",
                        s.decode.median_ms,
                        s.preprocess.median_ms,
                        s.inference.median_ms,
                        s.postprocess.median_ms,
                        s.lanes.median_ms,
                        s.sinks.median_ms
                    )
                })
                .unwrap_or_default();
            let rss = match (p.rss_mb_after_300_frames, p.peak_rss_mb) {
                (Some(a), Some(b)) => format!("{a:.0} at 300 frames, peak {b:.0}"),
                (None, Some(b)) => format!("peak {b:.0}"),
                _ => String::new(),
            };
            writeln!(
                f,
                "{:<22} {:<11} {:<10} {:>7} {:>9} {:>7} {:>8.2} {:>8.1}   {:<52} {rss}",
                format!("{}/{}", p.backend, p.precision),
                p.mode,
                p.outputs,
                p.imgsz,
                p.requests,
                p.frames,
                p.wall_s,
                p.frames_per_s,
                stages
            )?;
        }
        Ok(())
    }
}
