//! Properties every model must have (`docs/models/README.md` §5, "Properties every model is tested
//! for"), checked generically over `brdf::models::MODELS`, so every model is covered as soon as
//! it is registered: random parameters across each catalogue's documented range (log-uniform for
//! ranges spanning decades), each parameter at its exact min and max, every enum value; random
//! directions above and below the horizon. Checks: finite and ≥ 0, 0 below the horizon,
//! reciprocity to 1e-12 where `reciprocal()`, continuity at the grazing floor, and the `fast`
//! path against `reference` (relative error ≤ 1e-5 where the reference exceeds 1e-30).

use brdf::evaluate::above_horizon;
use brdf::params::{ParamDefault, ParamKind};
use brdf::{eval_pair, Brdf, Component, Components, Model, ParamInput, ParamSpec};
use glam::DVec3;
use std::f64::consts::PI;

/// splitmix64: a tiny deterministic generator (the tests must not depend on a seed source).
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        (lo + (hi - lo) * self.uniform()).clamp(lo, hi)
    }
}

/// A value across a parameter's documented range: log-uniform when the range spans more than
/// two decades above a positive floor (exponents, B, c), uniform otherwise.
fn sample_number(spec: &ParamSpec, rng: &mut Rng) -> f64 {
    let lo = spec.min.unwrap_or(-1e3);
    let hi = spec.max.unwrap_or(1e3);
    if lo >= 0.0 && hi > 100.0 * lo.max(1e-300) && hi > 10.0 {
        // Occasionally the exact ends.
        match rng.next_u64() % 16 {
            0 => return lo,
            1 => return hi,
            _ => {}
        }
        let floor = if lo > 0.0 { lo } else { 1e-6f64.min(hi * 1e-6) };
        let v = (floor.ln() + (hi.ln() - floor.ln()) * rng.uniform()).exp();
        v.clamp(lo, hi)
    } else if lo > 0.0 && hi / lo > 100.0 {
        let v = (lo.ln() + (hi.ln() - lo.ln()) * rng.uniform()).exp();
        v.clamp(lo, hi)
    } else {
        rng.range(lo, hi)
    }
}

/// Every combination of the catalogue's enum values.
fn enum_combinations(catalogue: &[ParamSpec]) -> Vec<Vec<(&'static str, &'static str)>> {
    let mut combos: Vec<Vec<(&'static str, &'static str)>> = vec![vec![]];
    for spec in catalogue.iter().filter(|s| s.kind == ParamKind::Enum) {
        let values = spec.values.unwrap_or(&[]);
        combos = combos
            .into_iter()
            .flat_map(|c| {
                values.iter().map(move |v| {
                    let mut c = c.clone();
                    c.push((spec.name, *v));
                    c
                })
            })
            .collect();
    }
    combos
}

/// How each parameter of a set is chosen.
type PickFn = Box<dyn Fn(&ParamSpec) -> Pick>;

#[derive(Clone, Copy)]
enum Pick {
    Random,
    Min,
    Max,
    Default,
}

/// One parameter set: enum values from `combo`, numbers picked per parameter.
fn parameter_set(
    catalogue: &[ParamSpec],
    combo: &[(&'static str, &'static str)],
    pick: &dyn Fn(&ParamSpec) -> Pick,
    rng: &mut Rng,
) -> Vec<(String, ParamInput)> {
    let mut out = Vec::new();
    for spec in catalogue {
        let value = match spec.kind {
            ParamKind::Enum => {
                let v = combo.iter().find(|(n, _)| *n == spec.name).map(|c| c.1);
                ParamInput::Name(v.unwrap_or("").to_string())
            }
            ParamKind::Scalar | ParamKind::Rgb => {
                let one = |rng: &mut Rng| match pick(spec) {
                    Pick::Random => sample_number(spec, rng),
                    Pick::Min => spec.min.unwrap_or(0.0),
                    Pick::Max => spec.max.unwrap_or(0.0),
                    Pick::Default => match spec.default {
                        ParamDefault::Number(x) => x,
                        ParamDefault::Rgb(x) => x[0],
                        ParamDefault::Name(_) => 0.0,
                    },
                };
                if spec.kind == ParamKind::Rgb {
                    ParamInput::Array(vec![one(rng), one(rng), one(rng)])
                } else {
                    ParamInput::Number(one(rng))
                }
            }
        };
        out.push((spec.name.to_string(), value));
    }
    out
}

fn describe(set: &[(String, ParamInput)]) -> String {
    set.iter()
        .map(|(k, v)| format!("{k}={v:?}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn random_direction(rng: &mut Rng, upper_only: bool) -> DVec3 {
    let z = if upper_only {
        rng.uniform()
    } else {
        rng.range(-1.0, 1.0)
    };
    let phi = rng.range(0.0, 2.0 * PI);
    let s = (1.0 - z * z).max(0.0).sqrt();
    // Some near-grazing and near-normal directions too.
    match rng.next_u64() % 10 {
        0 => brdf::geometry::from_angles(PI / 2.0 - 1e-6 * rng.uniform(), phi),
        1 => brdf::geometry::from_angles(1e-4 * rng.uniform(), phi),
        _ => DVec3::new(s * phi.cos(), s * phi.sin(), z),
    }
}

/// Component sets to check: each component alone and all together.
fn component_sets(model: &dyn Model) -> Vec<Components> {
    let info = model.info();
    let mut sets: Vec<Components> = info
        .components
        .iter()
        .map(|c| Components::of(&[*c]))
        .collect();
    sets.push(info.all_components());
    sets
}

#[derive(Default)]
struct Stats {
    values: u64,
    fast_worst: f64,
    fast_where: String,
    /// Property violations (the first few of each kind are kept).
    failures: Vec<String>,
    failure_count: usize,
}

impl Stats {
    fn fail(&mut self, msg: String) {
        self.failure_count += 1;
        if self.failures.len() < 6 {
            self.failures.push(msg);
        }
    }
}

/// Records a failure instead of stopping, so one run lists every model's problems.
macro_rules! check {
    ($stats:expr, $cond:expr, $($fmt:tt)+) => {
        if !$cond {
            $stats.fail(format!($($fmt)+));
        }
    };
}

fn check_pair(
    stats: &mut Stats,
    name: &str,
    brdf: &dyn Brdf,
    wi: DVec3,
    wo: DVec3,
    comps: Components,
    what: &str,
) -> [f64; 3] {
    let f = eval_pair(brdf, wi, wo, comps);
    for v in f {
        check!(
            stats,
            v.is_finite() && v >= 0.0,
            "{name} not finite or < 0 [{what}] wi={wi} wo={wo} {comps:?}: {f:?}"
        );
    }
    if wi.z <= 0.0 || wo.z <= 0.0 {
        check!(
            stats,
            f == [0.0; 3],
            "{name} [{what}] below the horizon: wi={wi} wo={wo}"
        );
    }
    f
}

fn check_set(
    model: &dyn Model,
    set: &[(String, ParamInput)],
    rng: &mut Rng,
    stats: &mut Stats,
    pairs: usize,
) {
    let name = model.info().name;
    let what = describe(set);
    let brdf = match brdf::prepare(model, set.iter().map(|(k, v)| (k.as_str(), v))) {
        Ok(b) => b,
        Err(e) => {
            stats.fail(format!(
                "{name}: parameters inside the documented range refused: {e:?} [{what}]"
            ));
            return;
        }
    };
    let sets = component_sets(model);
    let all = model.info().all_components();
    let mut wis = Vec::new();
    let mut wos = Vec::new();
    for k in 0..pairs {
        let wo = random_direction(rng, k % 4 != 0);
        // Half the pairs near the specular / retro configurations, where lobes are.
        let wi = match k % 4 {
            1 => DVec3::new(-wo.x, -wo.y, wo.z),
            2 => (wo + 0.01 * random_direction(rng, false)).normalize(),
            _ => random_direction(rng, k % 4 != 0),
        };
        for comps in &sets {
            let f = check_pair(stats, name, brdf.as_ref(), wi, wo, *comps, &what);
            stats.values += 3;
            if brdf.reciprocal() && wi.z > 0.0 && wo.z > 0.0 {
                let g = eval_pair(brdf.as_ref(), wo, wi, *comps);
                for c in 0..3 {
                    let scale = f[c].abs().max(g[c].abs());
                    check!(
                        stats,
                        // Subnormal values carry fewer than 12 digits.
                        (f[c] - g[c]).abs() <= 1e-12 * scale || scale < 1e-300,
                        "{name} reciprocity {comps:?} wi={wi} wo={wo}: {:e} vs {:e} [{what}]",
                        f[c],
                        g[c]
                    );
                }
            }
        }
        if let Some((a, b)) = above_horizon(wi, wo) {
            wis.push(a);
            wos.push(b);
        }
    }
    // Grazing: 89.9999° against the floor, for wi and for wo. The floor raises cos θ from
    // c0 = cos 89.9999° = 1.745e-6 to 1e-6, a step of ln 1.745 in ln cos θ. The change of ln f
    // it causes must stay within the model's own variation over the four equal ln cos θ steps
    // above c0 (×3, plus 25 %): lobes there change like powers of cos θ, by orders of
    // magnitude, and both-grazing pairs have kinks (max, min of the cosines), but nothing may
    // jump out of scale, turn non-finite or vanish.
    let ratio = 1e-6f64.recip() * ((90.0 - 1e-4) * PI / 180.0).cos();
    for _ in 0..4 {
        let phi_i = rng.range(0.0, 2.0 * PI);
        // Not within 1e-3 rad of the normal: there the boundary R(other)·w = 0 of a mirror lobe
        // runs through the grazing window, and at exponent → 0 that lobe is a step.
        let other = loop {
            let d = random_direction(rng, true);
            if d.z < (1e-3f64).cos() {
                break d;
            }
        };
        let dir = |cos_theta: f64| {
            let s = (1.0 - cos_theta * cos_theta).sqrt();
            DVec3::new(s * phi_i.cos(), s * phi_i.sin(), cos_theta)
        };
        let horizon = DVec3::new(phi_i.cos(), phi_i.sin(), 0.0);
        for comps in &sets {
            for swap in [false, true] {
                let mut ev = |d: DVec3| {
                    let (wi, wo) = if swap { (other, d) } else { (d, other) };
                    check_pair(stats, name, brdf.as_ref(), wi, wo, *comps, &what)
                };
                let floor = ev(dir(1e-9));
                let stencil: Vec<[f64; 3]> =
                    (0..6).map(|j| ev(dir(1e-6 * ratio.powi(j + 1)))).collect();
                let at_horizon = ev(horizon);
                check!(
                    stats,
                    at_horizon == [0.0; 3],
                    "{name}: exactly 90° must give 0"
                );
                for c in 0..3 {
                    let f0 = stencil[0][c];
                    let ff = floor[c];
                    let ok = if ff.max(f0) <= 1e-100 {
                        true
                    } else if ff > 0.0 && f0 > 0.0 {
                        let own = stencil
                            .windows(2)
                            .map(|w| (w[0][c] / w[1][c]).ln().abs())
                            .fold(0.0f64, |m, x| if x.is_nan() { m } else { m.max(x) });
                        (ff / f0).ln().abs() <= 3.0 * own + 1.25f64.ln()
                    } else {
                        false
                    };
                    check!(
                        stats,
                        ok,
                        "{name} {comps:?} grazing jump (swap {swap}) other={other}: floor {ff:e}, \
                         89.9999° {f0:e}, above: {:?} [{what}]",
                        stencil.iter().map(|v| v[c]).collect::<Vec<_>>()
                    );
                }
            }
        }
    }
    // Fast against reference.
    if let Some(fast) = brdf.fast() {
        for comps in &sets {
            let mut reference = vec![[0.0f64; 3]; wis.len()];
            brdf.eval_batch(&wis, &wos, *comps, &mut reference);
            let mut out = vec![[0.0f32; 3]; wis.len()];
            fast.eval_batch_f32(&wis, &wos, *comps, &mut out);
            for k in 0..wis.len() {
                for c in 0..3 {
                    let r = reference[k][c];
                    let f = out[k][c] as f64;
                    check!(
                        stats,
                        f.is_finite() && f >= 0.0,
                        "{name} fast {comps:?}: {f} [{what}]"
                    );
                    if r > 1e-30 {
                        let rel = (f - r).abs() / r;
                        if rel > stats.fast_worst {
                            stats.fast_worst = rel;
                            stats.fast_where = format!(
                                "{comps:?} wi={} wo={} ref={r:e} fast={f:e} [{what}]",
                                wis[k], wos[k]
                            );
                        }
                    }
                }
            }
        }
    }
    let _ = all;
}

const RANDOM_SETS: usize = 160;
const PAIRS: usize = 64;

#[test]
fn every_model_is_finite_nonnegative_reciprocal_and_continuous() {
    let mut report = Vec::new();
    let mut failures = Vec::new();
    for (m, model) in brdf::models::MODELS.iter().enumerate() {
        let info = model.info();
        let mut rng = Rng(0x5EED_0000 + m as u64);
        let mut stats = Stats::default();
        for combo in enum_combinations(info.parameters) {
            let mut picks: Vec<PickFn> = vec![
                Box::new(|_| Pick::Default),
                Box::new(|_| Pick::Min),
                Box::new(|_| Pick::Max),
            ];
            // Each parameter alone at its min and its max.
            for spec in info.parameters.iter().filter(|s| s.kind != ParamKind::Enum) {
                let n = spec.name;
                picks.push(Box::new(move |s: &ParamSpec| {
                    if s.name == n {
                        Pick::Min
                    } else {
                        Pick::Default
                    }
                }));
                picks.push(Box::new(move |s: &ParamSpec| {
                    if s.name == n {
                        Pick::Max
                    } else {
                        Pick::Default
                    }
                }));
            }
            for _ in 0..RANDOM_SETS {
                picks.push(Box::new(|_| Pick::Random));
            }
            for pick in &picks {
                let set = parameter_set(info.parameters, &combo, pick.as_ref(), &mut rng);
                check_set(*model, &set, &mut rng, &mut stats, PAIRS);
            }
        }
        report.push(format!(
            "{:<18} {:>9} values checked; fast worst rel. error {:.3e} {}",
            info.name, stats.values, stats.fast_worst, stats.fast_where
        ));
        if stats.fast_worst > 1e-5 {
            failures.push(format!(
                "{}: fast path relative error {:e} at {}",
                info.name, stats.fast_worst, stats.fast_where
            ));
        }
        if stats.failure_count > 0 {
            failures.push(format!(
                "{}: {} property violations, first: \n    {}",
                info.name,
                stats.failure_count,
                stats.failures.join("\n    ")
            ));
        }
    }
    println!("{}", report.join("\n"));
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn every_model_lists_consistent_components() {
    for model in brdf::models::MODELS {
        let info = model.info();
        assert!(!info.components.is_empty(), "{}", info.name);
        let b = brdf::prepare(*model, std::iter::empty()).expect("defaults are valid");
        // No component outside the model's list contributes.
        let missing: Vec<Component> = Component::ALL
            .into_iter()
            .filter(|c| !info.components.contains(c))
            .collect();
        if !missing.is_empty() {
            let f = eval_pair(
                b.as_ref(),
                DVec3::new(0.3, 0.1, 0.948_683_298_050_513_8),
                DVec3::new(-0.3, 0.0, 0.953_939_201_416_945_6),
                Components::of(&missing),
            );
            assert_eq!(f, [0.0; 3], "{}: components outside its list", info.name);
        }
    }
}
