//! The live source's event clips over HTTP, listed and sent by name only, behind
//! the token, and on the dashboard in a real browser.

use std::time::{Duration, Instant};

use serde_json::Value;

use super::{agent, fits_at, start, Browser};
use crate::common::fixture;

const TOKEN: &str = "clips-token-0123456789abcdef";

fn get(url: &str, token: Option<&str>) -> (u16, Vec<u8>, String) {
    let mut req = agent().get(url);
    if let Some(t) = token {
        req = req.header("Authorization", &format!("Bearer {t}"));
    }
    let mut r = req.call().unwrap();
    let kind = r
        .headers()
        .get("content-type")
        .and_then(|v| v.to_str().ok())
        .unwrap_or_default()
        .to_string();
    let status = r.status().as_u16();
    let body = r.body_mut().read_to_vec().unwrap();
    (status, body, kind)
}

#[test]
fn the_live_sources_clips_are_listed_and_sent_by_name_only_behind_the_token() {
    let dir = tempfile::tempdir().unwrap();
    let events = dir.path().join("clips");
    let video = fixture("udacity/test_video.mp4");
    let flags = crate::events::headway_alert_flags(dir.path());
    let mut args = vec!["--source", &video, "--loop"];
    args.extend(flags.iter().map(String::as_str));
    args.extend(["--events", events.to_str().unwrap(), "--post-s", "1"]);
    let server = start(&args, Some(TOKEN));
    let list_url = format!("{}/v1/clips", server.url);
    let t0 = Instant::now();
    let clips = loop {
        let (status, body, _) = get(&list_url, Some(TOKEN));
        assert_eq!(status, 200, "{}", String::from_utf8_lossy(&body));
        let v: Value = serde_json::from_slice(&body).unwrap();
        if !v["clips"].as_array().unwrap().is_empty() {
            break v["clips"].as_array().unwrap().clone();
        }
        assert!(
            t0.elapsed() < Duration::from_secs(90),
            "no clip: {:?}",
            server.log.lock().unwrap()
        );
        std::thread::sleep(Duration::from_millis(300));
    };
    let clip = &clips[0];
    assert_eq!(clip["kind"], "headway", "{clip}");
    let name = clip["name"].as_str().unwrap();
    let (status, video, kind) = get(&format!("{list_url}/{name}"), Some(TOKEN));
    assert_eq!((status, kind.as_str()), (200, "video/mp4"));
    assert_eq!(video, std::fs::read(events.join(name)).unwrap(), "the file as it is");
    assert_eq!(clip["bytes"].as_u64(), Some(video.len() as u64));
    let sidecar = clip["sidecar"].as_str().unwrap();
    let (status, body, _) = get(&format!("{list_url}/{sidecar}"), Some(TOKEN));
    let side: Value = serde_json::from_slice(&body).unwrap();
    assert_eq!((status, side["clip"].as_str()), (200, Some(name)));
    let thumbnail = clip["thumbnail"].as_str().unwrap();
    assert_eq!(get(&format!("{list_url}/{thumbnail}"), Some(TOKEN)).2, "image/jpeg");

    // Without the token nothing is listed or sent; a path is no name; a name not
    // there is 404.
    assert_eq!(get(&list_url, None).0, 401);
    assert_eq!(get(&format!("{list_url}/{name}"), None).0, 401);
    for bad in [
        "..%2F..%2Fetc%2Fpasswd",
        "corridor.toml",
        "..%2Fcorridor.toml",
        &format!("{name}.part"),
    ] {
        let (status, body, _) = get(&format!("{list_url}/{bad}"), Some(TOKEN));
        let v: Value = serde_json::from_slice(&body).unwrap();
        assert_eq!((status, v["error"].as_str()), (400, Some("bad_parameter")), "{bad}");
    }
    let (status, _, _) = get(&format!("{list_url}/20200101T000000Z-headway-track1.mp4"), Some(TOKEN));
    assert_eq!(status, 404);

    // The dashboard lists the clips with their thumbnails and plays one, in a real
    // browser, and still fits a phone.
    let mut browser = Browser::open("about:blank");
    browser.call(
        "Page.navigate",
        serde_json::json!({ "url": format!("{}/?token={TOKEN}", server.url) }),
    );
    let listed = wait_in(
        &mut browser,
        r#"JSON.stringify({
        clips: document.querySelectorAll('#clips button.clip').length,
        thumbs: [...document.querySelectorAll('#clips img')].filter(i => i.naturalWidth > 0).length,
        words: (document.querySelector('#clips button.clip') || {}).textContent || ''
    })"#,
        |v| v["clips"].as_u64() >= Some(1) && v["thumbs"].as_u64() >= Some(1),
    );
    assert!(listed["words"].as_str().unwrap().starts_with("headway · "), "{listed}");
    browser.eval("document.querySelector('#clips button.clip').click()");
    let played = wait_in(
        &mut browser,
        r#"JSON.stringify((p => ({
        ready: p.readyState, width: p.videoWidth, duration: p.duration, error: p.error && p.error.code,
        hidden: p.hidden }))(document.getElementById('clip-player')))"#,
        |v| v["ready"].as_u64() >= Some(1) || !v["error"].is_null(),
    );
    assert_eq!(played["error"], Value::Null, "{played}");
    assert_eq!(
        (played["width"].as_u64(), played["hidden"].as_bool()),
        (Some(1280), Some(false)),
        "{played}"
    );
    // The source's time: a live source's dropped frames are filled, not skipped.
    let span_s = (side["end_ts_ms"].as_f64().unwrap() - side["start_ts_ms"].as_f64().unwrap()) / 1000.0 + 0.04;
    let duration = played["duration"].as_f64().unwrap();
    assert!(
        span_s > 1.0 && (duration - span_s).abs() < 0.1,
        "{duration} s for {span_s} s: {side}"
    );
    fits_at(&mut browser, 390, 844, "dashboard-clips");
    browser.eval("document.getElementById('clips-section').scrollIntoView()");
    let shot = browser.call("Page.captureScreenshot", serde_json::json!({"format": "png"}));
    let artefacts = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("artefacts");
    std::fs::write(
        artefacts.join("dashboard-clips-list.png"),
        super::base64_decode(shot["data"].as_str().unwrap()),
    )
    .unwrap();
}

/// `probe`'s JSON once `done` says so, or after a bound on the wait.
fn wait_in(browser: &mut Browser, probe: &str, done: impl Fn(&Value) -> bool) -> Value {
    let t0 = Instant::now();
    loop {
        let v: Value = serde_json::from_str(browser.eval(probe).as_str().unwrap_or("{}")).unwrap_or(Value::Null);
        if done(&v) || t0.elapsed() > Duration::from_secs(30) {
            return v;
        }
        std::thread::sleep(Duration::from_millis(250));
    }
}

#[test]
fn a_server_without_clips_says_so() {
    let server = start(&[], None);
    let (status, body, _) = get(&format!("{}/v1/clips", server.url), None);
    let v: Value = serde_json::from_slice(&body).unwrap();
    assert_eq!((status, v["error"].as_str()), (404, Some("no_clips")));
}
