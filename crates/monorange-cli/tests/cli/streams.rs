//! Network streams as inputs: ffmpeg serves the bundled clip as MPEG-TS on loopback
//! (over TCP, UDP and HTTP) and `monorange run URL` reads it live; a silent server
//! fails within the timeout; credentials in a URL are never shown; a stream that is
//! lost and comes back is read again with `--reconnect`.

use std::net::TcpListener;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

use super::common::{dropped_frames, fixture, monorange, stderr};

/// A free loopback port (the listener is closed again at once).
pub(crate) fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// ffmpeg sending the clip at its own rate (`passes` times) as MPEG-TS to `url`,
/// with `output` options before it (`-listen 1` for an HTTP server).
fn ffmpeg_sending(url: &str, passes: i32, output: &[&str]) -> Child {
    Command::new("ffmpeg")
        .args(["-nostdin", "-hide_banner", "-v", "error", "-re"])
        .args(["-stream_loop", &(passes - 1).to_string()])
        .args(["-i", &fixture("udacity/test_video.mp4")])
        .args(["-map", "0:v:0", "-c", "copy", "-f", "mpegts"])
        .args(output)
        .arg(url)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("ffmpeg runs")
}

/// ffmpeg as a one-client server on loopback `port` (`tcp://...?listen=1` or
/// `http://...` with `-listen 1`), once it listens: found in the kernel's socket
/// table, since a trial connection would be its one client.
pub(crate) fn ffmpeg_serving(url: &str, passes: i32, output: &[&str], port: u16) -> Child {
    let child = ffmpeg_sending(url, passes, output);
    wait_bound("/proc/net/tcp", port, "0A");
    child
}

/// ffmpeg serving the clip `passes` times to one TCP client on a free port, and the
/// URL to read it at.
fn tcp_server(passes: i32) -> (Killed, String) {
    let port = free_port();
    let server = ffmpeg_serving(&format!("tcp://127.0.0.1:{port}?listen=1"), passes, &[], port);
    (Killed(server), format!("tcp://127.0.0.1:{port}"))
}

/// Waits until a socket of the kernel's `table` is bound to loopback `port` in
/// `state` (0A: a TCP listener; 07: a UDP socket).
fn wait_bound(table: &str, port: u16, state: &str) {
    let needle = format!(":{port:04X} 00000000:0000 {state}");
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(20) {
        if std::fs::read_to_string(table).unwrap_or_default().contains(&needle) {
            return;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    panic!("nothing bound port {port} in {table}");
}

/// A child process, killed when dropped.
pub(crate) struct Killed(pub(crate) Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The frame records of a `run --json -`.
fn records(stdout: &[u8]) -> Vec<Value> {
    String::from_utf8_lossy(stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// Frames arrived in order with increasing timestamps, named by the URL, and each
/// of the `sent` frames was either measured or counted as dropped (a live source
/// is never waited for) — all of them for `exact`, else at least nine in ten.
fn check_live(out: &std::process::Output, name: &str, sent: u64, exact: bool) -> Vec<Value> {
    let records = records(&out.stdout);
    let err = stderr(out);
    let dropped = dropped_frames(&err);
    let seen = records.len() as u64 + dropped;
    if exact {
        assert_eq!(seen, sent, "measured {} + dropped {dropped}: {err}", records.len());
    } else {
        assert!(
            seen * 10 >= sent * 9,
            "measured {} + dropped {dropped} of {sent}: {err}",
            records.len()
        );
    }
    assert!(!records.is_empty(), "{err}");
    for pair in records.windows(2) {
        assert!(pair[1]["frame"].as_u64() > pair[0]["frame"].as_u64(), "{pair:?}");
        assert!(pair[1]["ts_ms"].as_f64() > pair[0]["ts_ms"].as_f64(), "{pair:?}");
    }
    assert!(
        records.iter().all(|r| r["source"] == name && r["width"] == 1280),
        "{:?}",
        records[0]
    );
    assert!(
        records.iter().any(|r| !r["objects"].as_array().unwrap().is_empty()),
        "cars are found"
    );
    records
}

#[test]
fn mpeg_ts_over_tcp_udp_and_http_is_read_live() {
    // TCP: ffmpeg listens, monorange connects.
    let (_server, url) = tcp_server(2);
    let out = monorange(&["run", &url, "--json", "-", "-q"]);
    // Two passes of the 38-frame clip.
    check_live(&out, &url, 76, true);

    // UDP: monorange listens on the port ffmpeg sends to.
    let port = free_port();
    let url = format!("udp://127.0.0.1:{port}");
    let reader = Command::new(env!("CARGO_BIN_EXE_monorange"))
        .args(["run", &url, "--json", "-", "-q", "--stream-timeout-s", "3"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_bound("/proc/net/udp", port, "07");
    let _sender = Killed(ffmpeg_sending(&format!("udp://127.0.0.1:{port}?pkt_size=1316"), 2, &[]));
    let out = reader.wait_with_output().unwrap();
    // UDP has no end: the stream is over when it has been silent for the timeout.
    assert!(
        stderr(&out).contains("went silent") || stderr(&out).contains("ended"),
        "{}",
        stderr(&out)
    );
    // Datagrams may be lost, as on any network.
    check_live(&out, &url, 76, false);

    // HTTP: ffmpeg serves one client, as an IP camera's MPEG-TS endpoint.
    let port = free_port();
    let url = format!("http://127.0.0.1:{port}/live.ts");
    let _server = Killed(ffmpeg_serving(&url, 2, &["-listen", "1"], port));
    let out = monorange(&["run", &url, "--json", "-", "-q"]);
    check_live(&out, &url, 76, true);
}

#[test]
fn a_silent_server_fails_within_the_timeout_and_credentials_are_never_shown() {
    // A server that accepts and then says nothing.
    let silent = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = silent.local_addr().unwrap().port();
    let held = std::thread::spawn(move || {
        let kept: Vec<_> = silent.incoming().take(1).collect();
        std::thread::sleep(Duration::from_secs(15));
        drop(kept);
    });
    let url = format!("tcp://viewer:hunter2secret@127.0.0.1:{port}");
    let t0 = Instant::now();
    let out = monorange(&["run", &url, "--json", "-", "--stream-timeout-s", "2"]);
    let took = t0.elapsed();
    assert!(!out.status.success());
    assert!(took < Duration::from_secs(10), "gave up after {took:?}");
    let err = stderr(&out);
    assert!(
        err.contains(&format!("tcp://***@127.0.0.1:{port}")),
        "the error names the stream: {err}"
    );
    assert!(err.contains("within 2 s") || err.contains("silent"), "{err}");
    for (what, text) in [
        ("stderr", err.clone()),
        ("stdout", String::from_utf8_lossy(&out.stdout).into_owned()),
    ] {
        assert!(
            !text.contains("hunter2secret") && !text.contains("viewer:"),
            "{what}: {text}"
        );
    }
    let _ = held;

    // The same from the environment: not in the URL, not in any output.
    let (_server, url) = tcp_server(1);
    let out = Command::new(env!("CARGO_BIN_EXE_monorange"))
        .args(["run", &url, "--json", "-"])
        .env("MONORANGE_STREAM_CREDENTIALS", "viewer:hunter2secret")
        .output()
        .unwrap();
    let all = format!("{}{}", String::from_utf8_lossy(&out.stdout), stderr(&out));
    assert!(!records(&out.stdout).is_empty(), "{}", stderr(&out));
    assert!(!all.contains("hunter2secret"), "{all}");
}

#[test]
fn a_lost_stream_is_read_again_when_it_comes_back() {
    let port = free_port();
    let listen = format!("tcp://127.0.0.1:{port}?listen=1");
    let first = Killed(ffmpeg_serving(&listen, 1, &[], port));
    let url = format!("tcp://127.0.0.1:{port}");
    let reader = Command::new(env!("CARGO_BIN_EXE_monorange"))
        .args([
            "run",
            &url,
            "--json",
            "-",
            "-q",
            "--reconnect",
            "3",
            "--stream-timeout-s",
            "3",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The first pass is sent whole (ffmpeg exits after it), then the server is
    // away for a second and back.
    let mut first = first;
    let _ = first.0.wait();
    std::thread::sleep(Duration::from_secs(1));
    let _second = Killed(ffmpeg_sending(&listen, 1, &[]));
    let out = reader.wait_with_output().unwrap();
    let err = stderr(&out);
    assert!(err.contains("connecting again in"), "{err}");
    // Both passes, frame numbers counting on across the gap.
    let records = check_live(&out, &url, 76, true);
    assert!(records.last().unwrap()["frame"].as_u64() >= Some(38), "{err}");
    // The loss and the return are in the JSON too: one warning, on the first frame
    // back, saying how long the stream was away and why it was lost.
    let back: Vec<&Value> = records
        .iter()
        .filter(|r| {
            r["warnings"]
                .as_array()
                .unwrap()
                .iter()
                .any(|w| w["kind"] == "stream_interrupted")
        })
        .collect();
    assert_eq!(back.len(), 1, "{err}");
    let warning = &back[0]["warnings"][0];
    assert!(back[0]["frame"].as_u64() >= Some(38), "{warning}");
    assert!(warning["lost_s"].as_f64().is_some_and(|s| s >= 0.5), "{warning}");
    assert!(warning["message"].as_str().unwrap().contains(&url), "{warning}");
    assert!(warning.get("track_id").is_none(), "{warning}");
    // The time after the return keeps the wall clock's pace: the gap in `ts_ms` is
    // the time the stream was away, not one frame.
    let at = records.iter().position(|r| std::ptr::eq(r, back[0])).unwrap();
    let gap_s = (records[at]["ts_ms"].as_f64().unwrap() - records[at - 1]["ts_ms"].as_f64().unwrap()) / 1000.0;
    let lost_s = warning["lost_s"].as_f64().unwrap();
    // (The server was away a second at least; `lost_s` is timed up to the frame's
    // result, a little later than its decoding.)
    assert!(
        gap_s >= 0.5 && gap_s + 0.5 >= lost_s,
        "{gap_s} s in ts_ms for {lost_s} s away"
    );
}
