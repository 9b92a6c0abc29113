//! TLS for everything the server listens on (rustls with ring; no OpenSSL): the
//! certificate and its key read from PEM files, each handshake bounded like a
//! request's head, and a self-signed certificate for a car computer, named by the
//! SHA-256 fingerprint a phone can pin.

use std::io;
use std::path::Path;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::Duration;

use rustls_pki_types::pem::PemObject;
use rustls_pki_types::{CertificateDer, PrivateKeyDer};
use sha2::{Digest, Sha256};
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::TcpStream;
use tokio_rustls::server::TlsStream;
use tokio_rustls::TlsAcceptor;

/// The server's certificate, ready to accept with.
#[derive(Clone)]
pub struct Tls {
    acceptor: TlsAcceptor,
    /// The leaf certificate's SHA-256, as `AB:CD:...`.
    pub fingerprint: String,
}

impl Tls {
    /// The certificate chain in `cert` and its key in `key` (PEM). Errors name the
    /// file and what is wrong with it, never the key's bytes.
    pub fn load(cert: &Path, key: &Path) -> Result<Tls, String> {
        let chain: Vec<CertificateDer<'static>> = CertificateDer::pem_file_iter(cert)
            .map_err(|e| format!("{}: {}", cert.display(), pem_error(&e)))?
            .collect::<Result<_, _>>()
            .map_err(|e| format!("{}: {}", cert.display(), pem_error(&e)))?;
        let Some(leaf) = chain.first() else {
            return Err(format!(
                "{}: no certificate in it (PEM, BEGIN CERTIFICATE)",
                cert.display()
            ));
        };
        let fingerprint = fingerprint(leaf);
        let private = PrivateKeyDer::from_pem_file(key).map_err(|e| format!("{}: {}", key.display(), pem_error(&e)))?;
        // ring, as the rest of the project: aws-lc-rs (with post-quantum key exchange)
        // needs a CMake build of a C library.
        #[allow(deprecated)]
        let provider = Arc::new(rustls::crypto::ring::default_provider());
        let mut config = rustls::ServerConfig::builder_with_provider(provider)
            .with_safe_default_protocol_versions()
            .map_err(|e| e.to_string())?
            .with_no_client_auth()
            .with_single_cert(chain, private)
            .map_err(|e| {
                format!(
                    "{} and {} do not make a certificate: {e}",
                    cert.display(),
                    key.display()
                )
            })?;
        // HTTP/1.1 only, as the server speaks; a WebSocket upgrade is HTTP/1.1 too.
        config.alpn_protocols = vec![b"http/1.1".to_vec()];
        Ok(Tls {
            acceptor: TlsAcceptor::from(Arc::new(config)),
            fingerprint,
        })
    }

    /// The TLS handshake on an accepted connection, within `limit`; `None` when the
    /// client is silent, too slow or does not speak TLS (a plain `http://` client
    /// gets no answer it could misread).
    pub async fn accept(&self, tcp: TcpStream, limit: Duration) -> Option<TlsStream<TcpStream>> {
        tokio::time::timeout(limit, self.acceptor.accept(tcp)).await.ok()?.ok()
    }
}

fn pem_error(e: &rustls_pki_types::pem::Error) -> String {
    match e {
        rustls_pki_types::pem::Error::NoItemsFound => "nothing of the kind asked for in it (PEM)".into(),
        rustls_pki_types::pem::Error::Io(io) => io.to_string(),
        other => format!("not PEM as expected: {other:?}"),
    }
}

/// SHA-256 of a certificate, as `AB:CD:...` (what browsers and phones show).
pub fn fingerprint(der: &[u8]) -> String {
    let digest = Sha256::digest(der);
    digest.iter().map(|b| format!("{b:02X}")).collect::<Vec<_>>().join(":")
}

/// A self-signed certificate and its key, PEM, with the certificate's fingerprint.
pub struct SelfSigned {
    pub cert_pem: String,
    pub key_pem: String,
    pub fingerprint: String,
}

/// A certificate for `names` (host names or addresses: the car's LAN name, its
/// address), signed by its own new key (ECDSA P-256).
pub fn self_signed(names: &[String]) -> Result<SelfSigned, String> {
    let mut params = rcgen::CertificateParams::new(names.to_vec()).map_err(|e| format!("the names {names:?}: {e}"))?;
    params.distinguished_name.push(
        rcgen::DnType::CommonName,
        names.first().map_or("monorange", String::as_str),
    );
    let key = rcgen::KeyPair::generate().map_err(|e| e.to_string())?;
    let cert = params.self_signed(&key).map_err(|e| e.to_string())?;
    Ok(SelfSigned {
        fingerprint: fingerprint(cert.der()),
        cert_pem: cert.pem(),
        key_pem: key.serialize_pem(),
    })
}

/// A client's connection, in the clear or over TLS.
pub enum Stream {
    Plain(TcpStream),
    Tls(Box<TlsStream<TcpStream>>),
}

impl AsyncRead for Stream {
    fn poll_read(self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &mut ReadBuf<'_>) -> Poll<io::Result<()>> {
        match self.get_mut() {
            Stream::Plain(s) => Pin::new(s).poll_read(cx, buf),
            Stream::Tls(s) => Pin::new(s.as_mut()).poll_read(cx, buf),
        }
    }
}

impl AsyncWrite for Stream {
    fn poll_write(self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &[u8]) -> Poll<io::Result<usize>> {
        match self.get_mut() {
            Stream::Plain(s) => Pin::new(s).poll_write(cx, buf),
            Stream::Tls(s) => Pin::new(s.as_mut()).poll_write(cx, buf),
        }
    }

    fn poll_flush(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        match self.get_mut() {
            Stream::Plain(s) => Pin::new(s).poll_flush(cx),
            Stream::Tls(s) => Pin::new(s.as_mut()).poll_flush(cx),
        }
    }

    fn poll_shutdown(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        match self.get_mut() {
            Stream::Plain(s) => Pin::new(s).poll_shutdown(cx),
            Stream::Tls(s) => Pin::new(s.as_mut()).poll_shutdown(cx),
        }
    }
}

impl Stream {
    /// The connection in the clear, or after its handshake when there is a
    /// certificate; `None` when the handshake fails or takes longer than `limit`.
    pub async fn open(tcp: TcpStream, tls: Option<&Tls>, limit: Duration) -> Option<Stream> {
        match tls {
            None => Some(Stream::Plain(tcp)),
            Some(tls) => Some(Stream::Tls(Box::new(tls.accept(tcp, limit).await?))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_self_signed_certificate_loads_and_its_fingerprint_is_its_sha256() {
        let dir = tempfile::tempdir().unwrap();
        let made = self_signed(&["car.local".into(), "192.168.1.20".into()]).unwrap();
        let (cert, key) = (dir.path().join("cert.pem"), dir.path().join("key.pem"));
        std::fs::write(&cert, &made.cert_pem).unwrap();
        std::fs::write(&key, &made.key_pem).unwrap();
        let tls = Tls::load(&cert, &key).unwrap();
        assert_eq!(tls.fingerprint, made.fingerprint);
        assert_eq!(made.fingerprint.len(), 32 * 3 - 1, "{}", made.fingerprint);
        assert!(made.fingerprint.chars().all(|c| c == ':' || c.is_ascii_hexdigit()));
    }

    #[test]
    fn files_that_are_not_a_certificate_and_its_key_are_named_in_the_error() {
        let dir = tempfile::tempdir().unwrap();
        let made = self_signed(&["car.local".into()]).unwrap();
        let other = self_signed(&["car.local".into()]).unwrap();
        let (cert, key, text) = (
            dir.path().join("cert.pem"),
            dir.path().join("key.pem"),
            dir.path().join("notes.txt"),
        );
        std::fs::write(&cert, &made.cert_pem).unwrap();
        std::fs::write(&key, &other.key_pem).unwrap();
        std::fs::write(&text, "not a certificate").unwrap();
        let err = Tls::load(&text, &key).err().unwrap();
        assert!(err.contains("notes.txt"), "{err}");
        let err = Tls::load(&cert, &text).err().unwrap();
        assert!(err.contains("notes.txt"), "{err}");
        let err = Tls::load(&cert, &key).err().unwrap();
        assert!(
            err.contains("cert.pem") && err.contains("key.pem"),
            "a key of another certificate: {err}"
        );
        assert!(!err.contains("PRIVATE KEY"), "{err}");
        let err = Tls::load(&dir.path().join("missing.pem"), &key).err().unwrap();
        assert!(err.contains("missing.pem"), "{err}");
    }
}
