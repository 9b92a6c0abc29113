//! The endpoints and the dashboard's files (embedded: nothing to build or install).

use std::convert::Infallible;
use std::path::PathBuf;
use std::sync::Arc;

use axum::body::{Body, Bytes};
use axum::extract::rejection::QueryRejection;
use axum::extract::{DefaultBodyLimit, Query, State};
use axum::http::{header, StatusCode};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use monorange::camera::CameraModel;
use monorange::settings::CameraSettings;
use serde::Deserialize;
use tokio::sync::oneshot;
use tokio_stream::wrappers::BroadcastStream;
use tokio_stream::StreamExt;

use crate::api_error::ApiError;
use crate::live::Live;
use crate::pool::{Job, MeasurePool};

#[derive(Clone)]
pub struct AppState {
    pub pool: Arc<MeasurePool>,
    pub live: Option<Arc<Live>>,
    pub camera_dir: Option<PathBuf>,
    pub token: Option<String>,
    pub backend: String,
    pub max_body_bytes: usize,
}

pub fn router(state: AppState, max_body_bytes: usize) -> Router {
    Router::new()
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
        .route("/v1/measure", post(measure))
        .route("/v1/events", get(events))
        .route("/v1/video.mjpg", get(video))
        .fallback(not_found)
        .layer(axum::middleware::from_fn_with_state(
            state.token.clone(),
            crate::auth::require_token,
        ))
        .layer(DefaultBodyLimit::max(max_body_bytes))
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

async fn healthz(State(state): State<AppState>) -> Json<serde_json::Value> {
    Json(serde_json::json!({
        "status": "ok",
        "version": env!("CARGO_PKG_VERSION"),
        "backend": state.backend,
        "live_source": state.live.is_some(),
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
fn request_camera(state: &AppState, q: &MeasureQuery) -> Result<Option<CameraModel>, ApiError> {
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
            file: Some(path),
            ..CameraSettings::default()
        };
        let camera = monorange::pipeline::camera_model(&settings)
            .map_err(|e| ApiError::bad_request("bad_camera", e.to_string()))?;
        return Ok(Some(camera));
    }
    match q.hfov_deg {
        Some(h) if h.is_finite() && h > 0.0 && h < 180.0 => Ok(Some(CameraModel::FieldOfView { hfov_deg: h })),
        Some(h) => Err(ApiError::bad_request(
            "bad_parameter",
            format!("hfov_deg {h} is outside 0..180"),
        )),
        None => Ok(None),
    }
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
    let body: Bytes = axum::body::to_bytes(request.into_body(), max)
        .await
        .map_err(|_| too_large(max))?;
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
    let (reply, answer) = oneshot::channel();
    state.pool.submit(Job {
        image: body.to_vec(),
        camera,
        reply,
    })?;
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

async fn events(State(state): State<AppState>) -> Result<impl IntoResponse, ApiError> {
    let live = live_of(&state)?;
    let frames = BroadcastStream::new(live.frames.subscribe())
        .filter_map(|f| f.ok())
        .map(|f| Event::default().event("frame").data(f.record.as_str()));
    let stats = BroadcastStream::new(live.stats.subscribe())
        .filter_map(|s| s.ok())
        .filter_map(|s| Event::default().event("stats").json_data(s).ok());
    let stream = frames.merge(stats).map(Ok::<_, Infallible>);
    Ok(Sse::new(stream).keep_alive(KeepAlive::default()))
}

const BOUNDARY: &str = "monorange-frame";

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

async fn video(State(state): State<AppState>) -> Result<Response, ApiError> {
    let live = live_of(&state)?;
    let first = live.latest.lock().ok().and_then(|l| l.clone()).map(|f| part(&f.jpeg));
    let rest = BroadcastStream::new(live.frames.subscribe())
        .filter_map(|f| f.ok())
        .map(|f| part(&f.jpeg));
    let stream = tokio_stream::iter(first).chain(rest).map(Ok::<_, Infallible>);
    Ok((
        [(
            header::CONTENT_TYPE,
            format!("multipart/x-mixed-replace; boundary={BOUNDARY}"),
        )],
        Body::from_stream(stream),
    )
        .into_response())
}
