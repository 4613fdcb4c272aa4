//! What one integrand evaluation costs in the quadrature path that albedo and LUT tables use
//! (scalar `Brdf::eval` through `eval_pair`, with the integrator's own work per node), per
//! model and variant, relative to `cook_torrance` at its defaults (Beckmann, V-cavity,
//! dielectric): the unit of `Model::evaluation_cost` and of the `max_cost()` admission
//! estimates. `cargo run --release -p brdf --example eval_cost`. Rounds are interleaved
//! (every variant once per round) and the median of 7 rounds is reported; one thread.

use brdf::albedo::{albedo_with_rule, Over};
use brdf::geometry::from_angles;
use brdf::{Brdf, Components, ParamInput, Rule};
use glam::DVec3;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// Counts evaluations of the wrapped model (one untimed pass).
struct Counting<'a>(&'a dyn Brdf, &'a AtomicU64);

impl Brdf for Counting<'_> {
    fn eval(&self, wi: DVec3, wo: DVec3, c: Components) -> [f64; 3] {
        self.1.fetch_add(1, Ordering::Relaxed);
        self.0.eval(wi, wo, c)
    }
    fn reciprocal(&self) -> bool {
        self.0.reciprocal()
    }
    fn integration_lobe(&self, c: brdf::Component, ch: usize) -> brdf::Lobe<'_> {
        self.0.integration_lobe(c, ch)
    }
}

fn work(b: &dyn Brdf, comps: Components) -> f64 {
    let mut s = 0.0;
    for theta in [0.1, 0.7, 1.2, 1.5] {
        let e = albedo_with_rule(
            b,
            from_angles(theta, 0.0),
            comps,
            Over::Incident,
            true,
            RULE,
        );
        s += e.value[0];
    }
    s
}

const RULE: Rule = Rule::new(48, 24);

fn main() {
    // Every model × every combination of its enum parameters.
    let mut variants: Vec<(String, Box<dyn Brdf>, Components)> = Vec::new();
    for m in brdf::models::MODELS {
        let info = m.info();
        let enums: Vec<_> = info
            .parameters
            .iter()
            .filter_map(|p| p.values.map(|v| (p.name, v)))
            .collect();
        let mut combos: Vec<Vec<(&str, &str)>> = vec![vec![]];
        for (name, values) in &enums {
            combos = combos
                .into_iter()
                .flat_map(|c| {
                    values.iter().map(move |v| {
                        let mut c = c.clone();
                        c.push((*name, *v));
                        c
                    })
                })
                .collect();
        }
        for combo in combos {
            let inputs: Vec<(&str, ParamInput)> = combo
                .iter()
                .map(|(k, v)| (*k, ParamInput::Name(v.to_string())))
                .collect();
            let b = brdf::prepare(*m, inputs.iter().map(|(k, v)| (*k, v))).expect("valid");
            let label = combo.iter().map(|(_, v)| *v).collect::<Vec<_>>().join("/");
            let name = if label.is_empty() {
                info.name.to_string()
            } else {
                format!("{} {label}", info.name)
            };
            variants.push((name, b, info.all_components()));
        }
    }
    let counts: Vec<u64> = variants
        .iter()
        .map(|(_, b, c)| {
            let n = AtomicU64::new(0);
            work(&Counting(b.as_ref(), &n), *c);
            n.load(Ordering::Relaxed)
        })
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); variants.len()];
    pool.install(|| {
        for _round in 0..7 {
            for (k, (_, b, c)) in variants.iter().enumerate() {
                let t0 = Instant::now();
                std::hint::black_box(work(b.as_ref(), *c));
                times[k].push(t0.elapsed().as_secs_f64());
            }
        }
    });
    let per_eval: Vec<f64> = times
        .iter_mut()
        .zip(&counts)
        .map(|(t, n)| {
            t.sort_by(|a, b| a.total_cmp(b));
            t[t.len() / 2] / *n as f64
        })
        .collect();
    let unit = variants
        .iter()
        .position(|(n, _, _)| n == "cook_torrance beckmann/v_cavity/dielectric")
        .map(|k| per_eval[k])
        .expect("cook_torrance default");
    println!("| model variant | ns per evaluation (quadrature path) | cost (units) |");
    println!("|---|---:|---:|");
    for ((name, _, _), t) in variants.iter().zip(&per_eval) {
        println!("| {name} | {:.1} | {:.2} |", t * 1e9, t / unit);
    }
}
