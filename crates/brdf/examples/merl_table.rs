//! Time of one MERL-layout table (1,458,000 pairs, f32, `fast`) in process, on one thread
//! and on all cores, for the case of issue 12 (cook_torrance ggx / smith_separable / F = 1)
//! and for any model named on the command line (its defaults); plus the direction pass alone.
//! One thread: median thread CPU time (robust on a shared machine); all cores: median wall time.
//!
//! Run: `cargo run --release -p brdf --example merl_table [-- MODEL ...]`.

#[path = "../benches/support/mod.rs"]
mod support;

use brdf::directions::Directions;
use brdf::geometry::merl;
use brdf::model::Brdf;
use brdf::params::ParamValue;
use brdf::{evaluate_into, EvalOptions, Precision};
use std::sync::atomic::AtomicBool;
use support::{all_variants, median_times};

/// (median thread CPU seconds, median wall seconds) of `rounds` tables; the CPU figure is
/// that of the calling thread, the whole table's work when called inside a one-thread pool.
fn time_table(brdf: &dyn Brdf, opts: &EvalOptions, out: &mut [f32], rounds: usize) -> (f64, f64) {
    median_times(rounds, || {
        evaluate_into(brdf, &Directions::Merl, opts, out, &AtomicBool::new(false)).unwrap();
    })
}

fn main() {
    let names: Vec<String> = std::env::args().skip(1).collect();
    // MERL_TABLE_ROUNDS=1 for a run under an instruction counter (valgrind).
    let rounds = std::env::var("MERL_TABLE_ROUNDS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(9);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let mut out = vec![0.0f32; 3 * merl::LEN];
    let mut cases: Vec<(String, Box<dyn Brdf>, brdf::model::Components)> = Vec::new();
    for v in all_variants() {
        let label = v.label();
        let case = v.name() == "cook_torrance" && label.starts_with("ggx/smith_separable");
        if case && names.is_empty() || names.iter().any(|n| n == v.name()) && v.is_default() {
            let mut p = v.defaults();
            if case {
                p.set("roughness", ParamValue::Scalar(0.3));
                p.set("f0", ParamValue::Scalar(1.0));
                p.set("kd", ParamValue::Scalar(0.0));
                p.set("ks", ParamValue::Scalar(1.0));
            }
            let comps = v.model.info().all_components();
            if let Some(b) = v.prepare(&p) {
                cases.push((format!("{} {}", v.name(), label), b, comps));
            }
        }
    }
    // The direction pass alone, one thread (thread CPU time).
    let (directions, _) = median_times(rounds, || {
        let mut acc = 0.0;
        Directions::Merl.visit(0, merl::LEN, |_, a, b| acc += a.z + b.x);
        std::hint::black_box(acc);
    });
    println!("directions only (1 thread): {:.2} ms", 1e3 * directions);
    for (name, brdf, comps) in &cases {
        let opts = EvalOptions {
            components: *comps,
            cosine_weighted: true,
            precision: Precision::Fast,
        };
        let (t1, _) = one.install(|| time_table(brdf.as_ref(), &opts, &mut out, rounds));
        let (_, tn) = time_table(brdf.as_ref(), &opts, &mut out, rounds);
        println!(
            "{name:<50} 1 thread {:7.2} ms ({:5.2} ns/pair)  all cores {:7.2} ms",
            1e3 * t1,
            1e9 * t1 / merl::LEN as f64,
            1e3 * tn
        );
    }
}
