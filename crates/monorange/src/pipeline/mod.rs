//! The one way in: [`Pipeline::from_settings`] assembles every stage from
//! [`Settings`], and [`Pipeline::run`] is the one frame loop, over a list of inputs:
//!
//! ```text
//! source ─▶ decode ─▶ pre-process ─▶ inference + distance + tracking + description ─▶ sinks
//! ```
//!
//! The loop has one contract whichever [`Schedule`] lays it on threads: frames come
//! out in order, each input starts its own time line (tracks and description
//! intervals restart), an unreadable item or input is reported as an event and
//! skipped, an output that fails is reported once and closed while the others go
//! on, a detector error ends the run, and the outputs are always finished before
//! `run` returns, so what was written stays readable.
//!
//! ```no_run
//! use monorange::{Input, Pipeline, Settings};
//! let mut settings = Settings::default();
//! settings.tracking.enabled = true;
//! let mut pipeline = Pipeline::from_settings(&settings)?;
//! let inputs = [Input::from_path("dashcam.mp4".as_ref())?];
//! pipeline.run(&inputs, &mut |event| {
//!     if let monorange::pipeline::Event::Frame { frame, result } = event {
//!         println!("frame {}: {} objects", frame.index, result.objects.len());
//!     }
//! })?;
//! # Ok::<(), monorange::Error>(())
//! ```

mod build;
mod plan;
mod schedule;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde::Serialize;

pub use build::{camera_choice, load_detector, PipelineBuilder};
pub(crate) use build::{load_detector_cached, prompt_template, vlm_client};
pub use plan::{DetectorPlan, Plan};

use crate::camera::{Camera, CameraChoice};
use crate::describe::worker::DescribeStage;
use crate::describe::Scene;
use crate::detect::{Detector, LetterboxTransform, Letterboxer};
use crate::distance::DistanceEstimator;
use crate::error::{Error, Result};
use crate::frame::{
    CameraEstimate, CameraMount, Detection, EstimateSource, Frame, FrameResult, MeasuredObject, RoadReading,
};
use crate::geometry::BBox;
use crate::latency::{LatencyHistogram, LatencySummary};
use crate::mount::SelfCalibration;
use crate::road::{LaneCalibration, LaneStage};
use crate::settings::{Schedule, Settings};
use crate::sink::{OutputFate, Outputs};
use crate::source::{FrameSource, Input};
use crate::track::TrackingStage;

/// What happened in a run, in order.
pub enum Event<'a> {
    /// An input was opened; its frames follow.
    SourceStarted {
        /// Frames expected, when known.
        len_hint: Option<u64>,
    },
    /// A frame was processed; it goes to every sink.
    Frame {
        /// The frame.
        frame: &'a Frame,
        /// What was found in it.
        result: &'a FrameResult,
    },
    /// An input that could not be opened, or one item of it that could not be read;
    /// the loop went on.
    SourceError(&'a Error),
    /// An output failed (it names the input and the output); it is closed for the
    /// rest of the run and the other outputs go on.
    OutputError(&'a Error),
    /// The vision-language model failed on a frame (the frame carries the template
    /// description and a note instead).
    ModelError(&'a Error),
    /// An input is done.
    SourceFinished {
        /// Frames of a live source dropped to keep up.
        dropped_frames: u64,
    },
}

/// Latency of each stage, per frame.
#[derive(Debug, Clone, Default)]
pub struct StageLatencies {
    /// Frame decoding.
    pub decode: LatencyHistogram,
    /// Letterbox and normalisation.
    pub preprocess: LatencyHistogram,
    /// The runtime's inference.
    pub inference: LatencyHistogram,
    /// Decode, NMS, distances, tracking, descriptions.
    pub postprocess: LatencyHistogram,
    /// Lane finding (a part of post-processing).
    pub lanes: LatencyHistogram,
    /// Writing to the outputs.
    pub sinks: LatencyHistogram,
}

/// Summaries of [`StageLatencies`], for reports.
#[derive(Debug, Clone, Serialize)]
pub struct StageSummary {
    /// Frame decoding.
    pub decode: LatencySummary,
    /// Letterbox and normalisation.
    pub preprocess: LatencySummary,
    /// The runtime's inference.
    pub inference: LatencySummary,
    /// Decode, NMS, distances, tracking, descriptions.
    pub postprocess: LatencySummary,
    /// Lane finding (a part of post-processing).
    pub lanes: LatencySummary,
    /// Writing to the outputs.
    pub sinks: LatencySummary,
}

impl StageLatencies {
    /// Count, mean and percentiles of each stage.
    pub fn summary(&self) -> StageSummary {
        StageSummary {
            decode: self.decode.summary(),
            preprocess: self.preprocess.summary(),
            inference: self.inference.summary(),
            postprocess: self.postprocess.summary(),
            lanes: self.lanes.summary(),
            sinks: self.sinks.summary(),
        }
    }
}

/// What a run did, over all its inputs.
#[derive(Debug, Clone, Default)]
pub struct RunStats {
    /// Frames processed.
    pub frames: u64,
    /// Objects detected.
    pub objects: u64,
    /// Objects with a distance.
    pub objects_with_distance: u64,
    /// Inputs that could not be opened and items that could not be read.
    pub source_errors: u64,
    /// Frames of a live source dropped because the pipeline was busy.
    pub dropped_frames: u64,
    /// Outputs that failed during the run.
    pub output_errors: u64,
    /// What became of each output, in the order of the settings (the annotated
    /// output, then the JSON), then the caller's own sinks.
    pub outputs: Vec<OutputFate>,
    /// Requests to the vision-language model that failed.
    pub model_errors: u64,
    /// Latencies by stage.
    pub stages: StageLatencies,
    /// Wall-clock time of the run.
    pub wall: Duration,
    /// The nearest object of the whole run.
    pub nearest: Option<Nearest>,
    /// The run was asked to stop (see [`Pipeline::stop_handle`]) before its inputs ended.
    pub stopped: bool,
}

/// An object at the smallest distance seen, and where.
#[derive(Debug, Clone, PartialEq)]
pub struct Nearest {
    /// Its distance, metres.
    pub distance_m: f64,
    /// Its class.
    pub class: String,
    /// The input it was seen in.
    pub source: String,
}

impl RunStats {
    /// The run in lines for a person: frames, objects and speed, the nearest object,
    /// and the files written in full.
    pub fn summary(&self) -> Vec<String> {
        let secs = self.wall.as_secs_f64();
        let mut lines = vec![format!(
            "{} frame(s), {} object(s), {} with a distance, in {secs:.1} s ({:.1} frames/s)",
            self.frames,
            self.objects,
            self.objects_with_distance,
            self.frames as f64 / secs.max(1e-9)
        )];
        if let Some(n) = &self.nearest {
            lines.push(format!("nearest: {} at {:.1} m in {}", n.class, n.distance_m, n.source));
        }
        let written: Vec<String> = self
            .outputs
            .iter()
            .filter(|o| o.written)
            .filter_map(|o| o.path.as_ref())
            .filter(|p| p.as_os_str() != "-")
            .map(|p| p.display().to_string())
            .collect();
        if !written.is_empty() {
            lines.push(format!("wrote {}", written.join(", ")));
        }
        lines
    }

    fn count(&mut self, frame: &Frame, result: &FrameResult) {
        self.frames += 1;
        self.objects += result.objects.len() as u64;
        for o in &result.objects {
            let Some(d) = &o.distance else { continue };
            self.objects_with_distance += 1;
            if self.nearest.as_ref().is_none_or(|n| d.meters < n.distance_m) {
                self.nearest = Some(Nearest {
                    distance_m: d.meters,
                    class: o.detection.class_name.to_string(),
                    source: frame.source.clone(),
                });
            }
        }
    }
}

/// Gives each detection its distance.
pub fn measure_detections(
    detections: Vec<Detection>,
    estimator: &dyn DistanceEstimator,
    camera: &Camera,
) -> Vec<MeasuredObject> {
    detections
        .into_iter()
        .map(|detection| MeasuredObject {
            distance: estimator.estimate(&detection, camera),
            bearing: Some(crate::road::bearing(camera, &detection)),
            detection,
            track: None,
            place: Default::default(),
        })
        .collect()
}

/// Everything a prepared frame goes through: inference, distance, tracking and
/// descriptions. Both schedules call this, so a frame's result never depends on
/// how the loop is laid on threads.
pub(crate) struct Stages {
    detector: Box<dyn Detector>,
    estimator: Box<dyn DistanceEstimator>,
    camera: CameraChoice,
    /// The traffic's estimate of the camera's mount: asked for (`--self-calibrate`),
    /// or a part of the road's estimate.
    self_calibration: Option<SelfCalibration>,
    /// `--self-calibrate`: the traffic's estimate alone, as asked, whatever the camera gives.
    traffic_asked: bool,
    /// The lanes' estimate, where the camera gives no height (`road.camera_estimate`).
    lane_calibration: Option<LaneCalibration>,
    tracking: Option<TrackingStage>,
    /// The lane finder, when the settings ask for lanes.
    lanes: Option<LaneStage>,
    /// The corridor's width where no lanes are found, metres.
    corridor_width_m: f64,
    /// Riders and their machines made one road user.
    merge_riders: bool,
    describing: Option<DescribeStage>,
}

impl Stages {
    /// Each source has its own time line: tracks and intervals do not carry over.
    fn reset(&mut self) {
        if let Some(t) = self.tracking.as_mut() {
            t.reset();
        }
        if let Some(c) = self.self_calibration.as_mut() {
            c.reset();
        }
        if let Some(c) = self.lane_calibration.as_mut() {
            c.reset();
        }
        if let Some(l) = self.lanes.as_mut() {
            l.reset();
        }
        if let Some(d) = self.describing.as_mut() {
            d.reset();
        }
    }

    fn process_frame(
        &mut self,
        frame: &Frame,
        input: &[f32],
        transform: &LetterboxTransform,
        latencies: &mut StageLatencies,
    ) -> Result<FrameResult> {
        let t0 = Instant::now();
        let detections = self.detector.detect_prepared(input, transform)?;
        latencies.inference.record(t0.elapsed());
        self.process_detections(frame, detections, latencies)
    }

    /// Distance, tracking and descriptions for a frame's detections.
    fn process_detections(
        &mut self,
        frame: &Frame,
        detections: Vec<Detection>,
        latencies: &mut StageLatencies,
    ) -> Result<FrameResult> {
        let mut camera = self.camera.for_frame(frame.width(), frame.height())?;
        let t0 = Instant::now();
        let (camera_mount, camera_estimate) = self.calibrate(frame, &detections, &mut camera);
        let detections = match self.merge_riders {
            true => crate::detect::merge_riders(detections),
            false => detections,
        };
        let objects = measure_detections(detections, self.estimator.as_ref(), &camera);
        let estimating =
            self.lane_calibration.is_some() && camera_estimate.is_none_or(|e| e.source != EstimateSource::Given);
        let road = self.lanes.as_mut().map(|l| {
            let t_lanes = Instant::now();
            let mut reading = match camera_estimate {
                None if estimating => RoadReading::corridor(
                    "no lanes: the camera's height is being estimated from the road (no estimate yet)".into(),
                ),
                _ => l.find(frame, &camera, &objects),
            };
            latencies.lanes.record(t_lanes.elapsed());
            if camera_estimate.is_some_and(|e| !e.scale_ready) {
                // Metres from a height still this uncertain are not a speed.
                reading.ego_speed = None;
                reading.scale_ready = false;
            }
            reading
        });
        let mut result = FrameResult {
            objects,
            camera_mount,
            camera_estimate,
            road,
            ..Default::default()
        };
        let ts_s = frame.ts_ms / 1000.0;
        if let Some(tracking) = self.tracking.as_mut() {
            tracking.apply(ts_s, &mut result);
        }
        // Lanes on the filtered distances, then the warnings for the lead they give.
        crate::road::assign(result.road.as_ref(), self.corridor_width_m, &mut result.objects);
        if let Some(tracking) = self.tracking.as_mut() {
            tracking.warn(ts_s, &mut result);
        }
        latencies.postprocess.record(t0.elapsed());
        if let Some(describing) = self.describing.as_mut() {
            describing.apply(frame, &camera, &mut result);
        }
        Ok(result)
    }

    /// The camera's mount for this frame, applied to `camera`: as `--self-calibrate`
    /// asks (the traffic's, as `camera_mount` too), as the camera gives it, or as
    /// the road (lanes and traffic) shows it where the camera gives no height.
    fn calibrate(
        &mut self,
        frame: &Frame,
        detections: &[Detection],
        camera: &mut Camera,
    ) -> (Option<CameraMount>, Option<CameraEstimate>) {
        if self.traffic_asked {
            let Some(c) = self.self_calibration.as_mut() else {
                return (None, CameraEstimate::given(camera));
            };
            c.observe(frame.index, frame.ts_ms, detections, camera);
            c.apply(camera);
            let estimate = c.estimate().map(|e| e.camera_estimate());
            return (
                c.estimate().map(|e| e.reading()),
                estimate.or_else(|| CameraEstimate::given(camera)),
            );
        }
        let given = CameraEstimate::given(camera);
        let (Some(lanes), None) = (self.lane_calibration.as_mut(), given) else {
            return (None, given);
        };
        let occluders: Vec<BBox> = detections.iter().map(|d| d.bbox).collect();
        lanes.observe(frame, camera, &occluders);
        let traffic = self.self_calibration.as_mut().and_then(|c| {
            c.observe(frame.index, frame.ts_ms, detections, camera);
            c.estimate()
        });
        let estimate = crate::mount::fuse_estimates(lanes.estimate(), traffic);
        if let Some(e) = &estimate {
            e.apply(camera);
        }
        (None, estimate)
    }

    /// Reports what went wrong beside the frame: the model's failures.
    fn report(&mut self, on_event: &mut dyn FnMut(Event), stats: &mut RunStats) {
        let Some(describing) = self.describing.as_mut() else {
            return;
        };
        for e in describing.take_failures() {
            stats.model_errors += 1;
            on_event(Event::ModelError(&e));
        }
    }
}

/// A detector, an estimator, a camera model, optional tracking and descriptions,
/// and the sinks, run by one frame loop.
pub struct Pipeline {
    settings: Settings,
    plan: Plan,
    stages: Stages,
    letterboxer: Letterboxer,
    outputs: Outputs,
    stop: Arc<AtomicBool>,
    /// Latencies of the frames given to `process`, kept so that a frame does not
    /// allocate its histograms anew.
    process_latencies: StageLatencies,
}

impl Pipeline {
    /// Assembles every stage from the settings: the model on its runtime, the
    /// camera, the estimator with its class sizes, tracking, descriptions and the
    /// outputs.
    pub fn from_settings(settings: &Settings) -> Result<Pipeline> {
        PipelineBuilder::new(settings).build()
    }

    /// The same, with parts of your own (a detector, extra sinks).
    pub fn builder(settings: &Settings) -> PipelineBuilder {
        PipelineBuilder::new(settings)
    }

    /// A flag that, once set (from a signal handler, another thread), ends the run
    /// after the frames in flight: the outputs are closed as at the end of the inputs.
    pub fn stop_handle(&self) -> Arc<AtomicBool> {
        self.stop.clone()
    }

    /// The settings it was built from: what was asked.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// What the builder decided for this pipeline (the settings keep what was asked).
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// What the user should know about how the stages run (a model that runs at its
    /// own input size only, and why).
    pub fn notes(&self) -> Vec<String> {
        self.stages.detector.notes()
    }

    /// Uses another camera from now on (for a request that names its own); the
    /// camera it replaces comes back. Self-calibration starts afresh: the mount it
    /// found belongs to the other camera.
    pub fn set_camera(&mut self, camera: CameraChoice) -> CameraChoice {
        if let Some(c) = self.stages.self_calibration.as_mut() {
            c.reset();
        }
        if let Some(c) = self.stages.lane_calibration.as_mut() {
            c.reset();
        }
        std::mem::replace(&mut self.stages.camera, camera)
    }

    /// The camera for a frame of this size.
    pub fn camera_for(&self, width: u32, height: u32) -> Result<Camera> {
        self.stages.camera.for_frame(width, height)
    }

    /// The distance estimator.
    pub fn estimator(&self) -> &dyn DistanceEstimator {
        self.stages.estimator.as_ref()
    }

    /// The detector's boxes of one frame, without distances.
    pub fn detect(&mut self, frame: &Frame) -> Result<Vec<Detection>> {
        let transform = self.letterboxer.apply(&frame.image)?;
        self.stages
            .detector
            .detect_prepared(&self.letterboxer.tensor, &transform)
    }

    /// One frame through every stage but the sinks: what `run` would write for it.
    /// Frames given one after another share tracks and description intervals, as
    /// the frames of one source do.
    pub fn process(&mut self, frame: &Frame) -> Result<FrameResult> {
        let transform = self.letterboxer.apply(&frame.image)?;
        self.stages
            .process_frame(frame, &self.letterboxer.tensor, &transform, &mut self.process_latencies)
    }

    /// One frame's result and its scene, in the words a description needs (our
    /// speed and lane from the tracking settings).
    pub fn scene(&mut self, frame: &Frame) -> Result<(FrameResult, Scene)> {
        let result = self.process(frame)?;
        let camera = self.camera_for(frame.width(), frame.height())?;
        let t = &self.settings.tracking;
        let scene = Scene::from_result(&result, &camera, t.ego_speed_mps());
        Ok((result, scene))
    }

    /// Starts tracks and description intervals afresh, as a new source does.
    pub fn reset(&mut self) {
        self.stages.reset();
    }

    /// Runs every input, in order, through the stages and into the sinks (see the
    /// module's contract). Inputs that cannot be opened are reported and skipped.
    pub fn run(&mut self, inputs: &[Input], on_event: &mut dyn FnMut(Event)) -> Result<RunStats> {
        let (format, realtime) = (self.settings.run.decode, self.settings.run.realtime);
        let streams = self.settings.run.stream_options();
        let sources = inputs
            .iter()
            .map(|input| input.clone().with_stream_options(streams).open_with(format, realtime));
        self.run_sources(sources, on_event)
    }

    /// Runs sources of your own, with the same contract as [`Pipeline::run`].
    pub fn run_sources(
        &mut self,
        sources: impl IntoIterator<Item = Result<Box<dyn FrameSource + Send>>>,
        on_event: &mut dyn FnMut(Event),
    ) -> Result<RunStats> {
        let started = Instant::now();
        let mut stats = RunStats::default();
        let mut outcome = Ok(());
        for source in sources {
            if self.stop.load(Ordering::SeqCst) {
                break;
            }
            let source = match source {
                Ok(s) => s,
                Err(e) => {
                    stats.source_errors += 1;
                    on_event(Event::SourceError(&e));
                    continue;
                }
            };
            on_event(Event::SourceStarted {
                len_hint: source.len_hint(),
            });
            self.stages.reset();
            let dropped_before = stats.dropped_frames;
            let preprocessor = self.stages.detector.preprocessor();
            let run = &self.settings.run;
            let reading = schedule::Reading {
                source,
                limit: (run.max_frames > 0).then_some(run.max_frames),
                stop: &self.stop,
                taken: 0,
            };
            outcome = match run.schedule {
                Schedule::Sequential => schedule::sequential(
                    &mut self.stages,
                    &mut self.letterboxer,
                    &mut self.outputs,
                    reading,
                    on_event,
                    &mut stats,
                ),
                Schedule::Threaded => schedule::threaded(
                    &mut self.stages,
                    preprocessor,
                    &mut self.outputs,
                    reading,
                    run.queue_depth,
                    on_event,
                    &mut stats,
                ),
            };
            on_event(Event::SourceFinished {
                dropped_frames: stats.dropped_frames - dropped_before,
            });
            if outcome.is_err() {
                break;
            }
        }
        stats.stopped = self.stop.load(Ordering::SeqCst);
        let (failed, fates) = self.outputs.finish();
        for e in failed {
            stats.output_errors += 1;
            on_event(Event::OutputError(&e));
        }
        stats.outputs = fates;
        stats.wall = started.elapsed();
        outcome.map(|_| stats)
    }
}

#[cfg(test)]
mod tests;
