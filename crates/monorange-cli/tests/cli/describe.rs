//! `monorange describe` and `run --describe-every` against a loopback HTTP server that
//! speaks the Ollama and OpenAI wire formats (the one fake: no model runs here).

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use serde_json::Value;

use super::common::{assert_clear_failure, fixture, json_lines, monorange, stderr};

#[derive(Clone)]
enum Reply {
    OllamaJson(&'static str),
    OllamaStream(Vec<&'static str>),
    OpenAiJson(&'static str),
    OpenAiStream(Vec<&'static str>),
    Status500,
    Malformed,
    /// Holds the request unanswered until the client hangs up (or a minute passes,
    /// then answers "late").
    Hang,
}

struct Server {
    url: String,
    /// (request line, body) of every request.
    requests: Arc<Mutex<Vec<(String, Value)>>>,
    /// Requests whose client hung up before any answer.
    hung_up: Arc<Mutex<u32>>,
}

/// Waits, without answering, until the client closes the connection: true when it
/// did within `limit`.
fn client_hangs_up(stream: &mut TcpStream, limit: Duration) -> bool {
    let _ = stream.set_read_timeout(Some(Duration::from_millis(50)));
    let mut waited = Duration::ZERO;
    let mut byte = [0u8; 1];
    while waited < limit {
        match stream.read(&mut byte) {
            Ok(0) => return true,
            Ok(_) => {}
            Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {
                waited += Duration::from_millis(50);
            }
            Err(_) => return true,
        }
    }
    false
}

fn read_request(stream: &mut TcpStream) -> Option<(String, Value)> {
    let mut reader = BufReader::new(stream.try_clone().ok()?);
    let mut request_line = String::new();
    reader.read_line(&mut request_line).ok()?;
    let mut length = 0usize;
    loop {
        let mut line = String::new();
        reader.read_line(&mut line).ok()?;
        if line.trim().is_empty() {
            break;
        }
        if let Some(v) = line.to_ascii_lowercase().strip_prefix("content-length:") {
            length = v.trim().parse().ok()?;
        }
    }
    let mut body = vec![0u8; length];
    reader.read_exact(&mut body).ok()?;
    Some((
        request_line.trim().to_string(),
        serde_json::from_slice(&body).unwrap_or(Value::Null),
    ))
}

fn respond(stream: &mut TcpStream, reply: &Reply) {
    let head =
        |status: &str, kind: &str| format!("HTTP/1.1 {status}\r\nContent-Type: {kind}\r\nConnection: close\r\n\r\n");
    let json = |v: Value| v.to_string();
    let text = match reply {
        Reply::OllamaJson(t) => {
            head("200 OK", "application/json")
                + &json(serde_json::json!({"message": {"role": "assistant", "content": t}, "done": true}))
        }
        Reply::OpenAiJson(t) => {
            head("200 OK", "application/json")
                + &json(serde_json::json!({"choices": [{"message": {"role": "assistant", "content": t}}]}))
        }
        Reply::Status500 => head("500 Internal Server Error", "text/plain") + "model crashed",
        Reply::Malformed => head("200 OK", "application/json") + "{\"message\": {\"content\": ",
        Reply::Hang => {
            head("200 OK", "application/json")
                + &json(serde_json::json!({"message": {"content": "late"}, "done": true}))
        }
        Reply::OllamaStream(pieces) | Reply::OpenAiStream(pieces) => {
            let ollama = matches!(reply, Reply::OllamaStream(_));
            let _ = stream.write_all(
                head(
                    "200 OK",
                    if ollama {
                        "application/x-ndjson"
                    } else {
                        "text/event-stream"
                    },
                )
                .as_bytes(),
            );
            for p in pieces {
                let chunk = if ollama {
                    json(serde_json::json!({"message": {"content": p}, "done": false})) + "\n"
                } else {
                    format!(
                        "data: {}\n\n",
                        json(serde_json::json!({"choices": [{"delta": {"content": p}}]}))
                    )
                };
                let _ = stream.write_all(chunk.as_bytes());
                let _ = stream.flush();
                std::thread::sleep(Duration::from_millis(20));
            }
            let end = if ollama {
                json(serde_json::json!({"message": {"content": ""}, "done": true})) + "\n"
            } else {
                "data: [DONE]\n\n".to_string()
            };
            let _ = stream.write_all(end.as_bytes());
            return;
        }
    };
    let _ = stream.write_all(text.as_bytes());
}

fn serve(reply: Reply) -> Server {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let url = format!("http://{}", listener.local_addr().unwrap());
    let requests = Arc::new(Mutex::new(Vec::new()));
    let hung_up = Arc::new(Mutex::new(0));
    let (seen, gone) = (requests.clone(), hung_up.clone());
    std::thread::spawn(move || {
        for stream in listener.incoming() {
            let Ok(mut stream) = stream else { continue };
            let (seen, gone, reply) = (seen.clone(), gone.clone(), reply.clone());
            std::thread::spawn(move || {
                if let Some(req) = read_request(&mut stream) {
                    seen.lock().unwrap().push(req);
                    if matches!(reply, Reply::Hang) && client_hangs_up(&mut stream, Duration::from_secs(60)) {
                        *gone.lock().unwrap() += 1;
                        return;
                    }
                    respond(&mut stream, &reply);
                }
            });
        }
    });
    Server { url, requests, hung_up }
}

fn describe_json(args: &[&str]) -> (std::process::Output, Value) {
    let photo = fixture_photo();
    let mut all = vec!["describe", photo.as_str()];
    all.extend_from_slice(args);
    let o = monorange(&all);
    let v = serde_json::from_slice(&o.stdout).unwrap_or(Value::Null);
    (o, v)
}

fn fixture_photo() -> String {
    fixture("udacity/test1.jpg")
}

#[test]
fn the_request_carries_the_image_and_every_distance_and_invented_distances_are_flagged() {
    let server = serve(Reply::OllamaJson(
        "Two cars ahead on the right, about 17.7 m and 38.7 m away.",
    ));
    let (o, j) = describe_json(&["--vlm", &server.url, "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let requests = server.requests.lock().unwrap();
    let (line, body) = &requests[0];
    assert!(line.starts_with("POST /api/chat"), "{line}");
    assert_eq!(body["model"], "llava");
    let image = body["messages"][0]["images"][0].as_str().unwrap();
    assert!(image.starts_with("/9j/"), "a base64 JPEG");
    let prompt = body["messages"][0]["content"].as_str().unwrap();
    let distances: Vec<f64> = j["scene"]["objects"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|o| o["distance_m"].as_f64())
        .collect();
    assert!(distances.len() >= 2);
    for d in &distances {
        // The prompt's own rule: one decimal under 20 m, whole metres beyond.
        let said = if *d < 20.0 {
            format!("{d:.1} m")
        } else {
            format!("{d:.0} m")
        };
        assert!(prompt.contains(&said), "{d} not in prompt: {prompt}");
    }
    assert_eq!(
        j["vlm"]["unverified_distances"],
        serde_json::json!(["38.7 m"]),
        "{}",
        j["vlm"]
    );
}

#[test]
fn openai_compatible_servers_stream_with_or_without_v1_in_the_url() {
    for suffix in ["", "/v1"] {
        let server = serve(Reply::OpenAiStream(vec!["A car ", "on the right, ", "15.1 m away."]));
        let url = format!("{}{suffix}", server.url);
        let o = monorange(&[
            "describe",
            &fixture_photo(),
            "--vlm",
            &url,
            "--vlm-api",
            "openai",
            "--stream",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(String::from_utf8_lossy(&o.stdout).contains("A car on the right, 15.1 m away."));
        let requests = server.requests.lock().unwrap();
        assert!(
            requests[0].0.starts_with("POST /v1/chat/completions"),
            "{}",
            requests[0].0
        );
        let content = &requests[0].1["messages"][0]["content"];
        assert!(content[1]["image_url"]["url"]
            .as_str()
            .unwrap()
            .starts_with("data:image/jpeg;base64,/9j/"));
        assert_eq!(requests[0].1["stream"], true);
    }
    let server = serve(Reply::OllamaStream(vec!["Two ", "cars."]));
    let o = monorange(&["describe", &fixture_photo(), "--vlm", &server.url, "--stream"]);
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("Two cars."),
        "{}",
        stderr(&o)
    );
    let server = serve(Reply::OpenAiJson("Plain reply."));
    let o = monorange(&[
        "describe",
        &fixture_photo(),
        "--vlm",
        &server.url,
        "--vlm-api",
        "openai",
    ]);
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("Plain reply."),
        "{}",
        stderr(&o)
    );
}

#[test]
fn compare_asks_without_and_with_the_distances() {
    let server = serve(Reply::OllamaJson("Some cars."));
    let (o, j) = describe_json(&["--vlm", &server.url, "--compare", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let requests = server.requests.lock().unwrap();
    assert_eq!(requests.len(), 2);
    let prompt = |k: usize| requests[k].1["messages"][0]["content"].as_str().unwrap().to_string();
    assert!(!prompt(0).contains(" m ("), "{}", prompt(0));
    assert!(prompt(1).contains(" m ("), "{}", prompt(1));
    assert!(j["vlm_without_distances"]["reply"].is_string() && j["vlm"]["reply"].is_string());
}

#[test]
fn server_failures_are_clear_errors_and_retried_a_bounded_number_of_times() {
    let server = serve(Reply::Status500);
    let o = monorange(&["describe", &fixture_photo(), "--vlm", &server.url, "--vlm-retries", "2"]);
    assert_clear_failure(&o, "HTTP 500");
    assert_eq!(server.requests.lock().unwrap().len(), 3, "one try and two retries");

    let server = serve(Reply::Malformed);
    assert_clear_failure(
        &monorange(&["describe", &fixture_photo(), "--vlm", &server.url]),
        "not JSON",
    );

    // A model that never answers: the client gives up after its timeout and hangs
    // up (a client without a timeout would get "late" a minute later, and succeed).
    let server = serve(Reply::Hang);
    let o = monorange(&[
        "describe",
        &fixture_photo(),
        "--vlm",
        &server.url,
        "--vlm-timeout-s",
        "1",
        "--vlm-retries",
        "0",
    ]);
    assert_clear_failure(&o, "timeout");
    assert_eq!(*server.hung_up.lock().unwrap(), 1, "the client hung up unanswered");

    let refused = {
        let l = TcpListener::bind("127.0.0.1:0").unwrap();
        l.local_addr().unwrap().port()
    };
    let url = format!("http://127.0.0.1:{refused}");
    let o = monorange(&["describe", &fixture_photo(), "--vlm", &url, "--vlm-retries", "0"]);
    assert_clear_failure(&o, &url);
    assert!(stderr(&o).to_lowercase().contains("refused"), "{}", stderr(&o));
    assert_clear_failure(
        &monorange(&["describe", &fixture_photo(), "--vlm", "ftp://example.invalid"]),
        "base URL",
    );
    // TLS to a server that speaks plain HTTP: a clear error, not a hang or a panic.
    let plain = serve(Reply::OllamaJson("never read"));
    let tls_url = plain.url.replace("http://", "https://");
    let o = monorange(&[
        "describe",
        &fixture_photo(),
        "--vlm",
        &tls_url,
        "--vlm-retries",
        "0",
        "--vlm-timeout-s",
        "5",
    ]);
    assert_clear_failure(&o, &tls_url);
    assert_clear_failure(
        &monorange(&["describe", &fixture_photo(), "--vlm", &url, "--vlm-api", "grpc"]),
        "grpc",
    );
}

#[test]
fn a_slow_model_does_not_slow_the_frame_loop() {
    let dir = tempfile::tempdir().unwrap();
    let video = fixture("udacity/test_video.mp4");
    // The model never answers while the run lasts. Were the frame loop waiting on
    // it, the run could not end before the model answered; it does end, with every
    // frame written, and leaves the model's request unanswered.
    let server = serve(Reply::Hang);
    let json = dir.path().join("b.jsonl");
    let o = monorange(&[
        "run",
        &video,
        "--backend",
        "openvino",
        "--describe-every",
        "0.2",
        "--vlm",
        &server.url,
        "--vlm-retries",
        "0",
        "--vlm-timeout-s",
        "120",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let frames = json_lines(&json);
    assert_eq!(frames.len(), 38);
    let described: Vec<&Value> = frames.iter().filter(|f| f["description"].is_string()).collect();
    assert!(described.len() >= 6, "every 0.2 s of a 1.5 s clip");
    assert!(described.iter().all(|f| f["description_source"] == "template"));
    assert!(described
        .iter()
        .any(|f| f["description_note"].as_str().unwrap_or_default().contains("busy")));
    assert_eq!(server.requests.lock().unwrap().len(), 1, "one request at a time");
    // The server notices the hang-up within its poll interval.
    for _ in 0..100 {
        if *server.hung_up.lock().unwrap() == 1 {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    assert_eq!(
        *server.hung_up.lock().unwrap(),
        1,
        "the run ended with the model's answer still pending"
    );
}

#[test]
fn template_descriptions_match_the_golden_files_and_name_every_distance_once() {
    let golden_dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden");
    for (photo, camera) in [
        ("kitti/image_2/000010.png", Some("kitti/calib/000010.txt")),
        ("kitti/image_2/000142.png", Some("kitti/calib/000142.txt")),
        // Traffic lights overhead, and one of our lane's lines found.
        ("kitti-lights/000012.png", Some("kitti-lights/000012.txt")),
        ("udacity/test1.jpg", None),
    ] {
        let mut args = vec![
            "describe".to_string(),
            fixture(photo),
            "--json".into(),
            "--backend".into(),
            "onnxruntime".into(),
        ];
        if let Some(c) = camera {
            args.extend(["--camera".into(), fixture(c)]);
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = monorange(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        let j: Value = serde_json::from_slice(&o.stdout).unwrap();
        let text = j["description"].as_str().unwrap();
        // Every object's distance is said once: as many times as objects share it.
        let said: Vec<String> = j["scene"]["objects"]
            .as_array()
            .unwrap()
            .iter()
            .map(|o| {
                let d = o["distance_m"].as_f64().unwrap();
                if d < 20.0 {
                    format!("about {d:.1} m away")
                } else {
                    format!("about {d:.0} m away")
                }
            })
            .collect();
        for phrase in &said {
            let objects = said.iter().filter(|p| *p == phrase).count();
            assert_eq!(text.matches(phrase.as_str()).count(), objects, "{phrase:?} in {text}");
        }
        assert_eq!(
            text.matches(" m away").count(),
            said.len(),
            "no other distances: {text}"
        );
        let name = photo.replace('/', "_") + ".txt";
        let golden =
            std::fs::read_to_string(golden_dir.join(&name)).unwrap_or_else(|_| panic!("missing golden file {name}"));
        assert_eq!(text, golden.trim_end(), "{name}");
    }
}
