//! `monorange run`: detect and measure over images, directories, videos and cameras.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::bail;
use clap::Args;

use monorange::camera::{CameraModel, DEFAULT_HFOV_DEG};
use monorange::describe::worker::DescribeStage;
use monorange::distance::{estimator_from_spec, ClassSizes, DEFAULT_ESTIMATOR};
use monorange::engine::Engine;
use monorange::pipeline::Event;
use monorange::sink::{AnnotatedDir, JsonLines, Sink, VideoEncoder};
use monorange::track::{ByteTracker, EgoSpeed, TrackerConfig, TrackingStage, WarningConfig};
use monorange::{Camera, DetectorConfig, Input};

use super::detector::{load_detector, parse_precision};
use super::runtime_args::{MeasureArgs, RuntimeArgs};
use super::vlm_args::VlmArgs;
use crate::config::RunConfig;
use crate::progress::frame_bar;

const VIDEO_EXTENSIONS: &[&str] = &["mp4", "mkv", "mov", "avi", "webm", "m4v"];

#[derive(Args, Debug)]
pub struct RunArgs {
    /// Images, directories of images, video files or a camera (/dev/videoN).
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Annotated output: a folder (images and videos named after their inputs) or a
    /// video file such as out.mp4 (every frame into that one video).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write one JSON object per frame to this file, or `-` for standard output.
    #[arg(long)]
    pub json: Option<PathBuf>,
    #[command(flatten)]
    pub runtime: RuntimeArgs,
    #[command(flatten)]
    pub measure: MeasureArgs,
    /// NMS IoU threshold [default: 0.45].
    #[arg(long, value_name = "F")]
    pub iou: Option<f64>,
    /// Real size of a class, CLASS=HEIGHTxWIDTH in metres (repeatable), e.g. car=1.50x1.80.
    #[arg(long = "size", value_name = "SPEC")]
    pub sizes: Vec<String>,
    /// Inference threads (0 = one per core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Track objects across frames: stable ids, filtered distance, closing speed, time
    /// to collision and warnings (videos and cameras).
    #[arg(long)]
    pub track: bool,
    /// Drop a track after this many seconds without a detection.
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    pub max_age_s: f64,
    /// Width of our lane, metres: objects within it are in our path.
    #[arg(long, value_name = "M", default_value_t = 3.5)]
    pub lane_width_m: f64,
    /// Forward collision warning below this time to collision, seconds.
    #[arg(long, value_name = "S", default_value_t = 2.5)]
    pub fcw_ttc_s: f64,
    /// Following-distance warning below this time headway, seconds (the two-second rule).
    #[arg(long, value_name = "S", default_value_t = 2.0)]
    pub min_headway_s: f64,
    /// Our own speed in km/h, for the following-distance check.
    #[arg(long, value_name = "KMH")]
    pub ego_speed_kmh: Option<f64>,
    /// Our own speed per frame: a CSV with ts_ms and speed_mps (or speed_kmh) columns.
    #[arg(long, value_name = "CSV", conflicts_with = "ego_speed_kmh")]
    pub ego_speed_csv: Option<PathBuf>,
    /// Attach a scene description to the JSON of a frame every this many seconds of
    /// video: the template narrator's at once, and with --vlm the model's when it
    /// answers (computed off the frame loop, so a slow model never slows detection).
    #[arg(long, value_name = "SECONDS")]
    pub describe_every: Option<f64>,
    #[command(flatten)]
    pub vlm: VlmArgs,
    /// Play video files in real time, like a camera: frames the pipeline cannot keep up
    /// with are dropped and counted (how the live path is tested without a camera).
    #[arg(long)]
    pub realtime: bool,
    /// Read settings from a TOML file; flags override it.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Print the effective configuration as TOML and exit.
    #[arg(long)]
    pub print_config: bool,
    /// No progress bar and no summary.
    #[arg(long, short)]
    pub quiet: bool,
}

impl RunArgs {
    fn flag_config(&self) -> RunConfig {
        RunConfig {
            iou: self.iou,
            sizes: (!self.sizes.is_empty()).then(|| self.sizes.clone()),
            threads: self.threads,
            ..self.measure.config(&self.runtime)
        }
    }
}

fn is_video_path(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| VIDEO_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
}

pub(crate) fn check_unit_interval(name: &str, v: Option<f64>) -> anyhow::Result<()> {
    match v {
        Some(x) if !(0.0..=1.0).contains(&x) => bail!("--{name} {x} is outside 0..1"),
        _ => Ok(()),
    }
}

pub(crate) fn camera_model(cfg: &RunConfig) -> anyhow::Result<CameraModel> {
    Ok(match (&cfg.camera, cfg.hfov_deg) {
        (Some(path), _) => CameraModel::Calibrated(Camera::from_file(path)?),
        (None, Some(hfov_deg)) => {
            // Validate now rather than on the first frame.
            Camera::from_hfov(640, 480, hfov_deg)?;
            CameraModel::FieldOfView { hfov_deg }
        }
        (None, None) => CameraModel::FieldOfView {
            hfov_deg: DEFAULT_HFOV_DEG,
        },
    })
}

pub(crate) fn detector_config(cfg: &RunConfig) -> DetectorConfig {
    let defaults = DetectorConfig::default();
    DetectorConfig {
        conf: cfg.conf.map_or(defaults.conf, |v| v as f32),
        iou: cfg.iou.map_or(defaults.iou, |v| v as f32),
        classes: match &cfg.classes {
            Some(list) if list.iter().any(|c| c == "all") => None,
            Some(list) => Some(list.clone()),
            None => defaults.classes,
        },
        ..defaults
    }
}

fn tracking_stage(args: &RunArgs) -> anyhow::Result<TrackingStage> {
    for (name, v) in [
        ("max-age-s", args.max_age_s),
        ("lane-width-m", args.lane_width_m),
        ("fcw-ttc-s", args.fcw_ttc_s),
        ("min-headway-s", args.min_headway_s),
    ] {
        if !(v.is_finite() && v > 0.0) {
            bail!("--{name} {v} must be a positive number");
        }
    }
    let ego = match (&args.ego_speed_csv, args.ego_speed_kmh) {
        (Some(csv), _) => EgoSpeed::from_csv(csv)?,
        (None, Some(kmh)) if kmh.is_finite() && kmh >= 0.0 => EgoSpeed::Constant { mps: kmh / 3.6 },
        (None, Some(kmh)) => bail!("--ego-speed-kmh {kmh} must be zero or more"),
        (None, None) => EgoSpeed::Unknown,
    };
    let tracker = ByteTracker::new(TrackerConfig {
        max_age_s: args.max_age_s,
        ..TrackerConfig::default()
    });
    let warnings = WarningConfig {
        lane_width_m: args.lane_width_m,
        fcw_ttc_s: args.fcw_ttc_s,
        min_headway_s: args.min_headway_s,
    };
    Ok(TrackingStage::new(Box::new(tracker), warnings, ego))
}

pub fn run(args: RunArgs) -> anyhow::Result<ExitCode> {
    let file_cfg = match &args.config {
        Some(p) => RunConfig::from_file(p)?,
        None => RunConfig::default(),
    };
    let cfg = file_cfg.merged(args.flag_config());
    if args.print_config {
        print!("{}", cfg.to_toml());
        return Ok(ExitCode::SUCCESS);
    }
    check_unit_interval("conf", cfg.conf)?;
    check_unit_interval("iou", cfg.iou)?;

    // Classify every input before loading the model, so typos fail fast.
    let mut failures = 0u64;
    let mut inputs = Vec::new();
    for path in &args.inputs {
        match Input::from_path(path) {
            Ok(input) => inputs.push(input),
            Err(e) => {
                eprintln!("monorange: error: {e}");
                failures += 1;
            }
        }
    }
    if inputs.is_empty() {
        return Ok(ExitCode::FAILURE);
    }

    let camera = camera_model(&cfg)?;
    let mut sizes = ClassSizes::default();
    for spec in cfg.sizes.iter().flatten() {
        sizes = sizes.with_override(spec).map_err(anyhow::Error::msg)?;
    }
    let estimator = estimator_from_spec(cfg.estimator.as_deref().unwrap_or(DEFAULT_ESTIMATOR), &sizes)?;

    let mut config = detector_config(&cfg);
    if args.track {
        // The tracker's second pass takes detections down to its low threshold.
        config.conf = config.conf.min(TrackerConfig::default().low_score);
    }
    let detector = load_detector(
        cfg.model.as_deref(),
        cfg.backend.as_deref(),
        parse_precision(cfg.precision.as_deref())?,
        cfg.threads.unwrap_or(0),
        config,
    )?;

    let mut engine = Engine::new(detector, estimator, camera);
    if let Some(every) = args.describe_every {
        if !(every.is_finite() && every >= 0.0) {
            bail!("--describe-every {every} must be zero or more seconds");
        }
        let ego = args.ego_speed_kmh.map(|k| k / 3.6);
        let stage = DescribeStage::new(every, args.vlm.client()?, args.vlm.template()?).with_ego_speed(ego);
        engine = engine.with_descriptions(stage);
    } else if args.vlm.vlm.is_some() {
        bail!("--vlm needs --describe-every SECONDS in run (or use monorange describe IMAGE)");
    }
    if args.track {
        let shown = detector_config(&cfg).conf;
        engine = engine.with_tracking(tracking_stage(&args)?.with_min_untracked_score(shown));
    }
    let mut outputs: Vec<String> = Vec::new();
    if let Some(out) = &args.out {
        if is_video_path(out) {
            engine = engine.with_sink(Box::new(VideoEncoder::to_file(out)));
        } else {
            engine = engine.with_sink(Box::new(AnnotatedDir::new(out)?) as Box<dyn Sink + Send>);
        }
        outputs.push(out.display().to_string());
    }
    if let Some(json) = &args.json {
        engine = engine.with_sink(Box::new(JsonLines::create(json)?));
        if json.as_os_str() != "-" {
            outputs.push(json.display().to_string());
        }
    }

    let started = Instant::now();
    let mut total = monorange::RunStats::default();
    let mut nearest: Option<(f64, String, String)> = None;
    for input in &inputs {
        let opened = if args.realtime {
            input.open_realtime()
        } else {
            input.open()
        };
        let source = match opened {
            Ok(s) => s,
            Err(e) => {
                eprintln!("monorange: error: {e}");
                failures += 1;
                continue;
            }
        };
        let bar = if args.quiet {
            indicatif::ProgressBar::hidden()
        } else {
            frame_bar(source.len_hint())
        };
        let mut on_event = |event: Event| match event {
            Event::Frame { frame, result } => {
                bar.inc(1);
                for o in &result.objects {
                    if let Some(d) = &o.distance {
                        if nearest.as_ref().is_none_or(|(m, _, _)| d.meters < *m) {
                            nearest = Some((d.meters, o.detection.class_name.to_string(), frame.source.clone()));
                        }
                    }
                }
            }
            Event::SourceError(e) => {
                bar.suspend(|| eprintln!("monorange: error: {e}"));
            }
        };
        let outcome = engine.run(source, &mut on_event);
        bar.finish_and_clear();
        let stats = match outcome {
            Ok(s) => s,
            Err(e) => {
                // Close what was written so far before reporting.
                let _ = engine.finish();
                return Err(e.into());
            }
        };
        if stats.dropped_frames > 0 {
            eprintln!(
                "monorange: dropped {} camera frame(s) to keep up in real time",
                stats.dropped_frames
            );
        }
        failures += stats.run.source_errors;
        total.frames += stats.run.frames;
        total.objects += stats.run.objects;
        total.objects_with_distance += stats.run.objects_with_distance;
    }
    engine.finish()?;

    if !args.quiet {
        let secs = started.elapsed().as_secs_f64();
        eprintln!(
            "monorange: {} frame(s), {} object(s), {} with a distance, in {:.1} s ({:.1} frames/s)",
            total.frames,
            total.objects,
            total.objects_with_distance,
            secs,
            total.frames as f64 / secs.max(1e-9)
        );
        if let Some((m, class, source)) = &nearest {
            eprintln!("monorange: nearest: {class} at {m:.1} m in {source}");
        }
        if !outputs.is_empty() {
            eprintln!("monorange: wrote {}", outputs.join(", "));
        }
    }
    if failures > 0 {
        eprintln!("monorange: {failures} input problem(s) reported above; everything else was processed");
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}
