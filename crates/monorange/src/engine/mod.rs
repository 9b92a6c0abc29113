//! The pipelined frame loop. Decode, pre-process, inference (with post-processing
//! and distance) and the sinks (drawing, encoding, JSON) each run on their own
//! thread, joined by bounded channels:
//!
//! ```text
//! source ─▶ decode ─[q]─▶ pre-process ─[q]─▶ inference + distance ─[q]─▶ sinks
//!             ▲                 ▲                    │                     │
//!             │                 └──── input buffers ─┘                     │
//!             └──────────────────────── frame buffers ─────────────────────┘
//! ```
//!
//! Inference never waits for I/O while a frame is queued; frames stay in order
//! (every stage is first-in first-out); a slow stage holds the others back
//! (back-pressure) instead of letting queues grow, so memory stays flat over any
//! length of video; input tensors and frame buffers go back to their producers and
//! are reused. A live source (a camera) never waits: when the queue is full its
//! newest frame is dropped and counted.

pub mod latency;

use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::time::{Duration, Instant};

use serde::Serialize;

pub use latency::{LatencyHistogram, LatencySummary};

use crate::camera::CameraModel;
use crate::describe::worker::DescribeStage;
use crate::detect::letterbox::{LetterboxTransform, Letterboxer};
use crate::detect::Detection;
use crate::distance::DistanceEstimator;
use crate::error::{Error, Result};
use crate::pipeline::{measure, Event, RunStats};
use crate::sink::{FrameResult, Sink};
use crate::source::{Frame, FrameSource, RgbImage};
use crate::track::TrackingStage;

/// A detector split at its pre-processing, so that pre-processing can run on
/// another thread than inference.
pub trait StagedDetector: Send {
    /// A pre-processor for this detector's input, to be moved to another thread.
    fn preprocessor(&self) -> Letterboxer;

    /// Inference and post-processing of an input prepared by the pre-processor.
    fn detect_prepared(&mut self, input: &[f32], transform: &LetterboxTransform) -> Result<Vec<Detection>>;
}

/// Latency of each stage, per frame.
#[derive(Debug, Clone, Default)]
pub struct StageLatencies {
    pub decode: LatencyHistogram,
    pub preprocess: LatencyHistogram,
    pub inference: LatencyHistogram,
    pub postprocess: LatencyHistogram,
    pub sinks: LatencyHistogram,
}

/// Summaries of [`StageLatencies`], for reports.
#[derive(Debug, Clone, Serialize)]
pub struct StageSummary {
    pub decode: LatencySummary,
    pub preprocess: LatencySummary,
    pub inference: LatencySummary,
    pub postprocess: LatencySummary,
    pub sinks: LatencySummary,
}

impl StageLatencies {
    pub fn summary(&self) -> StageSummary {
        StageSummary {
            decode: self.decode.summary(),
            preprocess: self.preprocess.summary(),
            inference: self.inference.summary(),
            postprocess: self.postprocess.summary(),
            sinks: self.sinks.summary(),
        }
    }
}

/// What a pipelined run did.
#[derive(Debug, Clone, Default)]
pub struct EngineStats {
    pub run: RunStats,
    /// Frames of a live source dropped because the pipeline was busy.
    pub dropped_frames: u64,
    pub stages: StageLatencies,
    pub wall: Duration,
}

/// Frames in flight between two stages. Two keeps every stage busy while bounding
/// memory to a handful of frames.
pub const DEFAULT_QUEUE_DEPTH: usize = 2;

enum Item<T> {
    Ready(T),
    SourceError(Error),
}

struct Prepared {
    frame: Frame,
    transform: LetterboxTransform,
    input: Vec<f32>,
}

/// The pipelined engine: a detector, an estimator, a camera model and sinks.
pub struct Engine<D: StagedDetector> {
    detector: D,
    estimator: Box<dyn DistanceEstimator>,
    camera: CameraModel,
    sinks: Vec<Box<dyn Sink + Send>>,
    queue_depth: usize,
    tracking: Option<TrackingStage>,
    describing: Option<DescribeStage>,
}

impl<D: StagedDetector> Engine<D> {
    pub fn new(detector: D, estimator: Box<dyn DistanceEstimator>, camera: CameraModel) -> Self {
        Engine {
            detector,
            estimator,
            camera,
            sinks: Vec::new(),
            queue_depth: DEFAULT_QUEUE_DEPTH,
            tracking: None,
            describing: None,
        }
    }

    /// Describes some frames (template at once, a model off the loop).
    pub fn with_descriptions(mut self, describing: DescribeStage) -> Self {
        self.describing = Some(describing);
        self
    }

    /// Tracks objects across frames (in the inference stage, in frame order).
    pub fn with_tracking(mut self, tracking: TrackingStage) -> Self {
        self.tracking = Some(tracking);
        self
    }

    pub fn with_sink(mut self, sink: Box<dyn Sink + Send>) -> Self {
        self.sinks.push(sink);
        self
    }

    pub fn with_queue_depth(mut self, depth: usize) -> Self {
        self.queue_depth = depth.max(1);
        self
    }

    /// Runs every frame of `source` through the stages. Errors of single source
    /// items go to `on_event` and are skipped; a detector or sink error stops the
    /// run. `on_event` sees each frame once its result is known, in order. Several
    /// sources may run one after another into the same sinks; call
    /// [`Engine::finish`] after the last one, also after an error, so that what was
    /// written stays readable.
    pub fn run(&mut self, source: Box<dyn FrameSource + Send>, on_event: &mut dyn FnMut(Event)) -> Result<EngineStats> {
        let depth = self.queue_depth;
        let started = Instant::now();
        // Each source has its own time line: tracks and intervals do not carry over.
        if let Some(t) = self.tracking.as_mut() {
            t.reset();
        }
        if let Some(d) = self.describing.as_mut() {
            d.reset();
        }
        let (decoded_tx, decoded_rx) = mpsc::sync_channel::<Item<Frame>>(depth);
        let (prepared_tx, prepared_rx) = mpsc::sync_channel::<Item<Prepared>>(depth);
        let (measured_tx, measured_rx) = mpsc::sync_channel::<(Frame, FrameResult)>(depth);
        // Buffer pools: enough buffers for every slot in flight, never more.
        let (free_inputs_tx, free_inputs_rx) = mpsc::sync_channel::<Vec<f32>>(2 * depth + 2);
        let (free_images_tx, free_images_rx) = mpsc::sync_channel::<RgbImage>(3 * depth + 3);
        let preprocessor = self.detector.preprocessor();
        let mut sinks = std::mem::take(&mut self.sinks);

        let mut stats = EngineStats::default();
        let outcome = std::thread::scope(|scope| {
            let decode = scope.spawn(move || decode_stage(source, decoded_tx, free_images_rx));
            let prepare = scope.spawn(move || prepare_stage(preprocessor, decoded_rx, prepared_tx, free_inputs_rx));
            let sink_stage = scope.spawn(move || {
                let outcome = sink_stage(&mut sinks, measured_rx, free_images_tx);
                (sinks, outcome)
            });
            let measured = self.measure_stage(prepared_rx, measured_tx, free_inputs_tx, on_event, &mut stats);
            let joined = |name: &str| Error::InvalidArgument(format!("the {name} stage panicked"));
            let (dropped, decode_times) = decode.join().map_err(|_| joined("decode"))?;
            let prepare_times = prepare.join().map_err(|_| joined("pre-process"))?;
            let (returned_sinks, (sink_times, sink_outcome)) = sink_stage.join().map_err(|_| joined("sink"))?;
            self.sinks = returned_sinks;
            stats.dropped_frames = dropped;
            stats.stages.decode = decode_times;
            stats.stages.preprocess = prepare_times;
            stats.stages.sinks = sink_times;
            measured.and(sink_outcome)
        });
        stats.wall = started.elapsed();
        outcome.map(|_| stats)
    }

    /// Closes every sink; the first error wins.
    pub fn finish(&mut self) -> Result<()> {
        crate::sink::finish_all(&mut self.sinks)
    }

    /// Inference, post-processing and distance, on the calling thread.
    fn measure_stage(
        &mut self,
        prepared: Receiver<Item<Prepared>>,
        measured: SyncSender<(Frame, FrameResult)>,
        free_inputs: SyncSender<Vec<f32>>,
        on_event: &mut dyn FnMut(Event),
        stats: &mut EngineStats,
    ) -> Result<()> {
        for item in prepared {
            let p = match item {
                Item::Ready(p) => p,
                Item::SourceError(e) => {
                    stats.run.source_errors += 1;
                    on_event(Event::SourceError(&e));
                    continue;
                }
            };
            let camera = self.camera.for_frame(p.frame.width(), p.frame.height())?;
            let t0 = Instant::now();
            let detections = self.detector.detect_prepared(&p.input, &p.transform)?;
            let t1 = Instant::now();
            let objects = measure(detections, self.estimator.as_ref(), &camera);
            stats.stages.inference.record(t1 - t0);
            stats.stages.postprocess.record(t1.elapsed());
            // The pool is sized for every buffer in flight; a full pool just frees it.
            let _ = free_inputs.try_send(p.input);
            let mut result = FrameResult {
                objects,
                ..Default::default()
            };
            if let Some(tracking) = self.tracking.as_mut() {
                tracking.apply(p.frame.ts_ms / 1000.0, &camera, &mut result);
            }
            if let Some(describing) = self.describing.as_mut() {
                describing.apply(&p.frame, &camera, &mut result);
            }
            stats.run.frames += 1;
            stats.run.objects += result.objects.len() as u64;
            stats.run.objects_with_distance += result.objects.iter().filter(|o| o.distance.is_some()).count() as u64;
            on_event(Event::Frame {
                frame: &p.frame,
                result: &result,
            });
            if measured.send((p.frame, result)).is_err() {
                // The sink stage stopped on an error; it reports it.
                break;
            }
        }
        Ok(())
    }
}

fn decode_stage(
    mut source: Box<dyn FrameSource + Send>,
    out: SyncSender<Item<Frame>>,
    free_images: Receiver<RgbImage>,
) -> (u64, LatencyHistogram) {
    let mut times = LatencyHistogram::default();
    let mut dropped = 0;
    let live = source.is_live();
    loop {
        while let Ok(image) = free_images.try_recv() {
            source.recycle(image);
        }
        let t0 = Instant::now();
        let item = match source.next_frame() {
            Ok(Some(frame)) => Item::Ready(frame),
            Ok(None) => break,
            Err(e) => Item::SourceError(e),
        };
        times.record(t0.elapsed());
        if live {
            match out.try_send(item) {
                Ok(()) => {}
                Err(TrySendError::Full(_)) => dropped += 1,
                Err(TrySendError::Disconnected(_)) => break,
            }
        } else if out.send(item).is_err() {
            break;
        }
    }
    (dropped, times)
}

fn prepare_stage(
    mut letterboxer: Letterboxer,
    decoded: Receiver<Item<Frame>>,
    out: SyncSender<Item<Prepared>>,
    free_inputs: Receiver<Vec<f32>>,
) -> LatencyHistogram {
    let mut times = LatencyHistogram::default();
    for item in decoded {
        let next = match item {
            Item::Ready(frame) => {
                let t0 = Instant::now();
                match letterboxer.apply(&frame.image) {
                    Ok(transform) => {
                        // Hand the filled buffer on and keep a recycled one (or a new
                        // one while the pool fills up) for the next frame.
                        let mut input = free_inputs.try_recv().unwrap_or_else(|_| letterboxer.tensor.clone());
                        std::mem::swap(&mut input, &mut letterboxer.tensor);
                        times.record(t0.elapsed());
                        Item::Ready(Prepared {
                            frame,
                            transform,
                            input,
                        })
                    }
                    Err(e) => Item::SourceError(e),
                }
            }
            Item::SourceError(e) => Item::SourceError(e),
        };
        if out.send(next).is_err() {
            break;
        }
    }
    times
}

fn sink_stage(
    sinks: &mut [Box<dyn Sink + Send>],
    measured: Receiver<(Frame, FrameResult)>,
    free_images: SyncSender<RgbImage>,
) -> (LatencyHistogram, Result<()>) {
    let mut times = LatencyHistogram::default();
    let mut outcome = Ok(());
    'frames: for (frame, result) in measured {
        let t0 = Instant::now();
        for sink in sinks.iter_mut() {
            if let Err(e) = sink.write(&frame, &result) {
                outcome = Err(e);
                break 'frames;
            }
        }
        times.record(t0.elapsed());
        let _ = free_images.try_send(frame.image);
    }
    (times, outcome)
}

#[cfg(test)]
mod tests {
    use std::sync::{Arc, Mutex};

    use super::*;
    use crate::distance::{PinholeEstimator, SizeCue};
    use crate::geometry::BBox;
    use crate::source::SourceKind;

    /// Frames whose first pixel's red value is the frame index (mod 256); item 3 is damaged.
    struct Numbered {
        next: u64,
        count: u64,
        live: bool,
        pace: Duration,
    }

    impl FrameSource for Numbered {
        fn next_frame(&mut self) -> Result<Option<Frame>> {
            if self.next >= self.count {
                return Ok(None);
            }
            std::thread::sleep(self.pace);
            let i = self.next;
            self.next += 1;
            if i == 3 && !self.live {
                return Err(Error::InvalidArgument("damaged item 3".into()));
            }
            let mut image = RgbImage::new(64, 48);
            image.get_pixel_mut(0, 0).0[0] = (i % 256) as u8;
            Ok(Some(Frame {
                image,
                source: "numbered".into(),
                index: i,
                ts_ms: i as f64 * 40.0,
                kind: SourceKind::Video { fps: 25.0 },
            }))
        }
        fn is_live(&self) -> bool {
            self.live
        }
    }

    /// One car per frame; slow when asked, failing at a given frame when asked.
    struct FakeDetector {
        delay: Duration,
    }

    impl StagedDetector for FakeDetector {
        fn preprocessor(&self) -> Letterboxer {
            Letterboxer::new(32, 32)
        }
        fn detect_prepared(&mut self, _input: &[f32], _t: &LetterboxTransform) -> Result<Vec<Detection>> {
            std::thread::sleep(self.delay);
            Ok(vec![Detection {
                bbox: BBox::new(10.0, 10.0, 30.0, 25.0),
                score: 0.9,
                class_id: 2,
                class_name: Arc::from("car"),
            }])
        }
    }

    /// Records the frame indices it is given; fails at `fail_at`.
    struct Recorder {
        seen: Arc<Mutex<Vec<u64>>>,
        fail_at: Option<u64>,
    }

    impl Sink for Recorder {
        fn write(&mut self, frame: &Frame, result: &FrameResult) -> Result<()> {
            assert_eq!(result.objects.len(), 1);
            assert_eq!(frame.image.get_pixel(0, 0).0[0] as u64, frame.index % 256);
            if Some(frame.index) == self.fail_at {
                return Err(Error::InvalidArgument("disk full".into()));
            }
            self.seen
                .lock()
                .map_err(|_| Error::InvalidArgument("poisoned".into()))?
                .push(frame.index);
            Ok(())
        }
    }

    fn engine(delay_ms: u64, seen: &Arc<Mutex<Vec<u64>>>, fail_at: Option<u64>) -> Engine<FakeDetector> {
        let estimator = Box::new(PinholeEstimator::new(SizeCue::Height, Default::default()));
        Engine::new(
            FakeDetector {
                delay: Duration::from_millis(delay_ms),
            },
            estimator,
            CameraModel::default(),
        )
        .with_sink(Box::new(Recorder {
            seen: seen.clone(),
            fail_at,
        }))
    }

    #[test]
    fn every_frame_comes_out_once_in_order_and_damaged_items_are_reported() {
        let seen = Arc::new(Mutex::new(Vec::new()));
        let mut e = engine(0, &seen, None);
        let mut events = Vec::new();
        let source = Numbered {
            next: 0,
            count: 300,
            live: false,
            pace: Duration::ZERO,
        };
        let stats = e
            .run(Box::new(source), &mut |ev| match ev {
                Event::Frame { frame, .. } => events.push(frame.index as i64),
                Event::SourceError(_) => events.push(-1),
            })
            .unwrap();
        e.finish().unwrap();
        let expected: Vec<u64> = (0..300).filter(|&i| i != 3).collect();
        assert_eq!(*seen.lock().unwrap(), expected);
        assert_eq!(
            (stats.run.frames, stats.run.source_errors, stats.dropped_frames),
            (299, 1, 0)
        );
        assert_eq!(&events[..5], &[0, 1, 2, -1, 4]);
        assert_eq!(stats.stages.inference.summary().count, 299);
    }

    #[test]
    fn a_live_source_drops_frames_instead_of_falling_behind() {
        let seen = Arc::new(Mutex::new(Vec::new()));
        // Frames every 2 ms, inference 10 ms: most frames cannot be taken.
        let mut e = engine(10, &seen, None);
        let source = Numbered {
            next: 0,
            count: 200,
            live: true,
            pace: Duration::from_millis(2),
        };
        let stats = e.run(Box::new(source), &mut |_| {}).unwrap();
        let seen = seen.lock().unwrap();
        assert!(stats.dropped_frames > 50, "{stats:?}");
        assert_eq!(stats.run.frames + stats.dropped_frames, 200);
        assert!(seen.windows(2).all(|w| w[0] < w[1]), "still in order");
    }

    #[test]
    fn a_sink_error_stops_the_run_and_is_returned() {
        let seen = Arc::new(Mutex::new(Vec::new()));
        let mut e = engine(0, &seen, Some(50));
        let source = Numbered {
            next: 0,
            count: 10_000,
            live: false,
            pace: Duration::ZERO,
        };
        let err = e.run(Box::new(source), &mut |_| {}).unwrap_err();
        assert!(err.to_string().contains("disk full"), "{err}");
        let seen = seen.lock().unwrap();
        assert_eq!(seen.last(), Some(&49));
    }
}
