//! Rough single-core throughput of the `guo_retro` fast path, per lobe width (for profiling).
//! `cargo run --release -p brdf --example guo_speed [derived|as_ported]`. Prints ns per
//! evaluation of the f32 path with all components; no assertions.

use brdf::{Component, Components, ParamInput};
use std::time::Instant;

#[path = "../benches/support/mod.rs"]
mod support;

fn main() {
    let epoch = Instant::now();
    let filter: Vec<String> = std::env::args().skip(1).collect();
    let model = brdf::models::find("guo_retro").expect("registered");
    let n = brdf::evaluate::CHUNK;
    let (wi, wo) = support::timing_pairs(0x2545_F491_4F6C_DD1D, n);
    let sets: [(&str, &[Component]); 4] = [
        (
            "all",
            &[Component::Diffuse, Component::Specular, Component::Retro],
        ),
        ("diffuse", &[Component::Diffuse]),
        ("specular", &[Component::Specular]),
        ("retro", &[Component::Retro]),
    ];
    let mut out32 = vec![[0.0f32; 3]; n];
    for lobe in ["derived", "as_ported"] {
        if !filter.is_empty() && !filter.iter().any(|w| w == lobe) {
            continue;
        }
        let input = [("lobe_width", ParamInput::Name(lobe.into()))];
        let brdf = brdf::prepare(model, input.iter().map(|(k, v)| (*k, v))).expect("valid");
        let fast = brdf.fast().expect("fast path");
        for (name, set) in sets {
            if filter.len() > 1 && !filter.iter().any(|w| w == name) {
                continue;
            }
            let comps = Components::of(set);
            let reps = 10000;
            let t0 = 1e9 * support::cpu_or_wall_secs(epoch);
            for _ in 0..reps {
                fast.eval_batch_f32(&wi, &wo, comps, &mut out32);
                std::hint::black_box(&mut out32);
            }
            let ns = (1e9 * support::cpu_or_wall_secs(epoch) - t0) / (reps * n) as f64;
            println!("guo_retro {lobe} {name}: fast {ns:.1} ns/eval");
        }
    }
}
