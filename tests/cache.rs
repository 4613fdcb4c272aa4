//! Answers named by their request (issue 13): strong ETags, 304 on If-None-Match, and the
//! in-process cache of `/v1/lut` and `/v1/albedo`, in process through the router.

mod common;

use common::*;
use serde_json::{json, Value};

fn lut_body() -> Value {
    json!({"kind": "dfg", "model": "cook_torrance", "size": [8, 4],
           "params": {"distribution": "ggx"}, "accuracy": {"nodes": 8}})
}

fn albedo_body() -> Value {
    json!({"model": "ward", "theta_o": {"values": [0.1, 0.7]}, "accuracy": {"nodes": 8}})
}

fn post(app: &App, path: &str, body: &[u8], extra: &[(&str, &str)]) -> Resp {
    let mut headers = vec![("content-type", "application/json")];
    headers.extend_from_slice(extra);
    app.send("POST", path, &headers, body)
}

#[test]
fn a_repeated_request_is_served_from_the_cache_and_revalidated_with_304() {
    let app = App::start(&[]);
    for (path, body) in [("/v1/lut", lut_body()), ("/v1/albedo", albedo_body())] {
        let url = format!("{path}?format=npy");
        let text = serde_json::to_vec(&body).expect("json");
        let first = post(&app, &url, &text, &[]);
        assert_eq!(first.status, 200, "{path}");
        assert_eq!(first.header("x-cache"), Some("miss"));
        let etag = first.header("etag").expect("etag").to_string();
        assert!(etag.starts_with('"') && etag.len() == 34, "{etag}");
        assert!(first
            .header("cache-control")
            .is_some_and(|c| c.contains("max-age")));
        assert_eq!(first.header("vary"), Some("accept"));

        // The same request written otherwise (key order, spacing) is the same answer.
        let reversed: serde_json::Map<String, Value> = body
            .as_object()
            .expect("object")
            .iter()
            .rev()
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect();
        let reordered = serde_json::to_string_pretty(&reversed).expect("json");
        assert_ne!(reordered.replace([' ', '\n'], ""), body.to_string());
        let second = post(&app, &url, reordered.as_bytes(), &[]);
        assert_eq!(second.status, 200);
        assert_eq!(second.header("x-cache"), Some("hit"));
        assert_eq!(second.header("etag"), Some(etag.as_str()));
        assert_eq!(
            second.body, first.body,
            "{path}: a hit gives the same bytes"
        );
        assert!(second
            .header("server-timing")
            .is_some_and(|t| t.contains("cache;desc=\"hit\"")));

        // A client holding it gets 304 without a body.
        let revalidated = post(&app, &url, &text, &[("if-none-match", &etag)]);
        assert_eq!(revalidated.status, 304, "{path}");
        assert!(revalidated.body.is_empty());
        assert_eq!(revalidated.header("etag"), Some(etag.as_str()));

        // Another format is another answer, with another tag.
        let json_answer = post(&app, path, &text, &[("if-none-match", &etag)]);
        assert_eq!(json_answer.status, 200);
        assert_ne!(json_answer.header("etag"), Some(etag.as_str()));
    }
    assert_eq!(metric(&app, "reflectance_cache_hits_total"), 2.0);
    assert_eq!(metric(&app, "reflectance_cache_misses_total"), 4.0);
    assert_eq!(metric(&app, "reflectance_cache_not_modified_total"), 2.0);
    assert_eq!(metric(&app, "reflectance_cache_entries"), 4.0);
    assert!(metric(&app, "reflectance_cache_bytes") > 0.0);
    // The cache holds bytes, not the memory budget of answers in flight.
    assert_eq!(metric(&app, "reflectance_answer_memory_bytes"), 0.0);
}

#[test]
fn a_changed_request_is_computed_again() {
    let app = App::start(&[]);
    let a = post(&app, "/v1/lut", lut_body().to_string().as_bytes(), &[]);
    let mut other = lut_body();
    other["size"] = json!([8, 5]);
    let b = post(&app, "/v1/lut", other.to_string().as_bytes(), &[]);
    assert_eq!((a.status, b.status), (200, 200));
    assert_eq!(b.header("x-cache"), Some("miss"));
    assert_ne!(a.header("etag"), b.header("etag"));
    assert_eq!(b.json()["shape"], json!([5, 8, 2]));
}

#[test]
fn with_the_cache_off_answers_are_still_named() {
    let app = App::start(&["--cache-bytes", "0"]);
    let text = lut_body().to_string();
    let first = post(&app, "/v1/lut", text.as_bytes(), &[]);
    assert_eq!(first.status, 200);
    assert_eq!(first.header("x-cache"), None);
    let etag = first.header("etag").expect("etag").to_string();
    let again = post(&app, "/v1/lut", text.as_bytes(), &[]);
    assert_eq!(again.header("x-cache"), None);
    assert_eq!(again.header("etag"), Some(etag.as_str()));
    let revalidated = post(
        &app,
        "/v1/lut",
        text.as_bytes(),
        &[("if-none-match", &etag)],
    );
    assert_eq!(revalidated.status, 304);
    assert_eq!(metric(&app, "reflectance_cache_hits_total"), 0.0);
    assert_eq!(metric(&app, "reflectance_cache_entries"), 0.0);
}

#[test]
fn a_bad_request_is_refused_whatever_it_names() {
    let app = App::start(&[]);
    let mut bad = lut_body();
    bad["model"] = json!("nope");
    let r = post(
        &app,
        "/v1/lut",
        bad.to_string().as_bytes(),
        &[("if-none-match", "*")],
    );
    r.problem(422);
    assert_eq!(r.header("etag"), None);
    // Evaluation answers are not named (they are cheap to recompute and may be uploads).
    let e = post(
        &app,
        "/v1/evaluate",
        br#"{"model": "lambert", "directions": {"pairs": {"wi": [[0,0,1]], "wo": [[0,0,1]]}}}"#,
        &[],
    );
    assert_eq!(e.status, 200);
    assert_eq!(e.header("etag"), None);
}
