//! Time of one MERL-layout table (1,458,000 pairs, f32, `fast`) in process, on one thread
//! and on all cores, for the case of issue 12 (cook_torrance ggx / smith_separable / F = 1)
//! and for every variant of each model named on the command line (its defaults), with each
//! one's ratio to the case; plus the direction pass alone. The tables are timed interleaved
//! (one round of every case, then the next round), and each time is the median of the rounds:
//! on one thread the thread's CPU time (where the system reports it), on all cores wall time.
//!
//! Run: `cargo run --release -p brdf --example merl_table [-- MODEL ...]`.

#[path = "../benches/support/mod.rs"]
mod support;

use brdf::directions::Directions;
use brdf::geometry::merl;
use brdf::model::{Brdf, Components};
use brdf::params::ParamValue;
use brdf::{evaluate_into, EvalOptions, Precision};
use std::sync::atomic::AtomicBool;
use std::time::Instant;
use support::{all_variants, median};

const ROUNDS: usize = 9;

fn table(brdf: &dyn Brdf, opts: &EvalOptions, out: &mut [f32]) {
    evaluate_into(brdf, &Directions::Merl, opts, out, &AtomicBool::new(false)).unwrap();
}

/// Wall time of one table.
fn time_table(brdf: &dyn Brdf, opts: &EvalOptions, out: &mut [f32]) -> f64 {
    let start = Instant::now();
    table(brdf, opts, out);
    start.elapsed().as_secs_f64()
}

/// One table on the calling thread alone (a one-thread pool runs it there): that thread's
/// CPU time, so that other processes sharing the cores inflate it less; wall time where the
/// system does not report CPU time.
fn time_table_one_thread(brdf: &dyn Brdf, opts: &EvalOptions, out: &mut [f32]) -> f64 {
    let start = Instant::now();
    let cpu0 = support::thread_cpu_secs();
    table(brdf, opts, out);
    match (cpu0, support::thread_cpu_secs()) {
        (Some(a), Some(b)) => b - a,
        _ => start.elapsed().as_secs_f64(),
    }
}

fn main() {
    let names: Vec<String> = std::env::args().skip(1).collect();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let mut out = vec![0.0f32; 3 * merl::LEN];
    // The case first: the others' ratios are to it.
    let mut cases: Vec<(String, Box<dyn Brdf>, Components)> = Vec::new();
    let mut named = Vec::new();
    for v in all_variants() {
        let label = v.label();
        let case = v.name() == "cook_torrance" && label.starts_with("ggx/smith_separable");
        if !case && !names.iter().any(|n| n == v.name()) {
            continue;
        }
        let mut p = v.defaults();
        if case {
            p.set("roughness", ParamValue::Scalar(0.3));
            p.set("f0", ParamValue::Scalar(1.0));
            p.set("kd", ParamValue::Scalar(0.0));
            p.set("ks", ParamValue::Scalar(1.0));
        }
        let comps = v.model.info().all_components();
        if let Some(b) = v.prepare(&p) {
            let entry = (format!("{} {}", v.name(), label), b, comps);
            if case {
                cases.push(entry);
            } else {
                named.push(entry);
            }
        }
    }
    cases.extend(named);
    // The direction pass alone, one thread.
    let mut t = Vec::new();
    for _ in 0..ROUNDS {
        let start = Instant::now();
        let mut acc = 0.0;
        Directions::Merl.visit(0, merl::LEN, |_, a, b| acc += a.z + b.x);
        std::hint::black_box(acc);
        t.push(start.elapsed().as_secs_f64());
    }
    println!("directions only (1 thread): {:.2} ms", 1e3 * median(&mut t));
    let opts: Vec<EvalOptions> = cases
        .iter()
        .map(|(_, _, comps)| EvalOptions {
            components: *comps,
            cosine_weighted: true,
            precision: Precision::Fast,
        })
        .collect();
    let mut t1 = vec![Vec::new(); cases.len()];
    let mut tn = vec![Vec::new(); cases.len()];
    for _ in 0..ROUNDS {
        for (k, (_, brdf, _)) in cases.iter().enumerate() {
            t1[k].push(one.install(|| time_table_one_thread(brdf.as_ref(), &opts[k], &mut out)));
            tn[k].push(time_table(brdf.as_ref(), &opts[k], &mut out));
        }
    }
    let t1: Vec<f64> = t1.iter_mut().map(|t| median(t)).collect();
    let tn: Vec<f64> = tn.iter_mut().map(|t| median(t)).collect();
    for (k, (name, _, _)) in cases.iter().enumerate() {
        println!(
            "{name:<50} 1 thread {:7.2} ms ({:5.2} ns/pair, {:4.2}× the case)  \
             all cores {:7.2} ms ({:4.2}× the case)",
            1e3 * t1[k],
            1e9 * t1[k] / merl::LEN as f64,
            t1[k] / t1[0],
            1e3 * tn[k],
            tn[k] / tn[0],
        );
    }
}
