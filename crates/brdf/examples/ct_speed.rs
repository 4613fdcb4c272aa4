//! Rough single-core throughput of `cook_torrance` (fast and reference paths), per variant.
//! `cargo run --release -p brdf --example ct_speed`. Prints ns per evaluation; no assertions.
//! Time is the thread's on-CPU time (`CLOCK_THREAD_CPUTIME_ID`) when available, so a busy
//! machine inflates it less than wall time; otherwise wall time.

use brdf::{Component, Components, ParamInput};
use std::time::Instant;

#[path = "../benches/support/mod.rs"]
mod support;

fn main() {
    // Optional filter: `ct_speed beckmann v_cavity` times only the variants whose names all
    // appear among the arguments' words (for profiling one kernel).
    let filter: Vec<String> = std::env::args().skip(1).collect();
    let epoch = Instant::now();
    let model = brdf::models::find("cook_torrance").expect("registered");
    // The driver evaluates chunks of `brdf::evaluate::CHUNK` pairs; time the same size.
    let n = brdf::evaluate::CHUNK;
    let (wi, wo) = support::timing_pairs(0x2545_F491_4F6C_DD1D, n);
    let comps = Components::of(&[Component::Diffuse, Component::Specular]);
    let mut out32 = vec![[0.0f32; 3]; n];
    let mut out64 = vec![[0.0f64; 3]; n];
    for d in ["beckmann", "ggx"] {
        for g in ["v_cavity", "smith", "smith_separable"] {
            for f in ["dielectric", "schlick"] {
                if !filter.is_empty()
                    && [d, g, f]
                        .iter()
                        .any(|name| !filter.iter().any(|w| w == name))
                {
                    continue;
                }
                for f0 in [
                    ParamInput::Number(0.04),
                    ParamInput::Array(vec![0.04, 0.5, 0.9]),
                ] {
                    let input = [
                        ("distribution", ParamInput::Name(d.into())),
                        ("geometry", ParamInput::Name(g.into())),
                        ("fresnel", ParamInput::Name(f.into())),
                        ("f0", f0.clone()),
                        ("kd", ParamInput::Number(0.2)),
                    ];
                    let brdf =
                        brdf::prepare(model, input.iter().map(|(k, v)| (*k, v))).expect("valid");
                    let fast = brdf.fast().expect("fast path");
                    let reps = 16000;
                    let t0 = 1e9 * support::cpu_or_wall_secs(epoch);
                    for _ in 0..reps {
                        fast.eval_batch_f32(&wi, &wo, comps, &mut out32);
                        std::hint::black_box(&mut out32);
                    }
                    let ns_fast = (1e9 * support::cpu_or_wall_secs(epoch) - t0) / (reps * n) as f64;
                    let reps = 160;
                    let t0 = 1e9 * support::cpu_or_wall_secs(epoch);
                    for _ in 0..reps {
                        brdf.eval_batch(&wi, &wo, comps, &mut out64);
                        std::hint::black_box(&mut out64);
                    }
                    let ns_ref = (1e9 * support::cpu_or_wall_secs(epoch) - t0) / (reps * n) as f64;
                    let rgb = if matches!(f0, ParamInput::Number(_)) {
                        "grey"
                    } else {
                        "rgb "
                    };
                    println!(
                        "{d:8} {g:15} {f:10} f0 {rgb}: fast {ns_fast:6.2} ns/eval ({:6.1} M/s), reference {ns_ref:6.2} ns/eval",
                        1e3 / ns_fast
                    );
                }
            }
        }
    }
}
