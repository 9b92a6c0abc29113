//! One Foxglove viewer, admitted by the [`gate`](crate::gate): the WebSocket
//! handshake and the Foxglove WebSocket protocol (`foxglove.sdk.v1`, the original
//! `foxglove.websocket.v1` under its SDK name) spoken here, in this process, so that
//! no listener exists that the gate does not guard.
//!
//! The viewer is a sink of the live channels' context: every channel is advertised
//! to it, it subscribes to those it shows, and a channel nobody subscribes to costs
//! the pipeline nothing. Messages wait in a short queue; a viewer that falls behind
//! misses messages, and one that stops reading altogether is dropped once a write has
//! waited the write timeout (`serve.write_timeout_s`).

use std::collections::HashMap;
use std::pin::Pin;
use std::sync::{Arc, Mutex};
use std::task::{Context as TaskContext, Poll};
use std::time::Duration;

use crate::tls::Stream;
use foxglove::websocket::ws_protocol::client::ClientMessage;
use foxglove::websocket::ws_protocol::server::{advertise, MessageData, ServerInfo, Unadvertise};
use foxglove::{ChannelId, Context, FoxgloveError, Metadata, RawChannel, Sink, SinkId};
use futures_util::{SinkExt, StreamExt};
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::sync::mpsc;
use tokio_tungstenite::tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tokio_tungstenite::tungstenite::http::HeaderValue;
use tokio_tungstenite::tungstenite::protocol::WebSocketConfig;
use tokio_tungstenite::tungstenite::Message;

/// The subprotocol names this server speaks, best first.
const SUBPROTOCOLS: [&str; 2] = ["foxglove.sdk.v1", "foxglove.websocket.v1"];

/// Messages a viewer may fall behind by before it misses some: about nine frames of
/// the seven channels.
pub const BACKLOG: usize = 64;

/// A client's own message (subscribe, unsubscribe) may be no larger than this.
const MAX_CLIENT_MESSAGE_BYTES: usize = 64 * 1024;

/// The viewer as the context sees it: subscriptions in, messages out.
struct ViewerSink {
    id: SinkId,
    /// Channel to the viewer's subscription id.
    subscriptions: Mutex<HashMap<ChannelId, u32>>,
    out: mpsc::Sender<Message>,
}

impl ViewerSink {
    fn subscriptions(&self) -> std::sync::MutexGuard<'_, HashMap<ChannelId, u32>> {
        self.subscriptions.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl Sink for ViewerSink {
    fn id(&self) -> SinkId {
        self.id
    }

    fn log(&self, channel: &RawChannel, msg: &[u8], metadata: &Metadata) -> Result<(), FoxgloveError> {
        let Some(subscription) = self.subscriptions().get(&channel.id()).copied() else {
            return Ok(());
        };
        let data = MessageData::new(subscription, metadata.log_time, msg);
        // A full queue means the viewer is behind: this message is the one it misses.
        let _ = self.out.try_send(Message::from(&data));
        Ok(())
    }

    fn add_channels(&self, channels: &[&Arc<RawChannel>]) -> Option<Vec<ChannelId>> {
        let advertisement = advertise::advertise_channels(channels.iter().copied());
        if !advertisement.channels.is_empty() {
            let _ = self.out.try_send(Message::from(&advertisement));
        }
        None
    }

    fn remove_channel(&self, channel: &RawChannel) {
        self.subscriptions().remove(&channel.id());
        let _ = self
            .out
            .try_send(Message::from(&Unadvertise::new([u64::from(channel.id())])));
    }

    fn auto_subscribe(&self) -> bool {
        false
    }
}

/// What a viewer is served from.
pub struct Session<'a> {
    pub context: &'a Arc<Context>,
    /// The server's name, in the server info.
    pub name: &'a str,
    /// A write that waits this long (the viewer reads nothing) ends the viewer.
    pub write_timeout: Duration,
}

/// Serves one admitted viewer whose upgrade request (`head`, already read and checked
/// by the gate) came on `client`, until it leaves, stops reading, or `stop` resolves.
pub async fn serve(client: Stream, head: Vec<u8>, session: Session<'_>, stop: impl std::future::Future<Output = ()>) {
    let Session {
        context,
        name,
        write_timeout,
    } = session;
    let stream = Replayed {
        head,
        at: 0,
        inner: client,
    };
    let mut config = WebSocketConfig::default();
    config.max_message_size = Some(MAX_CLIENT_MESSAGE_BYTES);
    config.max_frame_size = Some(MAX_CLIENT_MESSAGE_BYTES);
    let Ok(mut ws) = tokio_tungstenite::accept_hdr_async_with_config(stream, choose_subprotocol, Some(config)).await
    else {
        return;
    };
    let (out, mut queued) = mpsc::channel(BACKLOG);
    let sink = Arc::new(ViewerSink {
        id: SinkId::next(),
        subscriptions: Mutex::default(),
        out,
    });
    let info = ServerInfo::new(name);
    if send(&mut ws, Message::from(&info), write_timeout).await.is_err() {
        return;
    }
    // Adding the sink advertises every channel to it.
    context.add_sink(sink.clone());
    tokio::pin!(stop);
    loop {
        tokio::select! {
            message = queued.recv() => {
                let Some(message) = message else { break };
                if send(&mut ws, message, write_timeout).await.is_err() {
                    break;
                }
            }
            incoming = ws.next() => match incoming {
                Some(Ok(message)) => {
                    if message.is_close() {
                        break;
                    }
                    take(context, &sink, &message);
                }
                Some(Err(_)) | None => break,
            },
            () = &mut stop => {
                let _ = tokio::time::timeout(Duration::from_secs(1), ws.close(None)).await;
                break;
            }
        }
    }
    context.remove_sink(sink.id);
}

/// Sends one message, giving up after `limit`.
async fn send<S>(ws: &mut S, message: Message, limit: Duration) -> Result<(), ()>
where
    S: futures_util::Sink<Message> + Unpin,
{
    match tokio::time::timeout(limit, ws.send(message)).await {
        Ok(Ok(())) => Ok(()),
        Ok(Err(_)) | Err(_) => Err(()),
    }
}

/// A subscribe or unsubscribe from the viewer; anything else is ignored, as this
/// server offers no capability that takes more.
fn take(context: &Context, sink: &ViewerSink, message: &Message) {
    match ClientMessage::try_from(message) {
        Ok(ClientMessage::Subscribe(subscribe)) => {
            let channels: Vec<ChannelId> = {
                let mut subscriptions = sink.subscriptions();
                subscribe
                    .subscriptions
                    .iter()
                    .map(|s| {
                        let channel = ChannelId::from(s.channel_id);
                        subscriptions.insert(channel, s.id);
                        channel
                    })
                    .collect()
            };
            context.subscribe_channels(sink.id, &channels);
        }
        Ok(ClientMessage::Unsubscribe(unsubscribe)) => {
            let channels: Vec<ChannelId> = {
                let mut subscriptions = sink.subscriptions();
                let gone: Vec<ChannelId> = subscriptions
                    .iter()
                    .filter(|(_, id)| unsubscribe.subscription_ids.contains(id))
                    .map(|(channel, _)| *channel)
                    .collect();
                for channel in &gone {
                    subscriptions.remove(channel);
                }
                gone
            };
            context.unsubscribe_channels(sink.id, &channels);
        }
        _ => {}
    }
}

/// The handshake's answer: the best subprotocol the client offers, or 400.
#[allow(clippy::result_large_err)] // tungstenite's callback signature
fn choose_subprotocol(request: &Request, mut response: Response) -> Result<Response, ErrorResponse> {
    let offered: Vec<&str> = request
        .headers()
        .get_all("sec-websocket-protocol")
        .iter()
        .flat_map(|v| v.to_str().unwrap_or_default().split(','))
        .map(str::trim)
        .collect();
    let Some(chosen) = SUBPROTOCOLS.iter().find(|p| offered.contains(p)) else {
        let mut refused = ErrorResponse::new(Some(format!(
            "{{\"error\":\"bad_request\",\"detail\":\"offer the subprotocol {}\"}}",
            SUBPROTOCOLS[0]
        )));
        *refused.status_mut() = tokio_tungstenite::tungstenite::http::StatusCode::BAD_REQUEST;
        return Err(refused);
    };
    response
        .headers_mut()
        .insert("sec-websocket-protocol", HeaderValue::from_static(chosen));
    Ok(response)
}

/// The connection with the bytes the gate already read put back in front.
struct Replayed {
    head: Vec<u8>,
    at: usize,
    inner: Stream,
}

impl AsyncRead for Replayed {
    fn poll_read(self: Pin<&mut Self>, cx: &mut TaskContext<'_>, buf: &mut ReadBuf<'_>) -> Poll<std::io::Result<()>> {
        let this = self.get_mut();
        if this.at < this.head.len() {
            let n = (this.head.len() - this.at).min(buf.remaining());
            buf.put_slice(&this.head[this.at..this.at + n]);
            this.at += n;
            return Poll::Ready(Ok(()));
        }
        Pin::new(&mut this.inner).poll_read(cx, buf)
    }
}

impl AsyncWrite for Replayed {
    fn poll_write(self: Pin<&mut Self>, cx: &mut TaskContext<'_>, buf: &[u8]) -> Poll<std::io::Result<usize>> {
        Pin::new(&mut self.get_mut().inner).poll_write(cx, buf)
    }

    fn poll_flush(self: Pin<&mut Self>, cx: &mut TaskContext<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.get_mut().inner).poll_flush(cx)
    }

    fn poll_shutdown(self: Pin<&mut Self>, cx: &mut TaskContext<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.get_mut().inner).poll_shutdown(cx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tokio::io::AsyncReadExt;

    #[tokio::test]
    async fn the_bytes_already_read_come_first_then_the_connection() {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        let client = tokio::spawn(async move {
            let mut s = tokio::net::TcpStream::connect(addr).await.unwrap();
            tokio::io::AsyncWriteExt::write_all(&mut s, b" world").await.unwrap();
        });
        let (inner, _) = listener.accept().await.unwrap();
        let mut replayed = Replayed {
            head: b"hello".to_vec(),
            at: 0,
            inner: Stream::Plain(inner),
        };
        let mut all = String::new();
        replayed.read_to_string(&mut all).await.unwrap();
        client.await.unwrap();
        assert_eq!(all, "hello world");
    }

    #[test]
    fn the_sdk_subprotocol_is_chosen_and_one_without_it_is_refused() {
        let request = |offer: &str| {
            Request::builder()
                .header("sec-websocket-protocol", offer)
                .body(())
                .unwrap()
        };
        let ok = choose_subprotocol(&request("foxglove.websocket.v1, foxglove.sdk.v1"), Response::new(())).unwrap();
        assert_eq!(ok.headers()["sec-websocket-protocol"], "foxglove.sdk.v1");
        let legacy = choose_subprotocol(&request("foxglove.websocket.v1"), Response::new(())).unwrap();
        assert_eq!(legacy.headers()["sec-websocket-protocol"], "foxglove.websocket.v1");
        let refused = choose_subprotocol(&request("chat"), Response::new(())).unwrap_err();
        assert_eq!(refused.status().as_u16(), 400);
    }

    #[test]
    fn a_subscribed_channel_is_sent_and_an_unsubscribed_one_costs_nothing() {
        let context = Context::new();
        let channel = context
            .channel_builder("/t")
            .message_encoding("json")
            .build_raw()
            .unwrap();
        let (out, mut queued) = mpsc::channel(BACKLOG);
        let sink = Arc::new(ViewerSink {
            id: SinkId::next(),
            subscriptions: Mutex::default(),
            out,
        });
        context.add_sink(sink.clone());
        let advertised = queued.try_recv().unwrap();
        assert!(advertised.to_text().unwrap().contains("\"/t\""), "{advertised:?}");
        channel.log(b"{}");
        assert!(queued.try_recv().is_err(), "nothing before a subscription");
        let subscribe = format!(
            r#"{{"op":"subscribe","subscriptions":[{{"id":7,"channelId":{}}}]}}"#,
            u64::from(channel.id())
        );
        take(&context, &sink, &Message::text(subscribe));
        channel.log(b"{}");
        let Message::Binary(data) = queued.try_recv().unwrap() else {
            panic!("message data is binary")
        };
        assert_eq!(data[0], 1);
        assert_eq!(u32::from_le_bytes(data[1..5].try_into().unwrap()), 7);
        take(
            &context,
            &sink,
            &Message::text(r#"{"op":"unsubscribe","subscriptionIds":[7]}"#),
        );
        channel.log(b"{}");
        assert!(queued.try_recv().is_err(), "nothing after the unsubscription");
    }
}
