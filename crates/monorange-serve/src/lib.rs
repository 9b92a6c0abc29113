//! `monorange serve`: an HTTP API and a live dashboard on the library's one entry
//! point, made to stay up on a network. Each part has one job:
//!
//! - [`listen`]: connections, their cap and header timeout, the graceful stop;
//! - [`guard`]: the Host allow-list, the Origin check and the browser headers;
//! - [`auth`]: the token, and the session cookie a browser signs in with;
//! - [`pool`]: the measuring workers behind `POST /v1/measure`, admitted before
//!   the body is read (a full pool is a 503, never a backlog);
//! - [`live`]: the live source's pipeline, supervised ([`supervise`]), whose frame
//!   records and annotated JPEGs go to every subscriber of `/v1/events` and
//!   `/v1/video.mjpg`;
//! - [`foxglove`]: the live source's channels over the Foxglove WebSocket protocol,
//!   behind the [`gate`] that holds its clients to the same rules;
//! - [`routes`]: the endpoints and the dashboard's files; [`api_error`]: every
//!   error as `{"error", "detail"}` with its status;
//! - [`tls`]: the certificate, the handshake, and a self-signed certificate to
//!   start with.

pub mod api_error;
pub mod auth;
pub mod budget;
pub mod clips;
pub mod foxglove;
pub mod gate;
pub mod guard;
pub mod listen;
pub mod live;
pub mod pool;
pub mod recording;
pub mod routes;
pub mod session;
mod signals;
pub mod stall;
pub mod supervise;
pub mod throttle;
pub mod tls;
pub mod viewer;

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use monorange::source::DecodeLimits;
use monorange::{Input, Settings};
use tokio::sync::{watch, Semaphore};

pub use signals::{first_signal, serve_until_signalled};

/// The environment variable that holds the access token.
pub const TOKEN_ENV: &str = "MONORANGE_TOKEN";

/// What a server is started with: the settings (their `[serve]` section says where
/// it listens and what it bounds) and the token, which is never a setting.
#[derive(Debug, Clone)]
pub struct ServeConfig {
    pub settings: Settings,
    /// Required as `Authorization: Bearer TOKEN` (or a session cookie) when set.
    pub token: Option<String>,
}

/// Why a server could not start.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error("{0}")]
    Insecure(String),
    #[error(transparent)]
    Pipeline(#[from] monorange::Error),
    #[error("{0}")]
    Setting(String),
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

fn seconds(s: f64) -> Duration {
    Duration::from_secs_f64(s.clamp(0.0, 1e9))
}

/// Where a started server listens.
#[derive(Debug, Clone)]
pub struct Bound {
    /// The HTTP API and the dashboard.
    pub http: SocketAddr,
    /// The Foxglove WebSocket, when there is one.
    pub foxglove: Option<SocketAddr>,
    /// Under TLS, the certificate's SHA-256 fingerprint; `None`: plain HTTP.
    pub tls_fingerprint: Option<String>,
}

/// Starts the workers and the live source, then serves until `shutdown` resolves.
/// Then it accepts no more connections, ends the streams, lets requests in flight
/// finish for up to `shutdown_grace_s`, stops the source and returns.
/// `on_ready` hears the addresses actually bound (port 0 picks a free one).
pub async fn serve(
    config: ServeConfig,
    on_ready: impl FnOnce(Bound),
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> Result<(), ServeError> {
    let s = config.settings.serve.clone();
    let token = config.token.clone().filter(|t| !t.is_empty());
    check_security(&s.bind, token.as_deref())?;
    // A source that is not there is refused before the models load.
    let source = s.source.as_deref().map(Input::from_path).transpose()?;
    if let (Some(port), None) = (s.foxglove_port, &source) {
        return Err(ServeError::Setting(format!(
            "--foxglove-port {port}: the Foxglove WebSocket publishes the live source, and none is given (--source)"
        )));
    }
    let tls = match (&s.tls_cert, &s.tls_key) {
        (Some(cert), Some(key)) => Some(tls::Tls::load(cert, key).map_err(ServeError::Setting)?),
        _ => None,
    };
    let limits = DecodeLimits {
        max_pixels: s.max_pixels,
        max_bytes: s.max_decode_mb << 20,
    };
    let pool = pool::MeasurePool::start(&config.settings, s.workers, s.queue, limits)?;
    let channels = s
        .foxglove_port
        .map(|_| foxglove::channels(&config.settings))
        .transpose()?;
    let foxglove_context = channels.as_ref().map(foxglove::LiveChannels::context);
    let live = match source {
        Some(input) => Some(Arc::new(live::Live::start(
            &config.settings,
            input,
            s.loop_source,
            channels.map(|c| Box::new(c) as Box<dyn monorange::sink::Sink + Send>),
        )?)),
        None => None,
    };
    let (down, down_rx) = watch::channel(false);
    let max_body_bytes = s.max_body_mb.max(1) << 20;
    let state = routes::AppState {
        pool: Arc::new(pool),
        live: live.clone(),
        camera_dir: s.camera_dir.clone(),
        backend: monorange::pipeline::Plan::resolve(&config.settings, &[])
            .detector
            .backend
            .to_string(),
        max_body_bytes,
        // As many bodies of the largest size as the queue and the workers hold: the
        // most the previous rule (a queue place before the body) could hold.
        receiving: Arc::new(budget::ByteBudget::new((s.queue + s.workers) * max_body_bytes)),
        event_clients: Arc::new(Semaphore::new(s.max_stream_clients)),
        video_clients: Arc::new(Semaphore::new(s.max_stream_clients)),
        shutdown: down_rx.clone(),
        write_timeout: seconds(s.write_timeout_s),
        clips: clips::Clips {
            dir: live.as_ref().and(config.settings.output.events.clone()),
            downloads: Arc::new(Semaphore::new(s.max_stream_clients)),
            write_timeout: seconds(s.write_timeout_s),
        },
    };
    let limits = routes::RouterLimits {
        auth: auth::Auth::new(token, seconds(s.session_lifetime_h * 3600.0)).secure(tls.is_some()),
        hosts: guard::Hosts::new(&s.allow_hosts),
        body_timeout: seconds(s.body_timeout_s),
    };
    let app = routes::router(state, limits.clone());
    let listener = tokio::net::TcpListener::bind(s.bind)
        .await
        .map_err(|source| ServeError::Bind { addr: s.bind, source })?;
    let foxglove_server = match (&foxglove_context, s.foxglove_port) {
        (Some(context), Some(port)) => {
            let rules = gate::Rules {
                auth: limits.auth.clone(),
                hosts: limits.hosts.clone(),
                origins: s.foxglove_origins.clone(),
                header_timeout: seconds(s.header_timeout_s),
            };
            let at = SocketAddr::new(s.bind.ip(), port);
            let viewers = foxglove::ViewerLimits {
                max_clients: s.max_stream_clients,
                write_timeout: seconds(s.write_timeout_s),
            };
            Some(foxglove::FoxgloveServer::start(context, at, rules, viewers, tls.clone(), down_rx.clone()).await?)
        }
        _ => None,
    };
    on_ready(Bound {
        http: listener.local_addr()?,
        foxglove: foxglove_server.as_ref().map(|f| f.addr),
        tls_fingerprint: tls.as_ref().map(|t| t.fingerprint.clone()),
    });
    let listen_limits = listen::ListenLimits {
        max_connections: s.max_connections,
        header_timeout: seconds(s.header_timeout_s),
    };
    let open = listen::accept_until(listener, app, listen_limits, tls, shutdown).await;
    let grace = seconds(s.shutdown_grace_s);
    let _ = down.send(true);
    if tokio::time::timeout(grace, open.shutdown()).await.is_err() {
        eprintln!(
            "monorange: {} s of grace are over: closing the requests still open",
            s.shutdown_grace_s
        );
    }
    if let Some(server) = foxglove_server {
        server.stop().await;
    }
    if let Some(live) = live {
        tokio::task::spawn_blocking(move || live.stop(Duration::from_secs(5)))
            .await
            .ok();
    }
    Ok(())
}
