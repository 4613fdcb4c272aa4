//! Rough single-core throughput of the `guo_retro` fast path, per lobe width (for profiling).
//! `cargo run --release -p brdf --example guo_speed [derived|as_ported]`. Prints ns per
//! evaluation of the f32 path with all components; no assertions.

use brdf::evaluate::above_horizon;
use brdf::geometry::from_angles;
use brdf::{Component, Components, ParamInput};
use std::f64::consts::PI;
use std::time::Instant;

/// Nanoseconds this thread has run on a CPU, or wall time as a fallback.
fn cpu_ns(start: Instant) -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .unwrap_or_else(|| start.elapsed().as_secs_f64() * 1e9)
}

fn main() {
    let epoch = Instant::now();
    let filter: Vec<String> = std::env::args().skip(1).collect();
    let model = brdf::models::find("guo_retro").expect("registered");
    let n = brdf::evaluate::CHUNK;
    let mut state: u64 = 0x2545_F491_4F6C_DD1D;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut wi, mut wo) = (Vec::with_capacity(n), Vec::with_capacity(n));
    while wi.len() < n {
        let a = from_angles(0.5 * PI * next(), 2.0 * PI * next());
        let b = from_angles(0.5 * PI * next(), 2.0 * PI * next());
        if let Some((a, b)) = above_horizon(a, b) {
            wi.push(a);
            wo.push(b);
        }
    }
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
            let t0 = cpu_ns(epoch);
            for _ in 0..reps {
                fast.eval_batch_f32(&wi, &wo, comps, &mut out32);
                std::hint::black_box(&mut out32);
            }
            let ns = (cpu_ns(epoch) - t0) / (reps * n) as f64;
            println!("guo_retro {lobe} {name}: fast {ns:.1} ns/eval");
        }
    }
}
