//! `monorange serve`: an HTTP API and a live dashboard on the library's one entry
//! point. Each part has one job:
//!
//! - [`pool`]: the measuring workers behind `POST /v1/measure`, each with its own
//!   pipeline and a bounded queue in front (a full queue is a 503, never a backlog);
//! - [`live`]: the live source's pipeline, whose frame records and annotated JPEGs
//!   go to every subscriber of `/v1/events` and `/v1/video.mjpg`;
//! - [`routes`]: the endpoints and the dashboard's files; [`auth`]: the token;
//!   [`api_error`]: every error as `{"error", "detail"}` with its status.

pub mod api_error;
pub mod auth;
pub mod live;
pub mod pool;
pub mod routes;

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;

use monorange::{Input, Settings};

/// The environment variable that holds the access token.
pub const TOKEN_ENV: &str = "MONORANGE_TOKEN";

/// What a server is started with.
#[derive(Debug, Clone)]
pub struct ServeConfig {
    /// The pipeline: detector, camera, estimator, tracking, descriptions.
    pub settings: Settings,
    pub bind: SocketAddr,
    /// The live source of `/v1/events` and `/v1/video.mjpg`.
    pub source: Option<Input>,
    /// Play the live source again from the start when it ends.
    pub loop_source: bool,
    pub max_body_bytes: usize,
    /// Measuring workers, each with its own loaded model.
    pub workers: usize,
    /// Requests that may wait for a worker; beyond them the answer is 503.
    pub queue: usize,
    /// Camera TOML files a request may name with `?camera=NAME` (NAME.toml here).
    pub camera_dir: Option<PathBuf>,
    /// Required as `Authorization: Bearer TOKEN` (or `?token=`) when set.
    pub token: Option<String>,
}

impl ServeConfig {
    /// A server on `bind` with the defaults: one worker, eight waiting requests,
    /// bodies up to 32 MiB.
    pub fn new(settings: Settings, bind: SocketAddr) -> Self {
        ServeConfig {
            settings,
            bind,
            source: None,
            loop_source: false,
            max_body_bytes: 32 << 20,
            workers: 1,
            queue: 8,
            camera_dir: None,
            token: None,
        }
    }
}

/// Why a server could not start.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error("{0}")]
    Insecure(String),
    #[error(transparent)]
    Pipeline(#[from] monorange::Error),
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        addr: SocketAddr,
        #[source]
        source: std::io::Error,
    },
    #[error("the server stopped: {0}")]
    Io(#[from] std::io::Error),
}

/// Off loopback the API serves the network: only with a token.
pub fn check_security(bind: &SocketAddr, token: Option<&str>) -> Result<(), ServeError> {
    if !bind.ip().is_loopback() && token.is_none_or(str::is_empty) {
        return Err(ServeError::Insecure(format!(
            "binding to {bind} serves other machines: set {TOKEN_ENV} to a secret, which clients send as 'Authorization: Bearer TOKEN', or bind to 127.0.0.1"
        )));
    }
    Ok(())
}

/// Starts the workers and the live source, then serves until `shutdown` resolves.
/// `on_ready` hears the address actually bound (port 0 picks a free one).
pub async fn serve(
    config: ServeConfig,
    on_ready: impl FnOnce(SocketAddr),
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> Result<(), ServeError> {
    check_security(&config.bind, config.token.as_deref())?;
    let pool = pool::MeasurePool::start(&config.settings, config.workers, config.queue)?;
    let live = match &config.source {
        Some(input) => Some(live::Live::start(&config.settings, input.clone(), config.loop_source)?),
        None => None,
    };
    let state = routes::AppState {
        pool: Arc::new(pool),
        live: live.map(Arc::new),
        camera_dir: config.camera_dir.clone(),
        token: config.token.clone().filter(|t| !t.is_empty()),
        backend: config.settings.detector.backend.resolve().to_string(),
        max_body_bytes: config.max_body_bytes,
    };
    let app = routes::router(state, config.max_body_bytes);
    let listener = tokio::net::TcpListener::bind(config.bind)
        .await
        .map_err(|source| ServeError::Bind {
            addr: config.bind,
            source,
        })?;
    on_ready(listener.local_addr()?);
    axum::serve(listener, app).with_graceful_shutdown(shutdown).await?;
    Ok(())
}
