//! What the server's benches share: its memory as the kernel counts it, and one
//! photo posted the way a client does (a 503 is waited out a little, as
//! `Retry-After` asks, never retried in a busy loop).
#![allow(dead_code)]

use std::time::{Duration, Instant};

/// A line of `/proc/PID/status` such as `VmRSS:`, MiB.
pub fn status_mb(pid: &str, field: &str) -> Option<f64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let kb: f64 = status
        .lines()
        .find(|l| l.starts_with(field))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()?;
    Some(kb / 1024.0)
}

pub fn agent() -> ureq::Agent {
    ureq::Agent::config_builder()
        .http_status_as_error(false)
        .timeout_global(Some(Duration::from_secs(120)))
        .build()
        .into()
}

/// Posts `photo` until `deadline`: each answer's status (0: no answer) and latency, ms.
pub fn post_until(agent: &ureq::Agent, url: &str, photo: &[u8], deadline: Instant) -> Vec<(u16, f64)> {
    let mut out = Vec::new();
    while Instant::now() < deadline {
        let t0 = Instant::now();
        let status = match agent.post(url).send(photo) {
            Ok(mut r) => {
                let _ = r.body_mut().read_to_vec();
                r.status().as_u16()
            }
            Err(_) => 0,
        };
        out.push((status, t0.elapsed().as_secs_f64() * 1e3));
        if status == 503 {
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    out
}
