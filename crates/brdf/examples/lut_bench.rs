//! Times the default 128 × 128 GGX DFG table (Filament convention: `cook_torrance`, ggx, smith,
//! perceptual roughness) and measures the samples-vs-error-vs-time trade of the DFG and albedo
//! tables. Run with `cargo run --release -p brdf --example lut_bench`.
//!
//! Error of a rule = the largest |value − reference| over a 16 × 16 subsample of texel centres,
//! the reference being the 512 × 256 rule; "estimate" is the table's own max error estimate.

use brdf::lut::{dfg_point, LutKind, LutRequest, Mapping};
use brdf::{ParamInput, Rule};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

fn request(kind: LutKind, size: u64, rule: Rule) -> LutRequest {
    let mut params = std::collections::BTreeMap::new();
    params.insert("distribution".to_string(), ParamInput::Name("ggx".into()));
    params.insert("geometry".to_string(), ParamInput::Name("smith".into()));
    LutRequest {
        kind,
        model: "cook_torrance".into(),
        params,
        size: Some(vec![size, size]),
        layout: Default::default(),
        diffuse: false,
        texel: Default::default(),
        roughness: brdf::lut::RoughnessAxisInput {
            param: None,
            mapping: Some(Mapping::Perceptual),
            range: None,
        },
        channel: None,
        dtype: Default::default(),
        accuracy: Some(brdf::albedo::AccuracyInput {
            nodes: Some(rule.radial as u64),
            azimuthal_nodes: Some(rule.azimuthal as u64),
            tolerance: None,
        }),
        mu_nodes: None,
        rows: None,
    }
}

fn main() {
    let cancel = AtomicBool::new(false);
    let threads = rayon::current_num_threads();
    println!("rayon threads: {threads}");

    // The default table.
    let req = request(LutKind::Dfg, 128, brdf::lut::DEFAULT_RULE);
    let job = req
        .validate()
        .expect("valid request (is cook_torrance registered?)");
    let t0 = Instant::now();
    let table = job.run(&cancel).expect("runs");
    let dt = t0.elapsed();
    println!(
        "default 128x128 GGX DFG ({:?}): {:.3} s, estimated max error {:.2e}",
        brdf::lut::DEFAULT_RULE,
        dt.as_secs_f64(),
        table.max_error
    );

    // Reference values on a 16 × 16 subsample of the 128 × 128 texel centres.
    let sub: Vec<(usize, usize)> = (0..16)
        .flat_map(|j| (0..16).map(move |i| (8 * i + 4, 8 * j + 4)))
        .collect();
    let reference_rule = Rule::new(512, 256);
    let reference: Vec<(f64, f64)> = sub
        .iter()
        .map(|&(i, j)| {
            let r = (j as f64 + 0.5) / 128.0;
            let mu = (i as f64 + 0.5) / 128.0;
            let alpha = (r * r).max(1e-4);
            let m = brdf::models::find("cook_torrance").expect("registered");
            let p = [
                ("roughness", ParamInput::Number(alpha)),
                ("f0", ParamInput::Number(1.0)),
                ("distribution", ParamInput::Name("ggx".into())),
                ("geometry", ParamInput::Name("smith".into())),
            ];
            let b = brdf::prepare(m, p.iter().map(|(k, v)| (*k, v))).expect("valid");
            let pt = dfg_point(b.as_ref(), None, mu, 0, reference_rule);
            (pt.scale, pt.bias)
        })
        .collect();

    println!("\nDFG 128x128 (scale, bias), ggx smith perceptual:");
    println!(
        "| rule (radial x azimuthal) | evaluations/texel | time (s) | max error | max estimate |"
    );
    println!("|---|---|---|---|---|");
    for rule in [
        Rule::new(16, 8),
        Rule::new(32, 16),
        Rule::new(64, 32),
        Rule::new(128, 64),
        Rule::new(256, 128),
    ] {
        let job = request(LutKind::Dfg, 128, rule).validate().expect("valid");
        let t0 = Instant::now();
        let t = job.run(&cancel).expect("runs");
        let dt = t0.elapsed().as_secs_f64();
        let mut err: f64 = 0.0;
        for (k, &(i, j)) in sub.iter().enumerate() {
            let at = (j * 128 + i) * 2;
            err = err
                .max((t.values[at] as f64 - reference[k].0).abs())
                .max((t.values[at + 1] as f64 - reference[k].1).abs());
        }
        println!(
            "| {} x {} | {} | {:.3} | {:.2e} | {:.2e} |",
            rule.radial,
            rule.azimuthal,
            rule.evaluations(),
            dt,
            err,
            t.max_error
        );
    }

    println!("\nalbedo E(mu, r) 32x32, ggx smith perceptual:");
    println!("| rule | time (s) | max error | max estimate |");
    println!("|---|---|---|---|");
    let reference_table = request(LutKind::Albedo, 32, reference_rule)
        .validate()
        .expect("valid")
        .run(&cancel)
        .expect("runs");
    for rule in [
        Rule::new(16, 8),
        Rule::new(32, 16),
        Rule::new(64, 32),
        Rule::new(128, 64),
    ] {
        let job = request(LutKind::Albedo, 32, rule)
            .validate()
            .expect("valid");
        let t0 = Instant::now();
        let t = job.run(&cancel).expect("runs");
        let dt = t0.elapsed().as_secs_f64();
        let err = t
            .values
            .iter()
            .zip(&reference_table.values)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs() as f64));
        println!(
            "| {} x {} | {:.3} | {:.2e} | {:.2e} |",
            rule.radial, rule.azimuthal, dt, err, t.max_error
        );
    }
}
