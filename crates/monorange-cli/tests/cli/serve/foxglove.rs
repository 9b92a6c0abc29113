//! `serve --foxglove-port`: a Foxglove WebSocket client (the protocol's own
//! subprotocol, advertise, subscribe, binary message data) against the real binary.

use std::collections::HashMap;
use std::net::TcpStream;
use std::time::{Duration, Instant};

use foxglove::messages::{CompressedImage, SceneUpdate};
use foxglove::Decode;
use serde_json::Value;
use tungstenite::client::IntoClientRequest;
use tungstenite::handshake::client::Response;
use tungstenite::{Message, WebSocket};

use super::{start_at, Server};
use crate::common::{assert_clear_failure, fixture};

const TOKEN: &str = "s3cret-foxglove";

/// The port of the server's Foxglove WebSocket, from its log.
fn foxglove_port(server: &Server) -> u16 {
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(60) {
        let lines = server.log.lock().unwrap().clone();
        if let Some(addr) = lines.iter().find_map(|l| l.split("Foxglove WebSocket on ws://").nth(1)) {
            return addr.trim_end_matches('/').rsplit(':').next().unwrap().parse().unwrap();
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    panic!("the server never said where its Foxglove WebSocket is");
}

type Connected = Result<WebSocket<TcpStream>, Box<Response>>;

/// Connects as Foxglove does (subprotocol foxglove.sdk.v1), with these headers.
fn connect(port: u16, headers: &[(&str, &str)]) -> Connected {
    let stream = TcpStream::connect(("127.0.0.1", port)).unwrap();
    stream.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    let mut request = format!("ws://127.0.0.1:{port}/").into_client_request().unwrap();
    request
        .headers_mut()
        .insert("sec-websocket-protocol", "foxglove.sdk.v1".parse().unwrap());
    for (k, v) in headers {
        let name = tungstenite::http::HeaderName::from_bytes(k.as_bytes()).unwrap();
        request.headers_mut().insert(name, v.parse().unwrap());
    }
    match tungstenite::client(request, stream) {
        Ok((ws, _)) => Ok(ws),
        Err(tungstenite::HandshakeError::Failure(tungstenite::Error::Http(r))) => Err(Box::new(r)),
        Err(e) => panic!("the handshake failed otherwise: {e}"),
    }
}

/// The status and `error` of a refused handshake.
fn refusal(connected: Connected) -> (u16, String) {
    let response = connected.expect_err("refused");
    let body: Value = serde_json::from_slice(response.body().as_deref().unwrap_or_default()).unwrap();
    (response.status().as_u16(), body["error"].as_str().unwrap().to_string())
}

/// The channels the server advertises, topic to id (they all exist before anyone
/// connects, so the first advertisements have them).
fn advertised(ws: &mut WebSocket<TcpStream>) -> HashMap<String, u64> {
    let mut channels = HashMap::new();
    let t0 = Instant::now();
    while channels.len() < 7 && t0.elapsed() < Duration::from_secs(30) {
        let Message::Text(text) = ws.read().unwrap() else {
            continue;
        };
        let v: Value = serde_json::from_str(&text).unwrap();
        if v["op"] == "advertise" {
            for c in v["channels"].as_array().unwrap() {
                channels.insert(c["topic"].as_str().unwrap().to_string(), c["id"].as_u64().unwrap());
            }
        }
    }
    channels
}

#[test]
fn the_live_channels_reach_a_subscriber_with_the_token_and_no_one_without_it() {
    let video = fixture("udacity/test_video.mp4");
    // Off loopback, as a car's server is: the token is required of everyone.
    let server = start_at(
        "0.0.0.0:0",
        &["--source", &video, "--loop", "--foxglove-port", "0"],
        Some(TOKEN),
    );
    let port = foxglove_port(&server);

    assert_eq!(refusal(connect(port, &[])), (401, "unauthorized".into()));
    let wrong = format!("Bearer {TOKEN}x");
    assert_eq!(
        refusal(connect(port, &[("authorization", &wrong)])),
        (401, "unauthorized".into())
    );
    let bearer = format!("Bearer {TOKEN}");
    let from_elsewhere = [("authorization", bearer.as_str()), ("origin", "https://evil.example")];
    assert_eq!(refusal(connect(port, &from_elsewhere)), (403, "cross_origin".into()));

    let mut ws = connect(port, &[("authorization", &bearer)]).expect("admitted with the token");
    let channels = advertised(&mut ws);
    for topic in [
        "/camera/image",
        "/camera/annotations",
        "/camera/calibration",
        "/tf",
        "/scene",
        "/monorange/frame",
        "/monorange/log",
    ] {
        assert!(channels.contains_key(topic), "{topic} is not advertised: {channels:?}");
    }
    let wanted = ["/monorange/frame", "/camera/image", "/scene"];
    let subscriptions: Vec<Value> = wanted
        .iter()
        .enumerate()
        .map(|(i, t)| serde_json::json!({"id": i, "channelId": channels[*t]}))
        .collect();
    let subscribe = serde_json::json!({"op": "subscribe", "subscriptions": subscriptions});
    ws.send(Message::text(subscribe.to_string())).unwrap();

    // Binary message data: opcode 1, subscription id (u32), log time (u64, ns), payload.
    let mut got: HashMap<u32, Vec<(u64, Vec<u8>)>> = HashMap::new();
    let t0 = Instant::now();
    while got.get(&0).map_or(0, Vec::len) < 5 || got.len() < 3 {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "too few messages: {:?}",
            got.keys()
        );
        let Message::Binary(data) = ws.read().unwrap() else {
            continue;
        };
        assert_eq!(data[0], 1, "message data");
        let sub = u32::from_le_bytes(data[1..5].try_into().unwrap());
        let ns = u64::from_le_bytes(data[5..13].try_into().unwrap());
        got.entry(sub).or_default().push((ns, data[13..].to_vec()));
    }
    let frames: Vec<Value> = got[&0]
        .iter()
        .map(|(_, p)| serde_json::from_slice(p).unwrap())
        .collect();
    assert!(frames.iter().all(|f| f["objects"].is_array() && f["ts_ms"].is_number()));
    assert!(
        frames.iter().any(|f| !f["objects"].as_array().unwrap().is_empty()),
        "cars in the clip"
    );
    for messages in got.values() {
        let times: Vec<u64> = messages.iter().map(|m| m.0).collect();
        assert!(times.windows(2).all(|w| w[0] <= w[1]), "time goes forward: {times:?}");
    }
    let image = CompressedImage::decode(&got[&1][0].1[..]).unwrap();
    assert_eq!(image.format, "jpeg");
    assert_eq!(&image.data[..2], &[0xFF, 0xD8], "a JPEG");
    SceneUpdate::decode(&got[&2][0].1[..]).unwrap();
}

#[test]
fn a_foxglove_port_without_a_live_source_is_refused() {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_monorange"))
        .args(["serve", "--bind", "127.0.0.1:0", "--foxglove-port", "0"])
        .output()
        .unwrap();
    assert_clear_failure(&o, "--foxglove-port");
}

/// The TCP ports the process listens on, from `/proc` (its sockets' inodes matched
/// against the kernel's table of listening sockets).
fn listening_ports(pid: u32) -> Vec<u16> {
    let inodes: Vec<String> = std::fs::read_dir(format!("/proc/{pid}/fd"))
        .unwrap()
        .filter_map(|e| std::fs::read_link(e.ok()?.path()).ok())
        .filter_map(|l| {
            let l = l.to_string_lossy().into_owned();
            Some(l.strip_prefix("socket:[")?.strip_suffix(']')?.to_string())
        })
        .collect();
    let mut ports = Vec::new();
    for table in ["/proc/net/tcp", "/proc/net/tcp6"] {
        let Ok(text) = std::fs::read_to_string(table) else {
            continue;
        };
        for row in text.lines().skip(1) {
            let f: Vec<&str> = row.split_whitespace().collect();
            // State 0A is LISTEN; the local address is hex IP:port.
            if f.len() > 9 && f[3] == "0A" && inodes.iter().any(|i| i == f[9]) {
                let port = f[1].rsplit(':').next().unwrap();
                ports.push(u16::from_str_radix(port, 16).unwrap());
            }
        }
    }
    ports.sort_unstable();
    ports
}

#[test]
fn no_port_is_open_but_the_api_and_the_gate() {
    let video = fixture("udacity/test_video.mp4");
    let server = super::start(&["--source", &video, "--loop", "--foxglove-port", "0"], Some(TOKEN));
    let port = foxglove_port(&server);
    let api: u16 = server.addr().rsplit(':').next().unwrap().parse().unwrap();
    let mut expected = vec![api, port];
    expected.sort_unstable();
    // Any other listener would take a client that shows no token.
    assert_eq!(listening_ports(server.child.id()), expected);
}

#[test]
fn silent_sockets_keep_no_viewer_out() {
    let video = fixture("udacity/test_video.mp4");
    let server = super::start(
        &[
            "--source",
            &video,
            "--loop",
            "--foxglove-port",
            "0",
            "--max-stream-clients",
            "2",
        ],
        Some(TOKEN),
    );
    let port = foxglove_port(&server);
    // Two connections that never say anything, as many as there are places.
    let _silent: Vec<TcpStream> = (0..2)
        .map(|_| TcpStream::connect(("127.0.0.1", port)).unwrap())
        .collect();
    std::thread::sleep(Duration::from_millis(300));
    let bearer = format!("Bearer {TOKEN}");
    let mut ws = connect(port, &[("authorization", &bearer)]).expect("a place for the viewer with the token");
    assert!(advertised(&mut ws).contains_key("/camera/image"));
    // The places are the viewers': two with the token fill them.
    let _second = connect(port, &[("authorization", &bearer)]).expect("the second place");
    assert_eq!(
        refusal(connect(port, &[("authorization", &bearer)])),
        (503, "busy".into())
    );
}
