//! The listener: hyper's HTTP/1 server with a timer, so that a request's head
//! (and the next one on a kept-alive connection) must come within the header
//! timeout, over TLS when there is a certificate (its handshake within the same); at most `max_connections` open at once (more wait in the kernel's
//! backlog); each connection watched so that a shutdown lets requests in flight
//! finish and closes idle ones.

use std::sync::Arc;
use std::time::Duration;

use axum::Router;
use hyper::body::Incoming;
use hyper::server::conn::http1;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::server::graceful::GracefulShutdown;
use tokio::net::TcpListener;
use tokio::sync::Semaphore;
use tower::ServiceExt;

use crate::guard::LocalAddr;
use crate::stall::Hangup;
use crate::throttle::PeerAddr;
use crate::tls::{Stream, Tls};

/// Idle time before the kernel's first keep-alive probe, the wait between probes,
/// and how many go unanswered before the connection is dropped: a client that
/// vanished (a phone off the Wi-Fi) is found within about 25 s.
const KEEPALIVE_IDLE: Duration = Duration::from_secs(10);
const KEEPALIVE_INTERVAL: Duration = Duration::from_secs(5);
const KEEPALIVE_PROBES: u32 = 3;
/// Sent data left unacknowledged this long drops the connection.
const USER_TIMEOUT: Duration = Duration::from_secs(30);

/// Sets TCP keep-alive and the user timeout on a client's connection. Failing to is
/// no reason to refuse the client: the streams' own write timeouts still hold.
pub fn keep_alive(stream: &tokio::net::TcpStream) {
    let socket = socket2::SockRef::from(stream);
    let probes = socket2::TcpKeepalive::new()
        .with_time(KEEPALIVE_IDLE)
        .with_interval(KEEPALIVE_INTERVAL)
        .with_retries(KEEPALIVE_PROBES);
    let _ = socket.set_tcp_keepalive(&probes);
    #[cfg(target_os = "linux")]
    let _ = socket.set_tcp_user_timeout(Some(USER_TIMEOUT));
}

#[derive(Debug, Clone, Copy)]
pub struct ListenLimits {
    pub max_connections: usize,
    pub header_timeout: Duration,
}

/// Serves connections until `stop` resolves; then accepts no more and hands back
/// the watch over the open ones, for the caller to let them finish.
pub async fn accept_until(
    listener: TcpListener,
    app: Router,
    limits: ListenLimits,
    tls: Option<Tls>,
    stop: impl std::future::Future<Output = ()>,
) -> GracefulShutdown {
    let graceful = GracefulShutdown::new();
    let places = Arc::new(Semaphore::new(limits.max_connections.max(1)));
    let mut http = http1::Builder::new();
    http.timer(TokioTimer::new())
        .header_read_timeout(limits.header_timeout)
        .keep_alive(true);
    tokio::pin!(stop);
    loop {
        let place = tokio::select! {
            p = places.clone().acquire_owned() => match p {
                Ok(p) => p,
                Err(_) => break,
            },
            () = &mut stop => break,
        };
        let (stream, peer_addr) = tokio::select! {
            accepted = listener.accept() => match accepted {
                Ok(a) => a,
                Err(e) => {
                    // Out of file descriptors, say: wait rather than spin.
                    eprintln!("monorange: error: accepting a connection: {e}");
                    tokio::time::sleep(Duration::from_millis(100)).await;
                    continue;
                }
            },
            () = &mut stop => break,
        };
        keep_alive(&stream);
        let local = stream.local_addr().ok().map(LocalAddr);
        let peer = PeerAddr(peer_addr);
        let hangup = Hangup::default();
        let app = app.clone();
        let theirs = hangup.clone();
        let service = hyper::service::service_fn(move |mut req: hyper::Request<Incoming>| {
            if let Some(local) = local {
                req.extensions_mut().insert(local);
            }
            req.extensions_mut().insert(peer);
            req.extensions_mut().insert(theirs.clone());
            app.clone().oneshot(req)
        });
        let (watcher, http, tls) = (graceful.watcher(), http.clone(), tls.clone());
        let handshake_limit = limits.header_timeout;
        tokio::spawn(async move {
            // The TLS handshake is bounded as a request's head is; a client that
            // fails it (or speaks plain HTTP to it) is closed unanswered.
            let Some(stream) = Stream::open(stream, tls.as_ref(), handshake_limit).await else {
                drop(place);
                return;
            };
            let conn = watcher.watch(http.serve_connection(TokioIo::new(stream), service));
            // A client that timed out or went away is no error of the server's. One
            // that stopped reading a stream is hung up: dropping the connection
            // closes it.
            tokio::select! {
                _ = conn => {}
                () = hangup.wanted() => {}
            }
            drop(place);
        });
    }
    graceful
}
