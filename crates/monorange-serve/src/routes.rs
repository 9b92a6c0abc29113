//! The endpoints and the dashboard's files (embedded: nothing to build or install).

use std::convert::Infallible;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;

use axum::body::{Body, Bytes};
use axum::extract::rejection::QueryRejection;
use axum::extract::{DefaultBodyLimit, Query, State};
use axum::http::{header, StatusCode};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Extension, Json, Router};
use futures_util::Stream;
use monorange::camera::CameraChoice;
use monorange::settings::CameraSettings;
use serde::Deserialize;
use tokio::sync::{oneshot, watch, OwnedSemaphorePermit, Semaphore};
use tokio_stream::wrappers::{BroadcastStream, WatchStream};
use tokio_stream::StreamExt;
use tower_http::timeout::RequestBodyDeadlineLayer;

use crate::api_error::{body_failure, ApiError, BodyFailure};
use crate::auth::Auth;
use crate::guard::Hosts;
use crate::live::{Live, BOUNDARY};
use crate::pool::{Job, MeasurePool};
use crate::recording::RecordingState;
use crate::stall::Hangup;
use crate::supervise::{SourceState, SourceStatus};

#[derive(Clone)]
pub struct AppState {
    pub pool: Arc<MeasurePool>,
    pub live: Option<Arc<Live>>,
    pub camera_dir: Option<PathBuf>,
    pub backend: String,
    pub max_body_bytes: usize,
    /// Bytes of request bodies being received at once, at most.
    pub receiving: Arc<crate::budget::ByteBudget>,
    /// Places for `/v1/events` and for `/v1/video.mjpg` clients.
    pub event_clients: Arc<Semaphore>,
    pub video_clients: Arc<Semaphore>,
    /// Turns true when the server begins to shut down: the streams end.
    pub shutdown: watch::Receiver<bool>,
    /// A stream client that takes nothing for this long while data waits is hung up.
    pub write_timeout: Duration,
    /// The live source's event clips and their downloads.
    pub clips: crate::clips::Clips,
}

/// What the router is built with besides the state.
#[derive(Clone)]
pub struct RouterLimits {
    pub auth: Auth,
    pub hosts: Hosts,
    pub body_timeout: Duration,
}

pub fn router(state: AppState, limits: RouterLimits) -> Router {
    let measure_route = post(measure).layer(RequestBodyDeadlineLayer::new(limits.body_timeout));
    let guarded = Router::new()
        .route("/", get(dashboard))
        .route(
            "/app.js",
            get(|| file("text/javascript", include_str!("../static/app.js"))),
        )
        .route(
            "/style.css",
            get(|| file("text/css", include_str!("../static/style.css"))),
        )
        .route(
            "/uPlot.iife.min.js",
            get(|| file("text/javascript", include_str!("../static/uPlot.iife.min.js"))),
        )
        .route(
            "/uPlot.min.css",
            get(|| file("text/css", include_str!("../static/uPlot.min.css"))),
        )
        .route("/healthz", get(healthz))
        .route("/v1/measure", measure_route)
        .route("/v1/events", get(events))
        .route("/v1/video.mjpg", get(video))
        .merge(crate::clips::routes(state.clips.clone()))
        .fallback(not_found)
        .layer(axum::middleware::from_fn_with_state(
            limits.auth.clone(),
            crate::auth::require_token,
        ));
    // Open: the login form, and a liveness probe that says nothing but "ok".
    let open = Router::new()
        .route(
            "/login",
            post(crate::auth::login)
                .layer(RequestBodyDeadlineLayer::new(
                    limits.body_timeout.min(crate::auth::LOGIN_BODY_TIMEOUT),
                ))
                .with_state(limits.auth.clone()),
        )
        .route("/logout", post(crate::auth::logout).with_state(limits.auth))
        .route("/livez", get(|| async { "ok" }));
    let [nosniff, referrer, csp, frames] = crate::guard::security_headers();
    open.merge(guarded)
        .layer(axum::middleware::from_fn_with_state(
            limits.hosts,
            crate::guard::check_host_and_origin,
        ))
        .layer(DefaultBodyLimit::max(state.max_body_bytes))
        .layer(nosniff)
        .layer(referrer)
        .layer(csp)
        .layer(frames)
        .with_state(state)
}

async fn file(kind: &'static str, text: &'static str) -> Response {
    ([(header::CONTENT_TYPE, kind)], text).into_response()
}

async fn dashboard() -> Html<&'static str> {
    Html(include_str!("../static/index.html"))
}

async fn not_found(uri: axum::http::Uri) -> ApiError {
    ApiError::new(
        StatusCode::NOT_FOUND,
        "not_found",
        format!("no endpoint {}", uri.path()),
    )
}

fn source_status(state: &AppState) -> Option<SourceStatus> {
    state.live.as_ref().map(|l| l.status.borrow().clone())
}

async fn healthz(State(state): State<AppState>) -> Json<serde_json::Value> {
    let source = source_status(&state);
    let source_down = source
        .as_ref()
        .is_some_and(|s| matches!(s.state, SourceState::Retrying | SourceState::Failed));
    let recording = state
        .live
        .as_ref()
        .and_then(|l| l.recording.as_ref())
        .map(|r| r.borrow().clone());
    let recording_failed = recording.as_ref().is_some_and(|r| r.state == RecordingState::Failed);
    let health = &state.pool.health;
    let degraded = health.degraded() || source_down || recording_failed;
    Json(serde_json::json!({
        "status": if degraded { "degraded" } else { "ok" },
        "version": env!("CARGO_PKG_VERSION"),
        "backend": state.backend,
        "live_source": source.as_ref().is_some_and(|s| s.state == SourceState::Live),
        "source": source,
        "recording": recording,
        "workers": {
            "configured": health.configured,
            "ready": health.ready.load(Ordering::SeqCst),
            "panics": health.panics.load(Ordering::Relaxed),
            "abandoned_requests": health.abandoned.load(Ordering::Relaxed),
        },
    }))
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeasureQuery {
    /// A camera file of the server's camera folder, by name (`NAME.toml`).
    pub camera: Option<String>,
    /// Or a horizontal field of view, degrees.
    pub hfov_deg: Option<f64>,
    /// The token, for clients that cannot send headers (checked before this).
    pub token: Option<String>,
}

/// The camera a request names: never a path, only a name in the camera folder.
fn request_camera(state: &AppState, q: &MeasureQuery) -> Result<Option<CameraChoice>, ApiError> {
    if let Some(name) = &q.camera {
        let valid = !name.is_empty()
            && name.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
            && !name.starts_with('.');
        if !valid {
            return Err(ApiError::bad_request(
                "bad_parameter",
                format!("camera '{name}': give a camera's name, not a path"),
            ));
        }
        let dir = state.camera_dir.as_ref().ok_or_else(|| {
            ApiError::bad_request(
                "bad_parameter",
                "this server has no camera folder (--camera-dir); give hfov_deg",
            )
        })?;
        let path = dir.join(format!("{name}.toml"));
        if !path.is_file() {
            return Err(ApiError::new(
                StatusCode::NOT_FOUND,
                "unknown_camera",
                format!("no camera '{name}' on this server"),
            ));
        }
        let settings = CameraSettings {
            file: Some(path.clone()),
            ..CameraSettings::default()
        };
        let camera = monorange::pipeline::camera_choice(&settings).map_err(|e| {
            // The client named the camera; where the server keeps it is not theirs.
            let reason = e.to_string().replace(&*path.to_string_lossy(), &format!("{name}.toml"));
            ApiError::bad_request("bad_camera", reason)
        })?;
        return Ok(Some(camera));
    }
    q.hfov_deg
        .map(|h| {
            let hfov_deg = monorange::camera::check_hfov_deg(h)
                .map_err(|e| ApiError::bad_request("bad_parameter", format!("hfov_deg: {e}")))?;
            Ok(CameraChoice::FieldOfView { hfov_deg })
        })
        .transpose()
}

fn too_large(max: usize) -> ApiError {
    ApiError::new(
        StatusCode::PAYLOAD_TOO_LARGE,
        "too_large",
        format!(
            "the image is larger than this server takes ({} MiB, --max-body-mb)",
            max >> 20
        ),
    )
}

/// Why a body could not be read: too slow, too large, or cut off.
fn body_error(e: axum::Error, max: usize) -> ApiError {
    match body_failure(e) {
        BodyFailure::TooSlow => ApiError::new(
            StatusCode::REQUEST_TIMEOUT,
            "body_timeout",
            "the body did not arrive in time (--body-timeout-s)",
        ),
        BodyFailure::TooLarge => too_large(max),
        BodyFailure::Unreadable => ApiError::bad_request("bad_body", "the body could not be read"),
    }
}

/// Bytes a refused request may still send, read and dropped, so that a small
/// client hears the answer rather than a reset connection.
const POLITE_DRAIN_BYTES: usize = 1 << 20;

async fn drain(body: Body, declared: Option<u64>) {
    if declared.is_some_and(|n| n <= POLITE_DRAIN_BYTES as u64) {
        let read = axum::body::to_bytes(body, POLITE_DRAIN_BYTES);
        let _ = tokio::time::timeout(Duration::from_secs(2), read).await;
    }
}

async fn measure(
    State(state): State<AppState>,
    query: Result<Query<MeasureQuery>, QueryRejection>,
    request: axum::extract::Request,
) -> Result<Response, ApiError> {
    let max = state.max_body_bytes;
    // A declared length over the limit is refused before a byte is read.
    let declared = request
        .headers()
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    if declared.is_some_and(|n| n > max as u64) {
        return Err(too_large(max));
    }
    // The body is read within the budget of bytes being received; the queue place
    // is taken once it is complete, so that uploads still trickling in keep no
    // complete one out of the queue.
    let Some(_receiving) = state.receiving.take(declared.map_or(max, |n| n as usize)) else {
        drain(request.into_body(), declared).await;
        return Err(ApiError::busy(
            "as many bytes of uploads as this server holds are being received; retry",
        ));
    };
    let body: Bytes = axum::body::to_bytes(request.into_body(), max)
        .await
        .map_err(|e| body_error(e, max))?;
    // The parameters are checked after the body is read, so that a client still
    // sending gets the answer rather than a closed connection.
    let Query(q) = query.map_err(|e| ApiError::bad_request("bad_parameter", e.body_text()))?;
    if body.is_empty() {
        return Err(ApiError::bad_request(
            "not_an_image",
            "the body is empty: post the image's bytes",
        ));
    }
    let camera = request_camera(&state, &q)?;
    let admission = state.pool.admit()?;
    let (reply, answer) = oneshot::channel();
    admission.send(Job {
        image: body,
        camera,
        reply,
    });
    // Dropping this future (the client hung up) closes `answer`: the worker then
    // skips the job.
    let record = answer
        .await
        .map_err(|_| ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, "failed", "the worker stopped"))??;
    Ok(([(header::CONTENT_TYPE, "application/json")], record).into_response())
}

fn live_of(state: &AppState) -> Result<Arc<Live>, ApiError> {
    state.live.clone().ok_or_else(|| {
        ApiError::new(
            StatusCode::SERVICE_UNAVAILABLE,
            "no_source",
            "this server has no live source (--source)",
        )
    })
}

fn stream_place(places: &Arc<Semaphore>) -> Result<OwnedSemaphorePermit, ApiError> {
    places.clone().try_acquire_owned().map_err(|_| {
        ApiError::new(
            StatusCode::SERVICE_UNAVAILABLE,
            "too_many_streams",
            "this server has as many stream clients as it takes (--max-stream-clients); retry",
        )
    })
}

/// Resolves when the server begins to shut down.
async fn shutting_down(mut rx: watch::Receiver<bool>) {
    let _ = rx.wait_for(|down| *down).await;
}

/// `stream` until shutdown, holding `place` as long as it runs.
fn until_shutdown<T>(
    stream: impl Stream<Item = T> + Send + 'static,
    state: &AppState,
    place: OwnedSemaphorePermit,
) -> impl Stream<Item = T> + Send + 'static {
    let ending = futures_util::StreamExt::take_until(stream, shutting_down(state.shutdown.clone()));
    ending.map(move |item| {
        let _held = &place;
        item
    })
}

/// A stream's response, watched so that a client that stops reading is hung up.
fn stream_response(state: &AppState, hangup: Option<Extension<Hangup>>, response: Response) -> Response {
    match hangup {
        Some(Extension(hangup)) => crate::stall::watched(response, hangup, state.write_timeout),
        None => response,
    }
}

async fn events(State(state): State<AppState>, hangup: Option<Extension<Hangup>>) -> Result<Response, ApiError> {
    let live = live_of(&state)?;
    let place = stream_place(&state.event_clients)?;
    let frames = BroadcastStream::new(live.frames.subscribe())
        .filter_map(|f| f.ok())
        .map(|f| Event::default().event("frame").data(f.record.as_str()));
    let stats = BroadcastStream::new(live.stats.subscribe())
        .filter_map(|s| s.ok())
        .filter_map(|s| Event::default().event("stats").json_data(s).ok());
    let status = WatchStream::new(live.status.clone()).filter_map(status_event);
    let recording =
        futures_util::StreamExt::flat_map(futures_util::stream::iter(live.recording.clone()), WatchStream::new)
            .filter_map(|r| Event::default().event("recording").json_data(r).ok());
    let live_events = until_shutdown(frames.merge(stats).merge(status).merge(recording), &state, place);
    // The last word: the server is stopping (the dashboard says so, and does not
    // take the closed stream for a network fault).
    let last = tokio_stream::iter(status_event(SourceStatus::new(SourceState::Stopped, None)));
    let stream = live_events.chain(last).map(Ok::<_, Infallible>);
    let response = Sse::new(stream).keep_alive(KeepAlive::default()).into_response();
    Ok(stream_response(&state, hangup, response))
}

fn status_event(s: SourceStatus) -> Option<Event> {
    Event::default().event("status").json_data(s).ok()
}

async fn video(State(state): State<AppState>, hangup: Option<Extension<Hangup>>) -> Result<Response, ApiError> {
    let live = live_of(&state)?;
    let place = stream_place(&state.video_clients)?;
    let first = live.latest.lock().ok().and_then(|l| l.clone()).map(|f| f.part.clone());
    // Every client sends the same encoded part: one JPEG per frame for them all.
    let rest = BroadcastStream::new(live.frames.subscribe())
        .filter_map(|f| f.ok())
        .map(|f| f.part.clone());
    let stream = until_shutdown(tokio_stream::iter(first).chain(rest), &state, place).map(Ok::<_, Infallible>);
    let response = (
        [(
            header::CONTENT_TYPE,
            format!("multipart/x-mixed-replace; boundary={BOUNDARY}"),
        )],
        Body::from_stream(stream),
    )
        .into_response();
    Ok(stream_response(&state, hangup, response))
}
