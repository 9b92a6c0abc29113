//! Stream clients that stop reading lose their place within the write timeout; the
//! place goes to the next client.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

use super::{start, Server};
use crate::common::fixture;

/// A client that asks for `path`, reads the answer's first bytes and then nothing
/// more, with a receive buffer as small as the kernel allows, so that the server's
/// writes soon wait on it.
fn stops_reading(server: &Server, path: &str) -> (TcpStream, String) {
    let addr: SocketAddr = server.addr().parse().unwrap();
    let socket = socket2::Socket::new(socket2::Domain::IPV4, socket2::Type::STREAM, None).unwrap();
    socket.set_recv_buffer_size(4096).unwrap();
    socket.connect(&addr.into()).unwrap();
    let mut s: TcpStream = socket.into();
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    let host = server.addr();
    s.write_all(format!("GET {path} HTTP/1.1\r\nHost: {host}\r\n\r\n").as_bytes())
        .unwrap();
    let mut first = [0u8; 64];
    let n = s.read(&mut first).unwrap_or(0);
    (s, String::from_utf8_lossy(&first[..n]).into_owned())
}

/// The first line of the answer to a new client's `GET path`.
fn status_of(server: &Server, path: &str) -> String {
    let mut s = TcpStream::connect(server.addr()).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let host = server.addr();
    s.write_all(format!("GET {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n").as_bytes())
        .unwrap();
    let mut first = [0u8; 64];
    let n = s.read(&mut first).unwrap_or(0);
    String::from_utf8_lossy(&first[..n])
        .lines()
        .next()
        .unwrap_or_default()
        .to_string()
}

/// With one place per stream, a client that stops reading `path` is hung up and a
/// new client gets the place, within `limit` (a bound on a wait).
fn the_place_comes_back(path: &str, limit: Duration) {
    let video = fixture("udacity/test_video.mp4");
    let server = start(
        &[
            "--source",
            &video,
            "--loop",
            "--max-stream-clients",
            "1",
            "--write-timeout-s",
            "2",
        ],
        None,
    );
    let (_stalled, first) = stops_reading(&server, path);
    assert!(first.starts_with("HTTP/1.1 200"), "{first}");
    assert!(status_of(&server, path).contains("503"), "the one place is taken");
    let t0 = Instant::now();
    loop {
        let status = status_of(&server, path);
        if status.contains("200") {
            break;
        }
        assert!(
            t0.elapsed() < limit,
            "{path}: the place of a client that stopped reading was still held after {limit:?}: {status}"
        );
        std::thread::sleep(Duration::from_millis(500));
    }
}

#[test]
fn a_video_client_that_stops_reading_loses_its_place() {
    the_place_comes_back("/v1/video.mjpg", Duration::from_secs(40));
}

#[test]
fn an_event_client_that_stops_reading_loses_its_place() {
    the_place_comes_back("/v1/events", Duration::from_secs(90));
}
