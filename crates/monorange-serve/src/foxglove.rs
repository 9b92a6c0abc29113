//! `serve --foxglove-port`: the live source's channels, those that `--mcap`
//! records, published over the Foxglove WebSocket protocol by the SDK's own server,
//! for Foxglove or Lichtblick to connect to. The SDK's server listens on a loopback
//! port of its own; clients come through the [`gate`] module, which holds
//! them to the HTTP API's rules. A viewer subscribes to the channels it shows, and
//! a channel nobody subscribes to costs the pipeline nothing.

use std::net::SocketAddr;
use std::sync::Arc;

use foxglove::{Context, WebSocketServer, WebSocketServerHandle};
use monorange::frame::{Frame, FrameResult};
use monorange::sink::{FoxglovePublisher, Sink};
use monorange::Settings;
use tokio::net::TcpListener;
use tokio::sync::{watch, Semaphore};
use tokio::task::JoinHandle;

use crate::gate::{self, Rules};
use crate::ServeError;

/// Messages a client may fall behind by before it misses some: about nine frames
/// of the seven channels.
const BACKLOG: usize = 64;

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

/// The SDK's server and the gate in front of it.
pub struct FoxgloveServer {
    handle: WebSocketServerHandle,
    gate: JoinHandle<()>,
    /// Where clients connect.
    pub addr: SocketAddr,
}

impl FoxgloveServer {
    /// Publishes `context` to clients admitted at `at` by `rules`, `max_clients` at
    /// once, until `stop` turns true.
    pub async fn start(
        context: &Arc<Context>,
        at: SocketAddr,
        rules: Rules,
        max_clients: usize,
        stop: watch::Receiver<bool>,
    ) -> Result<FoxgloveServer, ServeError> {
        let handle = WebSocketServer::new()
            .name(format!("monorange {}", env!("CARGO_PKG_VERSION")))
            .context(context)
            .bind("127.0.0.1", 0)
            .message_backlog_size(BACKLOG)
            .tokio_runtime(&tokio::runtime::Handle::current())
            .start()
            .await
            .map_err(|e| ServeError::Io(std::io::Error::other(format!("the Foxglove server: {e}"))))?;
        let inner = SocketAddr::from(([127, 0, 0, 1], handle.port()));
        let listener = TcpListener::bind(at)
            .await
            .map_err(|source| ServeError::Bind { addr: at, source })?;
        let addr = listener.local_addr()?;
        let places = Arc::new(Semaphore::new(max_clients.max(1)));
        let gate = tokio::spawn(gate::admit_until(listener, inner, Arc::new(rules), places, stop));
        Ok(FoxgloveServer { handle, gate, addr })
    }

    /// Closes the door and the SDK's server (its clients too).
    pub async fn stop(self) {
        self.gate.abort();
        self.handle.stop().wait().await;
    }
}
