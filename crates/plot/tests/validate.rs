//! Bad requests: every error at once, each with the JSON pointer of its field.

use std::sync::atomic::AtomicBool;

fn pointers(json: &str) -> Vec<String> {
    let request: plot::PlotRequest = serde_json::from_str(json).expect("parses");
    match request.validate() {
        Ok(_) => panic!("accepted: {json}"),
        Err(errors) => {
            for e in &errors {
                assert!(!e.detail.is_empty());
            }
            errors.into_iter().map(|e| e.pointer).collect()
        }
    }
}

#[test]
fn unknown_model_and_parameters_are_named() {
    assert_eq!(pointers(r#"{"model": "nope"}"#), ["/model"]);
    assert_eq!(
        pointers(r#"{"model": "ward", "params": {"alpha_x": 7, "shiny": 1}}"#),
        ["/params/alpha_x", "/params/shiny"]
    );
    assert_eq!(
        pointers(
            r#"{"layers": [{"model": "ward"}, {"model": "phong", "params": {"exponent": -1}},
                           {"model": "lambert", "components": ["specular"]}]}"#
        ),
        ["/layers/1/params/exponent", "/layers/2/components/0"]
    );
}

#[test]
fn every_error_is_reported_at_once() {
    let p = pointers(
        r#"{"model": "nope", "theta_i": [0.2, 2.0, -1], "size": [10, 800],
            "axes": ["theta_i", "theta_o"], "range": [1, 0]}"#,
    );
    assert_eq!(
        p,
        [
            "/size/0",
            "/range",
            "/theta_i/1",
            "/theta_i/2",
            "/axes",
            "/model"
        ]
    );
}

#[test]
fn view_specific_fields_are_checked() {
    assert_eq!(
        pointers(
            r#"{"view": "slice", "model": "ward", "directions": {"isotropic_grid":
                {"theta_i": {"values": [0.1]}, "theta_o": {"start": 0, "stop": 1, "count": 0},
                 "phi_d": {"values": [0]}}}, "axes": ["theta_h", "phi_d"]}"#
        ),
        ["/directions/isotropic_grid/theta_o/count", "/axes/0"]
    );
    assert_eq!(
        pointers(r#"{"view": "slice", "model": "ward", "directions": {"merl": {}}}"#),
        ["/directions/merl"]
    );
    assert_eq!(
        pointers(r#"{"view": "lut", "lut": {"kind": "dfg", "model": "ward", "size": [0]}}"#),
        ["/lut/model", "/lut/size/0"]
    );
    assert_eq!(
        pointers(r#"{"view": "lut", "model": "ward", "channel": "r"}"#),
        ["/channel", "/model", "/lut"]
    );
    assert_eq!(
        pointers(r#"{"model": "ward", "scale": "log", "range": [0, 1]}"#),
        ["/range/0"]
    );
}

#[test]
fn unknown_fields_are_refused_by_the_parser() {
    let e = serde_json::from_str::<plot::PlotRequest>(r#"{"model": "ward", "colour": 1}"#)
        .expect_err("unknown field");
    assert!(e.to_string().contains("colour"), "{e}");
}

#[test]
fn work_grows_with_what_is_drawn() {
    let req = |json: &str| serde_json::from_str::<plot::PlotRequest>(json).expect("parses");
    let one = req(r#"{"model": "ward", "theta_i": [0.1]}"#).max_work();
    let six =
        req(r#"{"layers": [{"model": "ward"}, {"model": "lambert"}], "theta_i": [0.1, 0.2, 0.3]}"#)
            .max_work();
    assert_eq!(one, plot::request::LOBE_SAMPLES as u64);
    assert_eq!(six, 6 * one);
    let slice = req(
        r#"{"view": "slice", "model": "ward", "directions": {"rusinkiewicz": {"theta_h":
            {"start": 0, "stop": 1, "count": 90}, "theta_d": {"start": 0, "stop": 1, "count": 90},
            "phi_d": {"start": 0, "stop": 3, "count": 180}}}}"#,
    )
    .max_work();
    assert_eq!(slice, 90 * 180);
}

#[test]
fn a_raised_cancel_flag_stops_the_work() {
    let request: plot::PlotRequest = serde_json::from_str(r#"{"model": "ward"}"#).expect("parses");
    let job = request.validate().map_err(|e| e.len()).expect("valid");
    let cancel = AtomicBool::new(true);
    assert_eq!(
        job.render(plot::ImageFormat::Svg, &cancel),
        Err(plot::PlotError::Cancelled)
    );
}

#[test]
fn a_picture_too_small_for_its_panels_is_refused() {
    let layers: Vec<String> = (0..10)
        .map(|_| r#"{"model": "ward"}"#.to_string())
        .collect();
    let req = format!(
        r#"{{"layers": [{}], "arrange": "panels", "size": [800, 400]}}"#,
        layers.join(", ")
    );
    assert_eq!(pointers(&req), ["/size"]);
}
