//! `serve --mcap`: a recording that survives a crash, a restart and a full disk.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use serde_json::Value;

use super::{spawn, start, Server};
use crate::common::fixture;

fn live_args(mcap: &Path) -> Vec<String> {
    [
        "--source",
        &fixture("udacity/test_video.mp4"),
        "--loop",
        "--mcap",
        mcap.to_str().unwrap(),
    ]
    .map(str::to_string)
    .to_vec()
}

fn start_recording(mcap: &Path) -> Server {
    let args = live_args(mcap);
    start(&args.iter().map(String::as_str).collect::<Vec<_>>(), None)
}

/// The frame records a recording holds, read from its start as far as it reads (a
/// file whose writer was killed has no index and ends in the middle of a record).
fn frames_in(path: &Path) -> usize {
    let bytes = std::fs::read(path).unwrap();
    let Ok(stream) = mcap::MessageStream::new(&bytes) else {
        return 0;
    };
    stream
        .map_while(Result::ok)
        .filter(|m| m.channel.topic == "/monorange/frame")
        .count()
}

fn mcap_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    files.sort();
    files
}

/// Waits up to `limit` (a bound on a wait) for `ok`.
fn wait_until(limit: Duration, mut ok: impl FnMut() -> bool) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < limit {
        if ok() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    ok()
}

#[test]
fn a_killed_server_leaves_a_recording_that_reads_and_a_restart_keeps_it() {
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("live.mcap");
    let mut server = start_recording(&mcap);
    // Frames reach the disk while the server runs, not only when it stops.
    let recorded = wait_until(Duration::from_secs(60), || mcap.exists() && frames_in(&mcap) >= 20);
    assert!(recorded, "20 frames on disk while recording");
    server.signal("KILL");
    server.wait_exit(Duration::from_secs(10)).expect("killed");
    let frames = frames_in(&mcap);
    assert!(frames >= 20, "{frames} frames read back after SIGKILL");
    let size = std::fs::metadata(&mcap).unwrap().len();

    // A restart (as systemd does after a crash) records into a new file.
    let server = start_recording(&mcap);
    let second = wait_until(Duration::from_secs(60), || mcap_files(dir.path()).len() == 2);
    assert!(second, "a second file: {:?}", mcap_files(dir.path()));
    drop(server);
    assert_eq!(
        std::fs::metadata(&mcap).unwrap().len(),
        size,
        "the first recording is kept"
    );
    assert_eq!(frames_in(&mcap), frames);
}

#[test]
fn a_write_error_is_said_and_the_recording_goes_on_in_a_new_file() {
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("live.mcap");
    // Files of at most 2 MiB (as a disk that fills up), with the signal that would
    // kill the process ignored, so that a write past it fails as ENOSPC would.
    let mut cmd = Command::new("bash");
    cmd.arg("-c")
        .arg("trap '' XFSZ; ulimit -f 2048; exec \"$0\" serve --bind 127.0.0.1:0 \"$@\"")
        .arg(env!("CARGO_BIN_EXE_monorange"))
        .args(live_args(&mcap))
        .env_remove("MONORANGE_TOKEN");
    let server = spawn(cmd);
    let said = server.wait_for_log("error: the recording stopped", Duration::from_secs(90));
    let said = said.expect("the failed write is in the log");
    // The file, and the cause a user acts on (here EFBIG, as ENOSPC on a full disk).
    assert!(said.contains("live.mcap") && said.contains("too large"), "{said}");
    let health: Value = server.health();
    let failed_or_back = health["recording"]["state"] == "failed" || health["recording"]["files"].as_u64() >= Some(2);
    assert!(failed_or_back, "{health}");
    if health["recording"]["state"] == "failed" {
        assert_eq!(health["status"], "degraded", "{health}");
        assert!(health["recording"]["error"].is_string(), "{health}");
        assert!(
            !health.to_string().contains(dir.path().to_str().unwrap()),
            "no server path: {health}"
        );
    }
    assert!(
        server
            .wait_for_log("recording again", Duration::from_secs(30))
            .is_some(),
        "the recording resumes in a new file"
    );
    assert!(mcap_files(dir.path()).len() >= 2, "{:?}", mcap_files(dir.path()));
    assert_eq!(server.health()["source"]["state"], "live", "the source never stopped");
}
