//! The router in process (`tower::ServiceExt::oneshot`): every table route answers every
//! error class with a problem, and the same mistake gets the same problem, pointer and
//! sentence on every route that can make it (the core resolves every request).

mod common;

use common::*;
use serde_json::{json, Value};

/// A valid body of each table route (a LUT needs a model with a LUT declaration).
fn bases() -> Vec<(&'static str, Value)> {
    vec![
        (
            "/v1/evaluate",
            json!({"model": "cook_torrance",
                   "directions": {"pairs": {"wi": [[0, 0, 1]], "wo": [[0, 0, 1]]}}}),
        ),
        (
            "/v1/albedo",
            json!({"model": "cook_torrance", "theta_o": {"values": [0.5]},
                   "accuracy": {"nodes": 8}}),
        ),
        (
            "/v1/lut",
            json!({"kind": "albedo", "model": "cook_torrance", "size": [2, 2],
                   "accuracy": {"nodes": 8}}),
        ),
        (
            "/v1/plot",
            json!({"model": "cook_torrance", "size": [240, 240], "theta_i": [0.5]}),
        ),
    ]
}

fn with(base: &Value, key: &str, value: Value) -> Value {
    let mut b = base.clone();
    b[key] = value;
    b
}

#[test]
fn the_bases_are_valid() {
    let app = App::start(&[]);
    for (path, body) in bases() {
        assert_eq!(app.post_json(path, &body).status, 200, "{path}");
    }
}

#[test]
fn the_same_mistake_gets_the_same_problem_on_every_route() {
    let app = App::start(&[]);
    // (the mistake, the routes whose body has the field, the pointer it must name)
    let mistakes: Vec<(&str, Value, &[&str], &str)> = vec![
        (
            "model",
            json!("nope"),
            &["/v1/evaluate", "/v1/albedo", "/v1/lut"],
            "/model",
        ),
        (
            "params",
            json!({"roughness": true}),
            &["/v1/evaluate", "/v1/albedo", "/v1/lut", "/v1/plot"],
            "/params/roughness",
        ),
        (
            "params",
            json!({"roughness": [0.1, "x", 0.3]}),
            &["/v1/evaluate", "/v1/albedo", "/v1/lut", "/v1/plot"],
            "/params/roughness",
        ),
        (
            "params",
            json!({"a/b~c": 1}),
            &["/v1/evaluate", "/v1/albedo", "/v1/lut", "/v1/plot"],
            "/params/a~1b~0c",
        ),
        (
            "params",
            json!({"roughness": 7}),
            &["/v1/evaluate", "/v1/albedo", "/v1/lut", "/v1/plot"],
            "/params/roughness",
        ),
        (
            "dtype",
            json!("int8"),
            &["/v1/evaluate", "/v1/albedo", "/v1/lut"],
            "/dtype",
        ),
        (
            "components",
            json!([]),
            &["/v1/evaluate", "/v1/albedo", "/v1/plot"],
            "/components",
        ),
        (
            "components",
            json!(null),
            &["/v1/evaluate", "/v1/albedo", "/v1/plot"],
            "/components",
        ),
        (
            "components",
            json!(["diffuse", "sheen"]),
            &["/v1/evaluate", "/v1/albedo", "/v1/plot"],
            "/components/1",
        ),
    ];
    for (key, value, routes, pointer) in mistakes {
        let mut seen: Option<(&str, Value)> = None;
        for (path, base) in bases() {
            if !routes.contains(&path) {
                continue;
            }
            let p = app
                .post_json(path, &with(&base, key, value.clone()))
                .problem(422);
            let errors = p["errors"].as_array().expect("errors");
            assert_eq!(errors.len(), 1, "{path} {key}={value}: {p}");
            assert_eq!(errors[0]["pointer"], pointer, "{path} {key}={value}: {p}");
            if let Some((first, want)) = &seen {
                assert_eq!(&p, want, "{key}={value}: {first} and {path} differ");
            } else {
                seen = Some((path, p));
            }
        }
    }
}

#[test]
fn every_error_class_on_every_table_route() {
    let app = App::start(&["--max-body-bytes", "2048"]);
    let json_ct = [("Content-Type", "application/json")];
    for (path, base) in bases() {
        let body = serde_json::to_vec(&base).unwrap();
        // 400: malformed, trailing data.
        app.post(path, &json_ct, b"{\"model\": ").problem(400);
        let mut trailing = body.clone();
        trailing.extend_from_slice(b" x");
        app.post(path, &json_ct, &trailing).problem(400);
        // 400: a format the route does not offer; 406: an Accept it cannot meet.
        let p = app
            .post(&format!("{path}?format=xml"), &json_ct, &body)
            .problem(400);
        assert!(p["detail"].as_str().unwrap().contains(path), "{p}");
        let p = app
            .post(
                path,
                &[
                    ("Content-Type", "application/json"),
                    ("Accept", "text/html"),
                ],
                &body,
            )
            .problem(406);
        assert!(p["detail"].as_str().unwrap().contains(path), "{p}");
        // 415: no or a wrong content type.
        app.post(path, &[], &body).problem(415);
        app.post(path, &[("Content-Type", "text/plain")], &body)
            .problem(415);
        // 413: over the body limit.
        let p = app.post(path, &json_ct, &vec![b' '; 4096]).problem(413);
        assert_eq!(p["type"], "urn:reflectance:problem:payload-too-large");
        // 422: an unknown field, a missing one.
        let p = app
            .post_json(path, &with(&base, "bogus", json!(1)))
            .problem(422);
        assert!(p["detail"].as_str().unwrap().contains("bogus"), "{p}");
        let mut missing = base.clone();
        missing.as_object_mut().unwrap().remove("model");
        let p = app.post_json(path, &missing).problem(422);
        assert_eq!(p["errors"][0]["pointer"], "/model");
        // 405 with Allow.
        let r = app.get(path);
        r.problem(405);
        assert_eq!(r.header("allow"), Some("POST"));
        // Every answer of a table route carries Server-Timing, refusals included.
        let r = app.post(path, &[], &body);
        assert_eq!(
            r.header("server-timing"),
            Some("eval;dur=0.000, encode;dur=0.000"),
            "{path}"
        );
    }
    app.get("/v1/nothing").problem(404);
    app.get("/v1/models/nope").problem(404);
    let r = app.send("DELETE", "/healthz", &[], b"");
    r.problem(405);
}

#[test]
fn every_listed_route_is_served() {
    let app = App::start(&[]);
    for route in reflectance::app::ROUTES {
        let path = route.path.replace("{name}", "lambert");
        let r = app.send(&route.method.to_uppercase(), &path, &[], b"");
        assert!(
            r.status != 404 && r.status != 405,
            "{} {path}: {}",
            route.method,
            r.status
        );
    }
}

#[test]
fn plot_answers_svg_by_default_and_png_on_request() {
    let app = App::start(&[]);
    let body = json!({"model": "lambert", "size": [240, 240], "theta_i": [0.5]});
    let svg = app.post_json("/v1/plot", &body);
    assert_eq!(svg.status, 200);
    assert_eq!(svg.header("content-type"), Some("image/svg+xml"));
    let text = String::from_utf8(svg.body.clone()).unwrap();
    assert!(
        text.contains("<svg") && text.contains("lambert"),
        "{}",
        &text[..200]
    );
    assert!(svg.header("server-timing").is_some());
    // The same request gives the same bytes.
    assert_eq!(app.post_json("/v1/plot", &body).body, svg.body);
    let png = app.post_json("/v1/plot?format=png", &body);
    assert_eq!(png.header("content-type"), Some("image/png"));
    assert_eq!(&png.body[..8], b"\x89PNG\r\n\x1a\n");
}

#[test]
fn binary_lut_answers_carry_the_per_row_metadata_as_far_as_it_fits() {
    let app = App::start(&[]);
    let lut = |rows: usize, format: &str| {
        let body = json!({"kind": "albedo", "model": "cook_torrance", "size": [1, rows],
                          "accuracy": {"nodes": 4}});
        app.post_json(&format!("/v1/lut?format={format}"), &body)
    };
    // A small table: every per-row list, as in the JSON answer.
    let json_answer = lut(16, "json").json();
    let raw = lut(16, "raw");
    assert_eq!(raw.status, 200);
    let meta: Value = serde_json::from_str(raw.header("x-lut-metadata").expect("metadata"))
        .expect("metadata is JSON");
    assert_eq!(meta["axes"], json_answer["axes"]);
    assert_eq!(meta["row_info"], json_answer["row_info"]);
    assert_eq!(meta["axes"][1]["values"].as_array().map(Vec::len), Some(16));
    assert!(meta.get("omitted").is_none());
    // Larger: row_info first, then the parameter values give way, and the header says so.
    for (rows, gone) in [
        (200, vec!["row_info"]),
        (1024, vec!["row_info", "axes/values"]),
    ] {
        let r = lut(rows, "npy");
        assert_eq!(r.status, 200);
        let text = r.header("x-lut-metadata").expect("metadata");
        assert!(text.len() <= 8 * 1024, "{rows} rows: {} bytes", text.len());
        let meta: Value = serde_json::from_str(text).expect("JSON");
        assert_eq!(meta["omitted"]["fields"], json!(gone), "{rows} rows");
        let values = meta["axes"][1]["values"].as_array().map(Vec::len);
        assert_eq!(values, (gone.len() == 1).then_some(rows), "{rows} rows");
    }
}

#[test]
fn bands_of_rows_over_http_concatenate_to_the_whole_table() {
    let app = App::start(&[]);
    let body = |rows: Option<(u64, u64)>| {
        let mut b = json!({"kind": "dfg", "model": "cook_torrance", "size": [6, 7],
                           "params": {"distribution": "ggx", "geometry": "smith"},
                           "roughness": {"mapping": "perceptual"}, "dtype": "f16",
                           "accuracy": {"tolerance": 1e-3}});
        if let Some((start, stop)) = rows {
            b["rows"] = json!({"start": start, "stop": stop});
        }
        b
    };
    let whole = app.post_json("/v1/lut?format=raw", &body(None));
    assert_eq!(whole.status, 200);
    let mut joined = Vec::new();
    for band in [(0, 3), (3, 4), (4, 7)] {
        let r = app.post_json("/v1/lut?format=raw", &body(Some(band)));
        assert_eq!(r.status, 200, "{band:?}");
        assert_eq!(
            r.header("x-shape"),
            Some(format!("{},6,2", band.1 - band.0).as_str())
        );
        joined.extend_from_slice(&r.body);
    }
    assert_eq!(joined, whole.body);
}
