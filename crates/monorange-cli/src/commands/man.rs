//! `monorange man --out DIR`: the man pages, one for the tool and one for each command
//! (`monorange.1`, `monorange-run.1`, ...), from the same clap definitions as `--help`.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;

#[derive(Args)]
pub struct ManArgs {
    /// The folder to write the pages into (made if missing).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
}

/// Writes the man pages of `cli` (the whole command line) into the folder asked.
pub fn man(args: ManArgs, cli: clap::Command) -> anyhow::Result<ExitCode> {
    let out = &args.out;
    let pages = 1 + cli.get_subcommands().filter(|c| !c.is_hide_set()).count();
    std::fs::create_dir_all(out).with_context(|| format!("--out {}: cannot make the folder", out.display()))?;
    clap_mangen::generate_to(cli, out).with_context(|| format!("--out {}: cannot write the pages", out.display()))?;
    eprintln!("monorange: {pages} man pages written to {}", out.display());
    Ok(ExitCode::SUCCESS)
}
