//! Two ways to lay the same frame loop on threads. Both read a source item by item,
//! letterbox it, hand it to [`Measure::measure`], report it and write it to every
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

use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::time::Instant;

use super::{Event, Measure, RunStats};
use crate::detect::{LetterboxTransform, Letterboxer};
use crate::error::{Error, Result};
use crate::frame::{Frame, FrameResult, RgbImage};
use crate::latency::LatencyHistogram;
use crate::sink::Sink;
use crate::source::FrameSource;

/// One item of a source: a frame, or why it could not be read.
enum Item<T> {
    Ready(T),
    SourceError(Error),
}

/// The next item, or `None` at the end of the source or past `limit` items.
fn next_item(source: &mut dyn FrameSource, taken: &mut u64, limit: Option<u64>) -> Option<Item<Frame>> {
    if limit.is_some_and(|l| *taken >= l) {
        return None;
    }
    *taken += 1;
    match source.next_frame() {
        Ok(Some(frame)) => Some(Item::Ready(frame)),
        Ok(None) => None,
        Err(e) => Some(Item::SourceError(e)),
    }
}

fn write_all(sinks: &mut [Box<dyn Sink + Send>], frame: &Frame, result: &FrameResult) -> Result<()> {
    for sink in sinks.iter_mut() {
        sink.write(frame, result)?;
    }
    Ok(())
}

/// Every stage in turn on the calling thread.
pub(super) fn sequential(
    measure: &mut Measure,
    letterboxer: &mut Letterboxer,
    sinks: &mut [Box<dyn Sink + Send>],
    mut source: Box<dyn FrameSource + Send>,
    limit: Option<u64>,
    on_event: &mut dyn FnMut(Event),
    stats: &mut RunStats,
) -> Result<()> {
    let mut taken = 0;
    loop {
        let t0 = Instant::now();
        let Some(item) = next_item(source.as_mut(), &mut taken, limit) else {
            return Ok(());
        };
        stats.stages.decode.record(t0.elapsed());
        let frame = match item {
            Item::Ready(frame) => frame,
            Item::SourceError(e) => {
                stats.source_errors += 1;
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
        let result = measure.measure(&frame, &letterboxer.tensor, &transform, &mut stats.stages)?;
        stats.count(&frame, &result);
        on_event(Event::Frame {
            frame: &frame,
            result: &result,
        });
        let t0 = Instant::now();
        write_all(sinks, &frame, &result)?;
        stats.stages.sinks.record(t0.elapsed());
        source.recycle(frame.image);
    }
}

struct Prepared {
    frame: Frame,
    transform: LetterboxTransform,
    input: Vec<f32>,
}

/// Decode, pre-processing, measuring (on the calling thread) and the sinks overlap.
#[allow(clippy::too_many_arguments)]
pub(super) fn threaded(
    measure: &mut Measure,
    preprocessor: Letterboxer,
    sinks: &mut Vec<Box<dyn Sink + Send>>,
    source: Box<dyn FrameSource + Send>,
    limit: Option<u64>,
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
    let (free_images_tx, free_images_rx) = mpsc::sync_channel::<RgbImage>(3 * depth + 3);
    let mut owned_sinks = std::mem::take(sinks);

    std::thread::scope(|scope| {
        let decode = scope.spawn(move || decode_stage(source, limit, decoded_tx, free_images_rx));
        let prepare = scope.spawn(move || prepare_stage(preprocessor, decoded_rx, prepared_tx, free_inputs_rx));
        let sink_stage = scope.spawn(move || {
            let outcome = sink_stage(&mut owned_sinks, measured_rx, free_images_tx);
            (owned_sinks, outcome)
        });
        let measured = measure_stage(measure, prepared_rx, measured_tx, free_inputs_tx, on_event, stats);
        let joined = |name: &str| Error::InvalidArgument(format!("the {name} stage panicked"));
        let (dropped, decode_times) = decode.join().map_err(|_| joined("decode"))?;
        let prepare_times = prepare.join().map_err(|_| joined("pre-process"))?;
        let (returned_sinks, (sink_times, sink_outcome)) = sink_stage.join().map_err(|_| joined("sink"))?;
        *sinks = returned_sinks;
        stats.dropped_frames += dropped;
        stats.stages.decode.merge(&decode_times);
        stats.stages.preprocess.merge(&prepare_times);
        stats.stages.sinks.merge(&sink_times);
        measured.and(sink_outcome)
    })
}

fn measure_stage(
    measure: &mut Measure,
    prepared: Receiver<Item<Prepared>>,
    measured: SyncSender<(Frame, FrameResult)>,
    free_inputs: SyncSender<Vec<f32>>,
    on_event: &mut dyn FnMut(Event),
    stats: &mut RunStats,
) -> Result<()> {
    for item in prepared {
        let p = match item {
            Item::Ready(p) => p,
            Item::SourceError(e) => {
                stats.source_errors += 1;
                on_event(Event::SourceError(&e));
                continue;
            }
        };
        let result = measure.measure(&p.frame, &p.input, &p.transform, &mut stats.stages)?;
        // The pool is sized for every buffer in flight; a full pool just frees it.
        let _ = free_inputs.try_send(p.input);
        stats.count(&p.frame, &result);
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

fn decode_stage(
    mut source: Box<dyn FrameSource + Send>,
    limit: Option<u64>,
    out: SyncSender<Item<Frame>>,
    free_images: Receiver<RgbImage>,
) -> (u64, LatencyHistogram) {
    let mut times = LatencyHistogram::default();
    let mut dropped = 0;
    let mut taken = 0;
    let live = source.is_live();
    loop {
        while let Ok(image) = free_images.try_recv() {
            source.recycle(image);
        }
        let t0 = Instant::now();
        let Some(item) = next_item(source.as_mut(), &mut taken, limit) else {
            break;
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
    for (frame, result) in measured {
        let t0 = Instant::now();
        if let Err(e) = write_all(sinks, &frame, &result) {
            return (times, Err(e));
        }
        times.record(t0.elapsed());
        let _ = free_images.try_send(frame.image);
    }
    (times, Ok(()))
}
