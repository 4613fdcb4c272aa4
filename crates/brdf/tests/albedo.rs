//! The `/v1/albedo` core: tolerance mode, the request path, validation with JSON pointers,
//! determinism, and integration over wo for non-reciprocal models.

use brdf::albedo::{albedo, Accuracy, AccuracyInput, AlbedoRequest, Over};
use brdf::directions::Axis;
use brdf::{Component, Components, ParamInput};
use std::sync::atomic::AtomicBool;

fn ggx(r: f64) -> Box<dyn brdf::Brdf> {
    let m = brdf::models::find("cook_torrance").expect("registered");
    let p = [
        ("kd", ParamInput::Number(0.0)),
        ("f0", ParamInput::Number(1.0)),
        ("roughness", ParamInput::Number(r)),
        ("distribution", ParamInput::Name("ggx".into())),
        ("geometry", ParamInput::Name("smith".into())),
    ];
    brdf::prepare(m, p.iter().map(|(k, v)| (*k, v))).expect("valid")
}

#[test]
fn tolerance_mode_meets_its_tolerance() {
    let b = ggx(0.5);
    // `docs/models/cook_torrance.md`: ggx + smith, r = 0.5, μ = 0.5: 0.6983.
    let wo = glam::DVec3::new(0.75f64.sqrt(), 0.0, 0.5);
    let spec = Components::of(&[Component::Specular]);
    for tol in [1e-3, 1e-5, 1e-7] {
        let a = albedo(
            b.as_ref(),
            wo,
            spec,
            Over::Incident,
            true,
            Accuracy::Tolerance(tol),
        );
        assert!(a.converged, "{tol}: {a:?}");
        assert!(a.estimate.error[0] <= tol);
        assert!((a.estimate.value[0] - 0.6983).abs() < 1.5e-4 + tol, "{a:?}");
        println!(
            "tolerance {tol:e}: E = {:.7} ± {:.1e} with {:?}",
            a.estimate.value[0], a.estimate.error[0], a.rule
        );
    }
}

fn request() -> AlbedoRequest {
    AlbedoRequest {
        model: "guo_retro".into(),
        params: [("kd".to_string(), ParamInput::Number(1.0))]
            .into_iter()
            .collect(),
        components: None,
        theta_o: Axis::Range {
            start: 0.0,
            stop: 1.5,
            count: 4,
        },
        phi_o: None,
        accuracy: Some(AccuracyInput {
            nodes: Some(96),
            azimuthal_nodes: None,
            tolerance: None,
        }),
        integrate_over: Over::Incident,
        dtype: Default::default(),
    }
}

#[test]
fn request_path() {
    let job = request().validate().expect("valid");
    let t = job.run(&AtomicBool::new(false)).expect("runs");
    assert_eq!(t.shape, vec![4, 3]);
    assert_eq!(t.values.len(), 12);
    assert_eq!(t.rule, brdf::Rule::new(96, 48));
    // `docs/models/guo_retro.md`: /v1/albedo reaches 1.268 at θo = 0 with kd = 1, α = 0.1.
    assert!((t.values[0] - 1.268).abs() < 2e-3, "{:?}", t.values);
    // Deterministic.
    let again = request()
        .validate()
        .expect("valid")
        .run(&AtomicBool::new(false))
        .expect("runs");
    assert_eq!(again.values, t.values);
    // Over wo (energy per light direction) it stays below 1 (`docs/models/guo_retro.md`: ≤ 0.994).
    let mut r = request();
    r.integrate_over = Over::Outgoing;
    let t = r
        .validate()
        .expect("valid")
        .run(&AtomicBool::new(false))
        .expect("runs");
    assert!(t.values.iter().all(|v| *v <= 0.995), "{:?}", t.values);
    // A φ axis adds a dimension.
    let mut r = request();
    r.phi_o = Some(Axis::Values {
        values: vec![0.0, 1.0],
    });
    let t = r
        .validate()
        .expect("valid")
        .run(&AtomicBool::new(false))
        .expect("runs");
    assert_eq!(t.shape, vec![4, 2, 3]);
    // Isotropic: φ does not matter.
    for k in 0..4 {
        for c in 0..3 {
            assert!((t.values[k * 6 + c] - t.values[k * 6 + 3 + c]).abs() < 1e-6);
        }
    }
    assert!(request().max_work() > 0);
}

#[test]
fn validation_names_every_field() {
    let mut r = request();
    r.model = "nope".into();
    assert_eq!(r.validate().err().expect("refused")[0].pointer, "/model");
    let mut r = request();
    r.params.insert("alpha".into(), ParamInput::Number(7.0));
    r.params.insert("bogus".into(), ParamInput::Number(1.0));
    r.components = Some(vec!["specular".into(), "sheen".into()]);
    r.theta_o = Axis::Range {
        start: f64::NAN,
        stop: 1.0,
        count: 0,
    };
    r.accuracy = Some(AccuracyInput {
        nodes: Some(1),
        azimuthal_nodes: None,
        tolerance: Some(1e-3),
    });
    let errs = r.validate().err().expect("refused");
    let pointers: Vec<&str> = errs.iter().map(|e| e.pointer.as_str()).collect();
    for p in [
        "/params/alpha",
        "/params/bogus",
        "/components/1",
        "/theta_o/start",
        "/theta_o/count",
        "/accuracy",
    ] {
        assert!(pointers.contains(&p), "{p} missing from {pointers:?}");
    }
}
