//! `monorange serve`: the real binary on a loopback port with the real model, asked
//! over HTTP, and its dashboard in a real (headless) browser.

use std::io::{BufRead, BufReader, Read};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde_json::Value;

use super::common::{fixture, monorange};

mod before_the_token;
mod bounded_work;
mod clips;
mod foxglove;
mod network;
mod recordings;
mod stalled_streams;
mod stream_source;
mod tls;

/// A running server, stopped when dropped.
struct Server {
    child: Child,
    url: String,
    /// What it has written to stderr so far, line by line.
    log: Arc<Mutex<Vec<String>>>,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Server {
    fn addr(&self) -> &str {
        self.url.trim_start_matches("http://")
    }

    fn signal(&self, name: &str) {
        let pid = self.child.id().to_string();
        let ok = Command::new("kill").args(["-s", name, &pid]).status().unwrap();
        assert!(ok.success());
    }

    /// Its exit status, if it exits within `limit` (a bound on a wait).
    fn wait_exit(&mut self, limit: Duration) -> Option<ExitStatus> {
        let t0 = Instant::now();
        while t0.elapsed() < limit {
            if let Some(status) = self.child.try_wait().unwrap() {
                return Some(status);
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        None
    }

    /// The first log line containing `needle`, waited for up to `limit`.
    fn wait_for_log(&self, needle: &str, limit: Duration) -> Option<String> {
        let t0 = Instant::now();
        while t0.elapsed() < limit {
            if let Some(line) = self.log.lock().unwrap().iter().find(|l| l.contains(needle)) {
                return Some(line.clone());
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        None
    }

    fn log_lines(&self, needle: &str) -> usize {
        self.log.lock().unwrap().iter().filter(|l| l.contains(needle)).count()
    }

    /// Peak resident memory so far, MiB.
    fn peak_rss_mb(&self) -> f64 {
        let status = std::fs::read_to_string(format!("/proc/{}/status", self.child.id())).unwrap();
        let kb: f64 = status
            .lines()
            .find(|l| l.starts_with("VmHWM:"))
            .and_then(|l| l.split_whitespace().nth(1))
            .unwrap()
            .parse()
            .unwrap();
        kb / 1024.0
    }

    fn health(&self) -> Value {
        agent()
            .get(&format!("{}/healthz", self.url))
            .call()
            .unwrap()
            .body_mut()
            .read_json()
            .unwrap()
    }
}

fn start(args: &[&str], token: Option<&str>) -> Server {
    start_at("127.0.0.1:0", args, token)
}

/// A server listening on `bind`.
fn start_at(bind: &str, args: &[&str], token: Option<&str>) -> Server {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_monorange"));
    cmd.args(["serve", "--bind", bind]).args(args);
    match token {
        Some(t) => cmd.env("MONORANGE_TOKEN", t),
        None => cmd.env_remove("MONORANGE_TOKEN"),
    };
    spawn(cmd)
}

/// A server started by `cmd`, which must run `monorange serve` in the end.
fn spawn(mut cmd: Command) -> Server {
    let mut child = cmd.stderr(Stdio::piped()).spawn().unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let url = loop {
        let line = lines.next().expect("the server says where it listens").unwrap();
        if let Some(rest) = line.split("serving on ").nth(1) {
            break rest
                .split_whitespace()
                .next()
                .unwrap()
                .trim_end_matches('/')
                .to_string();
        }
    };
    // Keep reading its stderr so that it never blocks on a full pipe.
    let log = Arc::new(Mutex::new(Vec::new()));
    let kept = log.clone();
    std::thread::spawn(move || {
        for line in lines.map_while(Result::ok) {
            kept.lock().unwrap().push(line);
        }
    });
    Server { child, url, log }
}

fn agent() -> ureq::Agent {
    ureq::Agent::config_builder()
        .http_status_as_error(false)
        .timeout_global(Some(Duration::from_secs(60)))
        .build()
        .into()
}

fn post(url: &str, body: &[u8]) -> (u16, Value, Option<String>) {
    let mut r = agent().post(url).send(body).unwrap();
    let retry = r
        .headers()
        .get("retry-after")
        .and_then(|v| v.to_str().ok())
        .map(str::to_string);
    let status = r.status().as_u16();
    let v = r.body_mut().read_json::<Value>().unwrap_or(Value::Null);
    (status, v, retry)
}

fn objects(v: &Value) -> Vec<(String, f64, f64)> {
    v["objects"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| {
            (
                o["class"].as_str().unwrap().to_string(),
                o["distance_m"].as_f64().unwrap(),
                o["box"][0].as_f64().unwrap(),
            )
        })
        .collect()
}

#[test]
fn measure_over_http_gives_what_run_gives_and_bad_requests_get_their_status() {
    let server = start(&["--workers", "1", "--queue", "1"], None);
    let photo = std::fs::read(fixture("udacity/test1.jpg")).unwrap();
    let (status, over_http, _) = post(&format!("{}/v1/measure", server.url), &photo);
    assert_eq!(status, 200, "{over_http}");
    let cli = monorange(&["run", &fixture("udacity/test1.jpg"), "--json", "-", "-q"]);
    let from_run: Value = serde_json::from_slice(&cli.stdout).unwrap();
    assert!(!objects(&from_run).is_empty());
    assert_eq!(objects(&over_http), objects(&from_run));

    let health: Value = agent()
        .get(&format!("{}/healthz", server.url))
        .call()
        .unwrap()
        .body_mut()
        .read_json()
        .unwrap();
    assert_eq!(health["status"], "ok");
    assert!(health["backend"].is_string() && health["version"].is_string());

    let (status, v, _) = post(&format!("{}/v1/measure", server.url), b"this is text, not a photo");
    assert_eq!((status, v["error"].as_str()), (400, Some("not_an_image")), "{v}");
    let (status, v, _) = post(&format!("{}/v1/measure?hfov_deg=500", server.url), &photo);
    assert_eq!(status, 400, "{v}");
    let (status, v, _) = post(&format!("{}/v1/measure?camera=../../etc/passwd", server.url), &photo);
    assert_eq!(status, 400, "no request names a file: {v}");
    // A 40 MB body: refused from its Content-Length, before it is read (so the
    // client must read the answer while it would still be sending).
    let head = raw_request(
        &server.url,
        "POST /v1/measure HTTP/1.1",
        &[("Content-Length", "41943040")],
    );
    assert!(head.starts_with("HTTP/1.1 413"), "{head}");
    assert!(head.contains("too_large"), "{head}");
    let mut r = agent().get(&format!("{}/v1/nothing", server.url)).call().unwrap();
    assert_eq!(r.status().as_u16(), 404);
    assert_eq!(r.body_mut().read_json::<Value>().unwrap()["error"], "not_found");
    // No live source: the stream endpoints say so.
    let r = agent().get(&format!("{}/v1/events", server.url)).call().unwrap();
    assert_eq!(r.status().as_u16(), 503);

    // A flood: one worker, one waiting place, sixteen at once. Some are answered,
    // the rest are told to come back; nothing else fails.
    let url = format!("{}/v1/measure", server.url);
    let answers: Vec<(u16, Option<String>)> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..16)
            .map(|_| {
                s.spawn(|| {
                    let (status, _, retry) = post(&url, &photo);
                    (status, retry)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let ok = answers.iter().filter(|a| a.0 == 200).count();
    let busy: Vec<_> = answers.iter().filter(|a| a.0 == 503).collect();
    assert!(ok >= 1 && !busy.is_empty(), "{answers:?}");
    assert_eq!(ok + busy.len(), 16, "{answers:?}");
    assert!(
        busy.iter().all(|a| a.1.as_deref() == Some("1")),
        "Retry-After: {answers:?}"
    );
}

#[test]
fn a_token_is_required_when_set_and_off_loopback_the_server_refuses_to_start_without_one() {
    let server = start(&[], Some("s3cret"));
    let photo = std::fs::read(fixture("udacity/test1.jpg")).unwrap();
    let url = format!("{}/v1/measure", server.url);
    // Refused before the body is read: a small body, so that the client has sent
    // all of it when the answer comes (a large one may meet a closed connection).
    let (status, v, _) = post(&url, b"x");
    assert_eq!((status, v["error"].as_str()), (401, Some("unauthorized")));
    let mut r = agent()
        .post(&url)
        .header("Authorization", "Bearer wrong")
        .send(&b"x"[..])
        .unwrap();
    assert_eq!(r.status().as_u16(), 401);
    let _ = r.body_mut().read_to_string();
    let r = agent()
        .post(&url)
        .header("Authorization", "Bearer s3cret")
        .send(&photo[..])
        .unwrap();
    assert_eq!(r.status().as_u16(), 200);

    let o = Command::new(env!("CARGO_BIN_EXE_monorange"))
        .args(["serve", "--bind", "0.0.0.0:0"])
        .env_remove("MONORANGE_TOKEN")
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("MONORANGE_TOKEN") && err.contains("0.0.0.0"), "{err}");
}

#[test]
fn the_event_stream_delivers_frame_records_and_the_video_stream_jpegs() {
    let server = start(&["--source", &fixture("udacity/test_video.mp4"), "--loop"], None);
    let mut r = agent().get(&format!("{}/v1/events", server.url)).call().unwrap();
    assert_eq!(r.status().as_u16(), 200);
    let mut lines = BufReader::new(r.body_mut().as_reader()).lines();
    let mut records = Vec::new();
    while records.len() < 5 {
        let line = lines.next().unwrap().unwrap();
        if let Some(data) = line.strip_prefix("data: ") {
            let v: Value = serde_json::from_str(data).unwrap();
            if v.get("frame").is_some() {
                records.push(v);
            }
        }
    }
    for v in &records {
        assert!(v["source"].as_str().unwrap().ends_with("test_video.mp4"));
        assert!(
            v["objects"]
                .as_array()
                .unwrap()
                .iter()
                .any(|o| o["distance_m"].is_number()),
            "{v}"
        );
        assert!(v["objects"][0].get("track_id").is_some());
    }
    let mut r = agent().get(&format!("{}/v1/video.mjpg", server.url)).call().unwrap();
    assert!(r.headers()["content-type"]
        .to_str()
        .unwrap()
        .starts_with("multipart/x-mixed-replace"));
    let mut head = vec![0u8; 4096];
    let mut reader = r.body_mut().as_reader();
    let mut got = 0;
    while got < head.len() {
        got += reader.read(&mut head[got..]).unwrap();
    }
    let at = head
        .windows(2)
        .position(|w| w == [0xFF, 0xD8])
        .expect("a JPEG in the stream");
    assert!(String::from_utf8_lossy(&head[..at]).contains("Content-Type: image/jpeg"));
}

/// Sends a request's head (no body) and returns what the server answers.
#[test]
fn a_looped_live_source_is_recorded_pass_after_pass_and_closed_on_shutdown() {
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("live.mcap");
    let mut server = start(
        &[
            "--source",
            &fixture("udacity/test_video.mp4"),
            "--loop",
            "--mcap",
            mcap.to_str().unwrap(),
        ],
        None,
    );
    // Watch the events until the clip has started again and gone on a little.
    let mut r = agent().get(&format!("{}/v1/events", server.url)).call().unwrap();
    let mut lines = BufReader::new(r.body_mut().as_reader()).lines();
    let (mut last, mut second_pass) = (None, 0);
    while second_pass < 5 {
        let line = lines.next().unwrap().unwrap();
        let Some(frame) = line
            .strip_prefix("data: ")
            .and_then(|d| serde_json::from_str::<Value>(d).ok())
            .and_then(|v| v["frame"].as_u64())
        else {
            continue;
        };
        if second_pass > 0 || last.is_some_and(|l| frame < l) {
            second_pass += 1;
        }
        last = Some(frame);
    }
    server.signal("TERM");
    assert!(server.wait_exit(Duration::from_secs(20)).is_some_and(|s| s.success()));

    let bytes = std::fs::read(&mcap).unwrap();
    let mut frames = Vec::new();
    for m in mcap::MessageStream::new(&bytes).expect("a closed MCAP file") {
        let m = m.expect("every message reads");
        if m.channel.topic == "/monorange/frame" {
            let v: Value = serde_json::from_slice(&m.data).unwrap();
            frames.push((m.log_time, v["frame"].as_u64().unwrap()));
        }
    }
    let restart = frames.windows(2).position(|w| w[1].1 < w[0].1).expect("a second pass") + 1;
    // A live source drops the frames the pipeline cannot keep up with: fewer than 38 a pass.
    assert!(
        restart >= 5 && frames.len() >= restart + 5,
        "{restart} of {}",
        frames.len()
    );
    assert!(frames.windows(2).all(|w| w[0].0 <= w[1].0), "time never goes back");
    assert!(
        frames[restart].0 >= frames[restart - 1].0 + 1_000_000_000,
        "the next pass comes after the last"
    );
}

#[test]
fn a_recording_needs_a_live_source() {
    let o = monorange(&["serve", "--bind", "127.0.0.1:0", "--mcap", "x.mcap"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--mcap x.mcap") && err.contains("--source"), "{err}");
}

fn raw_request(url: &str, line: &str, headers: &[(&str, &str)]) -> String {
    use std::io::Write;
    let addr = url.trim_start_matches("http://");
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    let mut req = format!("{line}\r\nHost: {addr}\r\n");
    for (k, v) in headers {
        req.push_str(&format!("{k}: {v}\r\n"));
    }
    req.push_str("\r\n");
    s.write_all(req.as_bytes()).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    let mut out = vec![0u8; 4096];
    let n = s.read(&mut out).unwrap_or(0);
    String::from_utf8_lossy(&out[..n]).into_owned()
}

/// A DevTools protocol session with one page.
struct Browser {
    child: Child,
    page: tungstenite::WebSocket<std::net::TcpStream>,
    next_id: u64,
    _profile: tempfile::TempDir,
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Browser {
    fn open(url: &str) -> Browser {
        let profile = tempfile::tempdir().unwrap();
        let mut child = Command::new("chromium")
            .args([
                "--headless=new",
                "--no-sandbox",
                "--disable-gpu",
                "--remote-debugging-port=0",
            ])
            .arg("--window-size=1400,1000")
            .arg(format!("--user-data-dir={}", profile.path().display()))
            .arg("about:blank")
            .stderr(Stdio::piped())
            .spawn()
            .expect("chromium runs (scripts/setup installs Debian's chromium)");
        let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
        let port = loop {
            let line = lines.next().expect("chromium says where DevTools listens").unwrap();
            if let Some(rest) = line.strip_prefix("DevTools listening on ws://127.0.0.1:") {
                break rest.split('/').next().unwrap().to_string();
            }
        };
        std::thread::spawn(move || for _ in lines {});
        let target: Value = agent()
            .put(&format!("http://127.0.0.1:{port}/json/new?{url}"))
            .send_empty()
            .unwrap()
            .body_mut()
            .read_json()
            .unwrap();
        let ws = target["webSocketDebuggerUrl"].as_str().unwrap();
        let stream = std::net::TcpStream::connect(format!("127.0.0.1:{port}")).unwrap();
        let (page, _) = tungstenite::client(ws, stream).unwrap();
        Browser {
            child,
            page,
            next_id: 1,
            _profile: profile,
        }
    }

    fn call(&mut self, method: &str, params: Value) -> Value {
        let id = self.next_id;
        self.next_id += 1;
        let msg = serde_json::json!({"id": id, "method": method, "params": params});
        self.page.send(tungstenite::Message::text(msg.to_string())).unwrap();
        loop {
            let reply = self.page.read().unwrap();
            let Ok(text) = reply.to_text() else { continue };
            let v: Value = serde_json::from_str(text).unwrap_or(Value::Null);
            if v["id"] == id {
                return v["result"].clone();
            }
        }
    }

    fn eval(&mut self, js: &str) -> Value {
        let r = self.call(
            "Runtime.evaluate",
            serde_json::json!({"expression": js, "returnByValue": true}),
        );
        r["result"]["value"].clone()
    }
}

/// Without a token, and with one as a server off loopback has: the page is opened
/// once as `/?token=...` (a token with the characters a URL must escape), signs in
/// with a cookie, drops the token from the address bar, and its files and streams
/// all load. One after the other: two browsers and two live pipelines at once on
/// two cores would starve both pages.
#[test]
fn the_dashboard_in_a_real_browser_lists_objects_with_distances_and_charts_them_with_or_without_a_token() {
    let (_server, mut browser) = dashboard_in_a_browser(None, "dashboard.png");
    // A laptop's width and a phone's: nothing scrolls sideways, no column of the
    // objects table, no header item, chart or label is cut off.
    fits_at(&mut browser, 1280, 720, "dashboard");
    fits_at(&mut browser, 390, 844, "dashboard");
    dashboard_in_a_browser(Some("a+b/c=d"), "dashboard-token.png");
}

/// The dashboard in a window of `width` x `height`: it must fit, within a bound on
/// the wait for the page to lay itself out again; a screenshot is kept.
fn fits_at(browser: &mut Browser, width: u32, height: u32, shot_prefix: &str) {
    browser.call(
        "Emulation.setDeviceMetricsOverride",
        serde_json::json!({"width": width, "height": height, "deviceScaleFactor": 1, "mobile": width < 600}),
    );
    let probe = r#"JSON.stringify({
        scroll: document.documentElement.scrollWidth,
        inner: window.innerWidth,
        rows: document.querySelectorAll('#objects tr.object').length,
        clipped: Number(document.getElementById('birdseye').dataset.clippedLabels || 0),
        cut: [...document.querySelectorAll('header > *, #objects th, #objects td, canvas, #video, .charts > div, #clips .clip, #clip-player')]
            .filter(e => { const r = e.getBoundingClientRect(); return r.width > 0 && (r.right > window.innerWidth + 0.5 || r.left < -0.5); })
            .map(e => e.id || (e.tagName + ' ' + e.textContent.slice(0, 24)))
    })"#;
    let started = Instant::now();
    let state: Value = loop {
        let v: Value = serde_json::from_str(browser.eval(probe).as_str().unwrap_or("{}")).unwrap();
        let fits = v["inner"].as_u64() == Some(u64::from(width))
            && v["scroll"].as_u64() <= v["inner"].as_u64()
            && v["cut"].as_array().is_some_and(|c| c.is_empty())
            && v["rows"].as_u64() >= Some(1)
            && v["clipped"] == 0;
        if fits || started.elapsed() > Duration::from_secs(20) {
            break v;
        }
        std::thread::sleep(Duration::from_millis(250));
    };
    assert_eq!(state["inner"].as_u64(), Some(u64::from(width)), "{state}");
    assert!(
        state["scroll"].as_u64() <= state["inner"].as_u64(),
        "scrolls sideways at {width} px: {state}"
    );
    assert_eq!(state["cut"], serde_json::json!([]), "cut off at {width} px: {state}");
    assert_eq!(state["clipped"], 0, "bird's-eye labels cut off at {width} px: {state}");
    let shot = browser.call("Page.captureScreenshot", serde_json::json!({"format": "png"}));
    let artefacts = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("artefacts");
    std::fs::create_dir_all(&artefacts).unwrap();
    std::fs::write(
        artefacts.join(format!("{shot_prefix}-{width}.png")),
        base64_decode(shot["data"].as_str().unwrap()),
    )
    .unwrap();
}

/// The live dashboard of a server with a looped source, filled in a real browser:
/// the server and the browser, still open.
fn dashboard_in_a_browser(token: Option<&str>, shot_name: &str) -> (Server, Browser) {
    let camera = fixture("udacity/test_video.camera.toml");
    let server = start(
        &[
            "--source",
            &fixture("udacity/test_video.mp4"),
            "--loop",
            "--camera",
            &camera,
        ],
        token,
    );
    let page = match token {
        Some(t) => format!(
            "{}/?token={}",
            server.url,
            t.replace('+', "%2B").replace('/', "%2F").replace('=', "%3D")
        ),
        None => format!("{}/", server.url),
    };
    // Navigated to, not opened by URL: the DevTools endpoint would decode the
    // token's escapes on the way.
    let mut browser = Browser::open("about:blank");
    browser.call("Page.navigate", serde_json::json!({ "url": page }));
    let probe = r#"JSON.stringify({
        rows: document.querySelectorAll('#objects tr.object').length,
        distances: [...document.querySelectorAll('#objects tr.object td:nth-child(4)')].map(t => t.textContent),
        lane: document.getElementById('lane').textContent,
        points: Number(document.getElementById('distance-chart').dataset.points || 0),
        paths: document.querySelectorAll('#distance-chart canvas').length,
        status: document.getElementById('status').textContent,
        fps: document.getElementById('fps').textContent,
        video: document.getElementById('video').naturalWidth,
        address: location.href,
        footprints: Number(document.getElementById('birdseye').dataset.footprints || 0),
        headway: document.getElementById('headway') !== null,
        alert: document.getElementById('alert') !== null,
        mute: document.getElementById('mute').textContent,
        speed: document.getElementById('speed').textContent,
        closing: [...document.querySelectorAll('#objects tr.object td:nth-child(5)')].map(t => t.textContent)
    })"#;
    let started = Instant::now();
    let state: Value = loop {
        let v: Value = serde_json::from_str(browser.eval(probe).as_str().unwrap_or("{}")).unwrap();
        let ready = v["rows"].as_u64() >= Some(1)
            && v["points"].as_u64() >= Some(20)
            && v["footprints"].as_u64() >= Some(1)
            && v["speed"].as_str().is_some_and(|s| !s.starts_with('–'))
            && v["video"].as_u64() > Some(0)
            && v["fps"]
                .as_str()
                .is_some_and(|f| f.contains("FPS") && !f.starts_with('–'));
        // A bound on a wait, not a timing assertion: a page that never fills fails.
        if ready || started.elapsed() > Duration::from_secs(60) {
            break v;
        }
        std::thread::sleep(Duration::from_millis(250));
    };
    assert!(state["rows"].as_u64() >= Some(1), "{state}");
    assert!(
        state["distances"]
            .as_array()
            .unwrap()
            .iter()
            .all(|d| d.as_str().unwrap().ends_with(" m")),
        "{state}"
    );
    assert!(state["points"].as_u64() >= Some(20), "the chart has points: {state}");
    // The driver display: the road from above with the tracked objects on it, the
    // headway figure and the alert banner in place, speeds in km/h (our own from
    // the clip's lane dashes), sound waiting for the first click.
    assert!(state["footprints"].as_u64() >= Some(1), "{state}");
    assert!(state["headway"] == true && state["alert"] == true, "{state}");
    assert!(state["speed"].as_str().unwrap().ends_with(" km/h"), "{state}");
    assert!(
        state["closing"]
            .as_array()
            .unwrap()
            .iter()
            .all(|c| c == "–" || c.as_str().unwrap().ends_with(" km/h")),
        "{state}"
    );
    assert!(state["mute"].as_str().unwrap().contains("click to enable"), "{state}");
    // The clip's camera has a height: our lane is found and its width shown.
    let lane = state["lane"].as_str().unwrap();
    assert!(lane.starts_with("lane ") && lane.contains(" m, "), "{state}");
    assert!(state["paths"].as_u64() >= Some(1), "{state}");
    assert_eq!(state["status"], "live", "{state}");
    assert!(state["video"].as_u64() > Some(0), "the annotated video shows: {state}");
    assert!(
        !state["address"].as_str().unwrap().contains("token"),
        "the token leaves the address bar: {state}"
    );
    let shot = browser.call("Page.captureScreenshot", serde_json::json!({"format": "png"}));
    let png = base64_decode(shot["data"].as_str().unwrap());
    assert!(png.starts_with(b"\x89PNG"));
    let artefacts = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("artefacts");
    std::fs::create_dir_all(&artefacts).unwrap();
    std::fs::write(artefacts.join(shot_name), &png).unwrap();
    (server, browser)
}

fn base64_decode(text: &str) -> Vec<u8> {
    use base64::Engine;
    base64::engine::general_purpose::STANDARD.decode(text).unwrap()
}
