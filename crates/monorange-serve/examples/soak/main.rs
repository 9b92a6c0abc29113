//! A soak bench for `monorange serve` with a live source: for SECONDS, 8 clients on
//! `/v1/events`, 4 on `/v1/video.mjpg`, 8 posting a photo in a loop, and mixed in
//! with them the clients that stop: 100 connections that open, send half a request
//! and go quiet (each reopened when the server cuts it), 10 event and 10 video
//! clients that stop reading (each back 20 s after the server hangs it up), 4
//! logins and 4 uploads sent a byte at a time, and a new stream client every 5 s
//! that must get a place. Reports the posts' p50/p99 and what failed other than
//! 503, the streams' bytes, what became of each stopped client, and the server's
//! resident memory and open file descriptors each minute, which must be flat.
//!
//!   soak URL PHOTO SERVER_PID [SECONDS]
use std::io::{Read, Write};
use std::net::TcpStream;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

#[path = "../bench_client/mod.rs"]
mod bench_client;
mod stopped;
use bench_client::{agent, post_until, status_mb};

fn rss_mb(pid: &str) -> f64 {
    status_mb(pid, "VmRSS:").unwrap_or(f64::NAN)
}

fn open_fds(pid: &str) -> usize {
    std::fs::read_dir(format!("/proc/{pid}/fd")).map_or(0, |d| d.count())
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// Reads a stream until the deadline; the bytes it got, or 0 when it never opened.
fn stream(url: &str, deadline: Instant) -> u64 {
    let agent: ureq::Agent = ureq::Agent::config_builder().http_status_as_error(false).build().into();
    let mut total = 0u64;
    while Instant::now() < deadline {
        let Ok(mut r) = agent.get(url).call() else {
            std::thread::sleep(Duration::from_millis(200));
            continue;
        };
        let mut reader = r.body_mut().as_reader();
        let mut buf = [0u8; 16384];
        while Instant::now() < deadline {
            match reader.read(&mut buf) {
                Ok(0) | Err(_) => break,
                Ok(n) => total += n as u64,
            }
        }
    }
    total
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [url, photo, pid, rest @ ..] = args.as_slice() else {
        return Err("usage: soak URL PHOTO SERVER_PID [SECONDS]".into());
    };
    let photo = std::fs::read(photo)?;
    let seconds: u64 = rest.first().map_or(Ok(600), |s| s.parse())?;
    let addr = url.trim_start_matches("http://").trim_end_matches('/').to_string();
    let (rss0, fds0) = (rss_mb(pid), open_fds(pid));
    let started = Instant::now();
    let deadline = started + Duration::from_secs(seconds);
    let reopened = AtomicU64::new(0);
    type Soaked = (Vec<(u16, f64)>, Vec<u64>, Vec<(f64, usize)>);
    let (posts, stream_bytes, samples): Soaked = std::thread::scope(|s| {
        // Memory once a minute: growth that levels off is warm-up, growth that does
        // not is a leak; two readings cannot tell them apart.
        let samples = s.spawn(|| {
            let mut out = Vec::new();
            while Instant::now() < deadline {
                std::thread::sleep(Duration::from_secs(60).min(deadline.saturating_duration_since(Instant::now())));
                out.push((rss_mb(pid), open_fds(pid)));
            }
            out
        });
        let events: Vec<_> = (0..8)
            .map(|_| s.spawn(|| stream(&format!("{url}/v1/events"), deadline)))
            .collect();
        let videos: Vec<_> = (0..4)
            .map(|_| s.spawn(|| stream(&format!("{url}/v1/video.mjpg"), deadline)))
            .collect();
        for _ in 0..100 {
            s.spawn(|| {
                while Instant::now() < deadline {
                    let Ok(mut c) = TcpStream::connect(&addr) else {
                        std::thread::sleep(Duration::from_millis(200));
                        continue;
                    };
                    let _ = c.write_all(b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n");
                    let _ = c.set_read_timeout(Some(Duration::from_secs(1)));
                    let mut b = [0u8; 64];
                    // Quiet until the server cuts it (or the bench ends).
                    while Instant::now() < deadline {
                        match c.read(&mut b) {
                            Ok(0) => break,
                            Ok(_) => {}
                            Err(e)
                                if e.kind() == std::io::ErrorKind::WouldBlock
                                    || e.kind() == std::io::ErrorKind::TimedOut => {}
                            Err(_) => break,
                        }
                    }
                    reopened.fetch_add(1, Ordering::Relaxed);
                }
            });
        }
        let stalled: Vec<_> = (0..20)
            .map(|i| {
                let path = if i % 2 == 0 { "/v1/events" } else { "/v1/video.mjpg" };
                let addr = addr.as_str();
                s.spawn(move || stopped::stops_reading(addr, path, deadline))
            })
            .collect();
        let trickled: Vec<_> = (0..8)
            .map(|i| {
                let path = if i % 2 == 0 { "/login" } else { "/v1/measure" };
                let addr = addr.as_str();
                s.spawn(move || stopped::trickles(addr, path, deadline))
            })
            .collect();
        let probes = s.spawn(|| stopped::probe_places(&addr, deadline));
        let posters: Vec<_> = (0..8)
            .map(|_| s.spawn(|| post_until(&agent(), &format!("{url}/v1/measure"), &photo, deadline)))
            .collect();
        let posts = posters.into_iter().flat_map(|h| h.join().unwrap_or_default()).collect();
        let bytes = events
            .into_iter()
            .chain(videos)
            .map(|h| h.join().unwrap_or(0))
            .collect();
        let stalled: Vec<stopped::Stalled> = stalled.into_iter().flat_map(|h| h.join().unwrap_or_default()).collect();
        let trickled: Vec<stopped::Trickled> = trickled
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_default())
            .collect();
        stopped::report(&stalled, &trickled, &probes.join().unwrap_or_default());
        (posts, bytes, samples.join().unwrap_or_default())
    });
    // The clients have hung up; give the server a moment to see it.
    std::thread::sleep(Duration::from_secs(3));
    let (rss1, fds1) = (rss_mb(pid), open_fds(pid));
    let mut ok: Vec<f64> = posts.iter().filter(|p| p.0 == 200).map(|p| p.1).collect();
    ok.sort_by(f64::total_cmp);
    let busy = posts.iter().filter(|p| p.0 == 503).count();
    let failed: Vec<u16> = posts.iter().filter(|p| p.0 != 200 && p.0 != 503).map(|p| p.0).collect();
    let secs = started.elapsed().as_secs_f64();
    println!(
        "soak: {secs:.0} s; 8 event + 4 video clients, 8 posting, 100 half-open connections, \
         20 stream clients that stop reading, 8 bodies a byte at a time"
    );
    println!(
        "posts: {} answered ({:.1}/s), p50 {:.0} ms, p99 {:.0} ms; {busy} told 503; {} failed otherwise {:?}",
        ok.len(),
        ok.len() as f64 / secs,
        percentile(&ok, 0.5),
        percentile(&ok, 0.99),
        failed.len(),
        &failed[..failed.len().min(10)]
    );
    println!(
        "streams: {:.1} MB to the event clients, {:.1} MB to the video clients; {} half-open connections cut and reopened",
        stream_bytes[..8].iter().sum::<u64>() as f64 / 1e6,
        stream_bytes[8..].iter().sum::<u64>() as f64 / 1e6,
        reopened.load(Ordering::Relaxed)
    );
    let series: Vec<String> = samples.iter().map(|(mb, fds)| format!("{mb:.0}/{fds}")).collect();
    println!("server, each minute (resident MiB / open fds): {}", series.join(" "));
    println!("server: resident {rss0:.0} MiB -> {rss1:.0} MiB, open fds {fds0} -> {fds1} (clients gone)");
    Ok(())
}
