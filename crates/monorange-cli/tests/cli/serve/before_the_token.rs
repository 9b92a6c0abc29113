//! What a client without the token can cost the server: the login form's body is
//! small and must come soon, wrong tokens are throttled by address, and a token in
//! the address opens a page of this server only.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use super::{agent, start, Server};

/// A connection that sent `head` and then stops: kept open by the caller.
fn stalled(server: &Server, head: &str) -> TcpStream {
    let mut s = TcpStream::connect(server.addr()).unwrap();
    s.write_all(head.as_bytes()).unwrap();
    s
}

fn answer_of(s: &mut TcpStream, within: Duration) -> String {
    s.set_read_timeout(Some(within)).unwrap();
    let mut out = vec![0u8; 4096];
    let n = s.read(&mut out).unwrap_or(0);
    String::from_utf8_lossy(&out[..n]).into_owned()
}

fn login_head(server: &Server, length: usize) -> String {
    format!(
        "POST /login HTTP/1.1\r\nHost: {}\r\nContent-Type: application/x-www-form-urlencoded\r\nContent-Length: {length}\r\n\r\n",
        server.addr()
    )
}

#[test]
fn logins_that_stop_sending_are_cut_within_seconds_and_lock_nobody_out() {
    let server = start(
        &[
            "--max-connections",
            "4",
            "--header-timeout-s",
            "2",
            "--body-timeout-s",
            "3",
        ],
        Some("secret-token"),
    );
    // Every connection place taken by a login that sent 5 of its 100 body bytes.
    let mut stalled: Vec<TcpStream> = (0..4)
        .map(|_| {
            let mut s = stalled(&server, &login_head(&server, 100));
            s.write_all(b"token").unwrap();
            s
        })
        .collect();
    std::thread::sleep(Duration::from_millis(300));
    let started = Instant::now();
    // A new client is answered once the stalled bodies are past their deadline.
    let livez = agent()
        .get(&format!("{}/livez", server.url))
        .config()
        .timeout_global(Some(Duration::from_secs(20)))
        .build()
        .call();
    let waited = started.elapsed();
    assert!(livez.is_ok(), "no answer to /livez within 20 s: {livez:?}");
    assert!(
        waited < Duration::from_secs(10),
        "/livez waited {waited:?} behind stalled logins"
    );
    for s in &mut stalled {
        let answer = answer_of(s, Duration::from_secs(5));
        assert!(answer.is_empty() || answer.starts_with("HTTP/1.1 408"), "{answer}");
    }
}

#[test]
fn a_login_declaring_a_large_body_is_refused_before_it_is_sent() {
    let server = start(&[], Some("secret-token"));
    let mut s = stalled(&server, &login_head(&server, 16 << 20));
    let answer = answer_of(&mut s, Duration::from_secs(5));
    assert!(answer.starts_with("HTTP/1.1 413"), "{answer}");
}

#[test]
fn wrong_tokens_from_one_address_are_throttled_and_the_log_names_the_address_not_the_token() {
    let server = start(&[], Some("secret-token"));
    let url = &server.url;
    let healthz = |token: &str| {
        agent()
            .get(&format!("{url}/healthz"))
            .header("Authorization", &format!("Bearer {token}"))
            .call()
            .unwrap()
    };
    for i in 0..5 {
        let wrong = format!("guess-number-{i}");
        let status = if i < 2 {
            healthz(&wrong).status().as_u16()
        } else {
            // The login form counts too.
            agent()
                .post(&format!("{url}/login"))
                .content_type("application/x-www-form-urlencoded")
                .send(format!("token={wrong}").as_bytes())
                .unwrap()
                .status()
                .as_u16()
        };
        assert_eq!(status, 401, "wrong token {i}");
    }
    // Locked out: even the right token waits, and is told how long.
    let refused = healthz("secret-token");
    assert_eq!(refused.status().as_u16(), 429);
    let retry: u64 = refused.headers()["retry-after"].to_str().unwrap().parse().unwrap();
    assert!((1..=60).contains(&retry), "Retry-After {retry}");
    assert!(server
        .wait_for_log("wrong tokens from 127.0.0.1", Duration::from_secs(5))
        .is_some());
    assert_eq!(server.log_lines("guess-number"), 0, "a token in the log");
    assert_eq!(server.log_lines("secret-token"), 0, "the token in the log");
    // Not a client's signed-in session, nor the open liveness probe.
    let livez = agent().get(&format!("{url}/livez")).call().unwrap();
    assert_eq!(livez.status().as_u16(), 200);
}

#[test]
fn a_token_in_the_address_opens_the_dashboard_only_and_never_posts() {
    let server = start(&[], Some("secret-token"));
    let host = server.addr().to_string();
    let raw_get = |path: &str| {
        let mut s = stalled(
            &server,
            &format!("GET {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n"),
        );
        answer_of(&mut s, Duration::from_secs(5))
    };
    // The first `GET /` signs the browser in and goes on to `/`.
    let answer = raw_get("/?token=secret-token");
    assert!(answer.starts_with("HTTP/1.1 303"), "{answer}");
    assert!(answer.to_ascii_lowercase().contains("location: /\r\n"), "{answer}");
    // Any other path with the token in it is refused and redirects nowhere: a path a
    // browser would read as another site's address, an API route, a stream.
    for path in [
        "//evil.example/?token=secret-token",
        "/healthz?token=secret-token",
        "/video.mjpg?token=secret-token",
    ] {
        let answer = raw_get(path);
        assert!(answer.starts_with("HTTP/1.1 401"), "{path}: {answer}");
        assert!(answer.contains("token_in_query"), "{path}: {answer}");
        assert!(!answer.to_ascii_lowercase().contains("location:"), "{path}: {answer}");
    }
    // A POST with the token in its address is refused: it would sit in logs. The
    // body is small because the refusal comes before it is read, and a large one
    // could meet a closed socket.
    let answer = agent()
        .post(&format!("{}/v1/measure?token=secret-token", server.url))
        .send(&b"not read"[..])
        .unwrap();
    assert_eq!(answer.status().as_u16(), 401);
}

/// An agent that shows redirects rather than following them.
fn staying() -> ureq::Agent {
    ureq::Agent::config_builder()
        .http_status_as_error(false)
        .max_redirects(0)
        .timeout_global(Some(Duration::from_secs(60)))
        .build()
        .into()
}

/// Signs in with the form; the session cookie (`name=value`) it sets.
fn sign_in(server: &Server, token: &str) -> String {
    let answer = staying()
        .post(&format!("{}/login", server.url))
        .header("Content-Type", "application/x-www-form-urlencoded")
        .send(format!("token={token}").as_bytes())
        .unwrap();
    assert_eq!(answer.status().as_u16(), 303);
    let set = answer.headers()["set-cookie"].to_str().unwrap().to_string();
    assert!(set.contains("HttpOnly") && set.contains("Max-Age="), "{set}");
    set.split(';').next().unwrap().to_string()
}

fn status_with_cookie(server: &Server, cookie: &str) -> u16 {
    agent()
        .get(&format!("{}/healthz", server.url))
        .header("Cookie", cookie)
        .call()
        .unwrap()
        .status()
        .as_u16()
}

#[test]
fn each_sign_in_has_its_own_session_and_signing_out_ends_it_alone() {
    let server = start(&[], Some("secret-token"));
    let (a, b) = (sign_in(&server, "secret-token"), sign_in(&server, "secret-token"));
    assert_ne!(a, b, "two sign-ins, two sessions");
    assert_eq!(
        (status_with_cookie(&server, &a), status_with_cookie(&server, &b)),
        (200, 200)
    );
    let out = staying()
        .post(&format!("{}/logout", server.url))
        .header("Cookie", &a)
        .send(&b""[..])
        .unwrap();
    assert_eq!(out.status().as_u16(), 303);
    assert!(out.headers()["set-cookie"].to_str().unwrap().contains("Max-Age=0"));
    assert_eq!(status_with_cookie(&server, &a), 401, "signed out");
    assert_eq!(status_with_cookie(&server, &b), 200, "the other browser stays in");
}

#[test]
fn a_session_ends_at_its_expiry() {
    // 0.0005 h: 1.8 s.
    let server = start(&["--session-lifetime-h", "0.0005"], Some("secret-token"));
    let cookie = sign_in(&server, "secret-token");
    assert_eq!(status_with_cookie(&server, &cookie), 200);
    std::thread::sleep(Duration::from_millis(2500));
    assert_eq!(status_with_cookie(&server, &cookie), 401, "expired");
}
