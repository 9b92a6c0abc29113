//! The `[serve]` section: where `monorange serve` listens and every bound it holds
//! a network to. The access token is not here: it is a secret, read from the
//! environment (`MONORANGE_TOKEN`, or systemd's `EnvironmentFile`), never from a
//! file that `--print-config` would show.

use std::net::SocketAddr;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::{check, positive};
use crate::error::Result;

/// The HTTP server: where it listens and what it bounds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServeSettings {
    /// Address to listen on; anything but loopback needs the token.
    pub bind: SocketAddr,
    /// Live source of the dashboard, `/v1/events` and `/v1/video.mjpg`; unset: none.
    pub source: Option<PathBuf>,
    /// Play the live source again when it ends, and retry it when it fails.
    #[serde(rename = "loop")]
    pub loop_source: bool,
    /// Measuring workers for `POST /v1/measure`, each with its own loaded model.
    pub workers: usize,
    /// Requests admitted to wait for a worker; beyond them the answer is 503.
    pub queue: usize,
    /// Largest request body, MiB.
    pub max_body_mb: usize,
    /// Largest image a request may post, pixels, refused from its header.
    pub max_pixels: u64,
    /// Memory one request's image may take while it is decoded, MiB, reckoned from
    /// its header (bit depth, channels, the 8-bit copy, an EXIF rotation's copy).
    pub max_decode_mb: u64,
    /// Camera TOML files that requests may name (`?camera=NAME` for NAME.toml).
    pub camera_dir: Option<PathBuf>,
    /// Host names (or addresses) the server answers to besides the loopback names
    /// and the bound address: the car's LAN name, say.
    pub allow_hosts: Vec<String>,
    /// A request's head must arrive within this, and a kept-alive connection that
    /// sends nothing for this long is closed, seconds.
    pub header_timeout_s: f64,
    /// A request's body must arrive within this, seconds.
    pub body_timeout_s: f64,
    /// A stream client (`/v1/events`, `/v1/video.mjpg`, a Foxglove viewer) that
    /// takes nothing for this long while data waits for it loses its place, seconds.
    pub write_timeout_s: f64,
    /// How long a browser's sign-in lasts, hours (it also ends at sign-out and when
    /// the server restarts).
    pub session_lifetime_h: f64,
    /// Open connections at once; more wait in the listen backlog.
    pub max_connections: usize,
    /// Clients of `/v1/events` and `/v1/video.mjpg` at once (each kind); beyond them 503.
    pub max_stream_clients: usize,
    /// On SIGTERM or SIGINT, how long requests in flight may take to finish, seconds.
    pub shutdown_grace_s: f64,
    /// Port on the bound address where the live source's channels are published
    /// over the Foxglove WebSocket protocol (as `--mcap` records them); unset: none.
    pub foxglove_port: Option<u16>,
    /// Web pages (origins) that may open the Foxglove WebSocket besides this
    /// server's own: the Foxglove web app by default. A page of any other site is
    /// refused, so that no site a browser visits can watch the camera.
    pub foxglove_origins: Vec<String>,
    /// The server's certificate chain (PEM): with `tls_key`, the API, the dashboard
    /// and the Foxglove WebSocket are served over TLS only; unset: plain HTTP.
    pub tls_cert: Option<PathBuf>,
    /// The certificate's private key (PEM: PKCS#8, PKCS#1 or SEC1).
    pub tls_key: Option<PathBuf>,
}

/// The Foxglove web app's origin.
pub const FOXGLOVE_APP_ORIGIN: &str = "https://app.foxglove.dev";

impl Default for ServeSettings {
    fn default() -> Self {
        ServeSettings {
            bind: SocketAddr::from(([127, 0, 0, 1], 8080)),
            source: None,
            loop_source: false,
            workers: 1,
            queue: 8,
            max_body_mb: 32,
            max_pixels: 40_000_000,
            max_decode_mb: 256,
            camera_dir: None,
            allow_hosts: Vec::new(),
            header_timeout_s: 10.0,
            body_timeout_s: 30.0,
            write_timeout_s: 30.0,
            session_lifetime_h: 12.0,
            max_connections: 256,
            max_stream_clients: 16,
            shutdown_grace_s: 10.0,
            foxglove_port: None,
            foxglove_origins: vec![FOXGLOVE_APP_ORIGIN.to_string()],
            tls_cert: None,
            tls_key: None,
        }
    }
}

impl ServeSettings {
    pub(super) fn validate(&self) -> Result<()> {
        check(self.workers > 0, "serve.workers", "must be at least 1")?;
        check(self.max_body_mb > 0, "serve.max_body_mb", "must be at least 1")?;
        check(self.max_pixels > 0, "serve.max_pixels", "must be at least 1")?;
        check(self.max_decode_mb > 0, "serve.max_decode_mb", "must be at least 1")?;
        check(self.max_connections > 0, "serve.max_connections", "must be at least 1")?;
        check(
            self.max_stream_clients > 0,
            "serve.max_stream_clients",
            "must be at least 1",
        )?;
        for (key, v) in [
            ("serve.header_timeout_s", self.header_timeout_s),
            ("serve.body_timeout_s", self.body_timeout_s),
            ("serve.write_timeout_s", self.write_timeout_s),
            ("serve.session_lifetime_h", self.session_lifetime_h),
        ] {
            check(positive(v), key, "must be a positive number of seconds")?;
        }
        check(
            self.shutdown_grace_s.is_finite() && self.shutdown_grace_s >= 0.0,
            "serve.shutdown_grace_s",
            "must be zero or more seconds",
        )?;
        for origin in &self.foxglove_origins {
            let authority = origin
                .strip_prefix("https://")
                .or_else(|| origin.strip_prefix("http://"));
            check(
                authority.is_some_and(|a| !a.is_empty() && !a.contains(['/', ' ', '@'])),
                "serve.foxglove_origins",
                "give origins as scheme://host[:port], such as https://app.foxglove.dev",
            )?;
        }
        for host in &self.allow_hosts {
            check(
                !host.is_empty() && !host.contains(['/', ' ', '@']),
                "serve.allow_hosts",
                "give host names or addresses, such as car.local or 192.168.1.20",
            )?;
        }
        let lone = if self.tls_cert.is_some() {
            "serve.tls_key"
        } else {
            "serve.tls_cert"
        };
        check(
            self.tls_cert.is_some() == self.tls_key.is_some(),
            lone,
            "TLS needs both the certificate (tls_cert) and its key (tls_key)",
        )?;
        Ok(())
    }
}
