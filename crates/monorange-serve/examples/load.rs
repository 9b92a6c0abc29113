//! A load bench for `monorange serve`: CLIENTS threads post one photo in a loop for
//! SECONDS against a server on loopback, then report requests/s, latency and what
//! failed, and the server's resident memory before and after.
//!
//!   load URL PHOTO [CLIENTS] [SECONDS] [SERVER_PID]
use std::time::{Duration, Instant};

#[path = "bench_client/mod.rs"]
mod bench_client;
use bench_client::{agent, post_until, status_mb};

fn rss_mb(pid: &str) -> Option<f64> {
    status_mb(pid, "VmRSS:")
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (url, photo) = match (args.first(), args.get(1)) {
        (Some(u), Some(p)) => (format!("{u}/v1/measure"), std::fs::read(p)?),
        _ => return Err("usage: load URL PHOTO [CLIENTS] [SECONDS] [SERVER_PID]".into()),
    };
    let clients: usize = args.get(2).map_or(Ok(32), |s| s.parse())?;
    let seconds: u64 = args.get(3).map_or(Ok(60), |s| s.parse())?;
    let pid = args.get(4).cloned().unwrap_or_default();
    let before = rss_mb(&pid);
    let agent = agent();
    let deadline = Instant::now() + Duration::from_secs(seconds);
    let started = Instant::now();
    let results: Vec<(u16, f64)> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..clients)
            .map(|_| s.spawn(|| post_until(&agent, &url, &photo, deadline)))
            .collect();
        handles.into_iter().flat_map(|h| h.join().unwrap_or_default()).collect()
    });
    let wall = started.elapsed().as_secs_f64();
    let after = rss_mb(&pid);
    let mut ok: Vec<f64> = results.iter().filter(|r| r.0 == 200).map(|r| r.1).collect();
    ok.sort_by(f64::total_cmp);
    let busy = results.iter().filter(|r| r.0 == 503).count();
    let failed = results.len() - ok.len() - busy;
    let q = |p: f64| {
        ok.get(((ok.len() as f64 * p) as usize).min(ok.len().saturating_sub(1)))
            .copied()
            .unwrap_or(0.0)
    };
    println!(
        "{clients} clients for {wall:.0} s: {} answered ({:.1} requests/s), {busy} told to retry (503), {failed} failed",
        ok.len(),
        ok.len() as f64 / wall
    );
    println!(
        "latency of answered requests: p50 {:.0} ms, p99 {:.0} ms",
        q(0.5),
        q(0.99)
    );
    if let (Some(b), Some(a)) = (before, after) {
        println!("server resident memory: {b:.0} MiB before, {a:.0} MiB after");
    }
    if failed > 0 {
        return Err(format!("{failed} requests failed other than with 503").into());
    }
    Ok(())
}
