//! The contract of `/v1/evaluate` and the operational endpoints: the router in process for
//! answers and errors, the real server binary on a free port for what needs a socket (the
//! listener, shedding, signals, the healthcheck command).

mod common;

use brdf::{Components, DirectionsInput, EvalOptions, Params, Precision};
use common::*;
use serde_json::{json, Value};
use std::time::Duration;

/// The reference table from direct core calls, for a request's model, params, directions,
/// components and cosine weighting.
fn reference(req: &Value) -> (Vec<usize>, Vec<f64>) {
    let model = brdf::models::find(req["model"].as_str().unwrap()).unwrap();
    let info = model.info();
    let raw: Vec<(String, brdf::ParamInput)> = req
        .get("params")
        .and_then(Value::as_object)
        .map(|m| {
            m.iter()
                .map(|(k, v)| (k.clone(), serde_json::from_value(v.clone()).unwrap()))
                .collect()
        })
        .unwrap_or_default();
    let params =
        Params::resolve(info.parameters, raw.iter().map(|(k, v)| (k.as_str(), v))).unwrap();
    let b = model.prepare(&params).unwrap();
    let dirs: DirectionsInput = serde_json::from_value(req["directions"].clone()).unwrap();
    let dirs = dirs.validate().unwrap();
    let components = match req.get("components") {
        Some(list) => Components::of(
            &list
                .as_array()
                .unwrap()
                .iter()
                .map(|c| brdf::Component::from_name(c.as_str().unwrap()).unwrap())
                .collect::<Vec<_>>(),
        ),
        None => info.all_components(),
    };
    let opts = EvalOptions {
        components,
        cosine_weighted: req["cosine_weighted"].as_bool().unwrap_or(false),
        precision: if req["precision"] == "fast" {
            Precision::Fast
        } else {
            Precision::Reference
        },
    };
    let mut shape = dirs.shape();
    shape.push(3);
    (shape, brdf::evaluate(b.as_ref(), &dirs, &opts).unwrap())
}

fn direction_sets() -> Vec<(&'static str, Value)> {
    vec![
        (
            "pairs",
            json!({"pairs": {"wi": [[0, 0, 1], [0.6, 0, 0.8], [0, 0.6, -0.8]],
                             "wo": [[0.6, 0, 0.8], [-0.48, 0.6, 0.64], [0, 0, 1]]}}),
        ),
        (
            "angle_pairs",
            json!({"angle_pairs": {"theta_i": [0.1, 0.7, std::f64::consts::FRAC_PI_2, 1.2],
                                   "phi_i": [0, 1, 2, 3],
                                   "theta_o": [0.3, 0.2, 0.4, 1.9],
                                   "phi_o": [3.1, 0, 1, 2]}}),
        ),
        (
            "grid",
            json!({"grid": {"theta_i": {"start": 0, "stop": 1.5, "count": 4},
                            "phi_i": {"values": [0, 0.5]},
                            "theta_o": {"start": 0.1, "stop": 1.55, "count": 3},
                            "phi_o": {"start": 0, "stop": std::f64::consts::PI, "count": 5}}}),
        ),
        (
            "isotropic_grid",
            json!({"isotropic_grid": {"theta_i": {"start": 0, "stop": 1.5, "count": 5},
                                      "theta_o": {"values": [0.2, 0.9]},
                                      "phi_d": {"start": 0, "stop": std::f64::consts::PI, "count": 3}}}),
        ),
        (
            "rusinkiewicz",
            json!({"rusinkiewicz": {"theta_h": {"start": 0, "stop": 1.5, "count": 4},
                                    "theta_d": {"start": 0, "stop": 1.5, "count": 3},
                                    "phi_d": {"values": [0, 1, 2]}}}),
        ),
    ]
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()) || (a - b).abs() < 1e-300
}

#[test]
fn operational_endpoints() {
    let s = Server::start(&[]);
    let r = s.get("/healthz");
    assert_eq!(r.status, 200);
    assert_eq!(r.json()["status"], "ok");
    let r = s.get("/readyz");
    assert_eq!(r.status, 200);
    assert_eq!(r.json()["status"], "ready");
    let r = s.get("/version");
    assert_eq!(r.status, 200);
    let v = r.json();
    assert_eq!(v["name"], "reflectance");
    assert_eq!(v["version"], env!("CARGO_PKG_VERSION"));
    let r = s.get("/openapi.json");
    assert_eq!(r.status, 200);
    assert_eq!(r.header("content-type"), Some("application/json"));
    let file = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/openapi/openapi.json")).unwrap();
    assert_eq!(r.body, file);

    // One evaluation so that every metric family has a sample.
    let ok = s.post_json(
        "/v1/evaluate",
        &json!({"model": "lambert", "directions": {"pairs": {"wi": [[0, 0, 1]], "wo": [[0, 0, 1]]}}}),
    );
    assert_eq!(ok.status, 200);
    let r = s.get("/metrics");
    assert_eq!(r.status, 200);
    assert!(r.header("content-type").unwrap().starts_with("text/plain"));
    let text = String::from_utf8(r.body).unwrap();
    for needle in [
        "reflectance_http_requests_total{route=\"/v1/evaluate\",status=\"200\"} 1",
        "reflectance_http_request_duration_seconds_bucket{route=\"/v1/evaluate\",le=\"+Inf\"} 1",
        "reflectance_evaluations_total 3",
        "reflectance_response_bytes_total ",
        "reflectance_requests_shed_total 0",
        "reflectance_http_requests_total{route=\"/healthz\",status=\"200\"} 1",
    ] {
        assert!(text.contains(needle), "metrics lack `{needle}`:\n{text}");
    }
}

#[test]
fn models_are_listed_and_described() {
    let s = App::start(&[]);
    let r = s.get("/v1/models");
    assert_eq!(r.status, 200);
    let list = r.json();
    let names: Vec<&str> = list["models"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["name"].as_str().unwrap())
        .collect();
    let registry: Vec<&str> = brdf::models::MODELS.iter().map(|m| m.info().name).collect();
    assert_eq!(names, registry);
    for m in brdf::models::MODELS {
        let info = m.info();
        let r = s.get(&format!("/v1/models/{}", info.name));
        assert_eq!(r.status, 200);
        let one = r.json();
        assert_eq!(one["name"], info.name);
        assert_eq!(
            one["parameters"].as_array().unwrap().len(),
            info.parameters.len()
        );
        for p in one["parameters"].as_array().unwrap() {
            assert!(["scalar", "rgb", "enum"].contains(&p["kind"].as_str().unwrap()));
            assert!(p["description"].is_string() && !p["default"].is_null());
        }
    }
    let p = s.get("/v1/models/no_such_model").problem(404);
    assert!(p["detail"].as_str().unwrap().contains("no_such_model"));
}

/// Every model (default parameters) and every direction kind, as JSON, equals the core.
#[test]
fn json_matches_the_core_for_every_model_and_direction_kind() {
    let s = App::start(&[]);
    for m in brdf::models::MODELS {
        let name = m.info().name;
        for (kind, dirs) in direction_sets() {
            for cosine in [false, true] {
                let req = json!({"model": name, "directions": dirs, "cosine_weighted": cosine});
                let r = s.post_json("/v1/evaluate", &req);
                assert_eq!(
                    r.status,
                    200,
                    "{name} {kind}: {}",
                    String::from_utf8_lossy(&r.body)
                );
                let st = r.header("server-timing").expect("Server-Timing");
                assert!(
                    st.starts_with("eval;dur=") && st.contains(", encode;dur="),
                    "{st}"
                );
                let v = r.json();
                let (shape, want) = reference(&req);
                assert_eq!(v["model"], name);
                assert_eq!(v["precision"], "reference");
                assert_eq!(v["directions"], kind);
                assert_eq!(v["channels"], json!(["r", "g", "b"]));
                assert_eq!(v["dtype"], "float64");
                assert_eq!(v["cosine_weighted"], cosine);
                assert!(v["reciprocal"].is_boolean());
                assert!(v["params"].is_object());
                assert!(v["timing"]["eval_ms"].as_f64().unwrap() >= 0.0);
                assert!(v["timing"]["encode_ms"].as_f64().unwrap() >= 0.0);
                let got_shape: Vec<usize> = serde_json::from_value(v["shape"].clone()).unwrap();
                assert_eq!(got_shape, shape);
                let got: Vec<f64> = serde_json::from_value(v["values"].clone()).unwrap();
                assert_eq!(got.len(), want.len());
                for (i, (a, b)) in got.iter().zip(&want).enumerate() {
                    // JSON numbers round-trip f64 exactly.
                    assert_eq!(a, b, "{name} {kind} value {i}");
                }
            }
        }
    }
}

#[test]
fn lambert_closed_form_params_components_and_fast() {
    let s = App::start(&[]);
    let req = json!({"model": "lambert", "params": {"albedo": [0.2, 0.4, 0.6]},
        "components": ["diffuse"],
        "directions": {"pairs": {"wi": [[0, 0, 1], [0, 0, -1]], "wo": [[0.6, 0, 0.8], [0, 0, 1]]}}});
    let v = s.post_json("/v1/evaluate", &req).json();
    let pi = std::f64::consts::PI;
    let want = [0.2 / pi, 0.4 / pi, 0.6 / pi, 0.0, 0.0, 0.0];
    let got: Vec<f64> = serde_json::from_value(v["values"].clone()).unwrap();
    for (a, b) in got.iter().zip(want) {
        assert!(close(*a, b, 1e-15), "{a} vs {b}");
    }
    assert_eq!(v["params"]["albedo"], json!([0.2, 0.4, 0.6]));
    assert_eq!(v["components"], json!(["diffuse"]));

    // precision "fast": every registered model has a fast path, so every one answers (the
    // core's refusal for a model without one is tested with a test double in
    // crates/brdf/tests/fast_refusal.rs).
    for m in brdf::models::MODELS {
        let info = m.info();
        let defaults = Params::defaults(info.parameters);
        assert!(
            m.prepare(&defaults).unwrap().fast().is_some(),
            "{}: no fast path",
            info.name
        );
        let req = json!({"model": info.name, "precision": "fast",
            "directions": {"angle_pairs": {"theta_i": [0.3], "phi_i": [0], "theta_o": [0.5], "phi_o": [2]}}});
        let r = s.post_json("/v1/evaluate", &req);
        assert_eq!(r.status, 200);
        let v = r.json();
        assert_eq!(v["precision"], "fast");
        let got: Vec<f64> = serde_json::from_value(v["values"].clone()).unwrap();
        let (_, want) = reference(&req);
        for (a, b) in got.iter().zip(&want) {
            // The fast path's documented bound: 1e-4 relative (values > 1e-30).
            assert!(
                (a - b).abs() <= 1e-4 * a.abs().max(b.abs()) + 1e-30,
                "{}: {a} vs {b}",
                info.name
            );
        }
    }
}

#[test]
fn npy_and_raw_match_the_core_in_every_dtype() {
    let s = App::start(&[]);
    for (kind, dirs) in direction_sets() {
        let base = json!({"model": "lambert", "params": {"albedo": [0.1, 0.5, 0.9]},
                          "directions": dirs, "cosine_weighted": true});
        let (shape, want) = reference(&base);
        for (dtype, descr) in [
            (None, "<f4"),
            (Some("float64"), "<f8"),
            (Some("float16"), "<f2"),
            (Some("<f4"), "<f4"),
        ] {
            let mut req = base.clone();
            if let Some(d) = dtype {
                req["dtype"] = json!(d);
            }
            // By Accept header and by ?format=.
            let body = serde_json::to_vec(&req).unwrap();
            let r = s.post(
                "/v1/evaluate",
                &[
                    ("Content-Type", "application/json"),
                    ("Accept", "application/x-npy"),
                ],
                &body,
            );
            assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
            assert_eq!(r.header("content-type"), Some("application/x-npy"));
            assert!(r.header("server-timing").is_some());
            let npy = parse_npy(&r.body);
            assert_eq!(npy.descr, descr, "{kind}");
            assert_eq!(npy.shape, shape, "{kind}");
            match descr {
                "<f4" => {
                    let got = f32s(&npy.data);
                    assert_eq!(got.len(), want.len());
                    for (a, b) in got.iter().zip(&want) {
                        assert_eq!(*a, *b as f32);
                    }
                }
                "<f8" => assert_eq!(f64s(&npy.data), want),
                _ => {
                    let got = f16s(&npy.data);
                    for (a, b) in got.iter().zip(&want) {
                        assert_eq!(*a, half::f16::from_f64(*b));
                    }
                }
            }
            let raw = s.post_json("/v1/evaluate?format=raw", &req);
            assert_eq!(raw.status, 200);
            assert_eq!(raw.header("content-type"), Some("application/octet-stream"));
            assert_eq!(raw.header("x-dtype"), Some(descr));
            let xs: Vec<usize> = raw
                .header("x-shape")
                .unwrap()
                .split(',')
                .map(|d| d.parse().unwrap())
                .collect();
            assert_eq!(xs, shape);
            assert_eq!(raw.header("x-model"), Some("lambert"));
            assert_eq!(raw.header("x-precision"), Some("reference"));
            assert_eq!(raw.header("x-channels"), Some("r,g,b"));
            assert_eq!(raw.header("x-cosine-weighted"), Some("true"));
            assert_eq!(
                raw.body, npy.data,
                "raw is the npy data without the preamble"
            );
        }
    }
    // JSON with an explicit dtype rounds the values to it.
    let req = json!({"model": "lambert", "dtype": "float32",
        "directions": {"pairs": {"wi": [[0, 0, 1]], "wo": [[0, 0, 1]]}}});
    let v = s.post_json("/v1/evaluate", &req).json();
    assert_eq!(v["dtype"], "float32");
    let x = v["values"][0].as_f64().unwrap();
    assert_eq!(x as f32, (0.5 / std::f64::consts::PI) as f32);
}

/// The MERL `.binary` answer, read back with a reader written from docs/formats.md §1.
#[test]
fn merl_binary_reads_back() {
    let s = App::start(&[]);
    let albedo = [0.2, 0.4, 0.6];
    let req = json!({"model": "lambert", "params": {"albedo": albedo}, "directions": {"merl": {}}});
    let r = s.post_json("/v1/evaluate?format=merl", &req);
    assert_eq!(r.status, 200);
    assert_eq!(r.header("content-type"), Some("application/x-merl-binary"));
    assert_eq!(r.header("x-sampling"), Some("bin_lower_edge"));
    assert!(r.header("server-timing").is_some());
    let b = &r.body;
    assert_eq!(b.len(), 34_992_012);
    let dims: Vec<i32> = (0..3)
        .map(|k| i32::from_le_bytes(b[4 * k..4 * k + 4].try_into().unwrap()))
        .collect();
    assert_eq!(dims, [90, 90, 180]);
    let n = 1_458_000;
    let scale = [1.0 / 1500.0, 1.15 / 1500.0, 1.66 / 1500.0];
    let value = |ch: usize, ind: usize| {
        let o = 12 + 8 * (ch * n + ind);
        f64::from_le_bytes(b[o..o + 8].try_into().unwrap())
    };
    let mut invalid = 0;
    for ind in 0..n {
        let stored = [value(0, ind), value(1, ind), value(2, ind)];
        if stored.iter().any(|v| *v < 0.0) {
            assert_eq!(
                stored, [-1.0; 3],
                "invalid bins hold -1 in all three blocks"
            );
            assert!(brdf::geometry::merl::bin_directions(ind).is_none());
            invalid += 1;
        } else {
            for ch in 0..3 {
                let f = stored[ch] * scale[ch];
                assert!(
                    close(f, albedo[ch] / std::f64::consts::PI, 1e-14),
                    "bin {ind} ch {ch}: {f}"
                );
            }
        }
    }
    assert_eq!(invalid, 346_570);
    // Spot-check the worked example of docs/formats.md §1: ind = i_phi + 180 i_d + 16200 i_h.
    let (i, j, k) = (10, 20, 30);
    assert!(value(0, k + 180 * j + 16200 * i) > 0.0);

    // The same layout as .npy: unscaled, 0 in invalid bins, shape (90, 90, 180, 3).
    let r = s.post_json(
        "/v1/evaluate?format=npy",
        &json!({"model": "lambert", "params": {"albedo": albedo},
        "directions": {"merl": {}}, "dtype": "float64"}),
    );
    let npy = parse_npy(&r.body);
    assert_eq!(npy.shape, [90, 90, 180, 3]);
    assert_eq!(r.header("x-sampling"), Some("bin_lower_edge"));
    let vals = f64s(&npy.data);
    let zeros = vals
        .chunks(3)
        .filter(|c| c.iter().all(|v| *v == 0.0))
        .count();
    assert_eq!(zeros, 346_570);

    // JSON says which sampling rule.
    let r = s.post_json(
        "/v1/evaluate",
        &json!({"model": "lambert", "directions": {"merl": {}}}),
    );
    assert_eq!(r.status, 200);
    let v = r.json();
    assert_eq!(v["sampling"], "bin_lower_edge");
    assert_eq!(v["values"].as_array().unwrap().len(), 3 * n);
}

#[test]
fn every_error_class_is_a_problem() {
    let s = App::start(&["--max-body-bytes", "4096"]);
    let ok_dirs = json!({"pairs": {"wi": [[0, 0, 1]], "wo": [[0, 0, 1]]}});
    let json_ct = [("Content-Type", "application/json")];

    // Malformed JSON, trailing garbage.
    s.post("/v1/evaluate", &json_ct, b"{\"model\": ")
        .problem(400);
    s.post(
        "/v1/evaluate",
        &json_ct,
        b"{\"model\": \"lambert\", \"directions\": {\"merl\": {}}} x",
    )
    .problem(400);
    // A number beyond the range of a double is a field error, not a syntax error.
    let p = s
        .post(
            "/v1/evaluate",
            &json_ct,
            br#"{"model": "lambert", "params": {"albedo": 1e400}, "directions": {"merl": {}}}"#,
        )
        .problem(422);
    assert_eq!(p["errors"][0]["pointer"], "/params/albedo");
    // A path that is not UTF-8: axum's own rejection, as a problem.
    let p = s.get("/v1/models/%FF").problem(400);
    assert!(p["detail"].as_str().unwrap().contains("UTF-8"), "{p}");
    // Wrong or missing content type.
    s.post("/v1/evaluate", &[("Content-Type", "text/plain")], b"{}")
        .problem(415);
    s.post("/v1/evaluate", &[], b"{}").problem(415);
    // Missing field, wrong type, unknown field, null.
    let p = s
        .post_json("/v1/evaluate", &json!({"model": "lambert"}))
        .problem(422);
    assert_eq!(p["errors"][0]["pointer"], "/directions");
    let p = s
        .post_json("/v1/evaluate", &json!({"model": 3, "directions": ok_dirs}))
        .problem(422);
    assert_eq!(p["errors"][0]["pointer"], "/model");
    let p = s
        .post_json(
            "/v1/evaluate",
            &json!({"model": "lambert", "directions": ok_dirs, "bogus": 1}),
        )
        .problem(422);
    assert!(p["detail"].as_str().unwrap().contains("bogus"));
    let p = s
        .post_json(
            "/v1/evaluate",
            &json!({"model": "lambert", "directions": ok_dirs, "dtype": null}),
        )
        .problem(422);
    assert_eq!(p["errors"][0]["pointer"], "/dtype");
    let p = s
        .post_json(
            "/v1/evaluate",
            &json!({"model": "lambert", "directions": {"sphere": {}}}),
        )
        .problem(422);
    assert_eq!(p["errors"][0]["pointer"], "/directions");
    let p = s.post_json("/v1/evaluate", &json!({"model": "lambert",
        "directions": {"grid": {"theta_i": {"start": 0}, "phi_i": {"values": [0]}, "theta_o": {"values": [0]}, "phi_o": {"values": [0]}}}})).problem(422);
    assert_eq!(p["errors"][0]["pointer"], "/directions/grid/theta_i");
    // Unknown model, parameter errors, components, precision, dtype, directions: pointers.
    let r = s.post_json(
        "/v1/evaluate",
        &json!({"model": "nope", "directions": ok_dirs}),
    );
    assert_eq!(
        r.header("server-timing"),
        Some("eval;dur=0.000, encode;dur=0.000")
    );
    let p = r.problem(422);
    assert_eq!(p["errors"][0]["pointer"], "/model");
    let p = s
        .post_json(
            "/v1/evaluate",
            &json!({"model": "lambert", "params": {"albedo": 1.5, "sheen": 1, "a/b": true},
                    "components": ["diffuse", "specular"], "precision": "exact", "dtype": "int8",
                    "directions": {"pairs": {"wi": [[0, 0, 1], [0, 0, 0.5]], "wo": [[0, 0, 1], [1, 0, 0]]}}}),
        )
        .problem(422);
    let pointers: Vec<&str> = p["errors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["pointer"].as_str().unwrap())
        .collect();
    for want in [
        "/params/albedo",
        "/params/sheen",
        "/params/a~1b",
        "/components/1",
        "/precision",
        "/dtype",
        "/directions/pairs/wi/1",
    ] {
        assert!(pointers.contains(&want), "{want} missing from {pointers:?}");
    }
    assert_eq!(p["type"], "urn:reflectance:problem:validation");
    let p = s
        .post_json(
            "/v1/evaluate",
            &json!({"model": "lambert", "components": [], "directions": ok_dirs}),
        )
        .problem(422);
    assert_eq!(p["errors"][0]["pointer"], "/components");
    let p = s.post_json("/v1/evaluate", &json!({"model": "lambert",
        "directions": {"grid": {"theta_i": {"start": 0, "stop": 1, "count": 0}, "phi_i": {"values": []}, "theta_o": {"values": [0]}, "phi_o": {"values": [0]}}}})).problem(422);
    let pointers: Vec<&str> = p["errors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["pointer"].as_str().unwrap())
        .collect();
    assert_eq!(
        pointers,
        [
            "/directions/grid/theta_i/count",
            "/directions/grid/phi_i/values"
        ]
    );
    // MERL format needs the MERL layout.
    let p = s
        .post_json(
            "/v1/evaluate?format=merl",
            &json!({"model": "lambert", "directions": ok_dirs}),
        )
        .problem(422);
    assert_eq!(p["errors"][0]["pointer"], "/directions");
    // Bad format, unacceptable Accept.
    s.post_json(
        "/v1/evaluate?format=xml",
        &json!({"model": "lambert", "directions": ok_dirs}),
    )
    .problem(400);
    let body = serde_json::to_vec(&json!({"model": "lambert", "directions": ok_dirs})).unwrap();
    s.post(
        "/v1/evaluate",
        &[
            ("Content-Type", "application/json"),
            ("Accept", "text/html"),
        ],
        &body,
    )
    .problem(406);
    // Unknown route, wrong method.
    s.get("/v2/nothing").problem(404);
    s.get("/").problem(404);
    let r = s.get("/v1/evaluate");
    r.problem(405);
    assert_eq!(r.header("allow"), Some("POST"));
    let r = s.send("DELETE", "/healthz", &[], b"");
    r.problem(405);
    assert!(r.header("allow").unwrap().contains("GET"));
    // Too large a body.
    let big = vec![b' '; 10_000];
    let p = s.post("/v1/evaluate", &json_ct, &big).problem(413);
    assert_eq!(p["type"], "urn:reflectance:problem:payload-too-large");
}

#[test]
fn work_limit_is_checked_before_anything_else() {
    let s = App::start(&["--max-evaluations", "10"]);
    let ok = s.post_json("/v1/evaluate", &json!({"model": "lambert",
        "directions": {"isotropic_grid": {"theta_i": {"start": 0, "stop": 1, "count": 2}, "theta_o": {"values": [0.1]}, "phi_d": {"start": 0, "stop": 1, "count": 5}}}}));
    assert_eq!(ok.status, 200);
    let p = s.post_json("/v1/evaluate", &json!({"model": "lambert",
        "directions": {"isotropic_grid": {"theta_i": {"start": 0, "stop": 1, "count": 11}, "theta_o": {"values": [0.1]}, "phi_d": {"values": [0]}}}})).problem(422);
    assert_eq!(p["type"], "urn:reflectance:problem:work-limit");
    assert_eq!(p["errors"][0]["pointer"], "/directions");
    assert!(p["detail"].as_str().unwrap().contains("10"));
    // Absurd grids are refused at once, and before the (invalid) params are looked at.
    let p = s
        .post_json(
            "/v1/evaluate",
            &json!({"model": "lambert", "params": {"albedo": 7},
        "directions": {"grid": {"theta_i": {"start": 0, "stop": 1, "count": 4000000000u64},
            "phi_i": {"start": 0, "stop": 1, "count": 4000000000u64},
            "theta_o": {"start": 0, "stop": 1, "count": 4000000000u64},
            "phi_o": {"start": 0, "stop": 1, "count": 4000000000u64}}}}),
        )
        .problem(422);
    assert_eq!(p["type"], "urn:reflectance:problem:work-limit");
    let p = s
        .post_json(
            "/v1/evaluate",
            &json!({"model": "lambert", "directions": {"merl": {}}}),
        )
        .problem(422);
    assert!(p["detail"].as_str().unwrap().contains("1458000"));
}

/// Issue 10: `/v1/evaluate` is admitted by cost, its pairs weighted by the model's measured
/// cost per evaluation (`bench/results/eval_cost.md`: `cook_torrance` defaults 1 unit,
/// `bagher_sgd` with fitted G1 6.2, with smith 7.8): the same 1,000 pairs pass for the first
/// two and are refused for the third under a limit of 7,000 units, whether built whole or
/// streamed.
#[test]
fn evaluate_is_admitted_by_cost() {
    let grid = json!({"isotropic_grid": {"theta_i": {"start": 0, "stop": 1, "count": 10},
        "theta_o": {"values": [0.1, 0.5]}, "phi_d": {"start": 0, "stop": 3, "count": 50}}});
    for stream in ["100000000", "1000"] {
        let s = App::start(&["--max-evaluate-cost", "7000", "--stream-bytes", stream]);
        let ok = s.post_json(
            "/v1/evaluate",
            &json!({"model": "cook_torrance", "directions": grid}),
        );
        assert_eq!(ok.status, 200, "streamed above {stream} bytes");
        let ok = s.post_json(
            "/v1/evaluate",
            &json!({"model": "bagher_sgd", "directions": grid}),
        );
        assert_eq!(ok.status, 200, "bagher_sgd fitted G1, 6,200 units");
        let p = s
            .post_json(
                "/v1/evaluate",
                &json!({"model": "bagher_sgd", "params": {"shadowing": "smith"}, "directions": grid}),
            )
            .problem(422);
        assert_eq!(p["type"], "urn:reflectance:problem:work-limit");
        assert_eq!(p["errors"][0]["pointer"], "/directions");
        let detail = p["detail"].as_str().unwrap();
        assert!(
            detail.contains("7800") && detail.contains("--max-evaluate-cost"),
            "{detail}"
        );
    }
}

fn merl_npy_body() -> Vec<u8> {
    serde_json::to_vec(&json!({"model": "lambert", "directions": {"merl": {}}})).unwrap()
}

#[test]
fn overload_is_shed_with_retry_after() {
    let s = Server::start(&["--max-concurrent", "1"]);
    let addr = s.addr;
    let body = merl_npy_body();
    let threads: Vec<_> = (0..8)
        .map(|_| {
            let body = body.clone();
            std::thread::spawn(move || {
                request(
                    addr,
                    "POST",
                    "/v1/evaluate?format=json",
                    &[("Content-Type", "application/json")],
                    &body,
                )
            })
        })
        .collect();
    let answers: Vec<Resp> = threads.into_iter().map(|t| t.join().unwrap()).collect();
    let ok = answers.iter().filter(|r| r.status == 200).count();
    let shed: Vec<&Resp> = answers.iter().filter(|r| r.status == 503).collect();
    assert!(ok >= 1, "at least one request is served");
    assert!(!shed.is_empty(), "some requests are shed");
    assert_eq!(ok + shed.len(), answers.len());
    for r in &shed {
        let p = r.problem(503);
        assert_eq!(p["type"], "urn:reflectance:problem:overloaded");
        assert_eq!(r.header("retry-after"), Some("1"));
    }
    let metrics = String::from_utf8(s.get("/metrics").body).unwrap();
    assert!(
        metrics.contains(&format!("reflectance_requests_shed_total {}", shed.len())),
        "{metrics}"
    );
}

#[test]
fn deadline_cancels_and_answers_503() {
    let s = App::start(&["--deadline-ms", "5"]);
    let r = s.post(
        "/v1/evaluate?format=npy",
        &[("Content-Type", "application/json")],
        &merl_npy_body(),
    );
    let p = r.problem(503);
    assert_eq!(p["type"], "urn:reflectance:problem:deadline-exceeded");
    assert!(r.header("server-timing").unwrap().starts_with("eval;dur="));
    assert!(r.header("retry-after").is_some());
    // The cancelled work stops and gives its slot back; small requests still work.
    let start = std::time::Instant::now();
    loop {
        let m = String::from_utf8(s.get("/metrics").body).unwrap();
        if m.contains("reflectance_evaluations_in_flight 0") {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "cancelled work did not stop"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let ok = s.post_json("/v1/evaluate", &json!({"model": "lambert", "directions": {"pairs": {"wi": [[0, 0, 1]], "wo": [[0, 0, 1]]}}}));
    assert_eq!(ok.status, 200);
    let m = String::from_utf8(s.get("/metrics").body).unwrap();
    assert!(m.contains("reflectance_deadline_exceeded_total 1"), "{m}");
    assert!(m.contains("reflectance_evaluations_in_flight 0"), "{m}");
}

#[test]
fn sigterm_drains_requests_in_flight() {
    let mut s = Server::start(&["--drain-delay-ms", "1500"]);
    let addr = s.addr;
    let body = merl_npy_body();
    let threads: Vec<_> = (0..3)
        .map(|_| {
            let body = body.clone();
            std::thread::spawn(move || {
                request(
                    addr,
                    "POST",
                    "/v1/evaluate?format=npy",
                    &[("Content-Type", "application/json")],
                    &body,
                )
            })
        })
        .collect();
    std::thread::sleep(Duration::from_millis(150));
    s.sigterm();
    // During the drain delay the server still answers, and says it is not ready.
    std::thread::sleep(Duration::from_millis(100));
    let r = s.get("/readyz");
    let p = r.problem(503);
    assert_eq!(p["type"], "urn:reflectance:problem:draining");
    assert_eq!(s.get("/healthz").status, 200);
    for t in threads {
        let r = t.join().unwrap();
        assert_eq!(r.status, 200, "an in-flight request was lost");
        let npy = parse_npy(&r.body);
        assert_eq!(npy.shape, [90, 90, 180, 3]);
        assert_eq!(npy.data.len(), 1_458_000 * 3 * 4);
    }
    let status = s.wait(Duration::from_secs(30));
    assert!(status.success(), "exit status {status:?}");
    assert!(
        try_request(addr, "GET", "/healthz", &[], b"").is_err(),
        "no longer listening"
    );
}

#[test]
fn healthcheck_subcommand() {
    let s = Server::start(&[]);
    let bin = env!("CARGO_BIN_EXE_reflectance");
    let ok = std::process::Command::new(bin)
        .args(["healthcheck", "--addr", &s.addr.to_string()])
        .status()
        .unwrap();
    assert!(ok.success());
    let via_env = std::process::Command::new(bin)
        .arg("healthcheck")
        .env("REFLECTANCE_ADDR", format!("0.0.0.0:{}", s.addr.port()))
        .status()
        .unwrap();
    assert!(via_env.success(), "0.0.0.0 is probed through loopback");
    drop(s);
    let down = std::process::Command::new(bin)
        .args([
            "healthcheck",
            "--addr",
            "127.0.0.1:9",
            "--timeout-ms",
            "500",
        ])
        .stderr(std::process::Stdio::null())
        .status()
        .unwrap();
    assert!(!down.success());
}
