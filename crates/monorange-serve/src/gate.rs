//! The door of the Foxglove WebSocket, and its only listener: each connection's
//! upgrade request is read (bounded in size and time) and checked by the HTTP API's
//! rules (a Host this server answers to; from a browser, a page of this server or of
//! an allowed origin; the token, when one is set, as `Authorization: Bearer` or the
//! dashboard's session cookie), and only then does the client take a viewer place
//! and go on to the [`viewer`] in this process. A refused client gets
//! one HTTP answer saying why, in the API's `{"error", "detail"}` form.
//!
//! Connections that have not yet shown their request are bounded apart from the
//! viewers ([`MAX_UNSHOWN`], each for at most the header timeout), so that silent
//! sockets can keep no viewer out.

use std::net::IpAddr;
use std::sync::Arc;
use std::time::Duration;

use axum::http::{header, HeaderMap, HeaderName, HeaderValue, StatusCode};
use foxglove::Context;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{watch, OwnedSemaphorePermit, Semaphore};

use crate::auth::{query_token, Auth};
use crate::guard::{is_own_origin, Hosts};
use crate::tls::{Stream, Tls};
use crate::viewer;

/// An upgrade request's head may be no longer than this, bytes.
const MAX_HEAD_BYTES: usize = 16 * 1024;
const MAX_HEADERS: usize = 64;
/// Connections whose upgrade request is still being read, at most; more are closed
/// at accept.
pub const MAX_UNSHOWN: usize = 64;

/// What a connection must show.
pub struct Rules {
    pub auth: Auth,
    pub hosts: Hosts,
    /// Origins (`scheme://host[:port]`) whose pages may connect besides this server's.
    pub origins: Vec<String>,
    /// The head must arrive within this.
    pub header_timeout: Duration,
}

/// Why a connection is turned away.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refusal {
    pub status: StatusCode,
    pub error: &'static str,
    pub detail: &'static str,
}

const fn refuse(status: StatusCode, error: &'static str, detail: &'static str) -> Refusal {
    Refusal { status, error, detail }
}

impl Rules {
    /// The verdict on an upgrade request for `target` (path and query) with these
    /// headers, which came in on the address `local`.
    pub fn check(&self, target: &str, headers: &HeaderMap, local: IpAddr) -> Result<(), Refusal> {
        let host = headers.get(header::HOST).and_then(|v| v.to_str().ok());
        let Some(host) = host.filter(|h| self.hosts.allows(h, Some(local))) else {
            return Err(refuse(
                StatusCode::MISDIRECTED_REQUEST,
                "unknown_host",
                "this server does not answer to that Host; add its name with --allow-host",
            ));
        };
        if let Some(origin) = headers.get(header::ORIGIN) {
            let origin = origin.to_str().unwrap_or_default().trim_end_matches('/');
            let own = is_own_origin(origin, host);
            let allowed = self
                .origins
                .iter()
                .any(|o| o.trim_end_matches('/').eq_ignore_ascii_case(origin));
            if !own && !allowed {
                return Err(refuse(
                    StatusCode::FORBIDDEN,
                    "cross_origin",
                    "a page of another site may not watch this camera; add its origin to serve.foxglove_origins",
                ));
            }
        }
        if !self.auth.admits(headers) {
            let in_query = query_token(target.split_once('?').map(|(_, q)| q)).is_some();
            return Err(refuse(
                StatusCode::UNAUTHORIZED,
                "unauthorized",
                if in_query {
                    "a token in the address is not taken here (addresses end up in logs and histories): send 'Authorization: Bearer TOKEN'"
                } else {
                    "send the server's token as 'Authorization: Bearer TOKEN', or sign in to the dashboard first"
                },
            ));
        }
        Ok(())
    }
}

/// Where admitted viewers go.
pub struct Viewers {
    pub context: Arc<Context>,
    /// The server's name, in each viewer's server info.
    pub name: String,
    /// Viewers at most.
    pub places: Arc<Semaphore>,
    /// A write to a viewer that waits this long ends it.
    pub write_timeout: Duration,
}

/// Admits connections until `stop` turns true and serves the viewers the rules let
/// in; the viewers end with it.
pub async fn admit_until(
    listener: TcpListener,
    rules: Arc<Rules>,
    viewers: Arc<Viewers>,
    tls: Option<Tls>,
    mut stop: watch::Receiver<bool>,
) {
    let unshown = Arc::new(Semaphore::new(MAX_UNSHOWN));
    loop {
        let (stream, _peer) = tokio::select! {
            accepted = listener.accept() => match accepted {
                Ok(a) => a,
                Err(e) => {
                    eprintln!("monorange: error: accepting a Foxglove connection: {e}");
                    tokio::time::sleep(Duration::from_millis(100)).await;
                    continue;
                }
            },
            () = stopped(&mut stop) => return,
        };
        // Too many still silent: this one is closed unread.
        let Ok(reading) = unshown.clone().try_acquire_owned() else {
            continue;
        };
        let rules = rules.clone();
        let viewers = viewers.clone();
        let stop = stop.clone();
        let tls = tls.clone();
        tokio::spawn(async move { pass(stream, tls.as_ref(), reading, &rules, &viewers, stop).await });
    }
}

/// Resolves once `stop` is true (or its sender is gone).
async fn stopped(stop: &mut watch::Receiver<bool>) {
    let _ = stop.wait_for(|down| *down).await.map(drop);
}

/// One connection: its head read and checked, then a viewer place taken and the
/// viewer served.
async fn pass(
    tcp: TcpStream,
    tls: Option<&Tls>,
    reading: OwnedSemaphorePermit,
    rules: &Rules,
    viewers: &Viewers,
    mut stop: watch::Receiver<bool>,
) {
    let Ok(local) = tcp.local_addr() else { return };
    // A viewer that vanishes without closing (a phone off the Wi-Fi) is found by the
    // kernel's keep-alive probes as well as by the write timeout.
    crate::listen::keep_alive(&tcp);
    // The handshake and the head together within the header timeout: a client
    // silent at either holds a reading place no longer.
    let opened = async {
        let mut client = Stream::open(tcp, tls, rules.header_timeout).await?;
        let head = read_head(&mut client).await.ok()??;
        Some((client, head))
    };
    let (client, head) = tokio::select! {
        opened = tokio::time::timeout(rules.header_timeout, opened) => match opened {
            Ok(Some(opened)) => opened,
            // Gone, not TLS, or silent past the timeout: nothing to answer.
            Ok(None) | Err(_) => return,
        },
        () = stopped(&mut stop) => return,
    };
    drop(reading);
    let verdict = match parse_head(&head) {
        Some((target, headers)) => rules.check(&target, &headers, local.ip()),
        None => Err(refuse(
            StatusCode::BAD_REQUEST,
            "bad_request",
            "not an HTTP request for a WebSocket",
        )),
    };
    if let Err(refusal) = verdict {
        answer(client, &refusal).await;
        return;
    }
    let Ok(_place) = viewers.places.clone().try_acquire_owned() else {
        let busy = refuse(
            StatusCode::SERVICE_UNAVAILABLE,
            "busy",
            "as many Foxglove clients as serve.max_stream_clients are connected; try again later",
        );
        answer(client, &busy).await;
        return;
    };
    let session = viewer::Session {
        context: &viewers.context,
        name: &viewers.name,
        write_timeout: viewers.write_timeout,
    };
    viewer::serve(client, head, session, async move { stopped(&mut stop).await }).await;
}

/// The bytes up to and including the blank line after the headers (and whatever
/// came with them); `None` when the client went away first.
async fn read_head(stream: &mut Stream) -> std::io::Result<Option<Vec<u8>>> {
    let mut head = Vec::with_capacity(1024);
    let mut chunk = [0u8; 2048];
    loop {
        let n = stream.read(&mut chunk).await?;
        if n == 0 {
            return Ok(None);
        }
        // The end may straddle two reads: look from a little before the new bytes.
        let from = head.len().saturating_sub(3);
        head.extend_from_slice(&chunk[..n]);
        if head[from..].windows(4).any(|w| w == b"\r\n\r\n") {
            return Ok(Some(head));
        }
        if head.len() > MAX_HEAD_BYTES {
            return Err(std::io::Error::other("request head too long"));
        }
    }
}

/// The target and headers of a `GET` request's head.
fn parse_head(head: &[u8]) -> Option<(String, HeaderMap)> {
    let mut slots = [httparse::EMPTY_HEADER; MAX_HEADERS];
    let mut request = httparse::Request::new(&mut slots);
    if !request.parse(head).ok()?.is_complete() || request.method != Some("GET") {
        return None;
    }
    let mut headers = HeaderMap::new();
    for h in request.headers.iter() {
        let (Ok(name), Ok(value)) = (
            HeaderName::from_bytes(h.name.as_bytes()),
            HeaderValue::from_bytes(h.value),
        ) else {
            return None;
        };
        headers.append(name, value);
    }
    Some((request.path?.to_string(), headers))
}

async fn answer(mut stream: Stream, refusal: &Refusal) {
    let body = serde_json::json!({"error": refusal.error, "detail": refusal.detail}).to_string();
    let text = format!(
        "HTTP/1.1 {}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        refusal.status,
        body.len()
    );
    let _ = stream.write_all(text.as_bytes()).await;
    let _ = stream.shutdown().await;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rules(token: Option<&str>) -> Rules {
        Rules {
            auth: Auth::new(token.map(str::to_string), Duration::from_secs(3600)),
            hosts: Hosts::new(&["car.local".to_string()]),
            origins: vec!["https://app.foxglove.dev".to_string()],
            header_timeout: Duration::from_secs(1),
        }
    }

    fn head(lines: &[&str]) -> (String, HeaderMap) {
        let text = format!("GET /?x=1 HTTP/1.1\r\n{}\r\n\r\n", lines.join("\r\n"));
        parse_head(text.as_bytes()).unwrap()
    }

    const LOOPBACK: IpAddr = IpAddr::V4(std::net::Ipv4Addr::LOCALHOST);

    fn verdict(r: &Rules, lines: &[&str]) -> Result<(), &'static str> {
        let (target, headers) = head(lines);
        r.check(&target, &headers, LOOPBACK).map_err(|e| e.error)
    }

    #[test]
    fn hosts_origins_and_the_token_are_checked_in_turn() {
        let open = rules(None);
        assert_eq!(verdict(&open, &["Host: 127.0.0.1:8765"]), Ok(()));
        assert_eq!(verdict(&open, &["Host: evil.example:8765"]), Err("unknown_host"));
        assert_eq!(verdict(&open, &[]), Err("unknown_host"));
        // Browsers: this server's own pages and the allowed origins only.
        assert_eq!(
            verdict(&open, &["Host: car.local:8765", "Origin: http://car.local:8765"]),
            Ok(())
        );
        assert_eq!(
            verdict(&open, &["Host: localhost:8765", "Origin: https://app.foxglove.dev/"]),
            Ok(())
        );
        assert_eq!(
            verdict(&open, &["Host: localhost:8765", "Origin: https://evil.example"]),
            Err("cross_origin")
        );
        assert_eq!(
            verdict(&open, &["Host: localhost:8765", "Origin: null"]),
            Err("cross_origin")
        );

        let locked = rules(Some("s3cret"));
        assert_eq!(verdict(&locked, &["Host: localhost"]), Err("unauthorized"));
        assert_eq!(
            verdict(&locked, &["Host: localhost", "Authorization: Bearer nope"]),
            Err("unauthorized")
        );
        assert_eq!(
            verdict(&locked, &["Host: localhost", "Authorization: Bearer s3cret"]),
            Ok(())
        );
    }

    #[test]
    fn a_token_in_the_address_is_refused_and_told_why() {
        let locked = rules(Some("s3cret"));
        let text = b"GET /?token=s3cret HTTP/1.1\r\nHost: localhost\r\n\r\n";
        let (target, headers) = parse_head(text).unwrap();
        let refusal = locked.check(&target, &headers, LOOPBACK).unwrap_err();
        assert_eq!(refusal.status, StatusCode::UNAUTHORIZED);
        assert!(refusal.detail.contains("not taken"), "{}", refusal.detail);
    }

    #[test]
    fn only_complete_get_heads_parse() {
        assert!(parse_head(b"GET / HTTP/1.1\r\nHost: a\r\n\r\n").is_some());
        assert!(parse_head(b"POST / HTTP/1.1\r\nHost: a\r\n\r\n").is_none());
        assert!(parse_head(b"GET / HTTP/1.1\r\nHost: a\r\n").is_none());
        assert!(parse_head(b"\x16\x03\x01 not http").is_none());
    }
}
