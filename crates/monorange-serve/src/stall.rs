//! Stream clients that stop reading lose their place. A client of `/v1/events` or
//! `/v1/video.mjpg` that reads nothing (a phone whose browser went to the
//! background, a socket left open) makes the server's writes wait; hyper then stops
//! asking the response body for more. The body is watched: when a piece it handed
//! out has not been followed by a request for the next one within the write
//! timeout, the connection is hung up, and its stream place goes with it.
//!
//! A stream that is merely quiet (no frame to send) is asked and waits: that is no
//! stall.

use std::pin::Pin;
use std::sync::{Arc, Mutex, Weak};
use std::task::{Context, Poll};
use std::time::Duration;

use tokio::time::Instant;

use axum::body::{Body, Bytes};
use axum::response::Response;
use http_body::{Body as HttpBody, Frame, SizeHint};
use tokio::sync::Notify;

/// Put on each request by the listener: notified, it closes that connection.
#[derive(Debug, Clone, Default)]
pub struct Hangup(pub Arc<Notify>);

impl Hangup {
    /// Resolves when the connection is to be closed.
    pub async fn wanted(&self) {
        self.0.notified().await;
    }
}

/// When the body last handed out a piece that has not yet been followed by a poll.
type Waiting = Mutex<Option<Instant>>;

/// The response with its body watched: a client that takes nothing for `limit`
/// while a piece waits is hung up.
pub fn watched(response: Response, hangup: Hangup, limit: Duration) -> Response {
    let waiting: Arc<Waiting> = Arc::default();
    tokio::spawn(watch(Arc::downgrade(&waiting), hangup, limit));
    response.map(|inner| Body::new(Watched { inner, waiting }))
}

/// Checks the body about every second until it is gone or stalled.
async fn watch(waiting: Weak<Waiting>, hangup: Hangup, limit: Duration) {
    let mut tick = tokio::time::interval(Duration::from_secs(1).min(limit));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tick.tick().await;
        let Some(waiting) = waiting.upgrade() else { return };
        let since = *waiting.lock().unwrap_or_else(|e| e.into_inner());
        if since.is_some_and(|t| t.elapsed() >= limit) {
            hangup.0.notify_one();
            return;
        }
    }
}

struct Watched {
    inner: Body,
    waiting: Arc<Waiting>,
}

impl HttpBody for Watched {
    type Data = Bytes;
    type Error = axum::Error;

    fn poll_frame(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Option<Result<Frame<Bytes>, axum::Error>>> {
        let this = self.get_mut();
        let polled = Pin::new(&mut this.inner).poll_frame(cx);
        let handed_out = matches!(polled, Poll::Ready(Some(Ok(_))));
        *this.waiting.lock().unwrap_or_else(|e| e.into_inner()) = handed_out.then(Instant::now);
        polled
    }

    fn is_end_stream(&self) -> bool {
        self.inner.is_end_stream()
    }

    fn size_hint(&self) -> SizeHint {
        self.inner.size_hint()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use futures_util::StreamExt;
    use http_body_util::BodyExt;

    fn pieces(n: usize) -> Response {
        let stream = futures_util::stream::iter((0..n).map(|i| Ok::<_, std::io::Error>(Bytes::from(vec![i as u8; 8]))))
            .chain(futures_util::stream::pending());
        Response::new(Body::from_stream(stream))
    }

    #[tokio::test(start_paused = true)]
    async fn a_body_nobody_asks_for_more_of_hangs_up() {
        let hangup = Hangup::default();
        let mut body = watched(pieces(3), hangup.clone(), Duration::from_secs(5)).into_body();
        // One piece taken, then nothing asked for: a stalled client.
        let _ = body.frame().await;
        let hung = tokio::time::timeout(Duration::from_secs(7), hangup.wanted()).await;
        assert!(hung.is_ok(), "hung up within the limit");
    }

    #[tokio::test(start_paused = true)]
    async fn a_quiet_stream_that_is_read_is_no_stall() {
        let hangup = Hangup::default();
        let mut body = watched(pieces(2), hangup.clone(), Duration::from_secs(5)).into_body();
        let _ = body.frame().await;
        let _ = body.frame().await;
        // Asked for a third piece that never comes: waiting on the server, not the client.
        let reading = tokio::spawn(async move { body.frame().await.is_some() });
        let hung = tokio::time::timeout(Duration::from_secs(30), hangup.wanted()).await;
        assert!(hung.is_err(), "no hang-up while the client waits for data");
        reading.abort();
    }
}
