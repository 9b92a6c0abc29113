//! `serve --foxglove-port`: the live source's channels, those that `--mcap`
//! records, published over the Foxglove WebSocket protocol for Foxglove or
//! Lichtblick to connect to. The only listener is the [`gate`], which holds each
//! client to the HTTP API's rules before the [`viewer`](crate::viewer) speaks the
//! protocol to it in this process: no port is open that takes no token. A viewer
//! subscribes to the channels it shows, and a channel nobody subscribes to costs the
//! pipeline nothing.

use std::net::SocketAddr;
use std::sync::Arc;

use foxglove::Context;
use monorange::frame::{Frame, FrameResult};
use monorange::sink::{FoxglovePublisher, Sink};
use monorange::Settings;
use tokio::net::TcpListener;
use tokio::sync::{watch, Semaphore};
use tokio::task::JoinHandle;

use crate::gate::{self, Rules, Viewers};
use crate::tls::Tls;
use crate::ServeError;

/// The live pipeline's sink that publishes each frame on the channels.
pub struct LiveChannels(FoxglovePublisher);

impl Sink for LiveChannels {
    fn write(&mut self, frame: &Frame, result: &FrameResult) -> monorange::Result<()> {
        self.0
            .publish(frame, result)
            .map(drop)
            .map_err(|e| monorange::Error::InvalidArgument(format!("the Foxglove channels: {e}")))
    }
}

/// The channels for the live source of these settings, on a context of their own.
pub fn channels(settings: &Settings) -> monorange::Result<LiveChannels> {
    let camera = monorange::pipeline::camera_choice(&settings.camera)?;
    FoxglovePublisher::new(Context::new(), camera, settings.distance.class_sizes())
        .map(LiveChannels)
        .map_err(|e| monorange::Error::InvalidArgument(format!("the Foxglove channels: {e}")))
}

impl LiveChannels {
    pub fn context(&self) -> Arc<Context> {
        self.0.context().clone()
    }
}

/// How many viewers, and how long a write to one may wait.
#[derive(Debug, Clone, Copy)]
pub struct ViewerLimits {
    pub max_clients: usize,
    pub write_timeout: std::time::Duration,
}

/// The gate, and the viewers it admitted.
pub struct FoxgloveServer {
    gate: JoinHandle<()>,
    /// Where clients connect.
    pub addr: SocketAddr,
}

impl FoxgloveServer {
    /// Publishes `context` to clients admitted at `at` by `rules`, within `limits`,
    /// until `stop` turns true.
    pub async fn start(
        context: &Arc<Context>,
        at: SocketAddr,
        rules: Rules,
        limits: ViewerLimits,
        tls: Option<Tls>,
        stop: watch::Receiver<bool>,
    ) -> Result<FoxgloveServer, ServeError> {
        let listener = TcpListener::bind(at)
            .await
            .map_err(|source| ServeError::Bind { addr: at, source })?;
        let addr = listener.local_addr()?;
        let viewers = Viewers {
            context: context.clone(),
            name: format!("monorange {}", env!("CARGO_PKG_VERSION")),
            places: Arc::new(Semaphore::new(limits.max_clients.max(1))),
            write_timeout: limits.write_timeout,
        };
        let gate = tokio::spawn(gate::admit_until(
            listener,
            Arc::new(rules),
            Arc::new(viewers),
            tls,
            stop,
        ));
        Ok(FoxgloveServer { gate, addr })
    }

    /// Closes the door; the viewers end with the stop signal.
    pub async fn stop(self) {
        self.gate.abort();
        let _ = self.gate.await;
    }
}
