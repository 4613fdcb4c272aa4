//! `POST /v1/fit` through the router in process: inline JSON and multipart (MERL `.binary`,
//! `.npy`) transports, round trips from tables the service made with known parameters, and
//! every bad-data case as a problem.

mod common;

use common::*;
use serde_json::{json, Value};

const BOUNDARY: &str = "reflectance-test-boundary-7d1e";

fn multipart(request: &Value, data: Option<&[u8]>, extra: Option<(&str, &[u8])>) -> Vec<u8> {
    let mut out = Vec::new();
    let mut part = |name: &str, ct: &str, bytes: &[u8]| {
        out.extend_from_slice(
            format!(
                "--{BOUNDARY}\r\nContent-Disposition: form-data; name=\"{name}\"\r\nContent-Type: {ct}\r\n\r\n"
            )
            .as_bytes(),
        );
        out.extend_from_slice(bytes);
        out.extend_from_slice(b"\r\n");
    };
    part(
        "request",
        "application/json",
        &serde_json::to_vec(request).unwrap(),
    );
    if let Some(d) = data {
        part("data", "application/octet-stream", d);
    }
    if let Some((name, bytes)) = extra {
        part(name, "application/octet-stream", bytes);
    }
    out.extend_from_slice(format!("--{BOUNDARY}--\r\n").as_bytes());
    out
}

fn post_multipart(app: &App, body: &[u8]) -> Resp {
    let ct = format!("multipart/form-data; boundary={BOUNDARY}");
    app.post("/v1/fit", &[("Content-Type", ct.as_str())], body)
}

fn fitted(answer: &Value, model: &str) -> Value {
    answer["fits"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["model"] == model)
        .unwrap_or_else(|| panic!("no fit of {model}: {answer}"))
        .clone()
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs().max(1e-300)
}

#[test]
fn inline_measurements_of_a_lambertian_surface() {
    let app = App::start(&[]);
    // Lambert: f = albedo/π per channel (a closed form), at scattered pairs.
    let albedo = [0.2, 0.45, 0.7];
    let mut wi = Vec::new();
    let mut wo = Vec::new();
    let mut values = Vec::new();
    for k in 0..40 {
        let (ti, to, p) = (0.03 * k as f64, 1.4 - 0.03 * k as f64, 0.15 * k as f64);
        wi.push(json!([ti.sin(), 0.0, ti.cos()]));
        wo.push(json!([to.sin() * p.cos(), to.sin() * p.sin(), to.cos()]));
        values.push(json!(albedo.map(|a| a / std::f64::consts::PI)));
    }
    let req = json!({"data": {"directions": {"pairs": {"wi": wi, "wo": wo}}, "values": values},
                     "models": ["lambert"], "tolerance": 0.01});
    let r = app.post_json("/v1/fit", &req);
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    assert!(r.header("server-timing").is_some());
    let answer = r.json();
    let fit = fitted(&answer, "lambert");
    let got = fit["params"]["albedo"].as_array().unwrap();
    for c in 0..3 {
        let g = got[c].as_f64().unwrap();
        assert!(
            close(g, albedo[c], 1e-6),
            "channel {c}: {g} vs {}",
            albedo[c]
        );
    }
    assert!(fit["errors"]["e2"].as_f64().unwrap() < 1e-9, "{fit}");
    assert_eq!(answer["data"]["measurements"], 40);
    assert_eq!(answer["recommendation"]["model"], "lambert");
}

#[test]
fn a_merl_file_made_by_the_service_is_fitted_back() {
    let app = App::start(&[]);
    let truth = json!({"kd": 0.05, "ks": 0.6, "roughness": 0.25, "f0": 0.04});
    let merl = app.post_json(
        "/v1/evaluate?format=merl",
        &json!({"model": "cook_torrance", "params": truth, "directions": {"merl": {}}}),
    );
    assert_eq!(merl.status, 200);
    assert_eq!(merl.body.len(), 34_992_012);
    let req = json!({"data": {"format": "merl"}, "models": ["cook_torrance"], "samples": 4000});
    let r = post_multipart(&app, &multipart(&req, Some(&merl.body), None));
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    let answer = r.json();
    let fit = fitted(&answer, "cook_torrance");
    for p in ["ks", "roughness"] {
        // A colour parameter comes back as [r, g, b]; all three were the same.
        let v = &fit["params"][p];
        let got = v.as_f64().or_else(|| v[0].as_f64()).unwrap();
        let want = truth[p].as_f64().unwrap();
        assert!(close(got, want, 1e-3), "{p}: {got} vs {want}: {fit}");
    }
    assert!(answer["data"]["valid"].as_u64().unwrap() > 1_000_000);
    assert_eq!(answer["data"]["used"], 4000);
    assert!(fit["cost_ns"]["reference"].as_f64().unwrap() > 0.0);
    // The fitted parameters are /v1/evaluate's: they render at once.
    let again = app.post_json(
        "/v1/evaluate",
        &json!({"model": "cook_torrance", "params": fit["params"],
                "directions": {"pairs": {"wi": [[0, 0, 1]], "wo": [[0.6, 0, 0.8]]}}}),
    );
    assert_eq!(again.status, 200);
}

#[test]
fn an_npy_part_with_its_directions() {
    let app = App::start(&[]);
    let dirs = json!({"isotropic_grid": {"theta_i": {"start": 0.1, "stop": 1.3, "count": 6},
                                         "theta_o": {"start": 0.1, "stop": 1.3, "count": 6},
                                         "phi_d": {"start": 0, "stop": 3.1, "count": 8}}});
    let truth = json!({"kd": 0.1, "ks": 0.3, "alpha_x": 0.2, "alpha_y": 0.2});
    let table = app.post_json(
        "/v1/evaluate?format=npy",
        &json!({"model": "ward", "params": truth, "directions": dirs, "dtype": "float64"}),
    );
    assert_eq!(table.status, 200);
    let req = json!({"data": {"format": "npy", "directions": dirs}, "models": ["ward"]});
    let r = post_multipart(&app, &multipart(&req, Some(&table.body), None));
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    let fit = fitted(&r.json(), "ward");
    let got = fit["params"]["alpha_x"].as_f64().unwrap();
    assert!(close(got, 0.2, 1e-3), "{fit}");
}

#[test]
fn bad_data_is_a_problem() {
    let app = App::start(&["--max-upload-bytes", "40000000"]);
    let merl_req = json!({"data": {"format": "merl"}, "models": ["lambert"]});
    // Truncated and oversized files, a wrong header.
    let p = post_multipart(&app, &multipart(&merl_req, Some(&[0u8; 1000]), None)).problem(422);
    assert_eq!(p["errors"][0]["pointer"], "/data");
    let mut wrong = vec![0u8; 34_992_012];
    wrong[..4].copy_from_slice(&64i32.to_le_bytes());
    let p = post_multipart(&app, &multipart(&merl_req, Some(&wrong), None)).problem(422);
    assert!(
        p["errors"][0]["detail"].as_str().unwrap().contains("90"),
        "{p}"
    );
    let big = vec![0u8; 34_992_020];
    post_multipart(&app, &multipart(&merl_req, Some(&big), None)).problem(422);
    // No data part where one is named; a part nobody asked for.
    let p = post_multipart(&app, &multipart(&merl_req, None, None)).problem(422);
    assert_eq!(p["errors"][0]["pointer"], "/data/format");
    post_multipart(
        &app,
        &multipart(&merl_req, Some(&[0u8; 10]), Some(("extra", b"x"))),
    )
    .problem(400);
    // Values whose shape does not match their directions; non-finite values.
    let p = app
        .post_json(
            "/v1/fit",
            &json!({"data": {"directions": {"pairs": {"wi": [[0, 0, 1], [0, 0, 1]], "wo": [[0, 0, 1], [0, 0, 1]]}},
                             "values": [[0.1, 0.1, 0.1]]}, "models": ["lambert"]}),
        )
        .problem(422);
    assert!(
        p["errors"][0]["pointer"]
            .as_str()
            .unwrap()
            .starts_with("/data"),
        "{p}"
    );
    // Over the upload limit: 413 from the declared length.
    let huge = vec![0u8; 41_000_000];
    post_multipart(&app, &multipart(&merl_req, Some(&huge), None)).problem(413);
    // Unknown model.
    let p = app
        .post_json(
            "/v1/fit",
            &json!({"data": {"directions": {"pairs": {"wi": [[0, 0, 1]], "wo": [[0, 0, 1]]}},
                             "values": [[0.1, 0.1, 0.1]]}, "models": ["nope"]}),
        )
        .problem(422);
    assert_eq!(p["errors"][0]["pointer"], "/models/0");
}

#[test]
fn too_much_fitting_is_refused_before_it_starts() {
    let app = App::start(&["--max-fit-work", "1000"]);
    let mut wi = Vec::new();
    let mut values = Vec::new();
    for k in 0..50 {
        let t = 0.02 * k as f64;
        wi.push(json!([t.sin(), 0.0, t.cos()]));
        values.push(json!([0.1, 0.1, 0.1]));
    }
    let p = app
        .post_json(
            "/v1/fit",
            &json!({"data": {"directions": {"pairs": {"wi": wi, "wo": wi}}, "values": values},
                    "models": "all"}),
        )
        .problem(422);
    assert_eq!(p["type"], "urn:reflectance:problem:work-limit");
    assert!(p["detail"].as_str().unwrap().contains("samples"), "{p}");
}

#[test]
fn the_command_line_fits_a_merl_file() {
    let app = App::start(&[]);
    let merl = app.post_json(
        "/v1/evaluate?format=merl",
        &json!({"model": "cook_torrance", "params": {"roughness": 0.3}, "directions": {"merl": {}}}),
    );
    let dir = std::env::temp_dir().join(format!("reflectance-fit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("material.binary");
    std::fs::write(&file, &merl.body).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_reflectance"))
        .args([
            "fit",
            file.to_str().unwrap(),
            "--models",
            "lambert,cook_torrance",
        ])
        .args(["--samples", "2000", "--tolerance", "0.5", "--quiet"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let answer: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(answer["fits"].as_array().unwrap().len(), 2);
    let ct = fitted(&answer, "cook_torrance");
    assert!(
        close(ct["params"]["roughness"].as_f64().unwrap(), 0.3, 1e-3),
        "{ct}"
    );
    // A file that is not a MERL material: exit 2, the problem on stderr.
    std::fs::write(&file, b"not a material").unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_reflectance"))
        .args(["fit", file.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/data"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `"model": "measured"` on /v1/evaluate: a material the service wrote from cook_torrance,
/// looked up at the bins' own sample directions, gives the model's values back; a bin marked
/// unmeasured (−1 in the file) is reported, never filled in.
#[test]
fn a_measured_material_is_a_model() {
    let app = App::start(&[]);
    let params = json!({"roughness": 0.3, "kd": 0.2});
    let mut merl = app
        .post_json(
            "/v1/evaluate?format=merl",
            &json!({"model": "cook_torrance", "params": params, "directions": {"merl": {}}}),
        )
        .body;
    // Bins (i, j, k) of (θh, θd, φd): the file holds the model at each bin's lower edge
    // (docs/formats.md §1: θh = (i/90)² π/2, θd = j/90 · π/2, φd = k/180 · π); the nearest
    // lookup of any direction inside the bin (here its middle) must give that value.
    let pi = std::f64::consts::PI;
    let grid = |off: f64| {
        let th: Vec<f64> = [3.0, 20.0, 45.0]
            .iter()
            .map(|i: &f64| ((i + off) / 90.0).powi(2) * pi / 2.0)
            .collect();
        let td: Vec<f64> = [10.0, 60.0]
            .iter()
            .map(|j: &f64| (j + off) / 90.0 * pi / 2.0)
            .collect();
        json!({"rusinkiewicz": {"theta_h": {"values": th}, "theta_d": {"values": td},
                                "phi_d": {"values": [(30.0 + off) / 180.0 * pi]}}})
    };
    let dirs = grid(0.5);
    let model = app
        .post_json(
            "/v1/evaluate",
            &json!({"model": "cook_torrance", "params": params, "directions": grid(0.0)}),
        )
        .json();
    let ct = format!("multipart/form-data; boundary={BOUNDARY}");
    let measured = |body: &[u8], query: &str| {
        app.post(
            &format!("/v1/evaluate{query}"),
            &[("Content-Type", ct.as_str())],
            body,
        )
    };
    let req = json!({"model": "measured", "directions": dirs});
    let r = measured(&multipart(&req, Some(&merl), None), "");
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    let got = r.json();
    assert_eq!(got["shape"], json!([3, 2, 1, 3]));
    assert_eq!(got["unmeasured"], json!([]));
    let (a, b) = (
        got["values"].as_array().unwrap(),
        model["values"].as_array().unwrap(),
    );
    assert_eq!(a.len(), b.len());
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
        // The file stores value / scale; reading it back multiplies: a rounding or two.
        assert!((x - y).abs() <= 1e-12 * y.abs(), "value {k}: {x} vs {y}");
    }
    // Bin 0 (normal incidence) unmeasured: reported in JSON, −1.0 in binary answers.
    for ch in 0..3 {
        let at = 12 + 8 * (ch * 90 * 90 * 180);
        merl[at..at + 8].copy_from_slice(&(-1.0f64).to_le_bytes());
    }
    let normal = json!({"model": "measured", "params": {"interpolation": "nearest"},
                        "directions": {"pairs": {"wi": [[0, 0, 1], [0.6, 0, 0.8]], "wo": [[0, 0, 1], [0, 0, 1]]}}});
    let got = measured(&multipart(&normal, Some(&merl), None), "").json();
    assert_eq!(got["unmeasured"], json!([0]));
    assert_eq!(
        &got["values"].as_array().unwrap()[..3],
        &[json!(0.0), json!(0.0), json!(0.0)]
    );
    let r = measured(&multipart(&normal, Some(&merl), None), "?format=npy");
    assert_eq!(r.header("x-unmeasured"), Some("1"));
    let npy = parse_npy(&r.body);
    assert_eq!(&f32s(&npy.data)[..3], &[-1.0, -1.0, -1.0]);
    // Without its material, or with a model parameter: a problem.
    let p = app.post_json("/v1/evaluate", &normal).problem(422);
    assert_eq!(p["errors"][0]["pointer"], "/model");
    let bad = json!({"model": "measured", "params": {"roughness": 0.1}, "directions": dirs});
    let p = measured(&multipart(&bad, Some(&merl), None), "").problem(422);
    assert!(
        p["errors"][0]["pointer"]
            .as_str()
            .unwrap()
            .starts_with("/params"),
        "{p}"
    );
}

/// `"model": "measured"` on /v1/albedo: a Lambertian material (f = ρ/π in every bin, written
/// by the service) has albedo ρ at every view angle (closed form: ∫ ρ/π cos θi dωi = ρ). Nodes
/// in unmeasured bins (the file marks the bins whose sample directions lie below the horizon,
/// and here a grazing half too) are left out and their weight reported, so for this constant
/// table E = ρ (1 − unmeasured share) exactly.
#[test]
fn a_measured_material_has_an_albedo() {
    let app = App::start(&[]);
    let rho = [0.2, 0.5, 0.8];
    let mut merl = app
        .post_json(
            "/v1/evaluate?format=merl",
            &json!({"model": "lambert", "params": {"albedo": rho}, "directions": {"merl": {}}}),
        )
        .body;
    let ct = format!("multipart/form-data; boundary={BOUNDARY}");
    let albedo = |req: &Value, merl: &[u8], query: &str| {
        app.post(
            &format!("/v1/albedo{query}"),
            &[("Content-Type", ct.as_str())],
            &multipart(req, Some(merl), None),
        )
    };
    let req = json!({"model": "measured", "theta_o": {"values": [0.0, 0.7, 1.4]}});
    let r = albedo(&req, &merl, "");
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    let got = r.json();
    assert_eq!(got["shape"], json!([3, 3]));
    let check = |got: &Value, largest: f64| {
        let shares = got["unmeasured_share"].as_array().unwrap();
        for (p, share) in shares.iter().enumerate() {
            let share = share.as_f64().unwrap();
            assert!((0.0..largest).contains(&share), "point {p}: share {share}");
            for ch in 0..3 {
                let v = got["values"][3 * p + ch].as_f64().unwrap();
                let want = rho[ch] * (1.0 - share);
                assert!(
                    (v - want).abs() < 1e-9,
                    "point {p} channel {ch}: {v} vs {want}"
                );
            }
        }
    };
    // The horizon bins hold a few millionths of the weight: E is ρ to 1e-5.
    check(&got, 1e-5);
    // Grazing half of θd unmeasured (bins j ≥ 45 of every θh, φd and channel).
    for ch in 0..3 {
        for i in 0..90 {
            for j in 45..90 {
                let bin = (i * 90 + j) * 180;
                for k in 0..180 {
                    let at = 12 + 8 * (ch * 90 * 90 * 180 + bin + k);
                    merl[at..at + 8].copy_from_slice(&(-1.0f64).to_le_bytes());
                }
            }
        }
    }
    let got = albedo(&req, &merl, "").json();
    check(&got, 1.0);
    assert!(got["max_unmeasured_share"].as_f64().unwrap() > 0.1, "{got}");
    // Binary: the values as f32, the largest share in a header.
    let r = albedo(&req, &merl, "?format=npy");
    assert_eq!(r.status, 200);
    assert_eq!(parse_npy(&r.body).shape, vec![3, 3]);
    assert!(r.header("x-max-unmeasured-share").is_some());
    // Refused: no material, a rule, components, or a data part for another model.
    let p = app.post_json("/v1/albedo", &req).problem(422);
    assert_eq!(p["errors"][0]["pointer"], "/model");
    let with_rule = json!({"model": "measured", "theta_o": {"values": [0.1]},
                           "accuracy": {"nodes": 8}, "components": ["diffuse"]});
    let p = albedo(&with_rule, &merl, "").problem(422);
    let pointers: Vec<&str> = p["errors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["pointer"].as_str().unwrap())
        .collect();
    assert_eq!(pointers, ["/components", "/accuracy"]);
    let other = json!({"model": "lambert", "theta_o": {"values": [0.1]}});
    albedo(&other, &merl, "").problem(422);
}

/// A fit drawn over its measurement through `/v1/plot`: the material is the `data` part.
#[test]
fn a_measurement_and_its_fit_in_one_picture() {
    let app = App::start(&[]);
    let merl = app
        .post_json(
            "/v1/evaluate?format=merl",
            &json!({"model": "ward", "params": {"alpha_x": 0.2, "alpha_y": 0.2},
                    "directions": {"merl": {}}}),
        )
        .body;
    let ct = format!("multipart/form-data; boundary={BOUNDARY}");
    let plot = |req: &Value| {
        app.post(
            "/v1/plot",
            &[("Content-Type", ct.as_str())],
            &multipart(req, Some(&merl), None),
        )
    };
    let req = json!({"layers": [{"model": "measured"},
                                {"model": "ward", "params": {"alpha_x": 0.2, "alpha_y": 0.2},
                                 "label": "fit"}],
                     "theta_i": [0.6], "size": [500, 400]});
    let r = plot(&req);
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    assert!(r
        .header("content-type")
        .unwrap()
        .starts_with("image/svg+xml"));
    let svg = String::from_utf8(r.body).unwrap();
    assert!(
        svg.contains("measured (nearest)") && svg.contains("fit"),
        "legend: {}",
        &svg[..svg.len().min(3000)]
    );
    // A data part without a measured layer, and a measured layer without data: problems.
    let p = plot(&json!({"model": "ward", "size": [500, 400]})).problem(422);
    assert_eq!(p["errors"][0]["pointer"], "/layers");
    let p = app.post_json("/v1/plot", &req).problem(422);
    assert_eq!(p["errors"][0]["pointer"], "/layers/0/model");
}
