//! `monorange serve`: the HTTP API and the live dashboard.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use monorange::Settings;
use monorange_serve::{serve, ServeConfig, TOKEN_ENV};

use crate::args::{settings, ConfigArgs, Flags, PipelineArgs};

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
        let v = &mut s.serve;
        if let Some(source) = &self.source {
            f.note("serve.source", "source", &source.display());
            v.source = Some(source.clone());
        }
        if self.loop_source {
            v.loop_source = true;
        }
        f.set(&mut v.bind, "serve.bind", "bind", &self.bind);
        f.set(
            &mut v.max_body_mb,
            "serve.max_body_mb",
            "max-body-mb",
            &self.max_body_mb,
        );
        f.set(&mut v.max_pixels, "serve.max_pixels", "max-pixels", &self.max_pixels);
        f.set(&mut v.workers, "serve.workers", "workers", &self.workers);
        f.set(&mut v.queue, "serve.queue", "queue", &self.queue);
        if let Some(dir) = &self.camera_dir {
            f.note("serve.camera_dir", "camera-dir", &dir.display());
            v.camera_dir = Some(dir.clone());
        }
        for host in &self.allow_hosts {
            f.note("serve.allow_hosts", "allow-host", host);
            v.allow_hosts.push(host.clone());
        }
        f.set(
            &mut v.header_timeout_s,
            "serve.header_timeout_s",
            "header-timeout-s",
            &self.header_timeout_s,
        );
        f.set(
            &mut v.body_timeout_s,
            "serve.body_timeout_s",
            "body-timeout-s",
            &self.body_timeout_s,
        );
        f.set(
            &mut v.max_connections,
            "serve.max_connections",
            "max-connections",
            &self.max_connections,
        );
        f.set(
            &mut v.max_stream_clients,
            "serve.max_stream_clients",
            "max-stream-clients",
            &self.max_stream_clients,
        );
        f.set(
            &mut v.shutdown_grace_s,
            "serve.shutdown_grace_s",
            "shutdown-grace-s",
            &self.shutdown_grace_s,
        );
        Ok(())
    }
}

/// The first SIGTERM or SIGINT stops the server the orderly way; a second one ends
/// the process at once (128 + its number).
async fn first_signal() -> std::io::Result<impl std::future::Future<Output = ()>> {
    use tokio::signal::unix::{signal, SignalKind};
    let mut term = signal(SignalKind::terminate())?;
    let mut int = signal(SignalKind::interrupt())?;
    Ok(async move {
        let name = tokio::select! {
            _ = term.recv() => "SIGTERM",
            _ = int.recv() => "SIGINT",
        };
        eprintln!("monorange: {name}: stopping: no new connections, requests in flight finish (a second signal stops at once)");
        tokio::spawn(async move {
            let code = tokio::select! {
                _ = term.recv() => 143,
                _ = int.recv() => 130,
            };
            eprintln!("monorange: a second signal: stopped at once");
            std::process::exit(code);
        });
    })
}

pub fn serve_command(args: ServeArgs) -> anyhow::Result<ExitCode> {
    let (settings, flags) = settings(args.config.config.as_deref(), |s, f| args.apply(s, f))?;
    if args.config.printed(&settings, &[]) {
        return Ok(ExitCode::SUCCESS);
    }
    let config = ServeConfig {
        settings,
        token: std::env::var(TOKEN_ENV).ok().filter(|t| !t.is_empty()),
    };
    let runtime = tokio::runtime::Runtime::new()?;
    runtime
        .block_on(async {
            let stop = first_signal().await?;
            serve(
                config,
                |addr| {
                    eprintln!("monorange: serving on http://{addr}/ (the dashboard), POST /v1/measure, GET /v1/events, GET /v1/video.mjpg");
                },
                stop,
            )
            .await
        })
        .map_err(|e| match e {
            monorange_serve::ServeError::Pipeline(e) => flags.explain(e),
            other => other.into(),
        })?;
    eprintln!("monorange: stopped");
    Ok(ExitCode::SUCCESS)
}
