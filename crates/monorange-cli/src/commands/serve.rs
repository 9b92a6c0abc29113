//! `monorange serve`: the HTTP API and the live dashboard.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use monorange::Settings;
use monorange_serve::{serve_until_signalled, ServeConfig, TOKEN_ENV};

use crate::args::{settings, ConfigArgs, EventArgs, Flags, PipelineArgs};

#[derive(Args, Debug)]
#[command(allow_negative_numbers = true)]
pub struct ServeArgs {
    /// Live source for the dashboard, /v1/events and /v1/video.mjpg: a camera
    /// (/dev/videoN), a video file (played in real time) or a folder of images.
    #[arg(long)]
    pub source: Option<PathBuf>,
    /// Play the live source again from the start when it ends, and retry it (1 s,
    /// doubling to 30 s) when it fails.
    #[arg(long = "loop")]
    pub loop_source: bool,
    /// Record the live source as MCAP, as `run --mcap` does (a looped file's passes
    /// one after another on one time line).
    #[arg(long, value_name = "FILE")]
    pub mcap: Option<PathBuf>,
    /// Keep clips of the live source's alerts (see `run --events`), listed by
    /// GET /v1/clips and on the dashboard.
    #[command(flatten)]
    pub events: EventArgs,
    /// Publish the live source's channels (those --mcap records) over the Foxglove
    /// WebSocket protocol on this port of the bound address, for Foxglove or
    /// Lichtblick; the same token and Host rules as the HTTP API.
    #[arg(long, value_name = "PORT")]
    pub foxglove_port: Option<u16>,
    /// A web page's origin that may open the Foxglove WebSocket besides this
    /// server's own (repeatable) [default: https://app.foxglove.dev].
    #[arg(long = "foxglove-origin", value_name = "ORIGIN")]
    pub foxglove_origins: Vec<String>,
    /// Address to listen on [default: 127.0.0.1:8080]. Anything but loopback needs
    /// MONORANGE_TOKEN.
    #[arg(long)]
    pub bind: Option<SocketAddr>,
    /// Largest request body, MiB [default: 32].
    #[arg(long, value_name = "MIB")]
    pub max_body_mb: Option<usize>,
    /// Largest image a request may post, pixels, refused from its header [default: 40000000].
    #[arg(long, value_name = "N")]
    pub max_pixels: Option<u64>,
    /// Memory a request's image may take while it is decoded, MiB, reckoned from its
    /// header: bit depth, channels and an EXIF rotation count [default: 256].
    #[arg(long, value_name = "MIB")]
    pub max_decode_mb: Option<u64>,
    /// The server's certificate chain (PEM): with --tls-key, everything is served
    /// over TLS (HTTPS, WSS) only [default: plain HTTP].
    #[arg(long, value_name = "FILE", requires = "tls_key")]
    pub tls_cert: Option<PathBuf>,
    /// The certificate's private key (PEM).
    #[arg(long, value_name = "FILE", requires = "tls_cert")]
    pub tls_key: Option<PathBuf>,
    /// Measuring workers for POST /v1/measure, each with its own loaded model [default: 1].
    #[arg(long)]
    pub workers: Option<usize>,
    /// Requests that may wait for a worker; beyond them the answer is 503 [default: 8].
    #[arg(long)]
    pub queue: Option<usize>,
    /// Folder of camera TOML files that requests may name (?camera=NAME for NAME.toml).
    #[arg(long, value_name = "DIR")]
    pub camera_dir: Option<PathBuf>,
    /// Another name or address this server answers to, such as the car's LAN name
    /// (repeatable; loopback names and the address a client connected to always are).
    #[arg(long = "allow-host", value_name = "HOST")]
    pub allow_hosts: Vec<String>,
    /// Seconds a request's head may take, and a kept-alive connection may idle [default: 10].
    #[arg(long, value_name = "S")]
    pub header_timeout_s: Option<f64>,
    /// Seconds a request's body may take [default: 30].
    #[arg(long, value_name = "S")]
    pub body_timeout_s: Option<f64>,
    /// Seconds a stream client may take nothing while data waits for it before it
    /// loses its place [default: 30].
    #[arg(long, value_name = "S")]
    pub write_timeout_s: Option<f64>,
    /// Hours a browser's sign-in lasts [default: 12].
    #[arg(long, value_name = "H")]
    pub session_lifetime_h: Option<f64>,
    /// Connections open at once [default: 256].
    #[arg(long, value_name = "N")]
    pub max_connections: Option<usize>,
    /// Clients of each stream (/v1/events, /v1/video.mjpg) at once; beyond them 503 [default: 16].
    #[arg(long, value_name = "N")]
    pub max_stream_clients: Option<usize>,
    /// On SIGTERM or SIGINT, seconds that requests in flight may take to finish [default: 10].
    #[arg(long, value_name = "S")]
    pub shutdown_grace_s: Option<f64>,
    #[command(flatten)]
    pub pipeline: PipelineArgs,
    #[command(flatten)]
    pub config: ConfigArgs,
}

impl ServeArgs {
    fn apply(&self, s: &mut Settings, f: &mut Flags) -> anyhow::Result<()> {
        self.pipeline.apply(s, f)?;
        flag!(f.set_path, s.serve.source, &self.source);
        s.serve.loop_source |= self.loop_source;
        flag!(f.set_path, s.output.mcap, &self.mcap);
        self.events.apply(s, f);
        flag!(f.set_some, s.serve.foxglove_port, &self.foxglove_port);
        if !self.foxglove_origins.is_empty() {
            for origin in &self.foxglove_origins {
                f.note("serve.foxglove_origins", "foxglove-origin", origin);
            }
            s.serve.foxglove_origins = self.foxglove_origins.clone();
        }
        flag!(f.set, s.serve.bind, &self.bind);
        flag!(f.set, s.serve.max_body_mb, &self.max_body_mb);
        flag!(f.set, s.serve.max_pixels, &self.max_pixels);
        flag!(f.set, s.serve.max_decode_mb, &self.max_decode_mb);
        flag!(f.set_path, s.serve.tls_cert, &self.tls_cert);
        flag!(f.set_path, s.serve.tls_key, &self.tls_key);
        flag!(f.set, s.serve.workers, &self.workers);
        flag!(f.set, s.serve.queue, &self.queue);
        flag!(f.set_path, s.serve.camera_dir, &self.camera_dir);
        for host in &self.allow_hosts {
            f.note("serve.allow_hosts", "allow-host", host);
            s.serve.allow_hosts.push(host.clone());
        }
        flag!(f.set, s.serve.header_timeout_s, &self.header_timeout_s);
        flag!(f.set, s.serve.body_timeout_s, &self.body_timeout_s);
        flag!(f.set, s.serve.write_timeout_s, &self.write_timeout_s);
        flag!(f.set, s.serve.session_lifetime_h, &self.session_lifetime_h);
        flag!(f.set, s.serve.max_connections, &self.max_connections);
        flag!(f.set, s.serve.max_stream_clients, &self.max_stream_clients);
        flag!(f.set, s.serve.shutdown_grace_s, &self.shutdown_grace_s);
        // The live source is always tracked (its alerts, its clips).
        if s.serve.source.is_some() {
            s.tracking.enabled = true;
        }
        Ok(())
    }
}

pub fn serve_command(args: ServeArgs) -> anyhow::Result<ExitCode> {
    let (settings, flags) = settings(args.config.config.as_deref(), |s, f| args.apply(s, f))?;
    if args.config.printed(&settings, &[]) {
        return Ok(ExitCode::SUCCESS);
    }
    if let (Some(mcap), None) = (&settings.output.mcap, &settings.serve.source) {
        anyhow::bail!(
            "--mcap {}: a server records its live source, and none is given (--source)",
            mcap.display()
        );
    }
    if let (Some(events), None) = (&settings.output.events, &settings.serve.source) {
        anyhow::bail!(
            "--events {}: a server keeps clips of its live source's alerts, and none is given (--source)",
            events.display()
        );
    }
    let config = ServeConfig {
        settings,
        token: std::env::var(TOKEN_ENV).ok().filter(|t| !t.is_empty()),
    };
    serve_until_signalled(config, |bound| {
        let (http, ws) = if bound.tls_fingerprint.is_some() {
            ("https", "wss")
        } else {
            ("http", "ws")
        };
        eprintln!(
            "monorange: serving on {http}://{}/ (the dashboard), POST /v1/measure, GET /v1/events, GET /v1/video.mjpg",
            bound.http
        );
        if let Some(fingerprint) = &bound.tls_fingerprint {
            eprintln!("monorange: TLS certificate SHA-256 fingerprint {fingerprint}");
        }
        if let Some(addr) = bound.foxglove {
            eprintln!("monorange: Foxglove WebSocket on {ws}://{addr}/");
        }
    })
    .map_err(|e| match e {
        monorange_serve::ServeError::Pipeline(e) => flags.explain(e),
        other => other.into(),
    })?;
    eprintln!("monorange: stopped");
    Ok(ExitCode::SUCCESS)
}
