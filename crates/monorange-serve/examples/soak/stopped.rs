//! The soak's clients that stop: stream readers that stop reading, bodies sent a
//! byte at a time, and a probe that a new stream client still gets a place.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

/// A stream client that stopped reading: how long until the server hung it up
/// (`None`: still open when looked at, after 60 s).
pub struct Stalled {
    pub path: &'static str,
    pub cut_after_s: Option<f64>,
}

/// Opens `path` with a receive buffer as small as the kernel allows, reads the
/// first bytes and then nothing; after 60 s looks whether the server has hung up.
/// Back 20 s after each hang-up, until `deadline`.
pub fn stops_reading(addr: &str, path: &'static str, deadline: Instant) -> Vec<Stalled> {
    let mut out = Vec::new();
    let Ok(addr) = addr.parse::<SocketAddr>() else {
        return out;
    };
    while Instant::now() + Duration::from_secs(60) < deadline {
        let Ok(socket) = socket2::Socket::new(socket2::Domain::IPV4, socket2::Type::STREAM, None) else {
            break;
        };
        let _ = socket.set_recv_buffer_size(4096);
        if socket.connect(&addr.into()).is_err() {
            std::thread::sleep(Duration::from_secs(1));
            continue;
        }
        let mut c: TcpStream = socket.into();
        let _ = c.write_all(format!("GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n").as_bytes());
        let mut first = [0u8; 64];
        let _ = c.set_read_timeout(Some(Duration::from_secs(10)));
        if !matches!(c.read(&mut first), Ok(n) if n > 0 && first.starts_with(b"HTTP/1.1 200")) {
            std::thread::sleep(Duration::from_secs(5)); // no place: a later try
            continue;
        }
        let opened = Instant::now();
        std::thread::sleep(Duration::from_secs(60));
        // Drain what the kernel kept: a hung-up connection ends (0 or reset) soon.
        let _ = c.set_read_timeout(Some(Duration::from_secs(2)));
        let mut buf = vec![0u8; 1 << 16];
        let drain_until = Instant::now() + Duration::from_secs(20);
        let cut = loop {
            if Instant::now() > drain_until {
                break false;
            }
            match c.read(&mut buf) {
                Ok(0) => break true,
                Ok(_) => {}
                Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
                Err(_) => break true,
            }
        };
        out.push(Stalled {
            path,
            cut_after_s: cut.then(|| opened.elapsed().as_secs_f64()),
        });
        drop(c);
        std::thread::sleep(Duration::from_secs(20));
    }
    out
}

/// A body sent a byte a second: what the server answered (its status, 0 for a
/// close with no answer) and after how long.
pub struct Trickled {
    pub path: &'static str,
    pub status: u16,
    pub after_s: f64,
}

pub fn trickles(addr: &str, path: &'static str, deadline: Instant) -> Vec<Trickled> {
    let mut out = Vec::new();
    while Instant::now() + Duration::from_secs(40) < deadline {
        let Ok(mut c) = TcpStream::connect(addr) else {
            std::thread::sleep(Duration::from_secs(1));
            continue;
        };
        let kind = if path == "/login" {
            "application/x-www-form-urlencoded"
        } else {
            "image/jpeg"
        };
        let head =
            format!("POST {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: {kind}\r\nContent-Length: 2000\r\n\r\n");
        let _ = c.write_all(head.as_bytes());
        let _ = c.set_read_timeout(Some(Duration::from_millis(1000)));
        let t0 = Instant::now();
        let mut answer = Vec::new();
        let mut b = [0u8; 512];
        let status = loop {
            if c.write_all(b"t").is_err() {
                break 0;
            }
            match c.read(&mut b) {
                Ok(0) => break 0,
                Ok(n) => {
                    answer.extend_from_slice(&b[..n]);
                    break String::from_utf8_lossy(&answer)
                        .get(9..12)
                        .and_then(|code| code.parse().ok())
                        .unwrap_or(0);
                }
                Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
                Err(_) => break 0,
            }
            if t0.elapsed() > Duration::from_secs(120) {
                break 0;
            }
        };
        out.push(Trickled {
            path,
            status,
            after_s: t0.elapsed().as_secs_f64(),
        });
    }
    out
}

/// Every 5 s a new event client and a new video client: whether each got a place
/// (200), as (admitted, asked).
pub fn probe_places(addr: &str, deadline: Instant) -> (usize, usize) {
    let (mut admitted, mut asked) = (0, 0);
    while Instant::now() + Duration::from_secs(5) < deadline {
        std::thread::sleep(Duration::from_secs(5));
        for path in ["/v1/events", "/v1/video.mjpg"] {
            let Ok(mut c) = TcpStream::connect(addr) else { continue };
            let _ = c.set_read_timeout(Some(Duration::from_secs(10)));
            let _ = c.write_all(format!("GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n").as_bytes());
            let mut first = [0u8; 12];
            asked += 1;
            if c.read_exact(&mut first).is_ok() && first.starts_with(b"HTTP/1.1 200") {
                admitted += 1;
            }
        }
    }
    (admitted, asked)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

pub fn report(stalled: &[Stalled], trickled: &[Trickled], (admitted, asked): &(usize, usize)) {
    for path in ["/v1/events", "/v1/video.mjpg"] {
        let of: Vec<&Stalled> = stalled.iter().filter(|s| s.path == path).collect();
        let cut: Vec<f64> = of.iter().filter_map(|s| s.cut_after_s).collect();
        println!(
            "stopped readers of {path}: {} connections, {} hung up by the server when looked at after 60 s, {} still held",
            of.len(),
            cut.len(),
            of.len() - cut.len()
        );
    }
    for path in ["/login", "/v1/measure"] {
        let of: Vec<&Trickled> = trickled.iter().filter(|t| t.path == path).collect();
        let mut statuses: Vec<u16> = of.iter().map(|t| t.status).collect();
        statuses.sort_unstable();
        statuses.dedup();
        println!(
            "bodies a byte a second to {path}: {}, ended after median {:.1} s, max {:.1} s (statuses {statuses:?})",
            of.len(),
            median(of.iter().map(|t| t.after_s).collect()),
            of.iter().map(|t| t.after_s).fold(0.0, f64::max)
        );
    }
    println!("new stream clients, one of each kind every 5 s: {admitted} of {asked} got a place");
}
