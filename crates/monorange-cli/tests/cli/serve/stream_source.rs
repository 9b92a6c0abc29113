//! A network stream as the live source: lost when its server stops (`retrying`,
//! with the backoff), live again when it is back, and never named with its
//! credentials.

use std::io::{BufRead, BufReader};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use serde_json::Value;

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
    // The dashboard's records, read all along: the first one back says the stream
    // was lost, for how long and why.
    let warned = Arc::new(Mutex::new(Vec::<Value>::new()));
    let events_url = format!("{}/v1/events", server.url);
    let seen = warned.clone();
    std::thread::spawn(move || {
        let agent: ureq::Agent = ureq::Agent::config_builder().http_status_as_error(false).build().into();
        let Ok(mut r) = agent.get(&events_url).call() else {
            return;
        };
        for line in BufReader::new(r.body_mut().as_reader()).lines().map_while(Result::ok) {
            let Some(record) = line
                .strip_prefix("data: ")
                .and_then(|d| serde_json::from_str::<Value>(d).ok())
            else {
                continue;
            };
            for w in record["warnings"].as_array().into_iter().flatten() {
                seen.lock().unwrap().push(w.clone());
            }
        }
    });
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
    let t0 = std::time::Instant::now();
    while warned.lock().unwrap().is_empty() && t0.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(100));
    }
    let warnings = warned.lock().unwrap().clone();
    let interrupted: Vec<&Value> = warnings.iter().filter(|w| w["kind"] == "stream_interrupted").collect();
    assert_eq!(interrupted.len(), 1, "{warnings:?}");
    assert!(
        interrupted[0]["lost_s"].as_f64().is_some_and(|s| s > 0.0),
        "{warnings:?}"
    );
    let log = server.log.lock().unwrap().join("\n");
    let said = serde_json::to_string(&warnings).unwrap();
    for text in [
        log.as_str(),
        &live.to_string(),
        &down.to_string(),
        &back.to_string(),
        &said,
    ] {
        assert!(!text.contains("hunter2secret"), "{text}");
    }
}
