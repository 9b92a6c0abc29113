//! The live source: its own pipeline on a thread of its own (tracking on, video
//! files played in real time), whose frames go out as they are made: the frame
//! record (the `run --json` schema) and the annotated frame as JPEG, to every
//! subscriber; a slow subscriber misses frames, it never slows the pipeline.

use std::sync::{Arc, Mutex};
use std::time::Instant;

use monorange::describe::jpeg;
use monorange::frame::{Frame, FrameResult};
use monorange::sink::{draw_frame, FrameRecord, Sink};
use monorange::{Input, Pipeline, Settings};
use serde::Serialize;
use tokio::sync::broadcast;

/// One processed frame, ready to send.
pub struct LiveFrame {
    /// The frame record as JSON.
    pub record: String,
    pub jpeg: Vec<u8>,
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
}

/// Frames a subscriber may fall behind by before it misses some.
const BACKLOG: usize = 8;
const JPEG_QUALITY: u8 = 80;

impl Live {
    pub fn start(settings: &Settings, input: Input, loop_source: bool) -> monorange::Result<Live> {
        let mut s = settings.clone();
        s.tracking.enabled = true;
        s.run.realtime = true;
        s.output = Default::default();
        // The dashboard shows the latest scene description: the template's every
        // two seconds unless the settings say otherwise.
        s.describe.every_s = s.describe.every_s.or(Some(2.0));
        let (frames, _) = broadcast::channel(BACKLOG);
        let (stats, _) = broadcast::channel(BACKLOG);
        let latest = Arc::new(Mutex::new(None));
        let sink = Broadcast {
            frames: frames.clone(),
            stats: stats.clone(),
            latest: latest.clone(),
            clock: None,
            window: (Instant::now(), 0, 0.0),
            frames_total: 0,
            last_ts_ms: 0.0,
        };
        let mut pipeline = Pipeline::builder(&s).with_sink(Box::new(sink)).build()?;
        std::thread::spawn(move || loop {
            let outcome = pipeline.run(std::slice::from_ref(&input), &mut |event| {
                if let monorange::pipeline::Event::SourceError(e) = event {
                    eprintln!("monorange: error: live source: {e}");
                }
            });
            if let Err(e) = outcome {
                eprintln!("monorange: error: live source: {e}");
                return;
            }
            if !loop_source {
                return;
            }
        });
        Ok(Live { frames, stats, latest })
    }
}

struct Broadcast {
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
        let record = serde_json::to_string(&FrameRecord::new(frame, result))
            .map_err(|e| monorange::Error::InvalidArgument(format!("a frame record: {e}")))?;
        let mut image = frame.image.clone();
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
        let live = Arc::new(LiveFrame { record, jpeg });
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
