//! `GET /v1/clips` and `GET /v1/clips/NAME`: the live source's event clips, listed and
//! sent by name only (never a path), a bounded number of downloads at once.

use std::convert::Infallible;
use std::io::Read;

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use axum::body::{Body, Bytes};
use axum::extract::{Path, State};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Extension, Json, Router};
use tokio::sync::Semaphore;
use tokio_stream::wrappers::ReceiverStream;
use tokio_stream::StreamExt;

use crate::api_error::ApiError;
use crate::stall::Hangup;

/// What the clip endpoints need.
#[derive(Clone)]
pub struct Clips {
    /// The live source's event clips, when it keeps them.
    pub dir: Option<PathBuf>,
    /// Places for downloads at once.
    pub downloads: Arc<Semaphore>,
    /// A client that takes nothing for this long while data waits is hung up.
    pub write_timeout: Duration,
}

/// `GET /v1/clips` and `GET /v1/clips/NAME`, for a router of any state.
pub fn routes<S: Clone + Send + Sync + 'static>(clips: Clips) -> Router<S> {
    Router::new()
        .route("/v1/clips", get(list))
        .route("/v1/clips/{name}", get(download))
        .with_state(clips)
}

/// Bytes read from a clip at a time.
const CHUNK_BYTES: usize = 64 * 1024;

fn no_clips() -> ApiError {
    ApiError::new(
        StatusCode::NOT_FOUND,
        "no_clips",
        "this server keeps no event clips (serve --source ... --events DIR)",
    )
}

/// The clips, newest first.
async fn list(State(state): State<Clips>) -> Result<Json<serde_json::Value>, ApiError> {
    let dir = state.dir.clone().ok_or_else(no_clips)?;
    let clips = tokio::task::spawn_blocking(move || monorange::sink::list_clips(&dir))
        .await
        .unwrap_or_default();
    Ok(Json(serde_json::json!({ "clips": clips })))
}

/// One clip's video, sidecar or thumbnail, by its file name.
async fn download(
    State(state): State<Clips>,
    Path(name): Path<String>,
    hangup: Option<Extension<Hangup>>,
) -> Result<Response, ApiError> {
    let dir = state.dir.clone().ok_or_else(no_clips)?;
    if !monorange::sink::is_clip_file_name(&name) {
        return Err(ApiError::bad_request(
            "bad_parameter",
            "give a clip's file name as GET /v1/clips lists it, not a path",
        ));
    }
    let place = state.downloads.clone().try_acquire_owned().map_err(|_| {
        ApiError::new(
            StatusCode::SERVICE_UNAVAILABLE,
            "too_many_downloads",
            "this server sends as many clips at once as it takes (--max-stream-clients); retry",
        )
    })?;
    let path = dir.join(&name);
    let opened = tokio::task::spawn_blocking(move || {
        let file = std::fs::File::open(&path)?;
        let len = file.metadata()?.len();
        Ok::<_, std::io::Error>((file, len))
    })
    .await
    .map_err(|_| no_such(&name))?;
    let (mut file, len) = opened.map_err(|_| no_such(&name))?;
    // Read on a blocking thread, a chunk at a time, as fast as the client takes them.
    let (tx, rx) = tokio::sync::mpsc::channel::<Bytes>(4);
    tokio::task::spawn_blocking(move || {
        let _held = place;
        let mut chunk = vec![0u8; CHUNK_BYTES];
        while let Ok(n) = file.read(&mut chunk) {
            if n == 0 || tx.blocking_send(Bytes::copy_from_slice(&chunk[..n])).is_err() {
                break;
            }
        }
    });
    let kind = match name.rsplit_once('.').map(|(_, e)| e) {
        Some("mp4") => "video/mp4",
        Some("jpg") => "image/jpeg",
        _ => "application/json",
    };
    let body = Body::from_stream(ReceiverStream::new(rx).map(Ok::<_, Infallible>));
    let response = (
        [
            (header::CONTENT_TYPE, kind.to_string()),
            (header::CONTENT_LENGTH, len.to_string()),
        ],
        body,
    )
        .into_response();
    Ok(match hangup {
        Some(Extension(hangup)) => crate::stall::watched(response, hangup, state.write_timeout),
        None => response,
    })
}

fn no_such(name: &str) -> ApiError {
    ApiError::new(
        StatusCode::NOT_FOUND,
        "unknown_clip",
        format!("no clip file '{name}' on this server"),
    )
}
