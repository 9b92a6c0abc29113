//! `monorange serve`: the HTTP API and the live dashboard.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use monorange::Input;
use monorange_serve::{serve, ServeConfig, TOKEN_ENV};

use super::run::PipelineArgs;
use crate::args::{settings, ConfigArgs};

#[derive(Args, Debug)]
#[command(allow_negative_numbers = true)]
pub struct ServeArgs {
    /// Live source for the dashboard, /v1/events and /v1/video.mjpg: a camera
    /// (/dev/videoN), a video file (played in real time) or a folder of images.
    #[arg(long)]
    pub source: Option<PathBuf>,
    /// Play the live source again from the start when it ends.
    #[arg(long = "loop")]
    pub loop_source: bool,
    /// Address to listen on. Anything but loopback needs MONORANGE_TOKEN.
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub bind: SocketAddr,
    /// Largest image a request may post, MiB.
    #[arg(long, default_value_t = 32)]
    pub max_body_mb: usize,
    /// Measuring workers for POST /v1/measure, each with its own loaded model.
    #[arg(long, default_value_t = 1)]
    pub workers: usize,
    /// Requests that may wait for a worker; beyond them the answer is 503.
    #[arg(long, default_value_t = 8)]
    pub queue: usize,
    /// Folder of camera TOML files that requests may name (?camera=NAME for NAME.toml).
    #[arg(long, value_name = "DIR")]
    pub camera_dir: Option<PathBuf>,
    #[command(flatten)]
    pub pipeline: PipelineArgs,
    #[command(flatten)]
    pub config: ConfigArgs,
}

pub fn serve_command(args: ServeArgs) -> anyhow::Result<ExitCode> {
    let (settings, flags) = settings(args.config.config.as_deref(), |s, f| args.pipeline.apply(s, f))?;
    if args.config.printed(&settings) {
        return Ok(ExitCode::SUCCESS);
    }
    let source = args.source.as_deref().map(Input::from_path).transpose()?;
    let mut config = ServeConfig::new(settings, args.bind);
    config.source = source;
    config.loop_source = args.loop_source;
    config.max_body_bytes = args.max_body_mb.max(1) << 20;
    config.workers = args.workers.max(1);
    config.queue = args.queue;
    config.camera_dir = args.camera_dir.clone();
    config.token = std::env::var(TOKEN_ENV).ok().filter(|t| !t.is_empty());
    let runtime = tokio::runtime::Runtime::new()?;
    runtime
        .block_on(serve(
            config,
            |addr| {
                eprintln!("monorange: serving on http://{addr}/ (the dashboard), POST /v1/measure, GET /v1/events, GET /v1/video.mjpg");
            },
            async {
                let _ = tokio::signal::ctrl_c().await;
            },
        ))
        .map_err(|e| match e {
            monorange_serve::ServeError::Pipeline(e) => flags.explain(e),
            other => other.into(),
        })?;
    Ok(ExitCode::SUCCESS)
}
