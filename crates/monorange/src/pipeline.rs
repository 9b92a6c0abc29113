//! The frame loop: source -> detector -> distance -> sinks.

use crate::camera::{Camera, CameraModel};
use crate::detect::Detection;
use crate::detect::Detector;
use crate::distance::DistanceEstimator;
use crate::error::{Error, Result};
use crate::sink::{FrameResult, MeasuredObject, Sink};
use crate::source::{Frame, FrameSource};

/// What happened to one item of a source.
pub enum Event<'a> {
    /// A frame was processed and written to every sink.
    Frame { frame: &'a Frame, result: &'a FrameResult },
    /// One item of the source could not be read; the loop went on.
    SourceError(&'a Error),
}

/// Counts for a finished run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RunStats {
    pub frames: u64,
    pub objects: u64,
    pub objects_with_distance: u64,
    pub source_errors: u64,
}

/// Gives each detection its distance.
pub fn measure(detections: Vec<Detection>, estimator: &dyn DistanceEstimator, camera: &Camera) -> Vec<MeasuredObject> {
    detections
        .into_iter()
        .map(|detection| MeasuredObject {
            distance: estimator.estimate(&detection, camera),
            detection,
            track: None,
        })
        .collect()
}

/// Wires the stages together. The library depends only on the stage traits; the
/// command line assembles a pipeline from its flags.
pub struct Pipeline {
    detector: Box<dyn Detector + Send>,
    estimator: Box<dyn DistanceEstimator>,
    camera: CameraModel,
    sinks: Vec<Box<dyn Sink + Send>>,
}

impl Pipeline {
    pub fn new(detector: Box<dyn Detector + Send>, estimator: Box<dyn DistanceEstimator>, camera: CameraModel) -> Self {
        Pipeline {
            detector,
            estimator,
            camera,
            sinks: Vec::new(),
        }
    }

    pub fn with_sink(mut self, sink: Box<dyn Sink + Send>) -> Self {
        self.sinks.push(sink);
        self
    }

    /// Detection and distance for one frame.
    pub fn process(&mut self, frame: &Frame) -> Result<FrameResult> {
        let camera = self.camera.for_frame(frame.width(), frame.height())?;
        let detections = self.detector.detect(frame)?;
        let objects = measure(detections, self.estimator.as_ref(), &camera);
        Ok(FrameResult {
            objects,
            ..Default::default()
        })
    }

    /// Runs every frame of `source` through the stages and into the sinks. Errors
    /// of single source items are passed to `on_event` and skipped; errors of the
    /// detector or of a sink stop the run (sinks are still finished, so what was
    /// written stays readable).
    pub fn run(&mut self, source: &mut dyn FrameSource, on_event: &mut dyn FnMut(Event)) -> Result<RunStats> {
        let mut stats = RunStats::default();
        let outcome = self.run_inner(source, on_event, &mut stats);
        let finished = self.finish();
        outcome.and(finished).map(|_| stats)
    }

    fn run_inner(
        &mut self,
        source: &mut dyn FrameSource,
        on_event: &mut dyn FnMut(Event),
        stats: &mut RunStats,
    ) -> Result<()> {
        loop {
            let frame = match source.next_frame() {
                Ok(Some(frame)) => frame,
                Ok(None) => return Ok(()),
                Err(e) => {
                    stats.source_errors += 1;
                    on_event(Event::SourceError(&e));
                    continue;
                }
            };
            let result = self.process(&frame)?;
            for sink in &mut self.sinks {
                sink.write(&frame, &result)?;
            }
            stats.frames += 1;
            stats.objects += result.objects.len() as u64;
            stats.objects_with_distance += result.objects.iter().filter(|o| o.distance.is_some()).count() as u64;
            on_event(Event::Frame {
                frame: &frame,
                result: &result,
            });
        }
    }

    /// Closes every sink; the first error wins.
    pub fn finish(&mut self) -> Result<()> {
        crate::sink::finish_all(&mut self.sinks)
    }
}
