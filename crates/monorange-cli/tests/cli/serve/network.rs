//! `monorange serve` off a quiet loopback: browsers with a token, hostile and
//! careless clients, signals from a supervisor, a source that goes away.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use serde_json::Value;

use super::{agent, post, start, Server};
use crate::common::fixture;

/// Sends `head` (and `body`) on a fresh connection; the answer's first bytes, or
/// what the connection said instead.
fn exchange(server: &Server, head: &str, body: &[u8]) -> String {
    let mut s = TcpStream::connect(server.addr()).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    s.write_all(head.as_bytes()).unwrap();
    s.write_all(body).unwrap();
    let mut out = vec![0u8; 8192];
    let n = s.read(&mut out).unwrap_or(0);
    String::from_utf8_lossy(&out[..n]).into_owned()
}

/// A `POST` of `body` with the extra header lines `headers` (each ending in CRLF).
fn post_raw(server: &Server, path: &str, headers: &str, body: &[u8]) -> String {
    let host = server.addr().to_string();
    exchange(
        server,
        &format!(
            "POST {path} HTTP/1.1\r\nHost: {host}\r\n{headers}Content-Length: {}\r\nConnection: close\r\n\r\n",
            body.len()
        ),
        body,
    )
}

fn get_head(server: &Server, path: &str, headers: &str) -> String {
    let host = server.addr().to_string();
    exchange(
        server,
        &format!("GET {path} HTTP/1.1\r\nHost: {host}\r\n{headers}Connection: close\r\n\r\n"),
        b"",
    )
}

/// Waits for `ok` on the server's health, up to `limit` (a bound, not a timing claim).
pub(super) fn wait_for_health(server: &Server, limit: Duration, ok: impl Fn(&Value) -> bool) -> Value {
    let t0 = Instant::now();
    loop {
        let h = server.health();
        if ok(&h) || t0.elapsed() > limit {
            return h;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn a_token_reaches_every_route_by_bearer_in_any_case_by_cookie_or_percent_encoded_query() {
    let server = start(&[], Some("a+b/c=d"));
    let url = &server.url;
    let status = |path: &str, auth: Option<&str>| {
        let mut req = agent().get(&format!("{url}{path}"));
        if let Some(a) = auth {
            req = req.header("Authorization", a);
        }
        req.call().unwrap().status().as_u16()
    };
    assert_eq!(status("/healthz", None), 401);
    assert_eq!(status("/healthz", Some("Bearer a+b/c=d")), 200);
    assert_eq!(
        status("/healthz", Some("bearer a+b/c=d")),
        200,
        "the scheme is case-insensitive"
    );
    assert_eq!(status("/healthz", Some("BEARER a+b/c=d")), 200);
    assert_eq!(status("/healthz", Some("Bearer a+b/c=x")), 401);
    // A browser: the dashboard opened with the (percent-encoded) token gives a
    // cookie and sends it on without the token.
    let answer = get_head(&server, "/?token=a%2Bb%2Fc%3Dd", "");
    assert!(answer.starts_with("HTTP/1.1 303"), "{answer}");
    let lower = answer.to_ascii_lowercase();
    assert!(lower.contains("location: /\r\n"), "{answer}");
    let cookie = answer
        .lines()
        .find_map(|l| {
            l.strip_prefix("set-cookie: ")
                .or_else(|| l.strip_prefix("Set-Cookie: "))
        })
        .expect("a session cookie")
        .to_string();
    assert!(
        cookie.contains("HttpOnly") && cookie.contains("SameSite=Strict"),
        "{cookie}"
    );
    let pair = cookie.split(';').next().unwrap();
    for asset in ["/", "/app.js", "/style.css", "/uPlot.iife.min.js", "/healthz"] {
        let with = get_head(&server, asset, &format!("Cookie: {pair}\r\n"));
        assert!(with.starts_with("HTTP/1.1 200"), "{asset} with the cookie: {with}");
        let without = get_head(&server, asset, "");
        assert!(without.starts_with("HTTP/1.1 401"), "{asset} without: {without}");
    }
    // Unsigned, the page is a login form, which signs in by POST.
    assert!(get_head(&server, "/", "").contains("<form"));
    let form_type = "Content-Type: application/x-www-form-urlencoded\r\n";
    let answer = post_raw(&server, "/login", form_type, b"token=a%2Bb%2Fc%3Dd");
    assert!(
        answer.starts_with("HTTP/1.1 303") && answer.contains("monorange_session="),
        "{answer}"
    );
    // The liveness probe is open and says nothing else.
    let mut r = agent().get(&format!("{url}/livez")).call().unwrap();
    assert_eq!(
        (r.status().as_u16(), r.body_mut().read_to_string().unwrap()),
        (200, "ok".into())
    );
}

#[test]
fn half_sent_requests_and_idle_connections_are_cut_after_the_header_timeout() {
    let server = start(&["--header-timeout-s", "1"], None);
    let mut s = TcpStream::connect(server.addr()).unwrap();
    s.write_all(b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n").unwrap(); // never finished
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let t0 = Instant::now();
    let mut buf = [0u8; 512];
    let n = s.read(&mut buf);
    assert!(
        n.is_ok() && t0.elapsed() < Duration::from_secs(9),
        "a half-sent request is closed by the server, not held: {n:?} after {:?}",
        t0.elapsed()
    );
    // A kept-alive connection that goes quiet after its answer is closed too.
    let mut s = TcpStream::connect(server.addr()).unwrap();
    s.write_all(b"GET /livez HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n").unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let n = s.read(&mut buf).unwrap();
    assert!(String::from_utf8_lossy(&buf[..n]).starts_with("HTTP/1.1 200"));
    let t0 = Instant::now();
    let rest = s.read(&mut buf);
    assert!(
        matches!(rest, Ok(0)) && t0.elapsed() < Duration::from_secs(9),
        "an idle connection is closed: {rest:?} after {:?}",
        t0.elapsed()
    );
}

#[test]
fn sigterm_answers_the_request_in_flight_then_exits_0() {
    let mut server = start(&[], None);
    let photo = std::fs::read(fixture("udacity/test1.jpg")).unwrap();
    let mut s = TcpStream::connect(server.addr()).unwrap();
    let head = format!(
        "POST /v1/measure HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: {}\r\nConnection: close\r\n\r\n",
        photo.len()
    );
    s.write_all(head.as_bytes()).unwrap();
    let half = photo.len() / 2;
    s.write_all(&photo[..half]).unwrap();
    std::thread::sleep(Duration::from_millis(300));
    server.signal("TERM");
    std::thread::sleep(Duration::from_millis(300));
    assert!(
        server.wait_exit(Duration::ZERO).is_none(),
        "still finishing the request"
    );
    s.write_all(&photo[half..]).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
    let mut answer = String::new();
    s.read_to_string(&mut answer).unwrap();
    assert!(answer.starts_with("HTTP/1.1 200"), "{answer}");
    assert!(answer.contains("\"distance_m\""), "{answer}");
    let status = server.wait_exit(Duration::from_secs(30)).expect("it exits");
    assert_eq!(status.code(), Some(0), "{:?}", server.log.lock().unwrap());
}

#[test]
fn sigint_with_open_streams_ends_them_with_a_last_status_and_exits_0() {
    // Full-range 4:2:0 needs a conversion, so the ffmpeg program decodes it (8-bit
    // limited-range video is decoded inside the process): its process must not
    // outlive the server.
    let dir = tempfile::tempdir().unwrap();
    let full_range = dir.path().join("full_range.mp4");
    let made = std::process::Command::new("ffmpeg")
        .args(["-v", "error", "-i", &fixture("udacity/test_video.mp4")])
        .args(["-pix_fmt", "yuvj420p", "-c:v", "libx264", "-preset", "ultrafast"])
        .arg(&full_range)
        .status()
        .unwrap();
    assert!(made.success());
    let mut server = start(&["--source", full_range.to_str().unwrap(), "--loop"], None);
    let mut events = agent().get(&format!("{}/v1/events", server.url)).call().unwrap();
    let mut video = agent().get(&format!("{}/v1/video.mjpg", server.url)).call().unwrap();
    let mut lines = BufReader::new(events.body_mut().as_reader()).lines();
    let first_frame = lines.by_ref().map_while(Result::ok).find(|l| l == "event: frame");
    assert!(first_frame.is_some());
    let mut jpeg = [0u8; 1024];
    video.body_mut().as_reader().read_exact(&mut jpeg).unwrap();
    // Between two plays of the loop there is a moment with no decoder: wait one out.
    let t0 = Instant::now();
    let decoders = loop {
        let found = children_named(server.child.id(), "ffmpeg");
        if !found.is_empty() || t0.elapsed() > Duration::from_secs(20) {
            break found;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(!decoders.is_empty(), "the live source decodes through ffmpeg");
    server.signal("INT");
    let rest: Vec<String> = lines.map_while(Result::ok).collect(); // ends when the stream does
    let last_status = rest
        .iter()
        .rev()
        .find_map(|l| l.strip_prefix("data: ").filter(|d| d.contains("\"state\"")))
        .unwrap_or_default();
    assert!(
        last_status.contains("\"stopped\""),
        "the stream's last word: {last_status}"
    );
    let status = server
        .wait_exit(Duration::from_secs(30))
        .expect("it exits with streams open");
    assert_eq!(status.code(), Some(0));
    let left: Vec<_> = decoders
        .iter()
        .filter(|pid| std::path::Path::new(&format!("/proc/{pid}")).exists())
        .collect();
    assert!(left.is_empty(), "ffmpeg {left:?} outlived the server");
}

/// The processes whose parent is `parent` and whose name is `name`.
fn children_named(parent: u32, name: &str) -> Vec<u32> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
            continue;
        };
        // "PID (NAME) STATE PPID ..."
        let Some((head, rest)) = stat.rsplit_once(')') else {
            continue;
        };
        let ppid = rest.split_whitespace().nth(1).and_then(|p| p.parse::<u32>().ok());
        if ppid == Some(parent) && head.ends_with(&format!("({name}")) {
            out.push(pid);
        }
    }
    out
}

#[test]
fn a_vanished_loop_source_backs_off_says_so_and_resumes_when_it_returns() {
    let dir = tempfile::tempdir().unwrap();
    let video = dir.path().join("drive.mp4");
    std::fs::copy(fixture("udacity/test_video.mp4"), &video).unwrap();
    let server = start(&["--source", video.to_str().unwrap(), "--loop"], None);
    let live = wait_for_health(&server, Duration::from_secs(30), |h| h["live_source"] == true);
    assert_eq!(live["source"]["state"], "live", "{live}");
    std::fs::rename(&video, dir.path().join("elsewhere.mp4")).unwrap();
    let down = wait_for_health(&server, Duration::from_secs(30), |h| h["source"]["state"] == "retrying");
    assert_eq!(down["source"]["state"], "retrying", "{down}");
    assert_eq!(down["status"], "degraded");
    assert_eq!(down["live_source"], false);
    let error = down["source"]["error"].as_str().unwrap();
    assert!(
        error.contains("drive.mp4") && !error.contains(dir.path().to_str().unwrap()),
        "names the source, not where it is: {error}"
    );
    // Backing off: 1 s, 2 s, 4 s between tries; without it, a dozen a second.
    let before = server.log_lines("live source");
    std::thread::sleep(Duration::from_secs(4));
    let tries = server.log_lines("live source") - before;
    assert!(tries <= 3, "{tries} tries in 4 s");
    std::fs::rename(dir.path().join("elsewhere.mp4"), &video).unwrap();
    let back = wait_for_health(&server, Duration::from_secs(40), |h| h["live_source"] == true);
    assert_eq!(
        (back["source"]["state"].as_str(), back["status"].as_str()),
        (Some("live"), Some("ok")),
        "{back}"
    );
}

#[test]
fn a_foreign_host_and_a_cross_origin_post_are_refused_and_answers_carry_browser_headers() {
    let cameras = tempfile::tempdir().unwrap();
    std::fs::write(cameras.path().join("broken.toml"), "fx = -1\n").unwrap();
    let server = start(&["--camera-dir", cameras.path().to_str().unwrap()], None);
    let rebinding = exchange(
        &server,
        "GET /v1/events HTTP/1.1\r\nHost: attacker.example:8080\r\nConnection: close\r\n\r\n",
        b"",
    );
    assert!(rebinding.starts_with("HTTP/1.1 421"), "{rebinding}");
    let host = server.addr().to_string();
    let body = b"not an image, sent as a simple cross-site form";
    let cross = post_raw(
        &server,
        "/v1/measure",
        "Origin: http://attacker.example\r\nContent-Type: text/plain\r\n",
        body,
    );
    assert!(
        cross.starts_with("HTTP/1.1 403") && cross.contains("cross_origin"),
        "{cross}"
    );
    let same = post_raw(&server, "/v1/measure", &format!("Origin: http://{host}\r\n"), body);
    assert!(
        same.starts_with("HTTP/1.1 400") && same.contains("not_an_image"),
        "{same}"
    );
    let page = get_head(&server, "/", "").to_ascii_lowercase();
    assert!(page.contains("x-content-type-options: nosniff"), "{page}");
    assert!(page.contains("content-security-policy: default-src 'none'"), "{page}");
    assert!(page.contains("referrer-policy: no-referrer"), "{page}");
    let photo = std::fs::read(fixture("udacity/test1.jpg")).unwrap();
    let (status, v, _) = post(&format!("{}/v1/measure?camera=broken", server.url), &photo);
    assert_eq!(status, 400, "{v}");
    let detail = v["detail"].as_str().unwrap();
    assert!(
        detail.contains("broken.toml") && !detail.contains(cameras.path().to_str().unwrap()),
        "no server path in an error: {detail}"
    );
}

/// A BMP header that declares `w` x `h` pixels, 24-bit, and no pixels after it.
fn bmp_header(w: u32, h: u32) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(b"BM");
    b.extend_from_slice(&(54 + w * h * 3).to_le_bytes());
    b.extend_from_slice(&[0; 4]);
    b.extend_from_slice(&54u32.to_le_bytes());
    b.extend_from_slice(&40u32.to_le_bytes());
    b.extend_from_slice(&w.to_le_bytes());
    b.extend_from_slice(&h.to_le_bytes());
    b.extend_from_slice(&1u16.to_le_bytes());
    b.extend_from_slice(&24u16.to_le_bytes());
    b.extend_from_slice(&[0; 24]);
    b.extend_from_slice(&[0; 64]);
    b
}

#[test]
fn a_pixel_bomb_is_refused_from_its_header() {
    let server = start(&[], None);
    // 16000 x 16000 at 3 bytes is 768 MB: under the 800 MiB decode bound, over 40 MP.
    let (status, v, _) = post(&format!("{}/v1/measure", server.url), &bmp_header(16000, 16000));
    assert_eq!(status, 400, "{v}");
    let detail = v["detail"].as_str().unwrap();
    assert!(
        detail.contains("16000x16000") && detail.contains("40000000 pixels"),
        "{detail}"
    );
}

#[test]
fn stream_clients_beyond_the_cap_get_503() {
    let server = start(
        &[
            "--source",
            &fixture("udacity/test_video.mp4"),
            "--loop",
            "--max-stream-clients",
            "2",
        ],
        None,
    );
    let open = |path: &str| agent().get(&format!("{}{path}", server.url)).call().unwrap();
    let a = open("/v1/events");
    let b = open("/v1/events");
    assert_eq!((a.status().as_u16(), b.status().as_u16()), (200, 200));
    let mut c = open("/v1/events");
    assert_eq!(c.status().as_u16(), 503);
    assert_eq!(c.body_mut().read_json::<Value>().unwrap()["error"], "too_many_streams");
    let v = open("/v1/video.mjpg");
    assert_eq!(v.status().as_u16(), 200, "each stream has its own places");
    drop(a);
    // The place comes back once the server notices the client has gone (its next write).
    let t0 = Instant::now();
    let reopened = loop {
        let r = open("/v1/events");
        if r.status().as_u16() == 200 || t0.elapsed() > Duration::from_secs(20) {
            break r.status().as_u16();
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    assert_eq!(reopened, 200);
}

#[test]
fn abandoned_requests_are_not_worked_off() {
    let server = start(&["--workers", "1", "--queue", "8"], None);
    let photo = std::fs::read(fixture("udacity/test1.jpg")).unwrap();
    let head = format!(
        "POST /v1/measure HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: {}\r\n\r\n",
        photo.len()
    );
    let clients: Vec<TcpStream> = (0..8)
        .map(|_| {
            let mut s = TcpStream::connect(server.addr()).unwrap();
            s.write_all(head.as_bytes()).unwrap();
            s.write_all(&photo).unwrap();
            s
        })
        .collect();
    // They give up waiting, as a client with a timeout does: the server has their
    // requests queued when they hang up. (A client that closes in the same breath as
    // its last byte is read as one that half-closed and still waits: it is answered.)
    std::thread::sleep(Duration::from_millis(300));
    drop(clients);
    std::thread::sleep(Duration::from_millis(300));
    let (status, v, _) = post(&format!("{}/v1/measure", server.url), &photo);
    assert_eq!(status, 200, "{v}");
    let h = server.health();
    let abandoned = h["workers"]["abandoned_requests"].as_u64().unwrap();
    assert!(abandoned >= 4, "most of the eight were dropped unmeasured: {h}");
}

#[test]
fn many_simultaneous_large_uploads_stay_in_bounded_memory() {
    let server = start(&["--workers", "1", "--queue", "2"], None);
    let photo = std::fs::read(fixture("udacity/test1.jpg")).unwrap();
    let (status, _, _) = post(&format!("{}/v1/measure", server.url), &photo); // warm
    assert_eq!(status, 200);
    let before = server.peak_rss_mb();
    let upload = vec![0x5au8; 20 << 20];
    let url = format!("{}/v1/measure", server.url);
    let answers: Vec<u16> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..64)
            .map(|_| {
                s.spawn(|| match agent().post(&url).send(&upload[..]) {
                    Ok(r) => r.status().as_u16(),
                    Err(_) => 0, // refused before its body was read: the connection closes
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let grown = server.peak_rss_mb() - before;
    assert!(
        answers.iter().all(|s| [0, 400, 503].contains(s)),
        "only refusals: {answers:?}"
    );
    assert!(answers.contains(&400), "some were admitted and read: {answers:?}");
    // Admitted at most queue + worker bodies (3 x 20 MB) at a time, one copy each.
    assert!(grown < 200.0, "peak memory grew {grown:.0} MiB for 64 x 20 MB uploads");
}

#[test]
fn a_source_that_is_not_there_is_refused_before_the_models_load() {
    let missing = "/nonexistent/drive.mp4";
    // With no model to load either, the first error says which came first.
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_monorange"))
        .args(["serve", "--bind", "127.0.0.1:0", "--source", missing])
        .env("MONORANGE_MODEL", "/nonexistent/model.onnx")
        .output()
        .unwrap();
    crate::common::assert_clear_failure(&o, missing);
}

#[test]
fn uploads_still_trickling_in_keep_no_complete_one_out_of_the_queue() {
    let server = start(&["--workers", "1", "--queue", "2", "--body-timeout-s", "60"], None);
    let host = server.addr().to_string();
    // Two uploads that send their body a byte at a time, as many as the queue holds.
    let trickles: Vec<TcpStream> = (0..2)
        .map(|_| {
            let mut s = TcpStream::connect(server.addr()).unwrap();
            let head = format!("POST /v1/measure HTTP/1.1\r\nHost: {host}\r\nContent-Length: 88\r\n\r\n");
            s.write_all(head.as_bytes()).unwrap();
            s.write_all(b"\x89").unwrap();
            s
        })
        .collect();
    std::thread::sleep(Duration::from_millis(500));
    let photo = std::fs::read(fixture("udacity/test1.jpg")).unwrap();
    let (status, v, _) = post(&format!("{}/v1/measure", server.url), &photo);
    assert_eq!(status, 200, "a complete upload is measured: {v}");
    drop(trickles);
}

#[test]
fn what_one_client_posts_never_moves_the_camera_another_is_measured_with() {
    // With no camera file, the camera is estimated from the road and the traffic
    // each frame shows, and those estimates are kept frame after frame.
    let server = start(&[], None);
    let url = format!("{}/v1/measure", server.url);
    let distances = |v: &Value| -> Vec<f64> {
        v["objects"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|o| o["distance_m"].as_f64())
            .collect()
    };
    let theirs = std::fs::read(fixture("udacity/test1.jpg")).unwrap();
    let (status, before, _) = post(&url, &theirs);
    assert_eq!(status, 200, "{before}");
    assert!(!distances(&before).is_empty());
    // Another client posts other traffic (the photo mirrored, cropped), over and over.
    let photo = image::open(fixture("udacity/test1.jpg")).unwrap();
    let mirrored = image::imageops::flip_horizontal(&photo.to_rgb8());
    let cropped = image::imageops::crop_imm(&mirrored, 0, 40, mirrored.width(), mirrored.height() - 40).to_image();
    let mut other = Vec::new();
    cropped
        .write_to(&mut std::io::Cursor::new(&mut other), image::ImageFormat::Png)
        .unwrap();
    for _ in 0..20 {
        assert_eq!(post(&url, &other).0, 200);
    }
    let (_, after, _) = post(&url, &theirs);
    assert_eq!(distances(&after), distances(&before));
    assert_eq!(after["camera_estimate"], before["camera_estimate"]);
}
