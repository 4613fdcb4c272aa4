//! Single-core time of every model's `fast` path, per enum combination, at the defaults:
//! ns per evaluation of `FastBrdf::eval_batch_f32` over one driver chunk of seeded pairs,
//! median of 9 rounds (thread CPU time where available). For comparing two builds, run
//! them interleaved. `cargo run --release -p brdf --example fast_speed [model ...]`.

#[path = "../benches/support/mod.rs"]
mod support;

use brdf::model::Components;

fn main() {
    let filter: Vec<String> = std::env::args().skip(1).collect();
    let n = brdf::evaluate::CHUNK;
    let (wi, wo) = support::timing_pairs(0x2545_F491_4F6C_DD1D, n);
    let mut out = vec![[0.0f32; 3]; n];
    for variant in support::all_variants() {
        if !filter.is_empty() && !filter.iter().any(|w| w == variant.name()) {
            continue;
        }
        let Some(brdf) = variant.prepare(&variant.defaults()) else {
            continue;
        };
        let Some(fast) = brdf.fast() else {
            continue;
        };
        let comps = variant.model.info().all_components();
        let reps = (2_000_000 / n).max(1);
        let (cpu, _) = support::median_times(9, || {
            for _ in 0..reps {
                fast.eval_batch_f32(&wi, &wo, comps, &mut out);
                std::hint::black_box(&mut out);
            }
        });
        let _ = Components::NONE;
        println!(
            "{:<18} {:<40} {:6.2} ns/eval",
            variant.name(),
            variant.label(),
            1e9 * cpu / (reps * n) as f64
        );
    }
}
