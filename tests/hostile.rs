//! Hostile clients against the real binary: each attack of the reliability issue, bounded in
//! time. Small timeouts and limits are set by flags so that each case takes about a second.

mod common;

use common::*;
use serde_json::json;
use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

fn connect(s: &Server) -> TcpStream {
    let c = TcpStream::connect(s.addr).expect("connect");
    c.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    c
}

/// Reads until the peer closes (or 10 s pass); returns what arrived.
fn read_all(c: &mut TcpStream) -> Vec<u8> {
    let mut out = Vec::new();
    let mut buf = [0u8; 65536];
    loop {
        match c.read(&mut buf) {
            Ok(0) | Err(_) => return out,
            Ok(n) => out.extend_from_slice(&buf[..n]),
        }
    }
}

fn status_of(raw: &[u8]) -> Option<u16> {
    let text = String::from_utf8_lossy(&raw[..raw.len().min(64)]).to_string();
    text.split_whitespace().nth(1)?.parse().ok()
}

#[test]
fn a_trickled_request_head_is_cut_off() {
    let s = Server::start(&["--header-timeout-ms", "500"]);
    let mut c = connect(&s);
    let start = Instant::now();
    c.write_all(b"GET /healthz HTTP/1.1\r\n").unwrap();
    // One header byte every 100 ms: the head is never finished in time.
    let mut closed = false;
    for b in b"X-Slow: aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa".iter() {
        std::thread::sleep(Duration::from_millis(100));
        if c.write_all(&[*b]).is_err() {
            closed = true;
            break;
        }
    }
    if !closed {
        // The server may have closed without the writes failing yet: it must say nothing but
        // close (or answer 408), long before the 4.5 s the trickle would take.
        let raw = read_all(&mut c);
        assert!(raw.is_empty() || status_of(&raw) == Some(408), "{raw:?}");
    }
    assert!(
        start.elapsed() < Duration::from_secs(4),
        "{:?}",
        start.elapsed()
    );
    // A normal request still works.
    assert_eq!(s.get("/healthz").status, 200);
}

#[test]
fn an_oversized_head_is_refused_with_431() {
    let s = Server::start(&["--max-header-bytes", "16384"]);
    let mut c = connect(&s);
    let big = "a".repeat(40_000);
    let head = format!("GET /healthz HTTP/1.1\r\nHost: x\r\nX-Big: {big}\r\n\r\n");
    let _ = c.write_all(head.as_bytes());
    let raw = read_all(&mut c);
    assert_eq!(
        status_of(&raw),
        Some(431),
        "{:?}",
        String::from_utf8_lossy(&raw)
    );
}

#[test]
fn a_declared_length_over_the_limit_is_refused_before_the_body() {
    let s = Server::start(&["--max-body-bytes", "4096"]);
    let mut c = connect(&s);
    let start = Instant::now();
    c.write_all(
        b"POST /v1/evaluate HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 100000000\r\nExpect: 100-continue\r\n\r\n",
    )
    .unwrap();
    let mut buf = vec![0u8; 4096];
    let n = c.read(&mut buf).unwrap();
    let text = String::from_utf8_lossy(&buf[..n]).to_string();
    assert!(text.starts_with("HTTP/1.1 413"), "{text}");
    assert!(!text.contains("100 Continue"), "{text}");
    assert!(text.contains("application/problem+json"), "{text}");
    assert!(start.elapsed() < Duration::from_secs(2));
}

#[test]
fn a_stalled_body_gets_408() {
    let s = Server::start(&["--body-timeout-ms", "400"]);
    let mut c = connect(&s);
    let start = Instant::now();
    c.write_all(
        b"POST /v1/evaluate HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 1000\r\n\r\n{\"model\":",
    )
    .unwrap();
    let raw = read_all(&mut c);
    assert_eq!(
        status_of(&raw),
        Some(408),
        "{:?}",
        String::from_utf8_lossy(&raw)
    );
    assert!(String::from_utf8_lossy(&raw).contains("request-timeout"));
    assert!(
        start.elapsed() < Duration::from_secs(3),
        "{:?}",
        start.elapsed()
    );
}

#[test]
fn a_client_that_never_reads_releases_its_answer() {
    let s = Server::start(&["--write-timeout-ms", "500"]);
    let body =
        serde_json::to_vec(&json!({"model": "lambert", "directions": {"merl": {}}})).unwrap();
    let mut c = connect(&s);
    // A 17 MB answer that is never read.
    write!(
        c,
        "POST /v1/evaluate?format=npy HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n",
        body.len()
    )
    .unwrap();
    c.write_all(&body).unwrap();
    wait_until("the answer holds memory", Duration::from_secs(10), || {
        metric(&s, "reflectance_answer_memory_bytes") > 1e7
    });
    // Past the write timeout the connection is closed and the memory is back.
    wait_until("the memory is released", Duration::from_secs(5), || {
        metric(&s, "reflectance_answer_memory_bytes") == 0.0
    });
    drop(c);
}

#[test]
fn slow_connections_cannot_lock_out_new_clients() {
    let s = Server::start(&["--max-connections", "64"]);
    // 300 connections that never finish their heads, far over the cap.
    let mut slow = Vec::new();
    for _ in 0..300 {
        if let Ok(mut c) = TcpStream::connect(s.addr) {
            let _ = c.write_all(b"GET /healthz HTTP/1.1\r\nX-Slow: ");
            slow.push(c);
        }
    }
    let start = Instant::now();
    assert_eq!(s.get("/healthz").status, 200);
    let r = s.post_json(
        "/v1/evaluate",
        &json!({"model": "lambert", "directions": {"pairs": {"wi": [[0, 0, 1]], "wo": [[0, 0, 1]]}}}),
    );
    assert_eq!(r.status, 200);
    assert!(
        start.elapsed() < Duration::from_secs(2),
        "{:?}",
        start.elapsed()
    );
    assert!(metric(&s, "reflectance_connections_open") <= 64.0);
    assert!(metric(&s, "reflectance_connections_displaced_total") >= 236.0);
    drop(slow);
}

#[test]
fn a_huge_albedo_request_is_refused_by_its_memory_not_run() {
    let s = Server::start(&[]);
    // 1e8 points at 2 × 2 nodes: few evaluations, but gigabytes of answer.
    let p = s
        .post_json(
            "/v1/albedo",
            &json!({"model": "lambert", "theta_o": {"start": 0, "stop": 1, "count": 100000000u64},
                    "accuracy": {"nodes": 2, "azimuthal_nodes": 2}}),
        )
        .problem(422);
    assert_eq!(p["type"], "urn:reflectance:problem:work-limit");
    assert!(
        p["detail"].as_str().unwrap().contains("memory budget"),
        "{p}"
    );
    assert_eq!(s.get("/healthz").status, 200);
}

#[test]
fn a_flood_of_mistakes_gets_a_bounded_answer() {
    let s = Server::start(&[]);
    let names: Vec<String> = (0..500_000).map(|i| format!("bogus{i}")).collect();
    let r = s.post_json(
        "/v1/evaluate",
        &json!({"model": "lambert", "components": names,
                "directions": {"pairs": {"wi": [[0, 0, 1]], "wo": [[0, 0, 1]]}}}),
    );
    let p = r.problem(422);
    assert!(r.body.len() < 16_384, "{} bytes", r.body.len());
    assert!(p["errors"].as_array().unwrap().len() <= 100);
}

#[test]
fn a_request_id_cannot_forge_log_fields() {
    let s = Server::start(&[]);
    let r = s.send(
        "GET",
        "/healthz",
        &[("X-Request-Id", "abc status=500 forged")],
        b"",
    );
    let id = r.header("x-request-id").unwrap();
    assert!(!id.contains(' '), "{id}");
    let r = s.send(
        "GET",
        "/healthz",
        &[("X-Request-Id", "trace-42.a:b_c")],
        b"",
    );
    assert_eq!(r.header("x-request-id"), Some("trace-42.a:b_c"));
}

#[test]
fn a_client_that_goes_away_cancels_its_work() {
    let s = Server::start(&[]);
    // bagher_sgd with exact Smith shadowing on the MERL layout: seconds of work.
    let body = serde_json::to_vec(
        &json!({"model": "bagher_sgd", "params": {"shadowing": "smith"},
        "directions": {"merl": {}}}),
    )
    .unwrap();
    let mut c = connect(&s);
    write!(
        c,
        "POST /v1/evaluate?format=npy HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n",
        body.len()
    )
    .unwrap();
    c.write_all(&body).unwrap();
    wait_until("the work starts", Duration::from_secs(5), || {
        metric(&s, "reflectance_evaluations_in_flight") >= 1.0
    });
    drop(c);
    wait_until("the work is cancelled", Duration::from_secs(3), || {
        metric(&s, "reflectance_jobs_cancelled_total") >= 1.0
            && metric(&s, "reflectance_evaluations_in_flight") == 0.0
    });
}

#[test]
fn shutdown_is_bounded_by_the_grace_period() {
    let mut s = Server::start(&[
        "--shutdown-grace-ms",
        "1000",
        "--header-timeout-ms",
        "60000",
    ]);
    // An idle keep-alive client, a half-sent head, a stalled upload.
    let mut idle = connect(&s);
    idle.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n")
        .unwrap();
    let mut buf = [0u8; 512];
    let _ = idle.read(&mut buf);
    let mut half = connect(&s);
    half.write_all(b"GET /healthz HTTP/1.1\r\nX-Half: ")
        .unwrap();
    let mut upload = connect(&s);
    upload
        .write_all(b"POST /v1/evaluate HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 5000\r\n\r\n{")
        .unwrap();
    std::thread::sleep(Duration::from_millis(200));
    let start = Instant::now();
    s.sigterm();
    let status = s.wait(Duration::from_secs(10));
    assert!(status.success(), "{status:?}");
    assert!(
        start.elapsed() < Duration::from_secs(3),
        "{:?}",
        start.elapsed()
    );
}

#[test]
fn bearer_tokens_when_configured() {
    let s = Server::start(&["--auth-token", "t0ken-a,t0ken-b"]);
    let body = json!({"model": "lambert", "directions": {"pairs": {"wi": [[0, 0, 1]], "wo": [[0, 0, 1]]}}});
    let b = serde_json::to_vec(&body).unwrap();
    let ct = ("Content-Type", "application/json");
    let r = s.post("/v1/evaluate", &[ct], &b);
    let p = r.problem(401);
    assert_eq!(p["type"], "urn:reflectance:problem:unauthorized");
    assert!(r.header("www-authenticate").unwrap().starts_with("Bearer"));
    s.post("/v1/evaluate", &[ct, ("Authorization", "Bearer wrong")], &b)
        .problem(401);
    let ok = s.post(
        "/v1/evaluate",
        &[ct, ("Authorization", "Bearer t0ken-b")],
        &b,
    );
    assert_eq!(ok.status, 200);
    s.get("/v1/models").problem(401);
    for open in ["/healthz", "/readyz", "/metrics", "/version"] {
        assert_eq!(s.get(open).status, 200, "{open}");
    }
}
