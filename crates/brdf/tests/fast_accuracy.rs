//! The `fast` contract of issue 12: for every model and every enum combination, `precision:
//! fast` within 1e-5 relative of `reference` wherever the reference exceeds 1e-30, through the
//! batch driver (horizon rule and cosine floor applied as for a request). The directions and
//! parameters are the seeded sets of the trade-off report (`examples/tradeoff.rs`, between its quick and full sizes):
//! normal incidence, wi = wo, mirror, grazing to 90° − 1e-9 rad, near-mirror and near-retro
//! offsets from 1e-7 to 0.5 rad, uniform pairs; the defaults, each numeric parameter alone at
//! its min and its max, and random sets over the documented ranges. The reference path is the
//! independent f64 implementation of each model (itself checked against closed forms and
//! published values in the per-model tests).

#[path = "../benches/support/mod.rs"]
mod support;

use brdf::{evaluate_into, Directions, EvalOptions, Precision};
use std::sync::atomic::AtomicBool;

const SEED: u64 = 0x5EED_0004;
const PAIRS: usize = 8_192;
const RANDOM_SETS: usize = 16;
const BOUND: f64 = 1e-5;
const FLOOR: f64 = 1e-30;

fn eval(brdf: &dyn brdf::Brdf, dirs: &Directions, opts: &EvalOptions) -> Vec<f64> {
    let mut out = vec![0.0f64; 3 * dirs.len()];
    evaluate_into(brdf, dirs, opts, &mut out, &AtomicBool::new(false)).expect("evaluates");
    out
}

#[test]
fn fast_is_within_1e_5_of_reference_for_every_model_and_variant() {
    check_every_variant(|variant, params| {
        let brdf = variant
            .prepare(params)
            .expect("catalogue values are accepted");
        Some((brdf, variant.model.info().all_components()))
    });
}

/// The same contract for the F ≡ 1 specular terms the LUTs integrate with the fast path
/// (`LutSupport::unit_fresnel_specular`: `guo_retro` and `low_microfacet` drop their own
/// Fresnel factor there).
#[test]
fn unit_fresnel_specular_terms_are_within_1e_5_of_their_reference() {
    check_every_variant(|variant, params| {
        let support = variant.model.lut_support()?;
        let brdf = (support.unit_fresnel_specular)(params).expect("catalogue values are accepted");
        Some((brdf, brdf::Components::of(&[brdf::Component::Specular])))
    });
}

/// Every variant's parameter sets through `build` (None: the variant is skipped), fast
/// against reference over the accuracy pairs.
fn check_every_variant(
    build: impl Fn(&support::Variant, &brdf::Params) -> Option<(Box<dyn brdf::Brdf>, brdf::Components)>,
) {
    let (wi, wo) = support::accuracy_pairs(SEED + 1, PAIRS);
    let dirs = Directions::Pairs {
        wi: wi.clone(),
        wo: wo.clone(),
    };
    let mut report = Vec::new();
    let mut failures = Vec::new();
    for variant in support::all_variants() {
        let mut worst = (0.0f64, String::new());
        let mut counted = 0usize;
        for (set, params) in support::param_sets(&variant, SEED + 2, RANDOM_SETS) {
            let Some((brdf, comps)) = build(&variant, &params) else {
                continue;
            };
            let opts = |precision| EvalOptions {
                components: comps,
                cosine_weighted: false,
                precision,
            };
            let Some(_) = brdf.fast() else { continue };
            let r = eval(brdf.as_ref(), &dirs, &opts(Precision::Reference));
            let f = eval(brdf.as_ref(), &dirs, &opts(Precision::Fast));
            for (i, (r, f)) in r.iter().zip(&f).enumerate() {
                assert!(
                    f.is_finite(),
                    "{} {}: non-finite fast value",
                    variant.name(),
                    set
                );
                if *r > FLOOR {
                    counted += 1;
                    let rel = (f - r).abs() / r;
                    if rel > worst.0 {
                        worst = (
                            rel,
                            format!(
                                "{set} pair {} ch {}: reference {r:e}, fast {f:e}, wi {} wo {}",
                                i / 3,
                                i % 3,
                                wi[i / 3],
                                wo[i / 3]
                            ),
                        );
                    }
                }
            }
        }
        let line = format!(
            "{:<18} {:<40} {counted:>8} values, worst {:.2e} {}",
            variant.name(),
            variant.label(),
            worst.0,
            worst.1
        );
        if counted == 0 {
            continue;
        }
        if worst.0 > BOUND {
            failures.push(line.clone());
        }
        report.push(line);
    }
    println!("{}", report.join("\n"));
    assert!(!report.is_empty(), "no variant was checked");
    assert!(
        failures.is_empty(),
        "fast beyond {BOUND:e}:\n{}",
        failures.join("\n")
    );
}
