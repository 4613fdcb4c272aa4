//! Single-core time of `bagher_sgd` with `shadowing = smith` at reference precision: the
//! direct quadrature per distinct θ (`Brdf::eval`, per-request cache) against the batch path
//! with the per-request G1 tables (`Brdf::eval_batch`), and the cost of building every table
//! panel. `cargo run --release -p brdf --example sgd_speed`. Prints times; no assertions.
//! Time is the thread's on-CPU time (`CLOCK_THREAD_CPUTIME_ID`) when available, so a
//! busy machine inflates it less than wall time; otherwise wall time.

use brdf::evaluate::above_horizon;
use brdf::microfacet::sgd::Sgd;
use brdf::microfacet::sgd_smith::{G1Table, SgdSmith};
use brdf::{Component, Components, ParamInput};
use glam::DVec3;
use std::f64::consts::PI;
use std::time::Instant;

#[path = "../benches/support/mod.rs"]
mod support;

fn main() {
    let epoch = Instant::now();
    let model = brdf::models::find("bagher_sgd").expect("registered");
    let sh = ParamInput::Name("smith".into());
    let prepare = || brdf::prepare(model, vec![("shadowing", &sh)]).expect("valid");
    let mut state: u64 = 0x2545_F491_4F6C_DD1D;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut dir = || {
        let z: f64 = next().max(1e-6);
        let r = (1.0 - z * z).sqrt();
        let phi = 2.0 * PI * next();
        DVec3::new(r * phi.cos(), r * phi.sin(), z)
    };
    // Almost every θ distinct, as in a MERL table; 1,458,000 pairs in chunks of 2048.
    let n = 1_458_000;
    let (wi, wo): (Vec<DVec3>, Vec<DVec3>) = (0..n)
        .map(|_| above_horizon(dir(), dir()).unwrap_or((DVec3::Z, DVec3::Z)))
        .unzip();
    let comps = Components::of(&[Component::Diffuse, Component::Specular]);

    // Before: the direct quadrature (on a subset: ~50 µs per pair).
    let brdf = prepare();
    let m = 20_000;
    let start = support::cpu_or_wall_secs(epoch);
    let mut sum = 0.0;
    for k in 0..m {
        sum += brdf.eval(wi[k], wo[k], comps)[0];
    }
    let direct = (support::cpu_or_wall_secs(epoch) - start) / m as f64 * 1e9;
    println!("direct quadrature (eval):   {direct:10.0} ns/pair  ({m} pairs, sum {sum:.6e})");

    // After: eval_batch with the tables, a fresh request (panels built on the way).
    let brdf = prepare();
    let mut out = vec![[0.0f64; 3]; brdf::evaluate::CHUNK];
    let start = support::cpu_or_wall_secs(epoch);
    let mut sum = 0.0;
    for (a, b) in wi
        .chunks(brdf::evaluate::CHUNK)
        .zip(wo.chunks(brdf::evaluate::CHUNK))
    {
        brdf.eval_batch(a, b, comps, &mut out[..a.len()]);
        sum += out[..a.len()].iter().map(|v| v[0]).sum::<f64>();
    }
    let total = support::cpu_or_wall_secs(epoch) - start;
    println!(
        "tables (eval_batch):        {:10.0} ns/pair  ({n} pairs in {total:.3} s, sum {sum:.6e})",
        total / n as f64 * 1e9
    );

    // The whole MERL table through the driver (rayon pool, wall time), fresh request.
    let brdf = prepare();
    let options = brdf::EvalOptions {
        components: comps,
        cosine_weighted: false,
        precision: brdf::Precision::Reference,
    };
    let wall = Instant::now();
    let table = brdf::evaluate(brdf.as_ref(), &brdf::Directions::Merl, &options).expect("runs");
    println!(
        "MERL table via the driver:  {:.3} s wall on {} threads ({} values)",
        wall.elapsed().as_secs_f64(),
        rayon::current_num_threads(),
        table.len()
    );

    // Building every panel of the three channels, at the default fit and the extremes (wall
    // time, best of 5: the on-CPU clock ticks too coarsely for a few ms).
    for (alpha, p) in [
        (
            [0.127954, 0.127825, 0.109623],
            [0.781093, 0.795517, 0.661313],
        ),
        ([1e-6; 3], [1.99; 3]),
        ([1e-6; 3], [0.0; 3]),
        ([2.0; 3], [1.0; 3]),
    ] {
        let best = (0..5)
            .map(|_| {
                let wall = Instant::now();
                for c in 0..3 {
                    G1Table::new(SgdSmith::new(&Sgd::new(alpha[c], p[c]))).build_all();
                }
                wall.elapsed().as_secs_f64()
            })
            .fold(f64::INFINITY, f64::min);
        println!(
            "all panels, 3 channels, α {:e} p {}: {:.2} ms",
            alpha[0],
            p[0],
            best * 1e3
        );
    }
}
