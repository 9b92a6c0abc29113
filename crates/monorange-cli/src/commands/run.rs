//! `monorange run`: detect and measure over images, directories, videos and cameras.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use monorange::pipeline::Event;
use monorange::source::scan_inputs;
use monorange::{Pipeline, Settings};

use crate::args::{known_inputs, note_missing_key, settings, ConfigArgs, EventArgs, Flags, PipelineArgs};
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
    /// Also record the run as MCAP (Foxglove, Lichtblick, Rerun open it): the
    /// camera image, boxes and labels, the objects on the road in metres, each
    /// frame's JSON record and warnings, on the source's own time line.
    #[arg(long, value_name = "FILE")]
    pub mcap: Option<PathBuf>,
    #[command(flatten)]
    pub events: EventArgs,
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
        if let Some(mcap) = &self.mcap {
            s.output.mcap = Some(mcap.clone());
        }
        self.events.apply(s, f);
        Ok(())
    }
}

pub fn run(args: RunArgs) -> anyhow::Result<ExitCode> {
    let (settings, flags) = settings(args.config.config.as_deref(), |s, f| args.apply(s, f))?;
    if args.config.printed(&settings, &known_inputs(&args.inputs)) {
        return Ok(ExitCode::SUCCESS);
    }
    let scanned = scan_inputs(&args.inputs);
    for note in &scanned.notes {
        eprintln!("monorange: note: {note}");
    }
    for e in &scanned.errors {
        eprintln!("monorange: error: {e}");
    }
    let (inputs, mut failures) = (scanned.inputs, scanned.errors.len() as u64);
    if inputs.is_empty() {
        return Ok(ExitCode::FAILURE);
    }
    note_missing_key(&settings);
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
    let stats = pipeline.run(&inputs, &mut |event| match event {
        Event::SourceStarted { len_hint } => {
            if !args.quiet {
                bar = frame_bar(len_hint);
            }
        }
        Event::Frame { .. } => bar.inc(1),
        Event::SourceError(e) => bar.suspend(|| eprintln!("monorange: error: {e}")),
        Event::OutputError(e) => bar.suspend(|| eprintln!("monorange: error: {e}")),
        Event::ModelError(e) => {
            model_failures += 1;
            if model_failures == 1 {
                bar.suspend(|| eprintln!("monorange: error: {e} (frames keep the template description)"));
            }
        }
        Event::SourceFinished { dropped_frames } => {
            bar.finish_and_clear();
            if dropped_frames > 0 {
                eprintln!("monorange: dropped {dropped_frames} frame(s) of a live source to keep up in real time");
            }
        }
    })?;
    failures += stats.source_errors + stats.output_errors;
    if model_failures > 0 {
        eprintln!("monorange: the vision-language model failed {model_failures} time(s)");
        failures += 1;
    }

    if !args.quiet {
        for line in stats.summary() {
            eprintln!("monorange: {line}");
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
