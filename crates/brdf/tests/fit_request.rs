//! `POST /v1/fit` requests: validation (every error at once, with JSON pointers), bad data,
//! determinism, cancellation, held parameters, the ordering of fits, the Pareto front and the
//! recommendation.

mod fit_support;
use brdf::fit::cost::{pareto, recommend};
use brdf::fit::{FitError, FitRequest, Upload};
use brdf::measured::MeasuredData;
use fit_support::*;
use std::sync::atomic::{AtomicBool, AtomicUsize};

fn parse(body: &str) -> FitRequest {
    serde_json::from_str(body).expect("parses")
}

fn pointers(errors: &[brdf::FieldError]) -> Vec<&str> {
    errors.iter().map(|e| e.pointer.as_str()).collect()
}

fn small_data() -> MeasuredData {
    merl_data(&merl_material("lambert", |_, _| 1.0))
}

#[test]
fn every_model_error_is_reported_at_once() {
    let req = parse(
        r#"{"data": {"format": "merl"},
            "models": ["cook_torrance", "nope", "cook_torrance",
                       {"model": "ward", "fixed": {"kd": 2.0, "variant": "dur"},
                        "start": {"kd": 0.1, "variant": "dur", "zz": 1}, "free": ["variant"]}],
            "samples": 0, "tolerance": -1}"#,
    );
    let errors = req.validate(small_data()).err().expect("refused");
    let ptrs = pointers(&errors);
    for want in [
        "/models/1",
        "/models/2",
        "/models/3/start/kd",
        "/models/3/fixed/kd",
        "/models/3/start/zz",
        "/models/3/start/variant",
        "/models/3/free/0",
        "/samples",
        "/tolerance",
    ] {
        assert!(ptrs.contains(&want), "{want} missing from {ptrs:?}");
    }
    for e in &errors {
        assert!(!e.detail.is_empty());
    }
}

#[test]
fn keywords_are_checked() {
    let req = parse(r#"{"data": {"format": "merl"}, "models": "everything", "samples": "most"}"#);
    let errors = req.validate(small_data()).err().expect("refused");
    assert_eq!(pointers(&errors), ["/models", "/samples"]);
}

#[test]
fn unknown_fields_are_refused() {
    assert!(
        serde_json::from_str::<FitRequest>(r#"{"data": {"format": "merl"}, "sample": 3}"#).is_err()
    );
    assert!(serde_json::from_str::<FitRequest>(r#"{"data": {"format": "merl", "x": 1}}"#).is_err());
    assert!(serde_json::from_str::<FitRequest>(
        r#"{"data": {"format": "merl"}, "models": [{"model": "ward", "fix": {}}]}"#
    )
    .is_err());
}

#[test]
fn bad_data_is_refused_with_pointers() {
    let dirs = explicit_pairs(10);
    // Shape.
    let e = MeasuredData::explicit(&dirs, &[0.1; 27], &[9, 3], None).unwrap_err();
    assert_eq!(pointers(&e), ["/data/values"]);
    assert!(e[0].detail.contains("[10, 3]"), "{}", e[0].detail);
    // Non-finite.
    let mut v = vec![0.1; 30];
    v[3 * 4 + 2] = f64::NAN;
    let e = MeasuredData::explicit(&dirs, &v, &[10, 3], None).unwrap_err();
    assert_eq!(pointers(&e), ["/data/values/4/2"]);
    // No valid measurement.
    let e = MeasuredData::explicit(&dirs, &[-1.0; 30], &[10, 3], None).unwrap_err();
    assert_eq!(pointers(&e), ["/data/values"]);
    assert!(e[0].detail.contains("no valid measurement"));
    // Weights.
    let e = MeasuredData::explicit(&dirs, &[0.1; 30], &[10, 3], Some(&[1.0; 9])).unwrap_err();
    assert_eq!(pointers(&e), ["/data/weights"]);
    let mut w = vec![1.0; 10];
    w[7] = -2.0;
    let e = MeasuredData::explicit(&dirs, &[0.1; 30], &[10, 3], Some(&w)).unwrap_err();
    assert_eq!(pointers(&e), ["/data/weights/7"]);
    // Rows of the wrong length, inline.
    let req = parse(
        r#"{"data": {"directions": {"pairs": {"wi": [[0,0,1],[0,0,1]], "wo": [[0,0,1],[0.6,0,0.8]]}},
                     "values": [[0.1, 0.1, 0.1], [0.2, 0.2]]}}"#,
    );
    let e = req.measured_data(None).unwrap_err();
    assert_eq!(pointers(&e), ["/data/values/1"]);
    // Bad directions are located under /data/directions.
    let req = parse(
        r#"{"data": {"directions": {"pairs": {"wi": [[0,0,2]], "wo": [[0,0,1]]}}, "values": [[0.1, 0.1, 0.1]]}}"#,
    );
    let e = req.measured_data(None).unwrap_err();
    assert_eq!(pointers(&e), ["/data/directions/pairs/wi/0"]);
    // A format without its part, a part without a format, values missing.
    let req = parse(r#"{"data": {"format": "merl"}}"#);
    assert_eq!(
        pointers(&req.measured_data(None).unwrap_err()),
        ["/data/format"]
    );
    let req = parse(r#"{"data": {"directions": {"merl": {}}}}"#);
    assert_eq!(
        pointers(&req.measured_data(None).unwrap_err()),
        ["/data/values"]
    );
    let up = Upload::Array {
        shape: vec![1, 3],
        values: vec![0.1; 3],
    };
    assert_eq!(
        pointers(&req.measured_data(Some(up)).unwrap_err()),
        ["/data/format"]
    );
    // npy: the shape may be the directions' shape + [3].
    let req = parse(
        r#"{"data": {"format": "npy", "directions": {"isotropic_grid": {
             "theta_i": {"values": [0.1, 0.5]}, "theta_o": {"values": [0.2, 0.4, 0.6]},
             "phi_d": {"values": [3.0]}}}}}"#,
    );
    let ok = req.measured_data(Some(Upload::Array {
        shape: vec![2, 3, 1, 3],
        values: vec![0.2; 18],
    }));
    assert_eq!(ok.expect("valid").valid.len(), 6);
    let bad = req.measured_data(Some(Upload::Array {
        shape: vec![3, 2, 1, 3],
        values: vec![0.2; 18],
    }));
    assert_eq!(pointers(&bad.unwrap_err()), ["/data/values"]);
}

#[test]
fn inline_data_is_fitted() {
    // Lambertian values 0.2/π at a few pairs: the fit gives albedo 0.2 back.
    let v = 0.2 / std::f64::consts::PI;
    let req = parse(&format!(
        r#"{{"data": {{"directions": {{"angle_pairs": {{"theta_i": [0.1, 0.5, 0.9, 1.2], "phi_i": [0, 0, 0, 0],
               "theta_o": [0.3, 0.2, 1.0, 0.4], "phi_o": [1, 2, 3, 4]}}}},
             "values": [[{v}, {v}, {v}], [{v}, {v}, {v}], [{v}, {v}, {v}], [-1, -1, -1]]}},
             "models": ["lambert"]}}"#
    ));
    let data = req.measured_data(None).expect("valid");
    assert_eq!((data.measurements, data.valid.len()), (4, 3));
    let answer = run(&req.validate(data).expect("valid"));
    assert_eq!(answer.data.used, 3);
    let a = answer.fits[0].params.get("albedo").expect("albedo");
    match a {
        brdf::ParamValue::Rgb(x) => {
            for c in x {
                assert!((c - 0.2).abs() < 1e-9, "{x:?}");
            }
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn same_request_same_answer() {
    let material = merl_material("ward", noise_1pct);
    let req = request(r#"["ward", "blinn_phong"]"#, 2000);
    let a = run(&req.validate(merl_data(&material)).expect("valid"));
    let b = run(&req.validate(merl_data(&material)).expect("valid"));
    for (x, y) in a.fits.iter().zip(&b.fits) {
        assert_eq!(x.model, y.model);
        assert_eq!(x.params, y.params);
        assert_eq!(x.errors, y.errors);
        assert_eq!(x.evaluations, y.evaluations);
    }
}

#[test]
fn a_cancelled_fit_stops() {
    let req = request(r#""all""#, 2000);
    let job = req.validate(small_data()).expect("valid");
    let cancel = AtomicBool::new(true);
    let progress = AtomicUsize::new(0);
    assert_eq!(job.run(&cancel, &progress).err(), Some(FitError::Cancelled));
    // Nothing past the first chunk of each of at most a few parallel units was evaluated.
    assert!(progress.into_inner() <= 4 * brdf::fit::fitter::CHUNK);
}

#[test]
fn work_estimate_bounds_the_work() {
    let req = request(r#"["cook_torrance", "lambert"]"#, 2000);
    let job = req.validate(small_data()).expect("valid");
    let progress = AtomicUsize::new(0);
    job.run(&AtomicBool::new(false), &progress).expect("runs");
    let done = progress.into_inner() as u64;
    assert!(
        done > 0 && done <= job.max_work(),
        "{done} > {}",
        job.max_work()
    );
}

#[test]
fn isotropic_data_ties_unless_both_are_freed() {
    let material = merl_material("ward", |_, _| 1.0);
    let req = request(r#"["ward"]"#, 1500);
    let a = run(&req.validate(merl_data(&material)).expect("valid"));
    assert_eq!(a.fits[0].held[0].param, "alpha_y");
    assert_eq!(
        a.fits[0].params.get("alpha_x"),
        a.fits[0].params.get("alpha_y")
    );
    // Freed, alpha_y is still not determined by the MERL layout: its samples all have
    // φh = 0, the half vector in the x–z plane, where Ward's lobe does not depend on alpha_y.
    // The fitter finds that and says so.
    let req = request(
        r#"[{"model": "ward", "free": ["alpha_x", "alpha_y"]}]"#,
        1500,
    );
    let b = run(&req.validate(merl_data(&material)).expect("valid"));
    assert_eq!(b.fits[0].held.len(), 1);
    assert_eq!(b.fits[0].held[0].param, "alpha_y");
    assert!(b.fits[0].held[0].reason.contains("cannot determine"));
    assert!(b.fits[0].errors.e2 < 1e-8);
    let x = b.fits[0].params.get("alpha_x");
    match x {
        Some(brdf::ParamValue::Scalar(a)) => assert!((a - 0.12).abs() < 1.2e-4, "{a}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn fixed_parameters_stay_fixed() {
    let material = merl_material("cook_torrance", |_, _| 1.0);
    let req = request(
        r#"[{"model": "cook_torrance", "fixed": {"f0": [0.04, 0.06, 0.08]}, "start": {"roughness": 0.3}}]"#,
        2000,
    );
    let a = run(&req.validate(merl_data(&material)).expect("valid"));
    assert!(!a.fits[0].fitted.contains(&"f0"));
    assert_recovered("cook_torrance", &a.fits[0].params);
}

/// Cook–Torrance on a Lambertian material: the lobe vanishes (ks = 0), so its width and
/// Fresnel cannot be determined; the answer holds them and says so.
#[test]
fn undetermined_parameters_are_held_and_reported() {
    let req = request(r#"["cook_torrance"]"#, 2000);
    let a = run(&req.validate(small_data()).expect("valid"));
    let fit = &a.fits[0];
    assert!(fit.errors.e2 < 1e-8, "{}", fit.errors.e2);
    let held: Vec<&str> = fit.held.iter().map(|h| h.param).collect();
    assert!(
        held.contains(&"roughness") && held.contains(&"f0"),
        "{held:?}"
    );
}

/// Every model on a noisy Blinn–Phong material: parameters finite and inside their documented
/// ranges, fits sorted by error, the Pareto front and the recommendation consistent.
#[test]
fn all_models_in_range_sorted_and_traded() {
    let material = merl_material("blinn_phong", noise_1pct);
    let body =
        r#"{"data": {"format": "merl"}, "models": "all", "samples": 1500, "tolerance": 0.02}"#;
    let req = parse(body);
    let a = run(&req.validate(merl_data(&material)).expect("valid"));
    assert_eq!(a.fits.len(), brdf::fit::FIT_SPECS.len());
    for w in a.fits.windows(2) {
        assert!(w[0].errors.e2 <= w[1].errors.e2);
    }
    for fit in &a.fits {
        let info = brdf::models::find(fit.model).expect("model").info();
        for (name, v) in &fit.params.0 {
            let spec = info
                .parameters
                .iter()
                .find(|s| s.name == *name)
                .expect("catalogue");
            let nums: Vec<f64> = match v {
                brdf::ParamValue::Scalar(x) => vec![*x],
                brdf::ParamValue::Rgb(x) => x.to_vec(),
                brdf::ParamValue::Enum(_) => continue,
            };
            for x in nums {
                assert!(x.is_finite(), "{}.{name}", fit.model);
                assert!(
                    spec.min.is_none_or(|lo| x >= lo) && spec.max.is_none_or(|hi| x <= hi),
                    "{}.{name} = {x}",
                    fit.model
                );
            }
        }
        assert!(
            fit.errors.e2.is_finite()
                && fit.errors.e1.is_finite()
                && fit.errors.rel_rms.is_finite()
        );
        assert!(fit.cost_ns.reference > 0.0);
    }
    // blinn_phong fits its own table to the noise level, so a recommendation exists.
    let rec = a.recommendation.as_ref().expect("a fit within 0.02");
    let chosen = a.fits.iter().find(|f| f.model == rec.model).expect("fit");
    assert!(chosen.errors.e2 <= 0.02);
    assert!(
        a.pareto.contains(&a.fits[0].model),
        "the most accurate fit is on the front"
    );
}

#[test]
fn pareto_and_recommendation_rules() {
    // (error, cost)
    let pts = [
        (0.01, 100.0),
        (0.02, 10.0),
        (0.015, 10.5),
        (0.05, 1.0),
        (0.06, 1.05),
        (0.03, 50.0),
    ];
    // 10.5 ties 10 and has the smaller error: it wins the tie and dominates (0.02, 10).
    // 1.05 ties 1.0 with a larger error: dominated. (0.03, 50) is beaten by (0.015, 10.5).
    assert_eq!(pareto(&pts), [3, 2, 0]);
    assert_eq!(recommend(&pts, 0.02), Some(2));
    assert_eq!(recommend(&pts, 0.055), Some(3));
    assert_eq!(recommend(&pts, 0.001), None);
}

/// The Jacobian perturbs the three channels of a colour parameter in one evaluation; that is
/// exact only if channel c of a colour parameter changes output channel c alone. Checked for
/// every fitted colour parameter of every model, on explicit pairs.
#[test]
fn colour_parameters_act_on_their_own_channel() {
    let dirs = explicit_pairs(300);
    for spec in brdf::fit::FIT_SPECS {
        let model = brdf::models::find(spec.model).expect("model");
        let base = params_of(spec.model);
        let comps = model.info().all_components();
        let f0: Vec<[f64; 3]> = {
            let b = model.prepare(&base).expect("prepare");
            (0..dirs.len())
                .map(|i| {
                    let (wi, wo) = dirs.pair(i);
                    brdf::eval_pair(b.as_ref(), wi, wo, comps)
                })
                .collect()
        };
        for p in spec.params {
            let Some(brdf::ParamValue::Rgb(v)) = base.get(p.name).cloned() else {
                continue;
            };
            for c in 0..3 {
                let mut q = base.clone();
                let mut w = v;
                w[c] = if w[c] * 1.05 <= p.hi {
                    w[c] * 1.05 + 1e-3
                } else {
                    w[c] * 0.95
                };
                q.set(p.name, brdf::ParamValue::Rgb(w));
                let b = model.prepare(&q).expect("prepare");
                for (i, before) in f0.iter().enumerate() {
                    let (wi, wo) = dirs.pair(i);
                    let after = brdf::eval_pair(b.as_ref(), wi, wo, comps);
                    for o in (0..3).filter(|o| *o != c) {
                        assert_eq!(
                            after[o], before[o],
                            "{}.{}[{c}] moved channel {o}",
                            spec.model, p.name
                        );
                    }
                }
            }
        }
    }
}

/// `precision: "fast"` fits in f32 arithmetic (central differences); the final errors are in
/// reference arithmetic, so they show the f32 fit's own accuracy (relative error of the fast
/// path ≤ 1e-4, `docs/api.md`).
#[test]
fn fast_precision_fits() {
    let material = merl_material("cook_torrance", |_, _| 1.0);
    let body = r#"{"data": {"format": "merl"}, "models": ["cook_torrance"], "samples": 2000, "precision": "fast"}"#;
    let req = parse(body);
    let a = run(&req.validate(merl_data(&material)).expect("valid"));
    assert_eq!(a.fits[0].precision, "fast");
    assert!(a.fits[0].errors.e2 < 1e-4, "{}", a.fits[0].errors.e2);
    match a.fits[0].params.get("roughness") {
        Some(brdf::ParamValue::Scalar(r)) => assert!((r - 0.2).abs() < 2e-3, "{r}"),
        other => panic!("{other:?}"),
    }
}

/// Each metric can be minimised; a clean table is recovered whichever one is, and the answer
/// names the metric and sorts by it.
#[test]
fn every_metric_can_be_minimised() {
    let material = merl_material("blinn_phong", |_, _| 1.0);
    for metric in ["e1", "rel_rms"] {
        let body = format!(
            r#"{{"data": {{"format": "merl"}}, "models": ["blinn_phong", "lambert"], "samples": 2000, "metric": "{metric}"}}"#
        );
        let a = run(&parse(&body).validate(merl_data(&material)).expect("valid"));
        assert_eq!(a.metric.name(), metric);
        assert_eq!(a.fits[0].model, "blinn_phong");
        assert!(
            a.fits[0].errors.get(a.metric) < 1e-8,
            "{metric}: {:?}",
            a.fits[0].errors
        );
        assert_recovered("blinn_phong", &a.fits[0].params);
    }
}

/// The example request of `docs/api.md` (`POST /v1/fit`) is accepted as written.
#[test]
fn the_api_md_example_validates() {
    let req = parse(
        r#"{
  "data": {"format": "merl"},
  "models": ["cook_torrance", {"model": "bagher_sgd", "fixed": {"shadowing": "fitted"},
                               "start": {"alpha": 0.05}}],
  "metric": "e2",
  "samples": 60000,
  "seed": 0,
  "tolerance": 0.02,
  "precision": "fast"
}"#,
    );
    let job = req.validate(small_data()).expect("valid");
    assert_eq!(job.models.len(), 2);
    assert_eq!(job.models[1].width_starts, [0.05]);
    assert_eq!(job.samples, 60000.min(job.data.valid.len()));
    assert_eq!(job.tolerance, Some(0.02));
    assert!(job.max_work() >= job.estimated_work());
}
