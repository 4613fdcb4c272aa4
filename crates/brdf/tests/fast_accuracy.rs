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

use brdf::geometry::merl;
use brdf::{evaluate_into, evaluate_range_uninit, Directions, EvalOptions, Precision};
use std::mem::MaybeUninit;
use std::ops::Range;
use std::sync::atomic::AtomicBool;

const SEED: u64 = 0x5EED_0004;
const PAIRS: usize = 8_192;
const RANDOM_SETS: usize = 16;
const BOUND: f64 = 1e-5;
const FLOOR: f64 = 1e-30;

/// The pairs a check runs over: a set of pairs, or runs of the MERL layout (whose fast path
/// computes what depends on θh and θd once per run).
enum Checked {
    Pairs(Directions),
    Merl(Vec<Range<usize>>),
}

impl Checked {
    fn accuracy_pairs() -> Checked {
        let (wi, wo) = support::accuracy_pairs(SEED + 1, PAIRS);
        Checked::Pairs(Directions::Pairs { wi, wo })
    }

    /// Whole runs of φd bins at θh and θd from normal to grazing (rows where many bins are
    /// invalid, and the lower-edge bins where a direction is under the cosine floor,
    /// included).
    fn merl_runs() -> Checked {
        let mut ranges = Vec::new();
        for i_h in [0, 1, 5, 20, 45, 63, 80, 89] {
            for i_d in [0, 1, 10, 30, 45, 60, 80, 88, 89] {
                let start = merl::flat(i_h, i_d, 0);
                ranges.push(start..start + merl::N_PHI_D);
            }
        }
        Checked::Merl(ranges)
    }

    fn eval(&self, brdf: &dyn brdf::Brdf, opts: &EvalOptions) -> Vec<f64> {
        let cancel = AtomicBool::new(false);
        match self {
            Checked::Pairs(dirs) => {
                let mut out = vec![0.0f64; 3 * dirs.len()];
                evaluate_into(brdf, dirs, opts, &mut out, &cancel).expect("evaluates");
                out
            }
            Checked::Merl(ranges) => {
                let mut all = Vec::new();
                for range in ranges {
                    let mut out = vec![MaybeUninit::<f64>::uninit(); 3 * range.len()];
                    let dirs = Directions::Merl;
                    evaluate_range_uninit(brdf, &dirs, opts, range.clone(), &mut out, &cancel)
                        .expect("evaluates");
                    // SAFETY: on Ok every element was written.
                    all.extend(out.iter().map(|v| unsafe { v.assume_init() }));
                }
                all
            }
        }
    }

    /// Pair `k` of the checked set, for a report.
    fn describe(&self, k: usize) -> String {
        match self {
            Checked::Pairs(Directions::Pairs { wi, wo }) => format!("wi {} wo {}", wi[k], wo[k]),
            Checked::Pairs(_) => format!("pair {k}"),
            Checked::Merl(ranges) => {
                let ind = ranges[k / merl::N_PHI_D].start + k % merl::N_PHI_D;
                format!("MERL bin {:?}", merl::unflat(ind))
            }
        }
    }
}

#[test]
fn fast_is_within_1e_5_of_reference_for_every_model_and_variant() {
    check_every_variant(
        &Checked::accuracy_pairs(),
        RANDOM_SETS,
        |variant, params| {
            let brdf = variant
                .prepare(params)
                .expect("catalogue values are accepted");
            Some((brdf, variant.model.info().all_components()))
        },
    );
}

/// The same contract for the F ≡ 1 specular terms the LUTs integrate with the fast path
/// (`LutSupport::unit_fresnel_specular`: `guo_retro` and `low_microfacet` drop their own
/// Fresnel factor there).
#[test]
fn unit_fresnel_specular_terms_are_within_1e_5_of_their_reference() {
    check_every_variant(
        &Checked::accuracy_pairs(),
        RANDOM_SETS,
        |variant, params| {
            let support = variant.model.lut_support()?;
            let brdf =
                (support.unit_fresnel_specular)(params).expect("catalogue values are accepted");
            Some((brdf, brdf::Components::of(&[brdf::Component::Specular])))
        },
    );
}

/// The same contract over runs of the MERL layout, where the fast path takes each run with its
/// shared θh and θd.
#[test]
fn fast_merl_runs_are_within_1e_5_of_reference_for_every_model_and_variant() {
    check_every_variant(&Checked::merl_runs(), 4, |variant, params| {
        let brdf = variant
            .prepare(params)
            .expect("catalogue values are accepted");
        Some((brdf, variant.model.info().all_components()))
    });
}

/// Every variant's parameter sets (`random` of them drawn at random) through `build` (None:
/// the variant is skipped), fast against reference over `checked`.
fn check_every_variant(
    checked: &Checked,
    random: usize,
    build: impl Fn(&support::Variant, &brdf::Params) -> Option<(Box<dyn brdf::Brdf>, brdf::Components)>,
) {
    let mut report = Vec::new();
    let mut failures = Vec::new();
    for variant in support::all_variants() {
        let mut worst = (0.0f64, String::new());
        let mut counted = 0usize;
        for (set, params) in support::param_sets(&variant, SEED + 2, random) {
            let Some((brdf, comps)) = build(&variant, &params) else {
                continue;
            };
            let opts = |precision| EvalOptions {
                components: comps,
                cosine_weighted: false,
                precision,
            };
            let Some(_) = brdf.fast() else { continue };
            let r = checked.eval(brdf.as_ref(), &opts(Precision::Reference));
            let f = checked.eval(brdf.as_ref(), &opts(Precision::Fast));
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
                                "{set} pair {} ch {}: reference {r:e}, fast {f:e}, {}",
                                i / 3,
                                i % 3,
                                checked.describe(i / 3)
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
