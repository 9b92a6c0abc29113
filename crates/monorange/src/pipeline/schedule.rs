//! Two ways to lay the same frame loop on threads. Both read a source item by item,
//! letterbox it, hand it to [`Stages::process_frame`], report it and write it to every
//! sink, in order; they differ only in what overlaps.
//!
//! The threaded schedule runs decode, pre-processing, measuring and the sinks each
//! on a thread of its own, joined by bounded channels:
//!
//! ```text
//! source ─▶ decode ─[q]─▶ pre-process ─[q]─▶ inference + distance ─[q]─▶ sinks
//!             ▲                 ▲                    │                     │
//!             │                 └──── input buffers ─┘                     │
//!             └──────────────────────── frame buffers ─────────────────────┘
//! ```
//!
//! Inference never waits for I/O while a frame is queued; a slow stage holds the
//! others back instead of letting queues grow, so memory stays flat over any length
//! of video; input tensors and frame buffers go back to their producers. A live
//! source (a camera) never waits: when the queue is full its newest frame is
//! dropped and counted.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TryRecvError, TrySendError};
use std::time::Instant;

use super::{Event, RunStats, Stages};
use crate::detect::{LetterboxTransform, Letterboxer};
use crate::error::{Error, Result};
use crate::frame::{Frame, FrameResult, Warning};
use crate::latency::LatencyHistogram;
use crate::picture::Pixels;
use crate::sink::Outputs;
use crate::source::FrameSource;

/// One item of a source: a frame, or why it could not be read.
enum Item<T> {
    Ready(T),
    /// The error, and whether it is a live source's (a lost stream, whose next frame
    /// says it is back).
    SourceError(Error, bool),
}

/// A source as the loop reads it: at most `limit` items, and none once the run has
/// been asked to stop.
pub(super) struct Reading<'a> {
    pub source: Box<dyn FrameSource + Send>,
    pub limit: Option<u64>,
    pub stop: &'a AtomicBool,
    pub taken: u64,
}

impl Reading<'_> {
    /// The next item, or `None` at the end.
    fn next_item(&mut self) -> Option<Item<Frame>> {
        if self.limit.is_some_and(|l| self.taken >= l) || self.stop.load(Ordering::SeqCst) {
            return None;
        }
        self.taken += 1;
        match self.source.next_frame() {
            Ok(Some(frame)) => Some(Item::Ready(frame)),
            Ok(None) => None,
            Err(e) => Some(Item::SourceError(e, self.source.is_live())),
        }
    }
}

/// A live source's loss, kept until its next frame says it is back.
struct Interruption {
    since: Instant,
    reason: String,
}

impl Interruption {
    /// The first error of a loss starts it; the retries after it do not.
    fn note(slot: &mut Option<Interruption>, live: bool, e: &Error) {
        if live && slot.is_none() {
            *slot = Some(Interruption {
                since: Instant::now(),
                reason: e.to_string(),
            });
        }
    }

    /// The warning on the frame that came back.
    fn warn(slot: Option<Interruption>, result: &mut FrameResult) {
        if let Some(i) = slot {
            result.warnings.push(Warning::stream_back(&i.reason, i.since.elapsed()));
        }
    }
}

fn report_outputs(failed: Vec<Error>, on_event: &mut dyn FnMut(Event), stats: &mut RunStats) {
    for e in failed {
        stats.output_errors += 1;
        on_event(Event::OutputError(&e));
    }
}

/// Every stage in turn on the calling thread.
pub(super) fn sequential(
    stages: &mut Stages,
    letterboxer: &mut Letterboxer,
    outputs: &mut Outputs,
    mut reading: Reading,
    on_event: &mut dyn FnMut(Event),
    stats: &mut RunStats,
) -> Result<()> {
    let mut interrupted = None;
    loop {
        let t0 = Instant::now();
        let Some(item) = reading.next_item() else {
            return Ok(());
        };
        stats.stages.decode.record(t0.elapsed());
        let frame = match item {
            Item::Ready(frame) => frame,
            Item::SourceError(e, live) => {
                stats.source_errors += 1;
                Interruption::note(&mut interrupted, live, &e);
                on_event(Event::SourceError(&e));
                continue;
            }
        };
        let t0 = Instant::now();
        let transform = match letterboxer.apply(&frame.image) {
            Ok(t) => t,
            Err(e) => {
                stats.source_errors += 1;
                on_event(Event::SourceError(&e));
                continue;
            }
        };
        stats.stages.preprocess.record(t0.elapsed());
        let mut result = stages.process_frame(&frame, &letterboxer.tensor, &transform, &mut stats.stages)?;
        Interruption::warn(interrupted.take(), &mut result);
        stages.report(on_event, stats);
        stats.count(&frame, &result);
        on_event(Event::Frame {
            frame: &frame,
            result: &result,
        });
        let t0 = Instant::now();
        let failed = outputs.write(&frame, &result);
        stats.stages.sinks.record(t0.elapsed());
        report_outputs(failed, on_event, stats);
        reading.source.recycle(frame.image.into_pixels());
    }
}

struct Prepared {
    frame: Frame,
    transform: LetterboxTransform,
    input: Vec<f32>,
}

/// Decode, pre-processing, measuring (on the calling thread) and the sinks overlap.
pub(super) fn threaded(
    stages: &mut Stages,
    preprocessor: Letterboxer,
    outputs: &mut Outputs,
    reading: Reading,
    depth: usize,
    on_event: &mut dyn FnMut(Event),
    stats: &mut RunStats,
) -> Result<()> {
    let depth = depth.max(1);
    let (decoded_tx, decoded_rx) = mpsc::sync_channel::<Item<Frame>>(depth);
    let (prepared_tx, prepared_rx) = mpsc::sync_channel::<Item<Prepared>>(depth);
    let (measured_tx, measured_rx) = mpsc::sync_channel::<(Frame, FrameResult)>(depth);
    // Buffer pools: enough buffers for every slot in flight, never more.
    let (free_inputs_tx, free_inputs_rx) = mpsc::sync_channel::<Vec<f32>>(2 * depth + 2);
    let (free_images_tx, free_images_rx) = mpsc::sync_channel::<Pixels>(3 * depth + 3);
    // Output failures come back to the measuring thread, which reports events.
    let (failed_tx, failed_rx) = mpsc::channel::<Error>();
    let mut owned = std::mem::take(outputs);

    std::thread::scope(|scope| {
        let decode = scope.spawn(move || decode_stage(reading, decoded_tx, free_images_rx));
        let prepare = scope.spawn(move || prepare_stage(preprocessor, decoded_rx, prepared_tx, free_inputs_rx));
        let sink_stage = scope.spawn(move || {
            let times = sink_stage(&mut owned, measured_rx, free_images_tx, failed_tx);
            (owned, times)
        });
        let measured = measure_stage(
            stages,
            prepared_rx,
            measured_tx,
            free_inputs_tx,
            &failed_rx,
            on_event,
            stats,
        );
        let joined = |name: &str| Error::InvalidArgument(format!("the {name} stage panicked"));
        let (dropped, decode_times) = decode.join().map_err(|_| joined("decode"))?;
        let prepare_times = prepare.join().map_err(|_| joined("pre-process"))?;
        let (returned, sink_times) = sink_stage.join().map_err(|_| joined("sink"))?;
        *outputs = returned;
        report_outputs(failed_rx.try_iter().collect(), on_event, stats);
        stats.dropped_frames += dropped;
        stats.stages.decode.merge(&decode_times);
        stats.stages.preprocess.merge(&prepare_times);
        stats.stages.sinks.merge(&sink_times);
        measured
    })
}

/// Measures prepared frames in order. A detector with more than one inference in
/// flight gets the next frame before it is asked for this one's boxes when the next
/// frame is already queued; the frames wait here meanwhile, so results still leave
/// in frame order.
fn measure_stage(
    stages: &mut Stages,
    prepared: Receiver<Item<Prepared>>,
    measured: SyncSender<(Frame, FrameResult)>,
    free_inputs: SyncSender<Vec<f32>>,
    output_failures: &Receiver<Error>,
    on_event: &mut dyn FnMut(Event),
    stats: &mut RunStats,
) -> Result<()> {
    // Frames whose boxes are still in flight, oldest first, each with the loss of
    // the live source before it, if there was one.
    let mut waiting: VecDeque<(Frame, Option<Interruption>)> = VecDeque::new();
    let mut interrupted = None;
    // The oldest waiting frame with its boxes, through the rest of the stages and on
    // to the sinks; false once the sinks have gone.
    let finish = |stages: &mut Stages,
                  waiting: &mut VecDeque<(Frame, Option<Interruption>)>,
                  detections,
                  on_event: &mut dyn FnMut(Event),
                  stats: &mut RunStats| {
        let (frame, interruption) = waiting.pop_front().ok_or_else(lost_frame)?;
        let mut result = stages.process_detections(&frame, detections, &mut stats.stages)?;
        Interruption::warn(interruption, &mut result);
        stages.report(on_event, stats);
        stats.count(&frame, &result);
        on_event(Event::Frame {
            frame: &frame,
            result: &result,
        });
        Ok::<bool, Error>(measured.send((frame, result)).is_ok())
    };
    loop {
        let item = if waiting.is_empty() {
            match prepared.recv() {
                Ok(item) => item,
                Err(_) => break,
            }
        } else {
            match prepared.try_recv() {
                Ok(item) => item,
                Err(TryRecvError::Disconnected) => break,
                // Nothing queued (a live source between frames): finish the oldest
                // frame now rather than hold its result until the next one comes.
                Err(TryRecvError::Empty) => {
                    let detections = stages.detector.drain_one()?.ok_or_else(lost_result)?;
                    if !finish(stages, &mut waiting, detections, on_event, stats)? {
                        return Ok(());
                    }
                    continue;
                }
            }
        };
        report_outputs(output_failures.try_iter().collect(), on_event, stats);
        let p = match item {
            Item::Ready(p) => p,
            Item::SourceError(e, live) => {
                stats.source_errors += 1;
                Interruption::note(&mut interrupted, live, &e);
                on_event(Event::SourceError(&e));
                continue;
            }
        };
        let t0 = Instant::now();
        let done = stages.detector.submit(&p.input, &p.transform)?;
        stats.stages.inference.record(t0.elapsed());
        // The pool is sized for every buffer in flight; a full pool just frees it.
        let _ = free_inputs.try_send(p.input);
        waiting.push_back((p.frame, interrupted.take()));
        if let Some(detections) = done {
            if !finish(stages, &mut waiting, detections, on_event, stats)? {
                return Ok(());
            }
        }
    }
    while let Some(detections) = stages.detector.drain_one()? {
        if !finish(stages, &mut waiting, detections, on_event, stats)? {
            break;
        }
    }
    Ok(())
}

fn lost_frame() -> Error {
    Error::Inference("the detector returned more results than it was given frames".into())
}

/// A detector that took a frame and has nothing in flight would leave it waiting
/// for ever.
fn lost_result() -> Error {
    Error::Inference("the detector has no result in flight for a frame it was given".into())
}

fn decode_stage(
    mut reading: Reading,
    out: SyncSender<Item<Frame>>,
    free_images: Receiver<Pixels>,
) -> (u64, LatencyHistogram) {
    let mut times = LatencyHistogram::default();
    let mut dropped = 0;
    let live = reading.source.is_live();
    loop {
        while let Ok(image) = free_images.try_recv() {
            reading.source.recycle(image);
        }
        let t0 = Instant::now();
        let Some(item) = reading.next_item() else {
            break;
        };
        times.record(t0.elapsed());
        // A live source's frames are dropped when the next stage is busy; its errors
        // (a lost stream, a reconnection) never are.
        if live && matches!(item, Item::Ready(_)) {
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
                    Err(e) => Item::SourceError(e, false),
                }
            }
            Item::SourceError(e, live) => Item::SourceError(e, live),
        };
        if out.send(next).is_err() {
            break;
        }
    }
    times
}

fn sink_stage(
    outputs: &mut Outputs,
    measured: Receiver<(Frame, FrameResult)>,
    free_images: SyncSender<Pixels>,
    failures: mpsc::Sender<Error>,
) -> LatencyHistogram {
    let mut times = LatencyHistogram::default();
    for (frame, result) in measured {
        let t0 = Instant::now();
        for e in outputs.write(&frame, &result) {
            let _ = failures.send(e);
        }
        times.record(t0.elapsed());
        let _ = free_images.try_send(frame.image.into_pixels());
    }
    times
}
