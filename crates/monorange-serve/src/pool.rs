//! The measuring workers: a few threads, each with its own pipeline (its own loaded
//! model), fed by one bounded queue. A request that finds the queue full is told to
//! come back (503), so a flood cannot pile up memory or latency.

use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};

use axum::http::StatusCode;
use monorange::camera::CameraModel;
use monorange::frame::{Frame, SourceKind};
use monorange::sink::FrameRecord;
use monorange::source::decode_image;
use monorange::{Pipeline, Settings};
use tokio::sync::oneshot;

use crate::api_error::ApiError;

/// One image to measure.
pub struct Job {
    pub image: Vec<u8>,
    /// Another camera than the server's, for this request only.
    pub camera: Option<CameraModel>,
    pub reply: oneshot::Sender<Result<String, ApiError>>,
}

pub struct MeasurePool {
    jobs: SyncSender<Job>,
}

impl MeasurePool {
    /// Loads `workers` pipelines (no tracking, no descriptions, no outputs: each
    /// request stands alone) and waits until they are ready.
    pub fn start(settings: &Settings, workers: usize, queue: usize) -> monorange::Result<MeasurePool> {
        let mut s = settings.clone();
        s.tracking.enabled = false;
        s.describe = Default::default();
        s.output = Default::default();
        let (jobs, rx) = mpsc::sync_channel::<Job>(queue);
        let rx = Arc::new(Mutex::new(rx));
        let (ready_tx, ready_rx) = mpsc::channel::<monorange::Result<()>>();
        for _ in 0..workers.max(1) {
            let (s, rx, ready) = (s.clone(), rx.clone(), ready_tx.clone());
            std::thread::spawn(move || match Pipeline::from_settings(&s) {
                Ok(pipeline) => {
                    let _ = ready.send(Ok(()));
                    work(pipeline, &rx);
                }
                Err(e) => {
                    let _ = ready.send(Err(e));
                }
            });
        }
        for _ in 0..workers.max(1) {
            ready_rx
                .recv()
                .map_err(|_| monorange::Error::InvalidArgument("a measuring worker did not start".into()))??;
        }
        Ok(MeasurePool { jobs })
    }

    /// Queues a job; a full queue gives it back as a 503.
    pub fn submit(&self, job: Job) -> Result<(), ApiError> {
        match self.jobs.try_send(job) {
            Ok(()) => Ok(()),
            Err(TrySendError::Full(_)) => Err(ApiError::busy("every worker is busy and the queue is full; retry")),
            Err(TrySendError::Disconnected(_)) => Err(ApiError::new(
                StatusCode::SERVICE_UNAVAILABLE,
                "stopped",
                "the measuring workers have stopped",
            )),
        }
    }
}

fn work(mut pipeline: Pipeline, jobs: &Mutex<Receiver<Job>>) {
    loop {
        let job = match jobs.lock() {
            Ok(rx) => match rx.recv() {
                Ok(job) => job,
                Err(_) => return,
            },
            Err(_) => return,
        };
        let answer = measure(&mut pipeline, job.image, job.camera);
        let _ = job.reply.send(answer);
    }
}

/// The frame record as JSON text, in the field order of `run --json`.
fn measure(pipeline: &mut Pipeline, bytes: Vec<u8>, camera: Option<CameraModel>) -> Result<String, ApiError> {
    let image = decode_image(&bytes)
        .map_err(|reason| ApiError::bad_request("not_an_image", format!("the body is not an image: {reason}")))?;
    let frame = Frame {
        image,
        source: "request".into(),
        index: 0,
        ts_ms: 0.0,
        kind: SourceKind::Image,
    };
    let previous = camera.map(|c| pipeline.set_camera(c));
    let result = pipeline.process(&frame);
    if let Some(c) = previous {
        pipeline.set_camera(c);
    }
    let result = result.map_err(|e| ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, "failed", e.to_string()))?;
    serde_json::to_string(&FrameRecord::new(&frame, &result))
        .map_err(|e| ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, "failed", e.to_string()))
}
