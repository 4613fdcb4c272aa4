//! A measured material as a layer (issue 14: a fit drawn over its measurement): looked up per
//! direction, its unmeasured bins left as gaps (lobes) or the missing colour (heat maps).

mod common;

use brdf::measured::MeasuredMaterial;
use common::{hex, polylines};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

const LEN: usize = 90 * 90 * 180;

/// A Lambertian table, f = ρ/π in every bin, with the bins of θd index ≥ `cut` unmeasured.
fn lambertian(rho: f64, cut: usize) -> Arc<MeasuredMaterial> {
    let measured: Vec<bool> = (0..LEN).map(|i| (i / 180) % 90 < cut).collect();
    let values = measured
        .iter()
        .map(|&m| {
            if m {
                [rho / std::f64::consts::PI; 3]
            } else {
                [0.0; 3]
            }
        })
        .collect();
    Arc::new(MeasuredMaterial { values, measured })
}

fn render(json: &str, material: Arc<MeasuredMaterial>) -> String {
    let request: plot::PlotRequest = serde_json::from_str(json).expect("request parses");
    let job = request
        .validate_with(Some(material))
        .unwrap_or_else(|e| panic!("refused: {e:?}"));
    let bytes = job
        .render(plot::ImageFormat::Svg, &AtomicBool::new(false))
        .expect("renders");
    String::from_utf8(bytes).expect("UTF-8")
}

const LOBE: &str = r#"{"model": "measured", "theta_i": [0.9], "axes": "cartesian",
                       "size": [600, 400]}"#;

#[test]
fn a_constant_measurement_draws_a_flat_lobe_and_gaps_where_unmeasured() {
    // Fully measured: one curve, flat (ρ/π at every θo on a linear axis).
    let svg = render(LOBE, lambertian(0.5, 90));
    let doc = roxmltree::Document::parse(&svg).expect("SVG parses as XML");
    // (The legend's sample line is a polyline of two points too.)
    let mut curves = polylines(&doc, &hex(plot::PALETTE[0]), "2");
    curves.retain(|c| c.len() > 2);
    assert_eq!(curves.len(), 1, "{curves:?}");
    let ys: Vec<f64> = curves[0].iter().map(|p| p.1).collect();
    let (lo, hi) = ys
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), y| (a.min(*y), b.max(*y)));
    assert!(hi - lo <= 1.0, "a constant lobe spans {lo}..{hi} px");
    let words = common::texts(&doc).join(" | ");
    assert!(words.contains("measured"), "{words}");
    // θd ≥ 30° unmeasured: at θi ≈ 52° only directions near the mirror direction (small θd)
    // and none far from it are measured, so the curve breaks into separate runs.
    let svg = render(LOBE, lambertian(0.5, 30));
    let doc = roxmltree::Document::parse(&svg).expect("SVG parses as XML");
    let mut runs = polylines(&doc, &hex(plot::PALETTE[0]), "2");
    runs.retain(|c| c.len() > 2);
    let points: usize = runs.iter().map(Vec::len).sum();
    assert!(points < ys.len(), "{points} points drawn of {}", ys.len());
    assert!(!runs.is_empty());
}

#[test]
fn a_fit_over_its_measurement_and_a_heat_map_of_it() {
    let material = lambertian(0.4, 90);
    let overlay = r#"{"layers": [{"model": "measured", "params": {"interpolation": "linear"}},
                                 {"model": "lambert", "params": {"albedo": 0.4}, "label": "fit"}],
                      "theta_i": [0.5], "axes": "cartesian", "size": [600, 400]}"#;
    let svg = render(overlay, Arc::clone(&material));
    let doc = roxmltree::Document::parse(&svg).expect("SVG parses as XML");
    let words = common::texts(&doc).join(" | ");
    assert!(
        words.contains("measured (linear)") && words.contains("fit"),
        "{words}"
    );
    // Both layers drew a curve: the fit (Lambert, the same ρ) lies on the measurement.
    let measured = polylines(&doc, &hex(plot::PALETTE[0]), "2");
    let fit = polylines(&doc, &hex(plot::PALETTE[1]), "2");
    let flat = |runs: &[Vec<(f64, f64)>]| {
        runs.iter()
            .filter(|r| r.len() > 2)
            .flatten()
            .map(|p| p.1)
            .collect::<Vec<f64>>()
    };
    let (m, f) = (flat(&measured), flat(&fit));
    assert!(
        !m.is_empty() && !f.is_empty(),
        "{} and {} points",
        m.len(),
        f.len()
    );
    assert!(
        (m[0] - f[0]).abs() <= 1.0,
        "measured at y = {}, fit at y = {}",
        m[0],
        f[0]
    );
    let heat = r#"{"view": "slice", "model": "measured",
                   "directions": {"rusinkiewicz": {"theta_h": {"start": 0, "stop": 1.5, "count": 8},
                                                   "theta_d": {"start": 0, "stop": 1.5, "count": 8},
                                                   "phi_d": {"values": [1.5]}}},
                   "size": [500, 400]}"#;
    let svg = render(heat, material);
    roxmltree::Document::parse(&svg).expect("SVG parses as XML");
}

#[test]
fn measured_layers_need_the_material_and_no_components() {
    let request: plot::PlotRequest = serde_json::from_str(
        r#"{"layers": [{"model": "lambert"}, {"model": "measured", "components": ["diffuse"],
                        "params": {"interpolation": "cubic"}}]}"#,
    )
    .expect("parses");
    let errors = request.validate().err().expect("refused");
    let pointers: Vec<&str> = errors.iter().map(|e| e.pointer.as_str()).collect();
    assert!(pointers.contains(&"/layers/1/model"), "{pointers:?}");
    assert!(pointers.contains(&"/layers/1/components"), "{pointers:?}");
    assert!(
        pointers.iter().any(|p| p.starts_with("/layers/1/params")),
        "{pointers:?}"
    );
}
