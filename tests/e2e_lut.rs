//! End-to-end tests of `/v1/albedo`, `/v1/lut` and the `lut` / `table` / `albedo` commands:
//! the router in process (the command line through the real binary), every format compared
//! value by value with direct core calls, EXR files read back with the `exr` crate, errors, and CLI files identical to the
//! endpoints' bytes.

mod common;

use brdf::albedo::AlbedoRequest;
use brdf::lut::LutRequest;
use common::*;
use serde_json::{json, Value};
use std::io::Write;
use std::process::{Command, Stdio};
use std::sync::atomic::AtomicBool;

/// The table the core computes for a `/v1/lut` body.
fn core_lut(req: &Value) -> brdf::lut::LutTable {
    let r: LutRequest = serde_json::from_value(req.clone()).unwrap();
    let job = r.validate().unwrap_or_else(|e| panic!("{e:?}"));
    job.run(&AtomicBool::new(false)).unwrap()
}

fn core_albedo(req: &Value) -> brdf::albedo::AlbedoTable {
    let r: AlbedoRequest = serde_json::from_value(req.clone()).unwrap();
    let job = r.validate().unwrap_or_else(|e| panic!("{e:?}"));
    job.run(&AtomicBool::new(false)).unwrap()
}

fn post(s: &impl Http, path: &str, body: &Value, accept: Option<&str>) -> Resp {
    let b = serde_json::to_vec(body).unwrap();
    let mut h = vec![("Content-Type", "application/json")];
    if let Some(a) = accept {
        h.push(("Accept", a));
    }
    s.post(path, &h, &b)
}

fn assert_timing(r: &Resp) {
    let t = r.header("server-timing").expect("Server-Timing");
    assert!(
        t.starts_with("eval;dur=") && t.contains(", encode;dur="),
        "{t}"
    );
}

/// Small, quick requests covering every kind (and the DFG options).
fn lut_requests() -> Vec<Value> {
    vec![
        json!({"kind": "dfg", "model": "cook_torrance", "size": [6, 4],
               "params": {"distribution": "ggx", "geometry": "smith"},
               "accuracy": {"nodes": 16}}),
        json!({"kind": "dfg", "model": "cook_torrance", "size": [5, 3], "diffuse": true,
               "layout": "filament_multiscatter", "roughness": {"mapping": "perceptual"},
               "texel": "node", "accuracy": {"nodes": 16}}),
        json!({"kind": "albedo", "model": "bagher_sgd", "size": [4], "accuracy": {"nodes": 16}}),
        json!({"kind": "albedo_average", "model": "guo_retro", "size": [5],
               "mu_nodes": 4, "accuracy": {"nodes": 8}}),
        json!({"kind": "dfg", "model": "low_microfacet", "size": [3, 2],
               "roughness": {"mapping": "log"}, "accuracy": {"nodes": 16}}),
    ]
}

#[test]
fn lut_npy_raw_and_json_match_the_core() {
    let s = App::start(&[]);
    for req in lut_requests() {
        let table = core_lut(&req);
        let r = post(&s, "/v1/lut?format=npy", &req, None);
        assert_eq!(r.status, 200, "{req}: {}", String::from_utf8_lossy(&r.body));
        assert_eq!(r.header("content-type"), Some("application/x-npy"));
        assert_timing(&r);
        let npy = parse_npy(&r.body);
        assert_eq!(npy.descr, "<f4");
        assert_eq!(npy.shape, table.shape, "{req}");
        let got = f32s(&npy.data);
        assert_eq!(got.len(), table.values.len());
        for (k, (a, b)) in got.iter().zip(&table.values).enumerate() {
            assert_eq!(a.to_bits(), b.to_bits(), "{req}: value {k}: {a} vs {b}");
        }
        let shape: Vec<String> = table.shape.iter().map(|d| d.to_string()).collect();
        assert_eq!(r.header("x-shape"), Some(shape.join(",").as_str()));
        assert_eq!(r.header("x-dtype"), Some("<f4"));
        let meta: Value = serde_json::from_str(r.header("x-lut-metadata").unwrap()).unwrap();
        assert_eq!(meta["model"], req["model"]);
        assert_eq!(meta["kind"], req["kind"]);

        // Raw: the same bytes without the preamble, described by headers.
        let raw = post(&s, "/v1/lut", &req, Some("application/octet-stream"));
        assert_eq!(raw.status, 200);
        assert_eq!(raw.body, npy.data);
        assert_eq!(raw.header("x-shape"), r.header("x-shape"));
        assert!(raw.header("x-max-error").is_some());
        assert!(raw.header("x-rule").is_some());

        // JSON: values and the metadata.
        let j = post(&s, "/v1/lut", &req, None);
        assert_eq!(j.status, 200);
        assert_eq!(j.header("content-type"), Some("application/json"));
        assert_timing(&j);
        let v = j.json();
        let vals: Vec<f32> = v["values"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap() as f32)
            .collect();
        assert_eq!(vals, table.values, "{req}");
        for key in [
            "kind",
            "model",
            "params",
            "channels",
            "shape",
            "axes",
            "row_order",
            "dtype",
            "integration",
            "rule",
            "precision",
            "fresnel",
            "max_error",
            "timing",
        ] {
            assert!(v.get(key).is_some(), "JSON lacks {key}: {v}");
        }
        assert!(v["max_error"].as_f64().unwrap() >= 0.0);
        let rough = v["axes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|a| a["name"] == "roughness")
            .unwrap();
        assert!(rough["mapping"].is_string() && rough["param"].is_string());
        assert_eq!(
            rough["values"].as_array().unwrap().len(),
            table.shape[0],
            "one parameter value per row"
        );
    }
}

#[test]
fn lut_f16_is_rounded_to_nearest_even() {
    let s = App::start(&[]);
    let mut req = lut_requests()[0].clone();
    req["dtype"] = json!("f16");
    let table = core_lut(&req);
    let r = post(&s, "/v1/lut", &req, Some("application/x-npy"));
    assert_eq!(r.status, 200);
    let npy = parse_npy(&r.body);
    assert_eq!(npy.descr, "<f2");
    let got = f16s(&npy.data);
    let want: Vec<half::f16> = table
        .values
        .iter()
        .map(|v| half::f16::from_f32(*v))
        .collect();
    assert_eq!(got, want);
}

type ExrImage =
    exr::prelude::Image<exr::prelude::Layer<exr::prelude::AnyChannels<exr::prelude::FlatSamples>>>;

fn read_exr(bytes: &[u8]) -> ExrImage {
    use exr::prelude::*;
    read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_buffered(std::io::Cursor::new(bytes.to_vec()))
        .expect("a readable EXR file")
}

fn text_attr(attrs: &exr::meta::header::LayerAttributes, name: &str) -> String {
    match attrs.other.get(&exr::prelude::Text::from(name)) {
        Some(exr::meta::attribute::AttributeValue::Text(t)) => t.to_string(),
        other => panic!("attribute {name}: {other:?}"),
    }
}

#[test]
fn lut_exr_reads_back_with_the_values_and_the_metadata() {
    let s = App::start(&[]);
    for (req, accept) in [
        (lut_requests()[1].clone(), Some("image/x-exr")),
        (lut_requests()[3].clone(), None),
        (
            {
                let mut r = lut_requests()[0].clone();
                r["dtype"] = json!("f16");
                r
            },
            None,
        ),
    ] {
        let table = core_lut(&req);
        let path = if accept.is_some() {
            "/v1/lut"
        } else {
            "/v1/lut?format=exr"
        };
        let r = post(&s, path, &req, accept);
        assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
        assert_eq!(r.header("content-type"), Some("image/x-exr"));
        assert_timing(&r);
        let image = read_exr(&r.body);
        let layer = &image.layer_data;
        let (h, w, c) = match table.shape.as_slice() {
            [n] => (*n, 1, 1),
            [h, w, c] => (*h, *w, *c),
            _ => unreachable!(),
        };
        assert_eq!((layer.size.0, layer.size.1), (w, h));
        assert_eq!(
            layer.encoding.line_order,
            exr::meta::attribute::LineOrder::Increasing
        );
        let channels = &layer.channel_data.list;
        assert_eq!(channels.len(), c);
        for ch in channels {
            let name = ch.name.to_string();
            let idx = ["R", "G", "B"].iter().position(|n| *n == name).unwrap();
            // EXR lists channels sorted by name (B, G, R); R holds channel 0.
            let samples: Vec<f32> = ch.sample_data.values_as_f32().collect();
            assert_eq!(samples.len(), w * h);
            for (p, s) in samples.iter().enumerate() {
                let want = table.values[p * c + idx];
                let want = if req["dtype"] == "f16" {
                    half::f16::from_f32(want).to_f32()
                } else {
                    want
                };
                assert_eq!(s.to_bits(), want.to_bits(), "{name} texel {p}");
            }
            let is_f16 = matches!(ch.sample_data, exr::prelude::FlatSamples::F16(_));
            assert_eq!(is_f16, req["dtype"] == "f16");
        }
        let attrs = &layer.attributes;
        assert_eq!(text_attr(attrs, "model"), req["model"].as_str().unwrap());
        assert_eq!(text_attr(attrs, "kind"), req["kind"].as_str().unwrap());
        assert!(text_attr(attrs, "rowOrder").contains("INCREASING_Y"));
        let channel_map = text_attr(attrs, "tableChannels");
        assert!(channel_map.starts_with("R="), "{channel_map}");
        for key in [
            "params",
            "axes",
            "dtype",
            "integration",
            "rule",
            "precision",
        ] {
            assert!(!text_attr(attrs, key).is_empty(), "{key}");
        }
        let meta: Value = serde_json::from_str(&text_attr(attrs, "metadata")).unwrap();
        assert_eq!(meta["shape"], json!(table.shape));
        assert!(matches!(
            attrs.other.get(&exr::prelude::Text::from("maxError")),
            Some(exr::meta::attribute::AttributeValue::F32(_))
        ));

        // Reproducible: the same request gives the same bytes.
        let again = post(&s, path, &req, accept);
        assert_eq!(again.body, r.body, "EXR bytes differ between two answers");
    }
}

#[test]
fn albedo_json_and_npy_match_the_core() {
    let s = App::start(&[]);
    let reqs = [
        json!({"model": "cook_torrance", "params": {"roughness": 0.5, "f0": 1.0, "kd": 0.0},
               "components": ["specular"], "theta_o": {"start": 0, "stop": 1.4, "count": 3},
               "accuracy": {"nodes": 32}}),
        json!({"model": "lambert", "theta_o": {"values": [0.3, 1.0]},
               "phi_o": {"values": [0, 1]}, "accuracy": {"tolerance": 1e-6}}),
    ];
    for req in reqs {
        let table = core_albedo(&req);
        let j = post(&s, "/v1/albedo", &req, None);
        assert_eq!(j.status, 200, "{}", String::from_utf8_lossy(&j.body));
        assert_timing(&j);
        let v = j.json();
        let vals: Vec<f64> = v["values"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert_eq!(vals, table.values);
        let errs: Vec<f64> = v["errors"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert_eq!(errs, table.errors);
        for key in [
            "model",
            "params",
            "components",
            "shape",
            "rule",
            "max_error",
            "precision",
        ] {
            assert!(v.get(key).is_some(), "{key}");
        }
        assert_eq!(v["shape"], json!(table.shape));

        let n = post(&s, "/v1/albedo?format=npy", &req, None);
        assert_eq!(n.status, 200);
        assert_timing(&n);
        let npy = parse_npy(&n.body);
        assert_eq!(npy.shape, table.shape);
        assert_eq!(npy.descr, "<f4");
        let want: Vec<f32> = table.values.iter().map(|x| *x as f32).collect();
        assert_eq!(f32s(&npy.data), want);
        let meta: Value = serde_json::from_str(n.header("x-albedo-metadata").unwrap()).unwrap();
        assert_eq!(meta["model"], req["model"]);

        let mut r16 = req.clone();
        r16["dtype"] = json!("f16");
        let raw = post(&s, "/v1/albedo?format=raw", &r16, None);
        assert_eq!(raw.status, 200);
        assert_eq!(raw.header("x-dtype"), Some("<f2"));
        let want16: Vec<half::f16> = want.iter().map(|x| half::f16::from_f32(*x)).collect();
        assert_eq!(f16s(&raw.body), want16);
    }
}

fn pointers(p: &Value) -> Vec<String> {
    p["errors"]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|e| e["pointer"].as_str().unwrap().to_string())
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn errors_are_problems_with_pointers() {
    let s = App::start(&[]);
    let cases: Vec<(Value, &str)> = vec![
        (json!({"kind": "bogus", "model": "cook_torrance"}), "/kind"),
        (
            json!({"kind": "dfg", "model": "cook_torrance", "size": [0]}),
            "/size/0",
        ),
        (
            json!({"kind": "dfg", "model": "cook_torrance", "size": [4, 2000]}),
            "/size/1",
        ),
        (json!({"kind": "dfg", "model": "lambert"}), "/model"),
        (json!({"kind": "dfg", "model": "nope"}), "/model"),
        (
            json!({"kind": "dfg", "model": "cook_torrance", "params": {"roughness": 7}}),
            "/params/roughness",
        ),
        (
            json!({"kind": "albedo", "model": "cook_torrance", "diffuse": true}),
            "/diffuse",
        ),
        (
            json!({"kind": "dfg", "model": "cook_torrance", "channel": "x"}),
            "/channel",
        ),
        (
            json!({"kind": "dfg", "model": "cook_torrance", "extra": 1}),
            "",
        ),
    ];
    for (req, pointer) in cases {
        let r = post(&s, "/v1/lut", &req, None);
        let p = r.problem(422);
        if !pointer.is_empty() {
            assert!(
                pointers(&p).iter().any(|x| x == pointer),
                "{req}: expected {pointer} in {p}"
            );
        }
    }
    let r = post(
        &s,
        "/v1/albedo",
        &json!({"model": "lambert", "theta_o": {"values": [0.1]}, "accuracy": {"nodes": 1}}),
        None,
    );
    assert!(pointers(&r.problem(422)).contains(&"/accuracy/nodes".to_string()));
    let r = post(&s, "/v1/albedo", &json!({"model": "lambert"}), None);
    assert!(pointers(&r.problem(422)).contains(&"/theta_o".to_string()));

    // Formats: EXR is for tables only; an unknown format is a 400; Accept without a
    // producible type is 406.
    let albedo = json!({"model": "lambert", "theta_o": {"values": [0.1]}});
    post(&s, "/v1/albedo?format=exr", &albedo, None).problem(400);
    post(&s, "/v1/albedo", &albedo, Some("image/x-exr")).problem(406);
    post(&s, "/v1/lut?format=png", &lut_requests()[0], None).problem(400);
    post(&s, "/v1/lut", &lut_requests()[0], Some("text/html")).problem(406);
    // Malformed JSON and a wrong content type.
    s.post("/v1/lut", &[("Content-Type", "application/json")], b"{")
        .problem(400);
    s.post("/v1/lut", &[("Content-Type", "text/plain")], b"{}")
        .problem(415);
}

#[test]
fn f16_overflow_is_refused_naming_the_dtype() {
    let s = App::start(&[]);
    // An unnormalised ABC lobe scaled by the largest A: its albedo is far above 65504.
    let req = json!({"kind": "albedo", "model": "low_microfacet", "size": [2],
                     "params": {"a": 1e6, "c": 0.001},
                     "roughness": {"range": [0.001, 0.001]},
                     "dtype": "f16", "accuracy": {"nodes": 8}});
    let table = core_lut(&req);
    assert!(
        table.values.iter().any(|v| v.abs() > 65504.0),
        "the test needs a value above the f16 range: {:?}",
        table.values
    );
    for fmt in ["npy", "exr", "raw", "json"] {
        let r = post(&s, &format!("/v1/lut?format={fmt}"), &req, None);
        let p = r.problem(422);
        assert!(pointers(&p).contains(&"/dtype".to_string()), "{p}");
        assert!(p["detail"].as_str().unwrap().contains("f16"), "{p}");
    }
    // The same table in f32 is fine.
    let mut f32_req = req.clone();
    f32_req["dtype"] = json!("f32");
    assert_eq!(post(&s, "/v1/lut?format=npy", &f32_req, None).status, 200);
}

#[test]
fn work_limit_and_deadline() {
    let s = App::start(&["--max-table-work", "100000"]);
    let req = json!({"kind": "dfg", "model": "cook_torrance", "size": [64, 64]});
    let p = s.post_json("/v1/lut", &req).problem(422);
    assert_eq!(p["type"], "urn:reflectance:problem:work-limit");
    assert!(p["detail"].as_str().unwrap().contains("100000"), "{p}");
    assert!(pointers(&p).contains(&"/size".to_string()));
    // Refused before validation: even an invalid model is a work-limit answer.
    let p = s
        .post_json(
            "/v1/lut",
            &json!({"kind": "dfg", "model": "lambert", "size": [64]}),
        )
        .problem(422);
    assert_eq!(p["type"], "urn:reflectance:problem:work-limit");
    let p = s
        .post_json(
            "/v1/albedo",
            &json!({"model": "lambert", "theta_o": {"start": 0, "stop": 1, "count": 1000}}),
        )
        .problem(422);
    assert_eq!(p["type"], "urn:reflectance:problem:work-limit");
    // Small jobs pass.
    let ok = s.post_json(
        "/v1/lut",
        &json!({"kind": "albedo", "model": "cook_torrance", "size": [2], "accuracy": {"nodes": 8}}),
    );
    assert_eq!(ok.status, 200);

    let s = App::start(&["--deadline-ms", "1"]);
    let r = s.post_json(
        "/v1/lut",
        &json!({"kind": "dfg", "model": "cook_torrance", "size": [256, 256]}),
    );
    let p = r.problem(503);
    assert_eq!(p["type"], "urn:reflectance:problem:deadline-exceeded");
    assert!(r.header("retry-after").is_some());
}

#[test]
fn metrics_count_table_requests() {
    let s = App::start(&[]);
    let r = post(&s, "/v1/lut", &lut_requests()[2], Some("application/x-npy"));
    assert_eq!(r.status, 200);
    let m = String::from_utf8(s.get("/metrics").body).unwrap();
    assert!(
        m.contains("reflectance_http_requests_total{route=\"/v1/lut\",status=\"200\"}"),
        "{m}"
    );
    let line = m
        .lines()
        .find(|l| l.starts_with("reflectance_table_values_total "))
        .expect("table values counter");
    let n: u64 = line.split_whitespace().nth(1).unwrap().parse().unwrap();
    assert!(n > 0);
}

fn cli(args: &[&str], stdin: Option<&[u8]>) -> std::process::Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_reflectance"))
        .args(args)
        .stdin(if stdin.is_some() {
            Stdio::piped()
        } else {
            Stdio::null()
        })
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run the binary");
    if let Some(input) = stdin {
        child.stdin.take().unwrap().write_all(input).unwrap();
    }
    child.wait_with_output().unwrap()
}

#[test]
fn cli_writes_the_endpoints_bytes() {
    let s = App::start(&[]);
    let dir = std::env::temp_dir().join(format!("reflectance-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let req = lut_requests()[1].clone();
    let req_path = dir.join("lut.json");
    std::fs::write(&req_path, serde_json::to_vec(&req).unwrap()).unwrap();
    for (fmt, ext) in [("npy", "npy"), ("exr", "exr"), ("raw", "raw")] {
        let out = dir.join(format!("table.{ext}"));
        // The format comes from the extension.
        let o = cli(
            &[
                "lut",
                "--request",
                req_path.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ],
            None,
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let file = std::fs::read(&out).unwrap();
        let endpoint = post(&s, &format!("/v1/lut?format={fmt}"), &req, None);
        assert_eq!(endpoint.status, 200);
        assert!(
            file == endpoint.body,
            "{fmt}: the file differs from the answer"
        );
    }
    // From standard input to standard output, format by flag.
    let body = serde_json::to_vec(&req).unwrap();
    let o = cli(
        &["lut", "--request", "-", "--format", "npy", "--quiet"],
        Some(&body),
    );
    assert!(o.status.success());
    assert_eq!(o.stdout, post(&s, "/v1/lut?format=npy", &req, None).body);

    // `table`: the /v1/evaluate request.
    let eval = json!({"model": "lambert", "params": {"albedo": [0.2, 0.4, 0.6]},
                      "directions": {"grid": {"theta_i": {"start": 0, "stop": 1.5, "count": 4},
                                              "phi_i": {"values": [0]},
                                              "theta_o": {"start": 0, "stop": 1.5, "count": 3},
                                              "phi_o": {"values": [0, 1]}}}});
    let eval_path = dir.join("eval.json");
    std::fs::write(&eval_path, serde_json::to_vec(&eval).unwrap()).unwrap();
    let out = dir.join("brdf.npy");
    let o = cli(
        &[
            "table",
            "--request",
            eval_path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        None,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let endpoint = s.post_json("/v1/evaluate?format=npy", &eval);
    assert_eq!(std::fs::read(&out).unwrap(), endpoint.body);

    // `albedo`.
    let alb = json!({"model": "lambert", "theta_o": {"values": [0.1, 0.5]}});
    let o = cli(
        &["albedo", "--request", "-", "--format", "npy"],
        Some(&serde_json::to_vec(&alb).unwrap()),
    );
    assert!(o.status.success());
    assert_eq!(o.stdout, post(&s, "/v1/albedo?format=npy", &alb, None).body);

    // A refused request: exit status 2, the problem on stderr, no file.
    let bad = dir.join("bad.npy");
    let o = cli(
        &["lut", "--request", "-", "--out", bad.to_str().unwrap()],
        Some(br#"{"kind": "dfg", "model": "lambert"}"#),
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/model"));
    assert!(!bad.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn filament_reference_values_through_the_endpoint() {
    // docs/formats.md §3, "Reference values" (tolerance 2e-4): cook_torrance, ggx, smith, α = p².
    // `node` texels on a 3 × 3 table put μ at {floor, 0.5, 1} and r at {0, 0.5, 1}; with the
    // perceptual mapping the parameter is r², i.e. α for p = r.
    let s = App::start(&[]);
    let req = json!({"kind": "dfg", "model": "cook_torrance",
                     "params": {"distribution": "ggx", "geometry": "smith"},
                     "size": [3, 3], "texel": "node", "layout": "filament_multiscatter",
                     "roughness": {"mapping": "perceptual"}});
    let r = post(&s, "/v1/lut?format=npy", &req, None);
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    let v = f32s(&parse_npy(&r.body).data);
    let at = |row: usize, col: usize, ch: usize| v[(row * 3 + col) * 2 + ch] as f64;
    // (row, column, x = B, y = A + B)
    for (row, col, x, y) in [
        (1, 1, 0.0223, 0.8573),
        (1, 2, 0.0000, 0.9158),
        (2, 1, 0.0030, 0.4507),
        (2, 2, 0.0000, 0.3069),
    ] {
        assert!(
            (at(row, col, 0) - x).abs() <= 2e-4,
            "x at ({row}, {col}): {}",
            at(row, col, 0)
        );
        assert!(
            (at(row, col, 1) - y).abs() <= 2e-4,
            "y at ({row}, {col}): {}",
            at(row, col, 1)
        );
    }
    let meta: Value = serde_json::from_str(r.header("x-lut-metadata").unwrap()).unwrap();
    assert_eq!(meta["layout"], "filament_multiscatter");
    assert_eq!(meta["channels"], json!(["bias", "albedo"]));
}

/// The table endpoints parse bodies as `/v1/evaluate` does: a number beyond the range of a
/// double is a 422 naming its field, not a 400 for malformed JSON.
#[test]
fn out_of_range_number_is_a_field_error() {
    let s = App::start(&[]);
    for (path, body) in [
        (
            "/v1/lut",
            &br#"{"kind": "dfg", "model": "cook_torrance", "size": [1e400, 8]}"#[..],
        ),
        (
            "/v1/albedo",
            &br#"{"model": "lambert", "params": {"albedo": 1e400}}"#[..],
        ),
    ] {
        let r = s.send("POST", path, &[("Content-Type", "application/json")], body);
        let p = r.problem(422);
        assert!(
            p["detail"]
                .as_str()
                .unwrap()
                .contains("number out of range"),
            "{path}: {p}"
        );
    }
}

#[test]
fn cli_builds_the_common_requests_from_flags() {
    let s = App::start(&[]);
    // The DFG table pipelines ship, from flags, equals the endpoint's answer to the same JSON.
    let o = cli(
        &[
            "lut",
            "dfg",
            "--model",
            "cook_torrance",
            "--param",
            "distribution=ggx",
            "--param",
            "geometry=smith",
            "--mapping",
            "perceptual",
            "--size",
            "16",
            "--dtype",
            "f16",
            "--format",
            "exr",
            "--quiet",
        ],
        None,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let req = json!({"kind": "dfg", "model": "cook_torrance",
                     "params": {"distribution": "ggx", "geometry": "smith"},
                     "roughness": {"mapping": "perceptual"}, "size": [16], "dtype": "f16"});
    let answer = post(&s, "/v1/lut?format=exr", &req, None);
    assert_eq!(answer.status, 200);
    assert!(
        o.stdout == answer.body,
        "the flags' table differs from the endpoint's"
    );
    // A MERL table of ward with an RGB parameter.
    let o = cli(
        &[
            "table",
            "--model",
            "ward",
            "--param",
            "kd=[0.1,0.2,0.3]",
            "--merl",
            "--format",
            "merl",
            "--quiet",
        ],
        None,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let req =
        json!({"model": "ward", "params": {"kd": [0.1, 0.2, 0.3]}, "directions": {"merl": {}}});
    let answer = s.post_json("/v1/evaluate?format=merl", &req);
    assert_eq!(answer.status, 200);
    assert!(o.stdout == answer.body);
    // Albedos at evenly spaced angles.
    let o = cli(
        &["albedo", "--model", "lambert", "--points", "3", "--quiet"],
        None,
    );
    assert!(o.status.success());
    let req = json!({"model": "lambert", "theta_o": {"start": 0.0, "stop": std::f64::consts::FRAC_PI_2, "count": 3}});
    assert_eq!(o.stdout, post(&s, "/v1/albedo?format=npy", &req, None).body);
    // A bad request from flags: exit 2, the problem on stderr.
    let o = cli(
        &[
            "table",
            "--model",
            "ward",
            "--param",
            "alpha_x=7",
            "--merl",
            "--quiet",
        ],
        None,
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/params/alpha_x"));
    // Offline subcommands show only their own flags; the server's belong to serve.
    let help = String::from_utf8(cli(&["lut", "--help"], None).stdout).unwrap();
    assert!(
        help.contains("--mapping")
            && !help.contains("--addr")
            && !help.contains("--max-concurrent"),
        "{help}"
    );
    let help = String::from_utf8(cli(&["serve", "--help"], None).stdout).unwrap();
    assert!(
        help.contains("--addr") && help.contains("--max-connections"),
        "{help}"
    );
}
