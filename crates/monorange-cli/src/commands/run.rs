//! `monorange run`: detect and measure over images, directories, videos and cameras.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use monorange::pipeline::Event;
use monorange::{Input, Pipeline, Settings};

use crate::args::{settings, ConfigArgs, DetectorArgs, Flags, MeasureArgs, VlmArgs};
use crate::progress::frame_bar;

#[derive(Args, Debug)]
#[command(allow_negative_numbers = true)]
pub struct RunArgs {
    /// Images, directories of images, video files or a camera (/dev/videoN).
    #[arg(required_unless_present = "print_config")]
    pub inputs: Vec<PathBuf>,
    /// Annotated output: a folder (images and videos named after their inputs) or a
    /// video file such as out.mp4 (every frame into that one video).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write one JSON object per frame to this file, or `-` for standard output.
    #[arg(long)]
    pub json: Option<PathBuf>,
    #[command(flatten)]
    pub pipeline: PipelineArgs,
    /// Play video files in real time, like a camera: frames the pipeline cannot keep up
    /// with are dropped and counted (how the live path is tested without a camera).
    #[arg(long)]
    pub realtime: bool,
    #[command(flatten)]
    pub config: ConfigArgs,
    /// No progress bar and no summary.
    #[arg(long, short)]
    pub quiet: bool,
}

/// What every command that runs the pipeline takes: the detector, the distances,
/// tracking and descriptions.
#[derive(Args, Debug, Clone, Default)]
pub struct PipelineArgs {
    #[command(flatten)]
    pub detector: DetectorArgs,
    #[command(flatten)]
    pub measure: MeasureArgs,
    /// NMS IoU threshold.
    #[arg(long, value_name = "F")]
    pub iou: Option<f64>,
    /// Real size of a class, CLASS=HEIGHTxWIDTH in metres (repeatable), e.g. car=1.50x1.80.
    #[arg(long = "size", value_name = "SPEC")]
    pub sizes: Vec<String>,
    /// Inference threads (0 = one per core).
    #[arg(long)]
    pub threads: Option<usize>,
    #[command(flatten)]
    pub tracking: TrackingArgs,
    /// Attach a scene description to the JSON of a frame every this many seconds of
    /// video: the template narrator's at once, and with --vlm the model's when it
    /// answers (computed off the frame loop, so a slow model never slows detection).
    #[arg(long, value_name = "SECONDS")]
    pub describe_every: Option<f64>,
    #[command(flatten)]
    pub vlm: VlmArgs,
}

/// Tracking, time to collision and warnings.
#[derive(Args, Debug, Clone, Default)]
pub struct TrackingArgs {
    /// Track objects across frames: stable ids, filtered distance, closing speed, time
    /// to collision and warnings (videos and cameras).
    #[arg(long)]
    pub track: bool,
    /// Drop a track after this many seconds without a detection.
    #[arg(long, value_name = "S")]
    pub max_age_s: Option<f64>,
    /// Width of our lane, metres: objects within it are in our path.
    #[arg(long, value_name = "M")]
    pub lane_width_m: Option<f64>,
    /// Forward collision warning below this time to collision, seconds.
    #[arg(long, value_name = "S")]
    pub fcw_ttc_s: Option<f64>,
    /// Following-distance warning below this time headway, seconds (the two-second rule).
    #[arg(long, value_name = "S")]
    pub min_headway_s: Option<f64>,
    /// Our own speed in km/h, for the following-distance check.
    #[arg(long, value_name = "KMH")]
    pub ego_speed_kmh: Option<f64>,
    /// Our own speed per frame: a CSV with ts_ms and speed_mps (or speed_kmh) columns.
    #[arg(long, value_name = "CSV", conflicts_with = "ego_speed_kmh")]
    pub ego_speed_csv: Option<PathBuf>,
}

impl TrackingArgs {
    fn apply(&self, s: &mut Settings, f: &mut Flags) {
        let t = &mut s.tracking;
        t.enabled |= self.track;
        f.set(&mut t.max_age_s, "tracking.max_age_s", "max-age-s", &self.max_age_s);
        f.set(
            &mut t.lane_width_m,
            "tracking.lane_width_m",
            "lane-width-m",
            &self.lane_width_m,
        );
        f.set(&mut t.fcw_ttc_s, "tracking.fcw_ttc_s", "fcw-ttc-s", &self.fcw_ttc_s);
        f.set(
            &mut t.min_headway_s,
            "tracking.min_headway_s",
            "min-headway-s",
            &self.min_headway_s,
        );
        if self.ego_speed_kmh.is_some() {
            t.ego_speed_csv = None;
        }
        f.set_some(
            &mut t.ego_speed_kmh,
            "tracking.ego_speed_kmh",
            "ego-speed-kmh",
            &self.ego_speed_kmh,
        );
        if let Some(csv) = &self.ego_speed_csv {
            t.ego_speed_kmh = None;
            t.ego_speed_csv = Some(csv.clone());
        }
    }
}

impl PipelineArgs {
    pub fn apply(&self, s: &mut Settings, f: &mut Flags) -> anyhow::Result<()> {
        self.detector.apply(s, f)?;
        self.measure.apply(s, f)?;
        f.set(&mut s.detector.iou, "detector.iou", "iou", &self.iou);
        f.set(&mut s.detector.threads, "detector.threads", "threads", &self.threads);
        for spec in &self.sizes {
            let o = monorange::distance::parse_size_override(spec).map_err(|e| anyhow::anyhow!("--size {e}"))?;
            s.distance.set_size(&o);
        }
        self.tracking.apply(s, f);
        f.set_some(
            &mut s.describe.every_s,
            "describe.every_s",
            "describe-every",
            &self.describe_every,
        );
        self.vlm.apply(s, f)
    }
}

impl RunArgs {
    fn apply(&self, s: &mut Settings, f: &mut Flags) -> anyhow::Result<()> {
        self.pipeline.apply(s, f)?;
        s.run.realtime |= self.realtime;
        if let Some(out) = &self.out {
            s.output.out = Some(out.clone());
        }
        if let Some(json) = &self.json {
            s.output.json = Some(json.clone());
        }
        Ok(())
    }
}

pub fn run(args: RunArgs) -> anyhow::Result<ExitCode> {
    let (settings, flags) = settings(args.config.config.as_deref(), |s, f| args.apply(s, f))?;
    if args.config.printed(&settings) {
        return Ok(ExitCode::SUCCESS);
    }
    // Classify every input before loading the model, so typos fail fast.
    let mut failures = 0u64;
    let mut inputs = Vec::new();
    for path in &args.inputs {
        match Input::scan(path) {
            Ok((input, skipped)) => {
                if !skipped.is_empty() {
                    let names: Vec<String> = skipped.iter().map(|p| p.display().to_string()).collect();
                    eprintln!(
                        "monorange: note: {}: {} entr{} that are not images left out (give videos and folders as inputs of their own): {}",
                        path.display(),
                        skipped.len(),
                        if skipped.len() == 1 { "y" } else { "ies" },
                        names.join(", ")
                    );
                }
                inputs.push(input);
            }
            Err(e) => {
                eprintln!("monorange: error: {e}");
                failures += 1;
            }
        }
    }
    if inputs.is_empty() {
        return Ok(ExitCode::FAILURE);
    }
    VlmArgs::warn_missing_key(&settings);
    let mut pipeline = Pipeline::builder(&settings)
        .for_inputs(&inputs)
        .build()
        .map_err(|e| flags.explain(e))?;
    for note in pipeline.notes() {
        eprintln!("monorange: note: {note}");
    }
    let signal = crate::signals::stop_on_signal(pipeline.stop_handle())?;

    let mut bar = indicatif::ProgressBar::hidden();
    let mut model_failures = 0u64;
    let mut failed_outputs: Vec<String> = Vec::new();
    let stats = pipeline.run(&inputs, &mut |event| match event {
        Event::SourceStarted { len_hint } => {
            if !args.quiet {
                bar = frame_bar(len_hint);
            }
        }
        Event::Frame { .. } => bar.inc(1),
        Event::SourceError(e) => bar.suspend(|| eprintln!("monorange: error: {e}")),
        Event::OutputError(e) => {
            failed_outputs.push(e.to_string());
            bar.suspend(|| eprintln!("monorange: error: {e}"));
        }
        Event::ModelError(e) => {
            model_failures += 1;
            if model_failures == 1 {
                bar.suspend(|| eprintln!("monorange: error: {e} (frames keep the template description)"));
            }
        }
        Event::SourceFinished { dropped_frames } => {
            bar.finish_and_clear();
            if dropped_frames > 0 {
                eprintln!("monorange: dropped {dropped_frames} camera frame(s) to keep up in real time");
            }
        }
    })?;
    failures += stats.source_errors + stats.output_errors;
    if model_failures > 0 {
        eprintln!("monorange: the vision-language model failed {model_failures} time(s)");
        failures += 1;
    }

    if !args.quiet {
        let secs = stats.wall.as_secs_f64();
        eprintln!(
            "monorange: {} frame(s), {} object(s), {} with a distance, in {:.1} s ({:.1} frames/s)",
            stats.frames,
            stats.objects,
            stats.objects_with_distance,
            secs,
            stats.frames as f64 / secs.max(1e-9)
        );
        if let Some(n) = &stats.nearest {
            eprintln!(
                "monorange: nearest: {} at {:.1} m in {}",
                n.class, n.distance_m, n.source
            );
        }
        let outputs: Vec<String> = [&settings.output.out, &settings.output.json]
            .into_iter()
            .flatten()
            .filter(|p| p.as_os_str() != "-")
            .map(|p| p.display().to_string())
            .filter(|p| !failed_outputs.iter().any(|f| f.contains(p.as_str())))
            .collect();
        if !outputs.is_empty() {
            eprintln!("monorange: wrote {}", outputs.join(", "));
        }
    }
    if let Some(code) = signal.received() {
        eprintln!(
            "monorange: stopped by {}: the frames before it were processed and written",
            signal.name()
        );
        return Ok(ExitCode::from(code));
    }
    if failures > 0 {
        eprintln!("monorange: {failures} problem(s) reported above; everything else was processed and written");
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}
