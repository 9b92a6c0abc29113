//! What keeps a browser's other tabs out: the `Host` a request names must be one
//! this server answers to (a page on another site that re-points its own name at
//! this address, DNS rebinding, names its own host); a `POST` from a page of
//! another origin is refused; and every answer carries the headers that keep a
//! browser from sniffing types, framing the dashboard or leaking the address.

use std::net::{IpAddr, SocketAddr};
use std::sync::Arc;

use axum::extract::{Request, State};
use axum::http::{header, HeaderMap, HeaderName, HeaderValue, Method, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use tower_http::set_header::SetResponseHeaderLayer;

use crate::api_error::ApiError;

/// The address a connection came in on, set per connection by the listener.
#[derive(Debug, Clone, Copy)]
pub struct LocalAddr(pub SocketAddr);

/// The host names a server answers to.
#[derive(Debug, Clone)]
pub struct Hosts {
    names: Arc<Vec<String>>,
}

const LOOPBACK_NAMES: &[&str] = &["localhost", "127.0.0.1", "::1"];

impl Hosts {
    /// The loopback names and `extra` (lower case, without a port).
    pub fn new(extra: &[String]) -> Hosts {
        let mut names: Vec<String> = LOOPBACK_NAMES.iter().map(|s| s.to_string()).collect();
        names.extend(extra.iter().map(|h| h.trim_matches(['[', ']']).to_ascii_lowercase()));
        Hosts { names: Arc::new(names) }
    }

    /// Whether a `Host` value names this server: one of its names, or the very
    /// address the connection came in on (an address is never re-pointed).
    pub fn allows(&self, host: &str, local: Option<IpAddr>) -> bool {
        let name = host_name(host).to_ascii_lowercase();
        if self.names.contains(&name) {
            return true;
        }
        match (name.parse::<IpAddr>(), local) {
            (Ok(ip), Some(local)) => ip == local || ip.to_canonical() == local.to_canonical(),
            _ => false,
        }
    }
}

/// The host of a `Host` value or an origin's authority, without its port.
fn host_name(authority: &str) -> &str {
    if let Some(rest) = authority.strip_prefix('[') {
        return rest.split(']').next().unwrap_or_default();
    }
    match authority.rsplit_once(':') {
        Some((h, port)) if port.chars().all(|c| c.is_ascii_digit()) => h,
        _ => authority,
    }
}

/// A `POST` a browser sent from a page of another origin (or from an opaque one).
fn cross_origin(headers: &HeaderMap) -> bool {
    if headers
        .get("sec-fetch-site")
        .is_some_and(|v| v.as_bytes() == b"cross-site" || v.as_bytes() == b"same-site")
    {
        return true;
    }
    let Some(origin) = headers.get(header::ORIGIN).and_then(|v| v.to_str().ok()) else {
        return false; // not a browser's request: a program, which the token guards
    };
    let host = headers
        .get(header::HOST)
        .and_then(|v| v.to_str().ok())
        .unwrap_or_default();
    !is_own_origin(origin, host)
}

/// Whether a page's `Origin` is this server's own: `http://` or `https://` and the
/// very `Host` the request names.
pub fn is_own_origin(origin: &str, host: &str) -> bool {
    origin
        .strip_prefix("http://")
        .or_else(|| origin.strip_prefix("https://"))
        .is_some_and(|a| a.eq_ignore_ascii_case(host))
}

pub async fn check_host_and_origin(State(hosts): State<Hosts>, req: Request, next: Next) -> Response {
    let local = req.extensions().get::<LocalAddr>().map(|a| a.0.ip());
    let host = req
        .headers()
        .get(header::HOST)
        .and_then(|v| v.to_str().ok())
        .or_else(|| req.uri().authority().map(|a| a.as_str()));
    if !host.is_some_and(|h| hosts.allows(h, local)) {
        return ApiError::new(
            StatusCode::MISDIRECTED_REQUEST,
            "unknown_host",
            "this server does not answer to that Host; add its name with --allow-host",
        )
        .into_response();
    }
    if req.method() == Method::POST && cross_origin(req.headers()) {
        return ApiError::new(
            StatusCode::FORBIDDEN,
            "cross_origin",
            "a page of another site may not post to this server",
        )
        .into_response();
    }
    next.run(req).await
}

/// The dashboard loads its scripts, styles, frames and events from here alone.
const CSP: &str = "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self'; \
media-src 'self'; connect-src 'self'; form-action 'self'; frame-ancestors 'none'; base-uri 'none'";

/// The headers every answer carries.
pub fn security_headers() -> [SetResponseHeaderLayer<HeaderValue>; 4] {
    let fixed = |name: HeaderName, value: &'static str| {
        SetResponseHeaderLayer::if_not_present(name, HeaderValue::from_static(value))
    };
    [
        fixed(header::X_CONTENT_TYPE_OPTIONS, "nosniff"),
        fixed(header::REFERRER_POLICY, "no-referrer"),
        fixed(header::CONTENT_SECURITY_POLICY, CSP),
        fixed(header::X_FRAME_OPTIONS, "DENY"),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loopback_names_extra_names_and_the_connections_own_address_are_allowed() {
        let hosts = Hosts::new(&["Car.Local".into()]);
        let lan: IpAddr = "192.168.1.20".parse().unwrap();
        for ok in [
            "localhost:8080",
            "127.0.0.1:8080",
            "[::1]:8080",
            "car.local",
            "CAR.LOCAL:80",
        ] {
            assert!(hosts.allows(ok, None), "{ok}");
        }
        assert!(hosts.allows("192.168.1.20:8080", Some(lan)));
        for bad in [
            "evil.example",
            "evil.example:8080",
            "192.168.1.21:8080",
            "localhost.evil.example",
        ] {
            assert!(!hosts.allows(bad, Some(lan)), "{bad}");
        }
    }

    #[test]
    fn a_post_from_another_origin_is_cross_origin_and_one_without_origin_is_not() {
        let h = |pairs: &[(&str, &str)]| {
            let mut m = HeaderMap::new();
            for (k, v) in pairs {
                m.insert(HeaderName::from_bytes(k.as_bytes()).unwrap(), v.parse().unwrap());
            }
            m
        };
        assert!(!cross_origin(&h(&[("host", "127.0.0.1:8080")])));
        assert!(!cross_origin(&h(&[
            ("host", "127.0.0.1:8080"),
            ("origin", "http://127.0.0.1:8080")
        ])));
        assert!(cross_origin(&h(&[
            ("host", "127.0.0.1:8080"),
            ("origin", "http://evil.example")
        ])));
        assert!(cross_origin(&h(&[("host", "127.0.0.1:8080"), ("origin", "null")])));
        assert!(cross_origin(&h(&[
            ("host", "127.0.0.1:8080"),
            ("sec-fetch-site", "cross-site")
        ])));
    }
}
