//! Streamed `/v1/evaluate` answers against the real binary: the same bytes as whole answers,
//! answers larger than the memory budget, clients that never read or go away mid-way, and a
//! failure after the head. A small `--stream-bytes` makes pieces of 2048 pairs, so that a
//! few tens of thousands of pairs stream in many pieces within a second.

mod common;

use common::*;
use serde_json::{json, Value};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

/// The threshold the streaming servers use: every answer below is over it.
const STREAM_BYTES: &str = "100000";

/// A grid of `n_ti · 2 · 25 · 40` pairs, some below the horizon (θ up to 1.6).
fn grid(n_ti: u64) -> Value {
    json!({"grid": {
        "theta_i": {"start": 0.0, "stop": 1.5, "count": n_ti},
        "phi_i": {"values": [0.0, 1.0]},
        "theta_o": {"start": 0.0, "stop": 1.6, "count": 25},
        "phi_o": {"start": 0.0, "stop": 6.2, "count": 40}
    }})
}

/// Sends a request and leaves the answer unread.
fn send_unread(s: &Server, format: &str, body: &Value) -> TcpStream {
    let body = serde_json::to_vec(body).unwrap();
    let mut c = TcpStream::connect(s.addr).expect("connect");
    c.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    write!(
        c,
        "POST /v1/evaluate?format={format} HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n",
        body.len()
    )
    .unwrap();
    c.write_all(&body).unwrap();
    c
}

/// Reads until the head is in; returns the head's text and the body bytes read with it.
fn read_head(c: &mut TcpStream) -> (String, Vec<u8>) {
    let mut raw = Vec::new();
    let mut buf = [0u8; 4096];
    loop {
        let n = c.read(&mut buf).expect("read the head");
        assert!(n > 0, "closed before the head");
        raw.extend_from_slice(&buf[..n]);
        if let Some(end) = raw.windows(4).position(|w| w == b"\r\n\r\n") {
            let head = String::from_utf8_lossy(&raw[..end]).to_string();
            return (head, raw[end + 4..].to_vec());
        }
    }
}

/// Reads until the server closes or resets the connection (or 10 s pass).
fn read_to_close(c: &mut TcpStream, mut out: Vec<u8>) -> Vec<u8> {
    let mut buf = vec![0u8; 65536];
    loop {
        match c.read(&mut buf) {
            Ok(0) | Err(_) => return out,
            Ok(n) => out.extend_from_slice(&buf[..n]),
        }
    }
}

/// Everything of a JSON answer before its `timing` figures, and the figures.
fn split_timing(body: &[u8]) -> (&[u8], Value) {
    let key = b",\"timing\":";
    let at = body
        .windows(key.len())
        .rposition(|w| w == key)
        .expect("a timing field");
    let timing: Value = serde_json::from_slice(&body[at + key.len()..body.len() - 1]).unwrap();
    (&body[..at], timing)
}

/// (1) For each format, dtype and precision, the streamed answer is the whole one: the same
/// bytes (JSON: all but the `timing` figures, which are then checked to be figures), the
/// same metadata headers, `X-Streamed`, chunked JSON, exact `Content-Length` for binaries.
#[test]
fn streamed_answers_are_the_whole_answers() {
    let whole = Server::start(&[]);
    let streamed = Server::start(&["--stream-bytes", STREAM_BYTES]);
    // 20,000 pairs: 10 pieces.
    let directions = grid(10);
    let cases = [
        ("json", None, "reference"),
        ("json", Some("float32"), "fast"),
        ("json", Some("float16"), "reference"),
        ("npy", None, "reference"),
        ("npy", Some("float64"), "fast"),
        ("raw", Some("float16"), "reference"),
    ];
    for (format, dtype, precision) in cases {
        let mut req = json!({"model": "cook_torrance", "precision": precision,
                             "params": {"roughness": 0.2}, "directions": directions});
        if let Some(d) = dtype {
            req["dtype"] = json!(d);
        }
        let path = format!("/v1/evaluate?format={format}");
        let a = whole.post_json(&path, &req);
        let b = streamed.post_json(&path, &req);
        let case = format!("{format} {dtype:?} {precision}");
        assert_eq!(
            a.status,
            200,
            "{case}: {}",
            String::from_utf8_lossy(&a.body)
        );
        assert_eq!(
            b.status,
            200,
            "{case}: {}",
            String::from_utf8_lossy(&b.body)
        );
        assert_eq!(a.header("x-streamed"), None, "{case}");
        assert_eq!(b.header("x-streamed"), Some("true"), "{case}");
        assert!(a.header("server-timing").unwrap().starts_with("eval;dur="));
        assert_eq!(b.header("server-timing"), Some("stream"), "{case}");
        for h in [
            "content-type",
            "content-disposition",
            "x-model",
            "x-precision",
            "x-components",
            "x-cosine-weighted",
            "x-reciprocal",
            "x-directions",
            "x-shape",
            "x-channels",
            "x-dtype",
        ] {
            assert_eq!(a.header(h), b.header(h), "{case}: {h}");
        }
        if format == "json" {
            assert_eq!(b.header("transfer-encoding"), Some("chunked"), "{case}");
            let (a_values, a_timing) = split_timing(&a.body);
            let (b_values, b_timing) = split_timing(&b.body);
            assert!(
                a_values == b_values,
                "{case}: the bodies differ before timing"
            );
            for t in [&a_timing, &b_timing] {
                let keys: Vec<&String> = t.as_object().unwrap().keys().collect();
                assert_eq!(keys, ["eval_ms", "encode_ms"], "{case}");
                assert!(t["eval_ms"].as_f64().unwrap() > 0.0, "{case}: {t}");
                assert!(t["encode_ms"].as_f64().unwrap() >= 0.0, "{case}: {t}");
            }
            // And it is the JSON it claims to be.
            assert_eq!(b.json()["values"].as_array().unwrap().len(), 3 * 20_000);
        } else {
            assert_eq!(
                b.header("content-length"),
                Some(b.body.len().to_string().as_str()),
                "{case}"
            );
            assert!(a.body == b.body, "{case}: the bodies differ");
        }
    }
    assert_eq!(metric(&streamed, "reflectance_streams_aborted_total"), 0.0);
}

/// (2) An answer four times the memory budget streams whole to a client that reads slowly,
/// holding no more of the budget than its pieces in flight; the same answer built whole is
/// refused by the budget.
#[test]
fn an_answer_larger_than_the_memory_budget_streams() {
    let budget = 2_000_000u64;
    let budget_flag = budget.to_string();
    let s = Server::start(&[
        "--stream-bytes",
        STREAM_BYTES,
        "--memory-budget-bytes",
        &budget_flag,
    ]);
    // 200,000 pairs of lambert, all above the horizon: 4.8 MB of f64.
    let pairs = 200_000;
    let req = json!({"model": "lambert", "params": {"albedo": 0.8}, "dtype": "float64",
        "directions": {"grid": {
            "theta_i": {"start": 0.0, "stop": 1.2, "count": 100},
            "phi_i": {"values": [0.0]},
            "theta_o": {"start": 0.0, "stop": 1.2, "count": 50},
            "phi_o": {"start": 0.0, "stop": 6.0, "count": 40}}}});
    let mut c = send_unread(&s, "npy", &req);
    let (head, mut body) = read_head(&mut c);
    assert!(head.starts_with("HTTP/1.1 200"), "{head}");
    assert!(
        head.to_ascii_lowercase().contains("x-streamed: true"),
        "{head}"
    );
    let length: usize = head
        .lines()
        .find_map(|l| {
            l.to_ascii_lowercase()
                .strip_prefix("content-length: ")
                .map(str::to_string)
        })
        .expect("content-length")
        .parse()
        .unwrap();
    assert!(length as u64 > 2 * budget, "{length}");
    // Pieces of 2048 pairs of 24 bytes; three in flight and the metadata room, in units of
    // 1 KiB.
    let in_flight = (3 * 2048 * 24 + 65536) as f64;
    let mut buf = vec![0u8; 16384];
    let mut most_held = 0.0f64;
    let mut reads = 0;
    while body.len() < length {
        let n = c.read(&mut buf).expect("read");
        assert!(n > 0, "closed after {} of {length} bytes", body.len());
        body.extend_from_slice(&buf[..n]);
        reads += 1;
        if reads % 16 == 0 {
            let held = metric(&s, "reflectance_answer_memory_bytes");
            most_held = most_held.max(held);
            assert!(
                held <= in_flight,
                "{held} bytes held, more than {in_flight}"
            );
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    assert!(most_held > 0.0, "the stream held none of the budget");
    let npy = parse_npy(&body);
    assert_eq!(npy.descr, "<f8");
    assert_eq!(npy.shape, [100, 1, 50, 40, 3]);
    let values = f64s(&npy.data);
    assert_eq!(values.len(), 3 * pairs);
    // Lambert: f = ρ/π (closed form) at every pair above the horizon.
    let want = 0.8 / std::f64::consts::PI;
    assert!(
        values.iter().all(|v| (v - want).abs() <= 1e-15),
        "not all ρ/π"
    );
    wait_until("the memory is released", Duration::from_secs(3), || {
        metric(&s, "reflectance_answer_memory_bytes") == 0.0
    });
    // Built whole, the same answer does not fit the budget.
    let whole = Server::start(&["--memory-budget-bytes", &budget_flag]);
    let p = whole
        .post_json("/v1/evaluate?format=npy", &req)
        .problem(422);
    assert!(
        p["detail"].as_str().unwrap().contains("memory budget"),
        "{p}"
    );
}

/// (3) A client that never reads: the work stops once the socket buffers are full (the
/// values counter stops far short of the table), the memory held stays that of the pieces
/// in flight, and the write timeout closes the connection without a valid end.
#[test]
fn a_client_that_never_reads_stops_the_work() {
    let s = Server::start(&["--stream-bytes", STREAM_BYTES, "--write-timeout-ms", "1000"]);
    // 1,000,000 pairs: about 60 MB of JSON.
    let total_values = 3.0 * 1_000_000.0;
    let req = json!({"model": "cook_torrance", "directions": grid(500)});
    let mut c = send_unread(&s, "json", &req);
    let start = Instant::now();
    wait_until("the stream starts", Duration::from_secs(5), || {
        metric(&s, "reflectance_evaluations_total") > 0.0
    });
    // Stops growing: two readings 300 ms apart agree.
    let mut last = -1.0;
    wait_until("the work stops", Duration::from_secs(5), || {
        let now = metric(&s, "reflectance_evaluations_total");
        let still = now == last;
        last = now;
        if !still {
            std::thread::sleep(Duration::from_millis(300));
        }
        still
    });
    assert!(
        last < total_values / 4.0,
        "{last} of {total_values} values computed for a client that reads nothing"
    );
    let held = metric(&s, "reflectance_answer_memory_bytes");
    assert!(held <= (3 * 2048 * 99 + 65536) as f64, "{held}");
    // The write timeout ends it: the memory is back and the stream is counted as aborted.
    wait_until("the connection is closed", Duration::from_secs(5), || {
        metric(&s, "reflectance_streams_aborted_total") == 1.0
            && metric(&s, "reflectance_answer_memory_bytes") == 0.0
    });
    assert!(start.elapsed() < Duration::from_secs(8));
    // What the client finds in its buffers is a chunked answer without its last chunk.
    let raw = read_to_close(&mut c, Vec::new());
    assert!(raw.starts_with(b"HTTP/1.1 200"));
    assert!(!raw.ends_with(b"0\r\n\r\n"), "the body looks complete");
    assert_eq!(metric(&s, "reflectance_evaluations_total"), last);
}

/// (4) A client that goes away while a piece is being computed: that piece's work is
/// cancelled, no later piece is computed, and the stream is counted as aborted.
#[test]
fn a_client_that_goes_away_mid_stream_cancels_the_work() {
    // Pieces of 64 Ki pairs of bagher_sgd with Smith shadowing: tens of milliseconds each.
    let s = Server::start(&["--stream-bytes", "60000000"]);
    let req = json!({"model": "bagher_sgd", "params": {"shadowing": "smith"},
                     "directions": grid(1000)});
    let total_values = 3.0 * 2_000_000.0;
    let mut c = send_unread(&s, "json", &req);
    let (head, _) = read_head(&mut c);
    assert!(head.starts_with("HTTP/1.1 200"), "{head}");
    // Read on until a later piece is being computed, then hang up.
    let mut buf = vec![0u8; 1 << 20];
    let mut got = 0usize;
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        assert!(Instant::now() < deadline, "no piece seen in flight");
        got += c.read(&mut buf).expect("read");
        if got > 8_000_000 && metric(&s, "reflectance_evaluations_in_flight") >= 1.0 {
            break;
        }
    }
    drop(c);
    wait_until("the work is cancelled", Duration::from_secs(3), || {
        metric(&s, "reflectance_streams_aborted_total") == 1.0
            && metric(&s, "reflectance_evaluations_in_flight") == 0.0
    });
    assert!(metric(&s, "reflectance_jobs_cancelled_total") >= 1.0);
    let done = metric(&s, "reflectance_evaluations_total");
    assert!(done < total_values, "{done}");
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(metric(&s, "reflectance_evaluations_total"), done);
}

/// (5) A value the core finds non-finite after the head was sent (an f16 overflow: a
/// Beckmann lobe of roughness 1e-4 at the mirror direction is about 3e7, over f16's 65504)
/// ends the body abnormally: no last chunk, and the stream is counted.
#[test]
fn a_failure_after_the_head_breaks_the_connection() {
    let s = Server::start(&["--stream-bytes", STREAM_BYTES]);
    // 10,000 grazing pairs far from the mirror direction, then the mirror pair (normal
    // incidence and exitance) in the last piece.
    let n = 10_000;
    let mut theta_i = vec![1.2; n];
    let mut theta_o = vec![0.3; n];
    theta_i.push(0.0);
    theta_o.push(0.0);
    let zeros = vec![0.0; n + 1];
    let phi_o = vec![std::f64::consts::PI; n + 1];
    let req = json!({"model": "cook_torrance", "dtype": "float16",
        "params": {"roughness": 1e-4},
        "directions": {"angle_pairs": {"theta_i": theta_i, "phi_i": zeros,
                                       "theta_o": theta_o, "phi_o": phi_o}}});
    let mut c = send_unread(&s, "json", &req);
    let (head, body) = read_head(&mut c);
    assert!(head.starts_with("HTTP/1.1 200"), "{head}");
    let raw = read_to_close(&mut c, body);
    assert!(!raw.ends_with(b"0\r\n\r\n"), "the body looks complete");
    assert!(
        !raw.windows(9).any(|w| w == b"\"timing\":"),
        "the body has its tail"
    );
    wait_until("the stream is counted", Duration::from_secs(3), || {
        metric(&s, "reflectance_streams_aborted_total") == 1.0
    });
}
