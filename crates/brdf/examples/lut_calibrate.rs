//! Prints, per LUT model, rule and row: the two last differences of the rule ladder and the
//! true error against a rule four times finer (the data behind `extrapolated_error`).
//! `cargo run --release -p brdf --example lut_calibrate`.

use brdf::albedo::AccuracyInput;
use brdf::lut::{LutKind, LutRequest, Mapping};
use brdf::{ParamInput, Rule};
use std::sync::atomic::AtomicBool;

fn req(model: &str, rule: Rule) -> LutRequest {
    let mut r: LutRequest = serde_json_like(model);
    r.accuracy = Some(AccuracyInput {
        nodes: Some(rule.radial as u64),
        azimuthal_nodes: Some(rule.azimuthal as u64),
        tolerance: None,
    });
    r
}

fn serde_json_like(model: &str) -> LutRequest {
    let mut params = std::collections::BTreeMap::new();
    let mut mapping = None;
    let name = match model {
        "ggx" => {
            params.insert("distribution".to_string(), ParamInput::Name("ggx".into()));
            params.insert("geometry".to_string(), ParamInput::Name("smith".into()));
            mapping = Some(Mapping::Perceptual);
            "cook_torrance"
        }
        "sgd_smith" => {
            params.insert("shadowing".to_string(), ParamInput::Name("smith".into()));
            "bagher_sgd"
        }
        m => m,
    };
    LutRequest {
        kind: LutKind::Dfg,
        model: name.into(),
        params,
        size: Some(vec![10, 5]),
        layout: Default::default(),
        diffuse: name != "cook_torrance",
        texel: Default::default(),
        roughness: brdf::lut::RoughnessAxisInput {
            param: None,
            mapping,
            range: None,
        },
        channel: None,
        dtype: Default::default(),
        accuracy: None,
        mu_nodes: None,
        rows: None,
    }
}

fn main() {
    let cancel = AtomicBool::new(false);
    let model_filter = std::env::args().nth(1);
    for model in [
        "ggx",
        "cook_torrance",
        "bagher_sgd",
        "sgd_smith",
        "low_microfacet",
        "guo_retro",
    ] {
        if model_filter.as_deref().is_some_and(|m| m != model) {
            continue;
        }
        for rule in [Rule::new(32, 16), Rule::new(64, 32), Rule::new(128, 64)] {
            let h = rule.halved();
            let q = h.halved();
            let fine4 = Rule::new(rule.radial * 4, rule.azimuthal * 4);
            let jobs: Vec<_> = [q, h, rule, fine4]
                .iter()
                .map(|r| req(model, *r).validate().expect("valid"))
                .collect();
            let stride = jobs[0].channel_names().len();
            for j in 0..jobs[0].height {
                let rows: Vec<Vec<f64>> = jobs
                    .iter()
                    .map(|jb| jb.row(j, &cancel).expect("runs").0)
                    .collect();
                for c in 0..stride {
                    let mx = |a: &Vec<f64>, b: &Vec<f64>| {
                        (c..a.len())
                            .step_by(stride)
                            .fold(0.0f64, |m, k| m.max((a[k] - b[k]).abs()))
                    };
                    let d2 = mx(&rows[2], &rows[1]);
                    let d1 = mx(&rows[1], &rows[0]);
                    let t = mx(&rows[2], &rows[3]);
                    println!("{model} {} row {j} ch {c}: d1 {d1:.3e} d2 {d2:.3e} true {t:.3e} q {:.3e} true/d2 {:.3e}", rule.radial, d2 / d1, t / d2);
                }
            }
        }
    }
}
