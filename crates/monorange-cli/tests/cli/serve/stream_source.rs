//! A network stream as the live source: lost when its server stops (`retrying`,
//! with the backoff), live again when it is back, and never named with its
//! credentials.

use std::time::Duration;

use super::network::wait_for_health;
use super::start;
use crate::streams::{ffmpeg_serving, free_port, Killed};

#[test]
fn a_stream_source_that_stops_is_retried_and_live_again_when_its_server_is_back() {
    let port = free_port();
    let listen = format!("tcp://127.0.0.1:{port}?listen=1");
    let server_side = Killed(ffmpeg_serving(&listen, 100, &[], port));
    let url = format!("tcp://viewer:hunter2secret@127.0.0.1:{port}");
    let server = start(&["--source", &url, "--stream-timeout-s", "3"], None);
    let live = wait_for_health(&server, Duration::from_secs(30), |h| h["live_source"] == true);
    assert_eq!(live["source"]["state"], "live", "{live}");
    drop(server_side);
    let down = wait_for_health(&server, Duration::from_secs(30), |h| h["source"]["state"] == "retrying");
    assert_eq!(down["status"], "degraded", "{down}");
    let error = down["source"]["error"].as_str().unwrap_or_default().to_string();
    assert!(error.contains(&format!("tcp://***@127.0.0.1:{port}")), "{error}");
    let _back_side = Killed(ffmpeg_serving(&listen, 100, &[], port));
    let back = wait_for_health(&server, Duration::from_secs(40), |h| h["live_source"] == true);
    assert_eq!(
        (back["source"]["state"].as_str(), back["status"].as_str()),
        (Some("live"), Some("ok")),
        "{back}"
    );
    let log = server.log.lock().unwrap().join("\n");
    for text in [log.as_str(), &live.to_string(), &down.to_string(), &back.to_string()] {
        assert!(!text.contains("hunter2secret"), "{text}");
    }
}
