//! TLS on the car's network: `monorange certificate` makes a self-signed
//! certificate and names its fingerprint; `serve --tls-cert --tls-key` serves the
//! API, the dashboard's sign-in and the Foxglove gate over it, with a `Secure`,
//! `__Host-` cookie, and says nothing in the clear.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::Path;
use std::process::Command;
use std::sync::Arc;
use std::time::Duration;

use rustls_pki_types::pem::PemObject;
use rustls_pki_types::{CertificateDer, ServerName};
use sha2::{Digest, Sha256};

use super::{spawn, Server};
use crate::common::{fixture, monorange, stderr};

/// A client that trusts the certificate in `cert` and nothing else.
fn trusting(cert: &Path) -> Arc<rustls::ClientConfig> {
    let mut roots = rustls::RootCertStore::empty();
    for c in CertificateDer::pem_file_iter(cert).unwrap() {
        roots.add(c.unwrap()).unwrap();
    }
    #[allow(deprecated)]
    let provider = Arc::new(rustls::crypto::ring::default_provider());
    Arc::new(
        rustls::ClientConfig::builder_with_provider(provider)
            .with_safe_default_protocol_versions()
            .unwrap()
            .with_root_certificates(roots)
            .with_no_client_auth(),
    )
}

/// `GET path` over TLS to `addr` as `localhost`: the answer's head (and what came
/// with it), and the SHA-256 of the certificate the server showed. The connection
/// is closed after the answer unless `headers` name a `Connection` of their own.
fn https_get(addr: &str, client: &Arc<rustls::ClientConfig>, path: &str, headers: &str) -> (String, String) {
    let tcp = TcpStream::connect(addr).unwrap();
    tcp.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    let name = ServerName::try_from("localhost").unwrap();
    let conn = rustls::ClientConnection::new(client.clone(), name).unwrap();
    let mut tls = rustls::StreamOwned::new(conn, tcp);
    let port = addr.rsplit(':').next().unwrap();
    let close = if headers.contains("Connection:") {
        ""
    } else {
        "Connection: close\r\n"
    };
    write!(
        tls,
        "GET {path} HTTP/1.1\r\nHost: localhost:{port}\r\n{close}{headers}\r\n"
    )
    .unwrap();
    let mut answer = Vec::new();
    let mut chunk = [0u8; 4096];
    // Up to the end of the head, or the close (a server may close without TLS's
    // close_notify: what came before counts).
    while !answer.windows(4).any(|w| w == b"\r\n\r\n") {
        match tls.read(&mut chunk) {
            Ok(0) | Err(_) => break,
            Ok(n) => answer.extend_from_slice(&chunk[..n]),
        }
    }
    let shown = tls.conn.peer_certificates().unwrap()[0].as_ref().to_vec();
    (
        String::from_utf8_lossy(&answer).into_owned(),
        colon_hex(&Sha256::digest(shown)),
    )
}

fn colon_hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02X}")).collect::<Vec<_>>().join(":")
}

#[test]
fn a_self_signed_certificate_is_made_once_and_served_with_its_fingerprint() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("tls");
    let made = monorange(&["certificate", "--out", out.to_str().unwrap(), "--name", "localhost"]);
    assert!(made.status.success(), "{}", stderr(&made));
    let printed = String::from_utf8_lossy(&made.stdout).trim().to_string();
    let fingerprint = printed
        .strip_prefix("SHA-256 fingerprint ")
        .expect(&printed)
        .to_string();
    let (cert, key) = (out.join("cert.pem"), out.join("key.pem"));
    use std::os::unix::fs::PermissionsExt;
    let mode = std::fs::metadata(&key).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600, "the key is its owner's alone");
    // A certificate phones may have pinned is not replaced by a second run.
    let again = monorange(&["certificate", "--out", out.to_str().unwrap()]);
    assert!(!again.status.success());
    assert!(stderr(&again).contains("cert.pem exists"), "{}", stderr(&again));

    let mut cmd = Command::new(env!("CARGO_BIN_EXE_monorange"));
    cmd.args(["serve", "--bind", "127.0.0.1:0", "--foxglove-port", "0", "--loop"])
        .args(["--source", &fixture("udacity/test_video.mp4")])
        .args(["--tls-cert", cert.to_str().unwrap(), "--tls-key", key.to_str().unwrap()])
        .env("MONORANGE_TOKEN", "tls-token");
    let server: Server = spawn(cmd);
    let logged = server
        .wait_for_log("fingerprint", Duration::from_secs(5))
        .expect("the log names the certificate's fingerprint");
    assert!(logged.ends_with(&fingerprint), "{logged} / {fingerprint}");
    assert!(server.url.starts_with("https://"), "{}", server.url);
    let addr = server.url.trim_start_matches("https://").to_string();
    let client = trusting(&cert);

    let (answer, shown) = https_get(&addr, &client, "/healthz", "Authorization: Bearer tls-token\r\n");
    assert!(answer.starts_with("HTTP/1.1 200"), "{answer}");
    assert_eq!(shown, fingerprint, "the server shows the certificate it named");
    // The browser's sign-in: a cookie a browser keeps for HTTPS pages of this host only.
    let (answer, _) = https_get(&addr, &client, "/?token=tls-token", "");
    assert!(answer.starts_with("HTTP/1.1 303"), "{answer}");
    let cookie = answer
        .lines()
        .find_map(|l| l.strip_prefix("set-cookie: "))
        .expect("a session cookie");
    assert!(cookie.starts_with("__Host-monorange_session="), "{cookie}");
    assert!(
        cookie.contains("Secure") && cookie.contains("HttpOnly") && cookie.contains("Path=/"),
        "{cookie}"
    );
    let session = cookie.split(';').next().unwrap();
    let (answer, _) = https_get(&addr, &client, "/healthz", &format!("Cookie: {session}\r\n"));
    assert!(answer.starts_with("HTTP/1.1 200"), "the cookie signs in: {answer}");

    // In the clear, the port answers nothing a plain client could read.
    let mut plain = TcpStream::connect(&addr).unwrap();
    plain.set_read_timeout(Some(Duration::from_secs(15))).unwrap();
    plain
        .write_all(b"GET /healthz HTTP/1.1\r\nHost: localhost\r\nAuthorization: Bearer tls-token\r\n\r\n")
        .unwrap();
    let mut back = Vec::new();
    let _ = plain.read_to_end(&mut back);
    assert!(!String::from_utf8_lossy(&back).contains("HTTP/1.1 200"), "{back:?}");

    // The Foxglove gate speaks TLS too, and still wants the token.
    let line = server
        .wait_for_log("Foxglove WebSocket on wss://", Duration::from_secs(5))
        .expect("the Foxglove WebSocket is wss");
    let gate = line.rsplit("wss://").next().unwrap().trim_end_matches('/').to_string();
    let upgrade = "Upgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Version: 13\r\n\
                   Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Protocol: foxglove.sdk.v1\r\n";
    let (answer, shown) = https_get(&gate, &client, "/", upgrade);
    assert!(answer.starts_with("HTTP/1.1 401"), "{answer}");
    assert_eq!(shown, fingerprint);
    let (answer, _) = https_get(
        &gate,
        &client,
        "/",
        &format!("{upgrade}Authorization: Bearer tls-token\r\n"),
    );
    assert!(answer.starts_with("HTTP/1.1 101"), "{answer}");
}

#[test]
fn a_certificate_without_its_key_or_a_key_of_another_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["a", "b"] {
        let out = dir.path().join(name);
        let made = monorange(&["certificate", "--out", out.to_str().unwrap()]);
        assert!(made.status.success(), "{}", stderr(&made));
    }
    let cert = dir.path().join("a/cert.pem");
    let other_key = dir.path().join("b/key.pem");
    let alone = monorange(&["serve", "--tls-cert", cert.to_str().unwrap()]);
    assert!(!alone.status.success());
    assert!(stderr(&alone).contains("--tls-key"), "{}", stderr(&alone));
    let mismatched = monorange(&[
        "serve",
        "--bind",
        "127.0.0.1:0",
        "--tls-cert",
        cert.to_str().unwrap(),
        "--tls-key",
        other_key.to_str().unwrap(),
    ]);
    assert!(!mismatched.status.success());
    let err = stderr(&mismatched);
    assert!(err.contains("a/cert.pem") && err.contains("b/key.pem"), "{err}");
    assert!(!err.contains("PRIVATE KEY") && !err.contains("panicked"), "{err}");
}
