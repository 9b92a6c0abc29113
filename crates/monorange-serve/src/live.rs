//! The live source: its own pipeline on a thread of its own (tracking on, video
//! files played in real time), whose frames go out as they are made: the frame
//! record (the `run --json` schema) and the annotated frame as one JPEG, shared by
//! every subscriber; a slow subscriber misses frames, it never slows the pipeline.
//! The thread supervises the source: it says what the source is doing
//! ([`SourceStatus`]), plays a looped source again, and retries a looped source or
//! a camera that fails, waiting longer each time ([`Backoff`]).

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use bytes::Bytes;
use monorange::describe::jpeg;
use monorange::frame::{Frame, FrameResult};
use monorange::pipeline::Event;
use monorange::sink::{draw_frame, FrameRecord, Sink};
use monorange::{Input, Pipeline, Settings};
use serde::Serialize;
use tokio::sync::{broadcast, watch};

use crate::recording::{LiveRecording, RecordingStatus};
use crate::supervise::{Backoff, SourceState, SourceStatus, StopFlag};

/// One processed frame, ready to send.
pub struct LiveFrame {
    /// The frame record as JSON.
    pub record: String,
    /// The annotated frame as a part of the MJPEG stream, encoded once.
    pub part: Bytes,
}

/// How the live pipeline keeps up, once a second.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct LiveStats {
    pub fps: f64,
    /// How far frames come out behind their due time in the source (the first
    /// frame of a source taken as on time), milliseconds.
    pub latency_ms: f64,
    pub frames: u64,
}

pub struct Live {
    pub frames: broadcast::Sender<Arc<LiveFrame>>,
    pub stats: broadcast::Sender<LiveStats>,
    /// The newest frame, for a subscriber that has just come.
    pub latest: Arc<Mutex<Option<Arc<LiveFrame>>>>,
    pub status: watch::Receiver<SourceStatus>,
    /// The recording's state, when the source is recorded (`--mcap`).
    pub recording: Option<watch::Receiver<RecordingStatus>>,
    stop: Arc<StopFlag>,
    pipeline_stop: Arc<std::sync::atomic::AtomicBool>,
    thread: Mutex<Option<JoinHandle<()>>>,
}

/// Frames a subscriber may fall behind by before it misses some.
const BACKLOG: usize = 8;
const JPEG_QUALITY: u8 = 80;
pub const BOUNDARY: &str = "monorange-frame";

impl Live {
    /// The live pipeline, whose frames also go to `also` (the Foxglove channels) and
    /// to the recording, when the settings ask for one (`output.mcap`).
    pub fn start(
        settings: &Settings,
        input: Input,
        loop_source: bool,
        also: Option<Box<dyn Sink + Send>>,
    ) -> monorange::Result<Live> {
        let mut s = settings.clone();
        s.tracking.enabled = true;
        s.run.realtime = true;
        // The recording is the one output of the live source, kept by the server
        // itself (a new file per start, flushed each second, resumed after a
        // write error); of the files, the pipeline writes only the event clips.
        let wanted = s.output.mcap.take();
        s.output.out = None;
        s.output.json = None;
        let recording = wanted
            .map(|path| {
                let camera = monorange::pipeline::camera_choice(&s.camera)?;
                LiveRecording::start(&path, camera, s.distance.class_sizes())
            })
            .transpose()?;
        // The dashboard shows the latest scene description: the template's every
        // two seconds unless the settings say otherwise.
        s.describe.every_s = s.describe.every_s.or(Some(2.0));
        let (frames, _) = broadcast::channel(BACKLOG);
        let (stats, _) = broadcast::channel(BACKLOG);
        let latest = Arc::new(Mutex::new(None));
        let interrupted = Interrupted::default();
        let sink = Broadcast {
            interrupted: interrupted.clone(),
            frames: frames.clone(),
            stats: stats.clone(),
            latest: latest.clone(),
            clock: None,
            window: (Instant::now(), 0, 0.0),
            frames_total: 0,
            last_ts_ms: 0.0,
        };
        // Planned for its input: a live source plays in real time, one inference in flight.
        let mut builder = Pipeline::builder(&s)
            .for_inputs(std::slice::from_ref(&input))
            .with_sink(Box::new(sink));
        if let Some(also) = also {
            builder = builder.with_sink(also);
        }
        let mut recording_status = None;
        if let Some((sink, status)) = recording {
            builder = builder.with_sink(Box::new(sink));
            recording_status = Some(status);
        }
        let pipeline = builder.build()?;
        let (status_tx, status) = watch::channel(SourceStatus::new(SourceState::Starting, None));
        let stop = Arc::new(StopFlag::default());
        let pipeline_stop = pipeline.stop_handle();
        // A looped file, a camera or a stream comes back (a remounted disk, a
        // replugged camera, a restarted server); a single pass of a file does not.
        let retry = loop_source || input.is_live();
        let supervisor = Supervisor {
            interrupted,
            pipeline,
            input,
            loop_source,
            retry,
            status: status_tx,
            stop: stop.clone(),
        };
        let thread = std::thread::spawn(move || supervisor.run());
        Ok(Live {
            frames,
            stats,
            latest,
            status,
            recording: recording_status,
            stop,
            pipeline_stop,
            thread: Mutex::new(Some(thread)),
        })
    }

    /// Stops the source (and its ffmpeg) and waits up to `grace` for its thread.
    pub fn stop(&self, grace: Duration) {
        self.stop.stop();
        self.pipeline_stop.store(true, std::sync::atomic::Ordering::SeqCst);
        let Some(thread) = self.thread.lock().unwrap_or_else(|e| e.into_inner()).take() else {
            return;
        };
        let t0 = Instant::now();
        while !thread.is_finished() && t0.elapsed() < grace {
            std::thread::sleep(Duration::from_millis(10));
        }
        if thread.is_finished() {
            let _ = thread.join();
        }
    }
}

struct Supervisor {
    interrupted: Interrupted,
    pipeline: Pipeline,
    input: Input,
    loop_source: bool,
    retry: bool,
    status: watch::Sender<SourceStatus>,
    stop: Arc<StopFlag>,
}

/// A new state, told to the subscribers only when it is one: a looped source
/// that starts again is still live, since the same time.
fn set(status: &watch::Sender<SourceStatus>, new: SourceStatus) {
    status.send_if_modified(|now| {
        let changed = now.state != new.state || now.error != new.error;
        if changed {
            *now = new;
        }
        changed
    });
}

impl Supervisor {
    fn set(&self, status: SourceStatus) {
        set(&self.status, status);
    }

    fn run(mut self) {
        let mut backoff = Backoff::default();
        let input = [self.input.clone()];
        let name = source_name(&self.input);
        while !self.stop.is_stopped() {
            let mut got_frames = false;
            let mut last_error = None;
            let status = self.status.clone();
            // A panic in the pipeline (a bug) must not leave the source said to be
            // live while nothing runs: it is the pass's error, and the source is
            // tried again with the backoff like any other failure.
            let pipeline = &mut self.pipeline;
            let outcome = catch_unwind(AssertUnwindSafe(|| {
                pipeline.run(&input, &mut |event| match event {
                    Event::Frame { .. } if !got_frames => {
                        got_frames = true;
                        set(&status, SourceStatus::new(SourceState::Live, None));
                    }
                    Event::SourceError(e) => last_error = Some(e.to_string()),
                    _ => {}
                })
            }));
            let panicked = outcome.is_err();
            let outcome = outcome.unwrap_or_else(|panic| {
                Err(monorange::Error::InvalidArgument(format!(
                    "the live pipeline stopped on an internal error: {}",
                    panic_message(panic.as_ref())
                )))
            });
            if panicked {
                pipeline.reset();
            }
            if got_frames {
                backoff.reset();
            }
            if self.stop.is_stopped() {
                break;
            }
            let error = outcome
                .err()
                .map(|e| e.to_string())
                .or(last_error)
                // A looped source that gave nothing at all must not spin.
                .or_else(|| (!got_frames && self.loop_source).then(|| "the source gave no frames".to_string()))
                .map(|e| hide_path(&e, &self.input, &name));
            match (error, self.retry || panicked) {
                (None, true) => continue,
                (None, false) => {
                    self.set(SourceStatus::new(SourceState::Ended, None));
                    return;
                }
                (Some(e), true) => {
                    // A stream or camera lost (not a file played again): its first
                    // record back says so, with how long it was away.
                    if self.input.is_live() {
                        if let Ok(mut i) = self.interrupted.lock() {
                            i.get_or_insert_with(|| (Instant::now(), e.clone()));
                        }
                    }
                    let wait = backoff.wait();
                    eprintln!(
                        "monorange: error: live source: {e}; trying again in {} s",
                        wait.as_secs()
                    );
                    let mut s = SourceStatus::new(SourceState::Retrying, Some(e));
                    s.retry_in_s = Some(wait.as_secs_f64());
                    self.status.send_replace(s);
                    if self.stop.sleep(wait) {
                        break;
                    }
                }
                (Some(e), false) => {
                    eprintln!("monorange: error: live source: {e}");
                    self.set(SourceStatus::new(SourceState::Failed, Some(e)));
                    return;
                }
            }
        }
        self.status.send_replace(SourceStatus::new(SourceState::Stopped, None));
    }
}

/// What a panic said, when it said it with a string.
fn panic_message(panic: &(dyn std::any::Any + Send)) -> &str {
    panic
        .downcast_ref::<&str>()
        .copied()
        .or_else(|| panic.downcast_ref::<String>().map(String::as_str))
        .unwrap_or("no message")
}

/// Where the source is on the server: its file, device, or folder of images.
fn source_path(input: &Input) -> Option<&std::path::Path> {
    match input {
        Input::Images(paths) => paths.first().and_then(|p| p.parent()),
        Input::Video(p) | Input::Camera(p) => Some(p.as_path()),
        Input::Stream { .. } => None,
    }
}

/// The source as a client may see it: its file name, not where it is on the server.
fn source_name(input: &Input) -> String {
    if let Input::Stream { url, .. } = input {
        return url.redacted();
    }
    source_path(input)
        .and_then(|p| p.file_name())
        .map_or_else(|| "the source".into(), |n| n.to_string_lossy().into_owned())
}

fn hide_path(error: &str, input: &Input, name: &str) -> String {
    match source_path(input) {
        Some(p) => error.replace(&*p.to_string_lossy(), name),
        None => error.to_string(),
    }
}

/// The MJPEG part of one frame.
fn part(jpeg: &[u8]) -> Bytes {
    let mut out = format!(
        "--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {}\r\n\r\n",
        jpeg.len()
    )
    .into_bytes();
    out.extend_from_slice(jpeg);
    out.extend_from_slice(b"\r\n");
    Bytes::from(out)
}

/// A live input's loss, from its first failed pass, until a frame says it is back.
type Interrupted = Arc<Mutex<Option<(Instant, String)>>>;

struct Broadcast {
    /// Set by the supervisor while a stream or camera is lost: the first record
    /// back carries the `stream_interrupted` warning.
    interrupted: Interrupted,
    frames: broadcast::Sender<Arc<LiveFrame>>,
    stats: broadcast::Sender<LiveStats>,
    latest: Arc<Mutex<Option<Arc<LiveFrame>>>>,
    /// Wall time and source time of the first frame of the current source.
    clock: Option<(Instant, f64, String)>,
    /// Start of the current second, frames in it, summed latency.
    window: (Instant, u64, f64),
    frames_total: u64,
    last_ts_ms: f64,
}

impl Sink for Broadcast {
    fn write(&mut self, frame: &Frame, result: &FrameResult) -> monorange::Result<()> {
        let back = self.interrupted.lock().ok().and_then(|mut i| i.take());
        let with_warning;
        let result = match back {
            Some((since, reason)) => {
                let mut r = result.clone();
                r.warnings
                    .push(monorange::frame::Warning::stream_back(&reason, since.elapsed()));
                with_warning = r;
                &with_warning
            }
            None => result,
        };
        let record = serde_json::to_string(&FrameRecord::new(frame, result))
            .map_err(|e| monorange::Error::InvalidArgument(format!("a frame record: {e}")))?;
        let mut image = frame.image.rgb().clone();
        draw_frame(&mut image, result);
        let jpeg = jpeg(&image, JPEG_QUALITY)?;
        let now = Instant::now();
        // A real-time source releases a frame at its timestamp: latency is how long
        // after that it comes out annotated. A new source, or the same one again
        // (time going back), starts the clock afresh.
        let same_run = self
            .clock
            .as_ref()
            .is_some_and(|c| c.2 == frame.source && frame.ts_ms >= self.last_ts_ms);
        if !same_run {
            self.clock = Some((now, frame.ts_ms, frame.source.clone()));
        }
        self.last_ts_ms = frame.ts_ms;
        let latency_ms = self.clock.as_ref().map_or(0.0, |(t0, ts0, _)| {
            (now.duration_since(*t0).as_secs_f64() * 1e3 - (frame.ts_ms - ts0)).max(0.0)
        });
        let live = Arc::new(LiveFrame {
            record,
            part: part(&jpeg),
        });
        if let Ok(mut latest) = self.latest.lock() {
            *latest = Some(live.clone());
        }
        // No subscriber is not an error.
        let _ = self.frames.send(live);
        self.frames_total += 1;
        self.window.1 += 1;
        self.window.2 += latency_ms;
        let elapsed = now.duration_since(self.window.0).as_secs_f64();
        if elapsed >= 1.0 {
            let n = self.window.1.max(1) as f64;
            let _ = self.stats.send(LiveStats {
                fps: self.window.1 as f64 / elapsed,
                latency_ms: self.window.2 / n,
                frames: self.frames_total,
            });
            self.window = (now, 0, 0.0);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use monorange::detect::{Detector, LetterboxTransform, Letterboxer};
    use monorange::frame::Detection;

    /// A detector with a bug.
    struct Panics;

    impl Detector for Panics {
        fn preprocessor(&self) -> Letterboxer {
            Letterboxer::new(32, 32)
        }
        fn detect_prepared(&mut self, _: &[f32], _: &LetterboxTransform) -> monorange::Result<Vec<Detection>> {
            panic!("a bug in the detector")
        }
    }

    #[test]
    fn a_panic_in_the_pipeline_is_the_sources_failure_and_it_is_tried_again() {
        let mut settings = Settings::default();
        settings.distance.estimator = "pinhole-height".parse().unwrap();
        let pipeline = Pipeline::builder(&settings)
            .with_detector(Box::new(Panics))
            .build()
            .unwrap();
        let clip = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/udacity/test_video.mp4");
        let (status, watched) = watch::channel(SourceStatus::new(SourceState::Starting, None));
        let stop = Arc::new(StopFlag::default());
        let supervisor = Supervisor {
            interrupted: Interrupted::default(),
            pipeline,
            input: Input::from_path(&clip).unwrap(),
            // A single pass, which a failure would leave failed: a panic is retried.
            loop_source: false,
            retry: false,
            status,
            stop: stop.clone(),
        };
        let thread = std::thread::spawn(move || supervisor.run());
        let t0 = Instant::now();
        while watched.borrow().state != SourceState::Retrying && t0.elapsed() < Duration::from_secs(60) {
            std::thread::sleep(Duration::from_millis(20));
        }
        let seen = watched.borrow().clone();
        stop.stop();
        thread.join().expect("the supervisor itself never panics");
        assert_eq!(seen.state, SourceState::Retrying, "{seen:?}");
        let error = seen.error.unwrap_or_default();
        assert!(
            error.contains("internal error") && error.contains("a bug in the detector"),
            "{error}"
        );
    }
}
