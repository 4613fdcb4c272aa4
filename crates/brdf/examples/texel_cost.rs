//! Single-core cost of one texel's integral (`lut::texel::lobe_sums`, the unit of every
//! table's work): ns per quadrature node and per texel for one rule, over a sweep of view
//! angles μ and roughnesses, with the f32 `fast` path and with the f64 reference.
//! Separates the node placement and accumulation around the kernel from the kernel itself
//! (`fast_speed` times the kernel alone). For comparing two builds, run them interleaved.
//! `cargo run --release -p brdf --example texel_cost [model] [RxA] [fast]` (default
//! cook_torrance ggx/smith and the rule 48x8; `fast`: only the f32 path, more rounds, for a
//! profiler).

#[path = "../benches/support/mod.rs"]
mod support;

use brdf::lut::texel::{lobe_sums, Integrand, LobeEval};
use brdf::lut::view;
use brdf::model::Component;
use brdf::params::ParamValue;
use brdf::quadrature::RingMemo;
use brdf::Rule;
use std::sync::atomic::AtomicBool;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let model = args.get(1).map_or("cook_torrance", String::as_str);
    let rule = args
        .get(2)
        .and_then(|r| {
            let (a, b) = r.split_once('x')?;
            Some(Rule::new(a.parse().ok()?, b.parse().ok()?))
        })
        .unwrap_or(Rule::new(48, 8));
    let Some(variant) = support::all_variants()
        .into_iter()
        .find(|v| v.name() == model)
    else {
        eprintln!("unknown model {model}");
        std::process::exit(2);
    };
    let variant = support::Variant {
        choices: if model == "cook_torrance" {
            vec![("distribution", "ggx"), ("geometry", "smith")]
        } else {
            variant.choices.clone()
        },
        ..variant
    };
    let cancel = AtomicBool::new(false);
    let roughnesses = [0.02, 0.1, 0.3, 0.6, 1.0];
    let mus: Vec<f64> = (0..32).map(|k| (k as f64 + 0.5) / 32.0).collect();
    let only_fast = args.get(3).is_some_and(|a| a == "fast");
    for fast in [true, false] {
        if only_fast && !fast {
            continue;
        }
        let brdfs: Vec<_> = roughnesses
            .iter()
            .filter_map(|&r| {
                let mut p = variant.defaults();
                if p.get("roughness").is_some() {
                    p.set("roughness", ParamValue::Scalar(r));
                }
                variant.prepare(&p)
            })
            .collect();
        let mut nodes = 0u64;
        let mut texels = 0u64;
        let (cpu, _) = support::median_times(if only_fast { 41 } else { 5 }, || {
            nodes = 0;
            texels = 0;
            for brdf in &brdfs {
                let eval = LobeEval::new(
                    brdf.as_ref(),
                    Component::Specular,
                    0,
                    Integrand::SplitFresnel,
                    fast,
                );
                for &mu in &mus {
                    let s = lobe_sums(&eval, view(mu), rule, &mut RingMemo::default(), &cancel)
                        .unwrap_or_default();
                    std::hint::black_box(s.value);
                    nodes += s.evaluations;
                    texels += 1;
                }
            }
        });
        println!(
            "{model} {} rule {}x{}: {:.1} ns/node, {:.2} us/texel ({} nodes per texel)",
            if fast { "fast" } else { "reference" },
            rule.radial,
            rule.azimuthal,
            1e9 * cpu / nodes as f64,
            1e6 * cpu / texels as f64,
            nodes / texels
        );
    }
}
