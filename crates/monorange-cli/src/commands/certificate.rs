//! `monorange certificate --out DIR`: a self-signed TLS certificate for `serve
//! --tls-cert DIR/cert.pem --tls-key DIR/key.pem`, its SHA-256 fingerprint on
//! standard output for a phone or a laptop to pin.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;

#[derive(Args)]
pub struct CertificateArgs {
    /// Folder to write cert.pem and key.pem into (made if missing; the key readable by
    /// its owner only).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// A name or address the server is reached by, such as car.local or 192.168.1.20
    /// (repeatable) [default: localhost].
    #[arg(long = "name", value_name = "NAME")]
    names: Vec<String>,
    /// Replace a certificate already in the folder.
    #[arg(long)]
    force: bool,
}

pub fn certificate(args: CertificateArgs) -> anyhow::Result<ExitCode> {
    let (cert, key) = (args.out.join("cert.pem"), args.out.join("key.pem"));
    if !args.force {
        for path in [&cert, &key] {
            anyhow::ensure!(
                !path.exists(),
                "{} exists: a certificate phones may have pinned is never replaced unless --force says so",
                path.display()
            );
        }
    }
    let names = if args.names.is_empty() {
        vec!["localhost".to_string()]
    } else {
        args.names
    };
    let made = monorange_serve::tls::self_signed(&names).map_err(anyhow::Error::msg)?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot make {}", args.out.display()))?;
    write_private(&key, made.key_pem.as_bytes())?;
    std::fs::write(&cert, made.cert_pem).with_context(|| format!("cannot write {}", cert.display()))?;
    eprintln!(
        "monorange: wrote {} and {} for {}",
        cert.display(),
        key.display(),
        names.join(", ")
    );
    println!("SHA-256 fingerprint {}", made.fingerprint);
    Ok(ExitCode::SUCCESS)
}

/// Writes a file that only its owner can read, from its first byte.
fn write_private(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    use std::os::unix::fs::OpenOptionsExt;
    let _ = std::fs::remove_file(path);
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(path)
        .with_context(|| format!("cannot write {}", path.display()))?;
    file.write_all(bytes)
        .with_context(|| format!("cannot write {}", path.display()))
}
