//! `monorange`: distances to road users from one camera.

#[macro_use]
mod args;
mod commands;
mod progress;
mod signals;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "monorange",
    version,
    about = "Distance to cars, trucks, people and cyclists from one ordinary camera"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Detect road users in images, directories, videos or a camera, and measure their distance.
    Run(Box<commands::run::RunArgs>),
    /// Describe a photo with the measured distances (template, or a vision-language model).
    Describe(commands::describe::DescribeArgs),
    /// Score distance estimators on boxes with true distances.
    Eval(commands::eval::EvalArgs),
    /// Measure detector latency and pipeline throughput per runtime and precision.
    Bench(commands::bench::BenchArgs),
    /// Write a camera file: from photos of an object of known size, from lens specs, or
    /// its height and pitch from a drive.
    Calibrate(commands::calibrate::CalibrateArgs),
    /// Fit a distance model (regression forms with full statistics, or the learned form).
    Fit(commands::fit::FitArgs),
    /// Serve the HTTP API and the live dashboard.
    Serve(Box<commands::serve::ServeArgs>),
    /// Write a self-signed TLS certificate for serve --tls-cert/--tls-key and print
    /// its SHA-256 fingerprint.
    Certificate(commands::certificate::CertificateArgs),
    /// Print the shell completion script for bash, zsh, fish, elvish or PowerShell.
    Completions(commands::completions::CompletionsArgs),
    /// Write the man pages (monorange.1 and one per command) into a folder.
    Man(commands::man::ManArgs),
}

fn main() -> std::process::ExitCode {
    let cli = match Cli::from_arg_matches(&command_line().get_matches()) {
        Ok(cli) => cli,
        Err(e) => e.exit(),
    };
    let outcome = match cli.command {
        Command::Run(args) => commands::run::run(*args),
        Command::Eval(args) => commands::eval::eval(args),
        Command::Describe(args) => commands::describe::describe(args),
        Command::Fit(args) => commands::fit::fit_command(args),
        Command::Calibrate(args) => commands::calibrate::calibrate_command(args),
        Command::Bench(args) => commands::bench::bench(args),
        Command::Serve(args) => commands::serve::serve_command(*args),
        Command::Certificate(args) => commands::certificate::certificate(args),
        // The definition as written: the pages and scripts carry no path of this machine.
        Command::Completions(args) => commands::completions::completions(args, Cli::command()),
        Command::Man(args) => commands::man::man(args, Cli::command()),
    };
    match outcome {
        Ok(code) => code,
        Err(e) => {
            eprintln!("monorange: error: {}", said_once(&e));
            std::process::ExitCode::FAILURE
        }
    }
}

/// The command line as parsed, with `--version` naming the model and the runtimes
/// this binary finds (`-V` says the version alone).
fn command_line() -> clap::Command {
    let found = monorange::installed();
    let line = |what: &str, path: &Option<std::path::PathBuf>| match path {
        Some(path) => format!("{what}: {}", path.display()),
        None => format!("{what}: not found (scripts/setup installs it)"),
    };
    let long = [
        env!("CARGO_PKG_VERSION").to_string(),
        line("model", &found.model),
        line("openvino", &found.openvino),
        line("onnxruntime", &found.onnxruntime),
    ]
    .join("\n");
    // Once per process: clap keeps the text for the command's lifetime.
    Cli::command().long_version(&*Box::leak(long.into_boxed_str()))
}

/// An error and its causes on one line, without a cause its message already says
/// (an I/O error named by the error that wraps it).
fn said_once(e: &anyhow::Error) -> String {
    let mut parts: Vec<String> = Vec::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if !parts.iter().any(|p| p.contains(&text)) {
            parts.push(text);
        }
    }
    parts.join(": ")
}
