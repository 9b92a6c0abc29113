//! The measuring workers: a few threads, each with its own pipeline (its own loaded
//! model), fed by one bounded queue.
//!
//! - A request is admitted (a place in the queue reserved) before its body is
//!   read, so a full pool answers 503 at once and never holds more bodies than
//!   it has places.
//! - A job whose client has gone is dropped before inference: a stale queue never
//!   makes the next real client wait.
//! - A worker that panics answers 500 for that job, is rebuilt, and the pool says
//!   it is degraded until it is back.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use axum::http::StatusCode;
use bytes::Bytes;
use monorange::camera::CameraChoice;
use monorange::detect::InputSize;
use monorange::frame::{Frame, SourceKind};
use monorange::picture::RgbImage;
use monorange::sink::FrameRecord;
use monorange::source::{decode_image_within, DecodeLimits};
use monorange::{Pipeline, Settings};
use tokio::sync::{mpsc, oneshot};

use crate::api_error::ApiError;

/// One image to measure.
pub struct Job {
    pub image: Bytes,
    /// Another camera than the server's, for this request only.
    pub camera: Option<CameraChoice>,
    pub reply: oneshot::Sender<Result<String, ApiError>>,
}

/// What a worker does with a job: the frame record as JSON text.
pub trait Measure {
    fn measure(&mut self, image: &[u8], camera: Option<CameraChoice>) -> Result<String, ApiError>;
}

/// How the workers are, for `/healthz`.
#[derive(Debug, Default)]
pub struct PoolHealth {
    pub configured: usize,
    /// Workers with a loaded pipeline, waiting or working.
    pub ready: AtomicUsize,
    pub panics: AtomicU64,
    /// Jobs dropped unmeasured because their client had gone.
    pub abandoned: AtomicU64,
}

impl PoolHealth {
    pub fn degraded(&self) -> bool {
        self.ready.load(Ordering::SeqCst) < self.configured
    }
}

pub struct MeasurePool {
    jobs: mpsc::Sender<Job>,
    pub health: Arc<PoolHealth>,
}

/// A reserved place in the queue.
pub struct Admission(mpsc::OwnedPermit<Job>);

impl Admission {
    pub fn send(self, job: Job) {
        self.0.send(job);
    }
}

type Factory<M> = Arc<dyn Fn() -> monorange::Result<M> + Send + Sync>;

impl MeasurePool {
    /// Loads `workers` pipelines (no tracking, no descriptions, no outputs: each
    /// request stands alone) and waits until they are ready. Images over `limits`
    /// are refused from their headers.
    pub fn start(
        settings: &Settings,
        workers: usize,
        queue: usize,
        limits: DecodeLimits,
    ) -> monorange::Result<MeasurePool> {
        let mut s = settings.clone();
        s.tracking.enabled = false;
        s.describe = Default::default();
        s.output = Default::default();
        // Posted images come in every shape, and each new network input compiles a
        // model: fit them to the few fixed shapes, each compiled before the first
        // request, so that no request compiles one.
        if let InputSize::Fit { long_side_px } = s.detector.imgsz {
            s.detector.imgsz = InputSize::Fixed { long_side_px };
        }
        let shapes = s.detector.imgsz.shapes();
        let factory = move || {
            let mut pipeline = Pipeline::from_settings(&s)?;
            for &(w, h) in &shapes {
                pipeline.detect(&blank_frame(w, h))?;
            }
            Ok(PipelineMeasure { pipeline, limits })
        };
        Self::start_with(Arc::new(factory), workers, queue)
    }

    /// The pool with workers made by `factory` (the real pipelines, or a test's).
    pub fn start_with<M: Measure + 'static>(
        factory: Factory<M>,
        workers: usize,
        queue: usize,
    ) -> monorange::Result<MeasurePool> {
        let workers = workers.max(1);
        let (jobs, rx) = mpsc::channel::<Job>(queue.max(1));
        let rx = Arc::new(Mutex::new(rx));
        let health = Arc::new(PoolHealth {
            configured: workers,
            ..PoolHealth::default()
        });
        let (ready_tx, ready_rx) = std::sync::mpsc::channel::<monorange::Result<()>>();
        for _ in 0..workers {
            let (factory, rx, ready, health) = (factory.clone(), rx.clone(), ready_tx.clone(), health.clone());
            std::thread::spawn(move || match factory() {
                Ok(m) => {
                    health.ready.fetch_add(1, Ordering::SeqCst);
                    let _ = ready.send(Ok(()));
                    work(m, &factory, &rx, &health);
                }
                Err(e) => {
                    let _ = ready.send(Err(e));
                }
            });
        }
        for _ in 0..workers {
            ready_rx
                .recv()
                .map_err(|_| monorange::Error::InvalidArgument("a measuring worker did not start".into()))??;
        }
        Ok(MeasurePool { jobs, health })
    }

    /// Reserves a place for a job; a full queue is a 503 at once.
    pub fn admit(&self) -> Result<Admission, ApiError> {
        match self.jobs.clone().try_reserve_owned() {
            Ok(permit) => Ok(Admission(permit)),
            Err(mpsc::error::TrySendError::Full(_)) => {
                Err(ApiError::busy("every worker is busy and the queue is full; retry"))
            }
            Err(mpsc::error::TrySendError::Closed(_)) => Err(ApiError::new(
                StatusCode::SERVICE_UNAVAILABLE,
                "stopped",
                "the measuring workers have stopped",
            )),
        }
    }
}

fn next_job(jobs: &Mutex<mpsc::Receiver<Job>>) -> Option<Job> {
    jobs.lock().unwrap_or_else(|e| e.into_inner()).blocking_recv()
}

fn work<M: Measure>(mut m: M, factory: &Factory<M>, jobs: &Mutex<mpsc::Receiver<Job>>, health: &PoolHealth) {
    while let Some(job) = next_job(jobs) {
        if job.reply.is_closed() {
            health.abandoned.fetch_add(1, Ordering::Relaxed);
            continue;
        }
        match catch_unwind(AssertUnwindSafe(|| m.measure(&job.image, job.camera))) {
            Ok(answer) => {
                let _ = job.reply.send(answer);
            }
            Err(_) => {
                health.panics.fetch_add(1, Ordering::Relaxed);
                health.ready.fetch_sub(1, Ordering::SeqCst);
                let _ = job.reply.send(Err(ApiError::new(
                    StatusCode::INTERNAL_SERVER_ERROR,
                    "worker_failed",
                    "the measuring worker failed on this image; it is being replaced",
                )));
                drop(m);
                m = rebuilt(factory);
                health.ready.fetch_add(1, Ordering::SeqCst);
            }
        }
    }
}

/// A fresh worker after a panic; a pipeline that loaded once may fail to load
/// again for a while (memory), so keep trying, slowly.
fn rebuilt<M: Measure>(factory: &Factory<M>) -> M {
    let mut wait = Duration::from_millis(250);
    loop {
        match catch_unwind(AssertUnwindSafe(|| factory())) {
            Ok(Ok(m)) => return m,
            Ok(Err(e)) => eprintln!("monorange: error: a measuring worker could not be rebuilt: {e}"),
            Err(_) => eprintln!("monorange: error: a measuring worker could not be rebuilt"),
        }
        std::thread::sleep(wait);
        wait = (wait * 2).min(Duration::from_secs(30));
    }
}

/// A black frame of `width`x`height`, to compile the model at that input.
fn blank_frame(width: u32, height: u32) -> Frame {
    Frame {
        image: RgbImage::new(width, height).into(),
        source: "warm-up".into(),
        index: 0,
        ts_ms: 0.0,
        kind: SourceKind::Image,
    }
}

struct PipelineMeasure {
    pipeline: Pipeline,
    limits: DecodeLimits,
}

impl Measure for PipelineMeasure {
    /// The frame record as JSON text, in the field order of `run --json`.
    fn measure(&mut self, bytes: &[u8], camera: Option<CameraChoice>) -> Result<String, ApiError> {
        let image = decode_image_within(bytes, self.limits)
            .map_err(|reason| ApiError::bad_request("not_an_image", format!("the body is not an image: {reason}")))?;
        let frame = Frame {
            image: image.into(),
            source: "request".into(),
            index: 0,
            ts_ms: 0.0,
            kind: SourceKind::Image,
        };
        let previous = camera.map(|c| self.pipeline.set_camera(c));
        // Each request stands alone: what an earlier client posted (to a server with
        // --self-calibrate, say) never moves the camera this one is measured with.
        self.pipeline.reset();
        let result = self.pipeline.process(&frame);
        if let Some(c) = previous {
            self.pipeline.set_camera(c);
        }
        let result = result.map_err(|e| server_fault(&e))?;
        serde_json::to_string(&FrameRecord::new(&frame, &result)).map_err(|e| server_fault(&e))
    }
}

/// A failure of the server's own (the model, a runtime, the disk): the full error,
/// which names the server's files, goes to its log; the client hears that it failed
/// and nothing of where the server keeps things.
fn server_fault(e: &dyn std::fmt::Display) -> ApiError {
    eprintln!("monorange: error: measuring a request: {e}");
    ApiError::new(
        StatusCode::INTERNAL_SERVER_ERROR,
        "failed",
        "measuring failed on the server; its log says why",
    )
}

#[cfg(test)]
mod tests {
    use std::sync::atomic::AtomicBool;

    use super::*;

    /// Answers with the image's bytes; panics on "panic"; waits on "slow" until let go.
    struct Fake {
        measured: Arc<AtomicUsize>,
        hold: Arc<AtomicBool>,
    }

    impl Measure for Fake {
        fn measure(&mut self, image: &[u8], _: Option<CameraChoice>) -> Result<String, ApiError> {
            match image {
                b"panic" => panic!("a worker's bug"),
                b"slow" => {
                    while self.hold.load(Ordering::SeqCst) {
                        std::thread::sleep(Duration::from_millis(5));
                    }
                }
                _ => {}
            }
            self.measured.fetch_add(1, Ordering::SeqCst);
            Ok(String::from_utf8_lossy(image).into_owned())
        }
    }

    fn pool(queue: usize) -> (MeasurePool, Arc<AtomicUsize>, Arc<AtomicBool>) {
        let measured = Arc::new(AtomicUsize::new(0));
        let hold = Arc::new(AtomicBool::new(true));
        let (m, h) = (measured.clone(), hold.clone());
        let factory: Factory<Fake> = Arc::new(move || {
            Ok(Fake {
                measured: m.clone(),
                hold: h.clone(),
            })
        });
        (MeasurePool::start_with(factory, 1, queue).unwrap(), measured, hold)
    }

    fn submit(
        pool: &MeasurePool,
        image: &'static [u8],
    ) -> Result<oneshot::Receiver<Result<String, ApiError>>, ApiError> {
        let admission = pool.admit()?;
        let (reply, answer) = oneshot::channel();
        admission.send(Job {
            image: Bytes::from_static(image),
            camera: None,
            reply,
        });
        Ok(answer)
    }

    fn wait_until(what: &str, ok: impl Fn() -> bool) {
        let t0 = std::time::Instant::now();
        while !ok() {
            assert!(t0.elapsed() < Duration::from_secs(10), "never: {what}");
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    #[test]
    fn a_panicking_worker_answers_500_is_replaced_and_the_pool_is_degraded_meanwhile() {
        let (pool, _, hold) = pool(4);
        hold.store(false, Ordering::SeqCst);
        let answer = submit(&pool, b"panic").unwrap().blocking_recv().unwrap();
        assert_eq!(answer.unwrap_err().status, StatusCode::INTERNAL_SERVER_ERROR);
        assert_eq!(pool.health.panics.load(Ordering::SeqCst), 1);
        wait_until("the worker is back", || !pool.health.degraded());
        let answer = submit(&pool, b"fine").unwrap().blocking_recv().unwrap();
        assert_eq!(answer.unwrap(), "fine");
    }

    #[test]
    fn jobs_whose_client_has_gone_are_dropped_before_they_are_measured() {
        let (pool, measured, hold) = pool(4);
        let first = submit(&pool, b"slow").unwrap();
        wait_until("the worker has the first job", || {
            pool.admit().is_ok() && pool.jobs.capacity() == 4
        });
        for _ in 0..3 {
            drop(submit(&pool, b"gone").unwrap()); // the client hangs up
        }
        let last = submit(&pool, b"last").unwrap();
        hold.store(false, Ordering::SeqCst);
        assert_eq!(first.blocking_recv().unwrap().unwrap(), "slow");
        assert_eq!(last.blocking_recv().unwrap().unwrap(), "last");
        assert_eq!(
            measured.load(Ordering::SeqCst),
            2,
            "the three abandoned jobs were not measured"
        );
        assert_eq!(pool.health.abandoned.load(Ordering::SeqCst), 3);
    }

    #[test]
    fn a_full_queue_is_refused_at_admission() {
        let (pool, _, hold) = pool(1);
        let _working = submit(&pool, b"slow").unwrap();
        wait_until("the worker has it", || pool.jobs.capacity() == 1);
        let _held = pool.admit().unwrap(); // a request still reading its body
        let err = pool.admit().err().unwrap();
        assert_eq!((err.status, err.error), (StatusCode::SERVICE_UNAVAILABLE, "busy"));
        hold.store(false, Ordering::SeqCst);
    }

    #[test]
    fn a_servers_fault_names_none_of_its_files() {
        let fault = server_fault(&"/usr/share/monorange/yolov12n.onnx: inference failed in /var/cache/monorange");
        assert_eq!(fault.status, StatusCode::INTERNAL_SERVER_ERROR);
        assert!(!fault.detail.contains('/'), "{}", fault.detail);
    }
}
