//! The speed/accuracy trade-off report of issue 4, printed as Markdown:
//!
//! 1. for every registered model, every enum combination and both precisions: ns per
//!    evaluation on one core and the max / median relative error of `fast` against
//!    `reference` on a fixed seeded set of directions and parameters (extremes included),
//!    counting only values where the reference exceeds 1e-30;
//! 2. the MERL-size table (1,458,000 pairs) through the batch driver on one thread and on all
//!    cores, per model (defaults);
//! 3. formula-level approximations against the exact formula: Schlick against dielectric
//!    Fresnel, Walter's rational Smith G1 against the erfc form, and the model parameters that
//!    select an approximation (SGD fitted shadowing, Löw's projected θd, ...), the latter
//!    through the registry so that they appear once the model is merged.
//!
//! Run: `cargo run -p brdf --release --example tradeoff` (`-- --quick` for a smaller set,
//! `-- --no-merl` to skip the MERL table).

#[path = "../benches/support/mod.rs"]
mod support;

use brdf::directions::Directions;
use brdf::geometry::to_angles;
use brdf::microfacet::beckmann::Beckmann;
use brdf::microfacet::beckmann_rational::{self, BeckmannRational};
use brdf::microfacet::fresnel::{schlick, Dielectric};
use brdf::microfacet::shadowing::smith_correlated;
use brdf::microfacet::SmithLambda;
use brdf::model::{Brdf, Component, Components, Model};
use brdf::params::{ParamInput, ParamKind, ParamValue, Params};
use brdf::{evaluate_into, EvalOptions, Precision};
use glam::DVec3;
use std::hint::black_box;
use std::sync::atomic::AtomicBool;
use std::time::Instant;
use support::{accuracy_pairs, median, median_times, param_sets, timing_pairs, Rng};

const SEED: u64 = 0x5EED_0004;
/// Values at or below this are not counted (the contract's 1e-30).
const FLOOR: f64 = 1e-30;

struct Config {
    timing_pairs: usize,
    accuracy_pairs: usize,
    random_sets: usize,
    repeats: usize,
    merl_repeats: usize,
}

/// Where the worst relative error was found.
struct Worst {
    set: String,
    params: String,
    wi: DVec3,
    wo: DVec3,
    channel: usize,
    reference: f64,
    approx: f64,
}

#[derive(Default)]
struct ErrStats {
    rels: Vec<f64>,
    max: f64,
    nonfinite: usize,
    worst: Option<Worst>,
}

impl ErrStats {
    /// Adds every channel value with reference > 1e-30.
    fn add(
        &mut self,
        reference: &[f64],
        approx: &[f64],
        wi: &[DVec3],
        wo: &[DVec3],
        set: &str,
        params: &dyn Fn() -> String,
    ) {
        for (i, (r, a)) in reference.iter().zip(approx).enumerate() {
            if !a.is_finite() {
                self.nonfinite += 1;
            }
            if r.is_nan() || *r <= FLOOR {
                continue;
            }
            let rel = if a.is_finite() {
                (a - r).abs() / r
            } else {
                f64::INFINITY
            };
            self.rels.push(rel);
            if rel > self.max || self.worst.is_none() {
                self.max = self.max.max(rel);
                self.worst = Some(Worst {
                    set: set.to_string(),
                    params: params(),
                    wi: wi[i / 3],
                    wo: wo[i / 3],
                    channel: i % 3,
                    reference: *r,
                    approx: *a,
                });
            }
        }
    }

    fn median(&mut self) -> f64 {
        median(&mut self.rels)
    }
}

fn angles_deg(w: DVec3) -> String {
    let (t, p) = to_angles(w);
    format!("({:.7}°, {:.3}°)", t.to_degrees(), p.to_degrees())
}

fn sci(x: f64) -> String {
    if x.is_nan() {
        String::from("—")
    } else if x == 0.0 {
        String::from("0")
    } else {
        format!("{x:.2e}")
    }
}

fn eval_f64(brdf: &dyn Brdf, dirs: &Directions, opts: &EvalOptions) -> Option<Vec<f64>> {
    let mut out = vec![0.0f64; 3 * dirs.len()];
    evaluate_into(brdf, dirs, opts, &mut out, &AtomicBool::new(false)).ok()?;
    Some(out)
}

fn options(components: Components, precision: Precision) -> EvalOptions {
    EvalOptions {
        components,
        cosine_weighted: false,
        precision,
    }
}

/// ns per pair on one core, calling the batch method directly on floored directions in
/// chunks of `brdf::evaluate::CHUNK` pairs, as the driver does: (thread CPU time, wall time).
fn ns_per_eval2(
    brdf: &dyn Brdf,
    precision: Precision,
    components: Components,
    wi: &[DVec3],
    wo: &[DVec3],
    repeats: usize,
) -> Option<(f64, f64)> {
    let n = wi.len();
    let chunk = brdf::evaluate::CHUNK;
    let (cpu, wall) = match precision {
        Precision::Reference => {
            let mut out = vec![[0.0f64; 3]; n];
            median_times(repeats, || {
                for ((wi, wo), out) in wi
                    .chunks(chunk)
                    .zip(wo.chunks(chunk))
                    .zip(out.chunks_mut(chunk))
                {
                    brdf.eval_batch(black_box(wi), black_box(wo), components, out);
                }
                black_box(&out);
            })
        }
        Precision::Fast => {
            let fast = brdf.fast()?;
            let mut out = vec![[0.0f32; 3]; n];
            median_times(repeats, || {
                for ((wi, wo), out) in wi
                    .chunks(chunk)
                    .zip(wo.chunks(chunk))
                    .zip(out.chunks_mut(chunk))
                {
                    fast.eval_batch_f32(black_box(wi), black_box(wo), components, out);
                }
                black_box(&out);
            })
        }
    };
    Some((cpu * 1e9 / n as f64, wall * 1e9 / n as f64))
}

/// ns per pair on one core (thread CPU time).
fn ns_per_eval(
    brdf: &dyn Brdf,
    precision: Precision,
    components: Components,
    wi: &[DVec3],
    wo: &[DVec3],
    repeats: usize,
) -> Option<f64> {
    ns_per_eval2(brdf, precision, components, wi, wo, repeats).map(|t| t.0)
}

fn machine_info() -> (String, usize) {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| String::from("unknown"));
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    (cpu, cores)
}

/// UTC date and time from the system clock (civil-from-days, proleptic Gregorian).
fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02} UTC",
        rem / 3600,
        (rem % 3600) / 60
    )
}

/// Section 1: every variant × precision.
fn model_table(cfg: &Config, worst_notes: &mut Vec<String>) {
    let (twi, two) = timing_pairs(SEED, cfg.timing_pairs);
    let (awi, awo) = accuracy_pairs(SEED + 1, cfg.accuracy_pairs);
    let dirs = Directions::Pairs {
        wi: awi.clone(),
        wo: awo.clone(),
    };
    println!("## Models: fast against reference\n");
    println!(
        "ns/eval: one core, one (wi, wo) pair with all the model's components and 3 channels, \
         {} pairs uniform on the hemisphere passed in batches of {} (the batch driver's chunk), defaults, median of {} repeats; CPU = \
         the thread's on-CPU time (`CLOCK_THREAD_CPUTIME_ID`), which other processes on \
         a shared machine inflate far less than wall time. \
         Errors: |fast − reference| / reference per channel over {} direction pairs (normal \
         incidence, wi = wo, mirror, grazing to 90° − 1e-9 rad, near-mirror and near-retro \
         offsets 1e-7 … 0.5 rad, uniform) × parameter sets (defaults, each parameter alone at \
         its min and max, {} random sets log-uniform over wide ranges), counting values where \
         the reference > 1e-30.\n",
        cfg.timing_pairs,
        brdf::evaluate::CHUNK,
        cfg.repeats,
        cfg.accuracy_pairs,
        cfg.random_sets
    );
    println!(
        "| model | variant | precision | ns/eval (CPU) | ns/eval (wall) | M evals/s (CPU) | max rel. error | median rel. error | values counted | non-finite |"
    );
    println!("|---|---|---|---:|---:|---:|---:|---:|---:|---:|");
    for model in brdf::models::MODELS {
        let info = model.info();
        if !selected(info.name) {
            continue;
        }
        let comps = info.all_components();
        for variant in support::variants(*model) {
            let label = variant.label();
            let Some(default_brdf) = variant.prepare(&variant.defaults()) else {
                println!(
                    "| {} | {label} | — | prepare refused the defaults | | | | | |",
                    info.name
                );
                continue;
            };
            let mut stats = ErrStats::default();
            let mut skipped = 0usize;
            let has_fast = default_brdf.fast().is_some();
            if has_fast {
                for (set, params) in param_sets(&variant, SEED + 2, cfg.random_sets) {
                    let Some(brdf) = variant.prepare(&params) else {
                        skipped += 1;
                        continue;
                    };
                    let r = eval_f64(brdf.as_ref(), &dirs, &options(comps, Precision::Reference));
                    let f = eval_f64(brdf.as_ref(), &dirs, &options(comps, Precision::Fast));
                    if let (Some(r), Some(f)) = (r, f) {
                        stats.add(&r, &f, &awi, &awo, &set, &|| {
                            support::describe(variant.model, &params)
                        });
                    } else {
                        skipped += 1;
                    }
                }
            }
            for precision in [Precision::Reference, Precision::Fast] {
                let ns = ns_per_eval2(
                    default_brdf.as_ref(),
                    precision,
                    comps,
                    &twi,
                    &two,
                    cfg.repeats,
                );
                let (ns_txt, rate) = match ns {
                    Some((cpu, wall)) => {
                        (format!("{cpu:.2} | {wall:.2}"), format!("{:.1}", 1e3 / cpu))
                    }
                    None => (String::from("no fast path | —"), String::from("—")),
                };
                let (max, med, count, nonfinite) = match (precision, has_fast) {
                    (Precision::Reference, _) => (
                        "0 (is the reference)".into(),
                        "0".into(),
                        "—".into(),
                        "—".into(),
                    ),
                    (Precision::Fast, false) => ("—".into(), "—".into(), "—".into(), "—".into()),
                    (Precision::Fast, true) => (
                        sci(stats.max),
                        sci(stats.median()),
                        stats.rels.len().to_string(),
                        stats.nonfinite.to_string(),
                    ),
                };
                println!(
                    "| {} | {label} | {} | {ns_txt} | {rate} | {max} | {med} | {count} | {nonfinite} |",
                    info.name,
                    precision.name()
                );
            }
            if let Some(w) = &stats.worst {
                worst_notes.push(format!(
                    "- `{}` {label}: {} at {} wi {} wo {} channel {}: reference {:.9e}, fast \
                     {:.9e}{}. Parameters: {}",
                    info.name,
                    sci(stats.max),
                    w.set,
                    angles_deg(w.wi),
                    angles_deg(w.wo),
                    ["r", "g", "b"][w.channel],
                    w.reference,
                    w.approx,
                    if skipped > 0 {
                        format!(" ({skipped} parameter sets refused by prepare)")
                    } else {
                        String::new()
                    },
                    w.params
                ));
            }
        }
    }
    println!();
}

/// Section 2: the MERL table through the driver, one thread against all cores.
fn merl_table(cfg: &Config, cores: usize) {
    println!("## MERL-size table through the batch driver (defaults)\n");
    println!(
        "`brdf::evaluate_into` on `Directions::Merl` (1,458,000 pairs, f32 output, every bin \
         including the invalid ones, direction generation included), median of {} runs; one \
         thread (a 1-thread rayon pool) against rayon's default pool ({cores} threads).\n",
        cfg.merl_repeats
    );
    println!("| model | precision | 1 thread ms | ns/pair | all cores ms | ns/pair | speed-up |");
    println!("|---|---|---:|---:|---:|---:|---:|");
    // The driver's own cost: generating the MERL directions, without any model.
    {
        let n = brdf::geometry::merl::LEN;
        let chunk = brdf::evaluate::CHUNK;
        let mut wi = vec![DVec3::Z; chunk];
        let mut wo = vec![DVec3::Z; chunk];
        let fill = || {
            let mut start = 0;
            while start < n {
                let len = chunk.min(n - start);
                Directions::Merl.fill(start, &mut wi[..len], &mut wo[..len]);
                black_box((&wi, &wo));
                start += len;
            }
        };
        let mut fill = fill;
        let t = runs(cfg.merl_repeats.min(2), &mut fill);
        println!(
            "| (`Directions::Merl.fill` alone, no model) | — | {:.1} | {:.1} | | | |",
            t * 1e3,
            t * 1e9 / n as f64
        );
    }
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().ok();
    let n = brdf::geometry::merl::LEN;
    let mut out = vec![0.0f32; 3 * n];
    for model in brdf::models::MODELS {
        let variant = &support::variants(*model)[0];
        let Some(brdf) = variant.prepare(&variant.defaults()) else {
            continue;
        };
        for precision in [Precision::Reference, Precision::Fast] {
            if precision == Precision::Fast && brdf.fast().is_none() {
                continue;
            }
            let opts = options(model.info().all_components(), precision);
            let cancel = AtomicBool::new(false);
            let mut run = || {
                let _ = evaluate_into(brdf.as_ref(), &Directions::Merl, &opts, &mut out, &cancel);
            };
            // Each run is long (0.1–1 s), so no warm-up: the output buffer is already touched.
            let t1 = match &one {
                Some(pool) => pool.install(|| runs(cfg.merl_repeats.min(2), &mut run)),
                None => f64::NAN,
            };
            let tn = runs(cfg.merl_repeats, &mut run);
            println!(
                "| {} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.2}× |",
                model.info().name,
                precision.name(),
                t1 * 1e3,
                t1 * 1e9 / n as f64,
                tn * 1e3,
                tn * 1e9 / n as f64,
                t1 / tn
            );
        }
    }
    println!();
}

/// Median of `repeats` timed runs of `f`, in seconds, without a warm-up call.
fn runs<F: FnMut()>(repeats: usize, mut f: F) -> f64 {
    let mut t: Vec<f64> = (0..repeats.max(1))
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64()
        })
        .collect();
    median(&mut t)
}

/// A formula against its exact form over a 1-D sample set.
fn formula_row<A: Fn(f64) -> f64, E: Fn(f64) -> f64>(
    xs: &[f64],
    approx: A,
    exact: E,
    repeats: usize,
) -> (f64, f64, f64, f64, f64) {
    let mut rels = Vec::with_capacity(xs.len());
    let (mut max, mut at) = (0.0f64, f64::NAN);
    for &x in xs {
        let e = exact(x);
        if e > FLOOR {
            let rel = (approx(x) - e).abs() / e;
            if rel > max {
                (max, at) = (rel, x);
            }
            rels.push(rel);
        }
    }
    let time = |f: &dyn Fn(f64) -> f64| {
        median_times(repeats, || {
            let mut s = 0.0;
            for &x in xs {
                s += f(black_box(x));
            }
            black_box(s);
        })
        .0 * 1e9
            / xs.len() as f64
    };
    let ns_approx = time(&approx);
    let ns_exact = time(&exact);
    (max, median(&mut rels), at, ns_approx, ns_exact)
}

/// One model-level comparison: the same model with `param = approx` against `param = exact`.
struct Comparison {
    model: &'static str,
    param: &'static str,
    approx: &'static str,
    exact: &'static str,
    /// Parameter sets: `None` for random sets, or a CSV of published fits.
    fits: Option<&'static str>,
    note: &'static str,
}

const COMPARISONS: &[Comparison] = &[
    Comparison {
        model: "cook_torrance",
        param: "fresnel",
        approx: "schlick",
        exact: "dielectric",
        fits: None,
        note: "specular component, random parameters",
    },
    Comparison {
        model: "cook_torrance",
        param: "geometry",
        approx: "smith_separable",
        exact: "smith",
        fits: None,
        note: "separable against height-correlated Smith, specular",
    },
    Comparison {
        model: "bagher_sgd",
        param: "shadowing",
        approx: "fitted",
        exact: "smith",
        fits: Some(include_str!("../data/bagher2012_merl_sgd_fits.csv")),
        note: "the 100 published MERL fits, specular",
    },
    Comparison {
        model: "low_smooth",
        param: "theta_d",
        approx: "half",
        exact: "projected",
        fits: Some(include_str!("../data/low2012_merl_fits.csv")),
        note: "half θd against Löw's projected θd, published fits, specular",
    },
    Comparison {
        model: "blinn_phong",
        param: "variant",
        approx: "approximate",
        exact: "normalized",
        fits: None,
        note: "(n+8)/(8π) against the exact normalisation, specular",
    },
];

/// Published fits as parameter inputs, named by the catalogue. Two layouts: one row per
/// channel with a `channel` column (R, G, B rows in order), or one row per material with
/// `_r/_g/_b` suffixes and a `model` column that must equal `model`.
fn fits_from_csv(text: &str, model: &dyn Model) -> Vec<(String, Vec<(String, ParamInput)>)> {
    let catalogue = model.info().parameters;
    let kind_of = |name: &str| catalogue.iter().find(|s| s.name == name).map(|s| s.kind);
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let Some(header) = lines.next() else {
        return Vec::new();
    };
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let rows: Vec<Vec<&str>> = lines
        .map(|l| l.split(',').map(str::trim).collect())
        .collect();
    let col = |name: &str| cols.iter().position(|c| *c == name);
    let number = |s: &str| s.parse::<f64>().ok();
    let mut out = Vec::new();
    if let Some(ch) = col("channel") {
        for group in rows.chunks(3) {
            if group.len() < 3 || group.iter().any(|r| r.len() != cols.len()) {
                continue;
            }
            let chans: Vec<&str> = group.iter().map(|r| r[ch]).collect();
            if chans != ["R", "G", "B"] {
                continue;
            }
            let mut input = Vec::new();
            for (j, name) in cols.iter().enumerate() {
                match kind_of(name) {
                    Some(ParamKind::Rgb) => {
                        let v: Option<Vec<f64>> = group.iter().map(|r| number(r[j])).collect();
                        if let Some(v) = v {
                            input.push((name.to_string(), ParamInput::Array(v)));
                        }
                    }
                    Some(ParamKind::Scalar) => {
                        if let Some(x) = number(group[0][j]) {
                            input.push((name.to_string(), ParamInput::Number(x)));
                        }
                    }
                    _ => {}
                }
            }
            out.push((group[0][0].to_string(), input));
        }
    } else {
        let model_col = col("model");
        for r in rows.iter().filter(|r| r.len() == cols.len()) {
            if let Some(m) = model_col {
                if r[m] != model.info().name {
                    continue;
                }
            }
            let mut input: Vec<(String, ParamInput)> = Vec::new();
            for (j, name) in cols.iter().enumerate() {
                let Some(x) = number(r[j]) else { continue };
                if kind_of(name).is_some() {
                    input.push((name.to_string(), ParamInput::Number(x)));
                    continue;
                }
                for (c, suffix) in ["_r", "_g", "_b"].iter().enumerate() {
                    let Some(base) = name.strip_suffix(suffix) else {
                        continue;
                    };
                    if kind_of(base) != Some(ParamKind::Rgb) {
                        continue;
                    }
                    let slot = match input.iter().position(|(n, _)| n == base) {
                        Some(p) => p,
                        None => {
                            input.push((base.to_string(), ParamInput::Array(vec![0.0; 3])));
                            input.len() - 1
                        }
                    };
                    if let ParamInput::Array(v) = &mut input[slot].1 {
                        v[c] = x;
                    }
                }
            }
            out.push((r[0].to_string(), input));
        }
    }
    out
}

fn comparison_rows(cfg: &Config, worst_notes: &mut Vec<String>) {
    // A quarter of the model table's directions: the comparisons run over many published
    // fits, and some exact forms (SGD's Smith G1) cost microseconds per value.
    let (awi, awo) = accuracy_pairs(SEED + 3, cfg.accuracy_pairs / 4);
    let (twi, two) = timing_pairs(SEED, cfg.timing_pairs);
    let dirs = Directions::Pairs {
        wi: awi.clone(),
        wo: awo.clone(),
    };
    for cmp in COMPARISONS {
        let label = format!(
            "`{}` {} = {} against {}",
            cmp.model, cmp.param, cmp.approx, cmp.exact
        );
        let Some(model) = brdf::models::find(cmp.model) else {
            println!("| {label} | {} | model not merged yet | | | | |", cmp.note);
            continue;
        };
        let info = model.info();
        let has_values = info.parameters.iter().any(|s| {
            s.name == cmp.param
                && s.values
                    .is_some_and(|v| v.contains(&cmp.approx) && v.contains(&cmp.exact))
        });
        if !has_values {
            println!(
                "| {label} | {} | the catalogue lacks these values | | | | |",
                cmp.note
            );
            continue;
        }
        let comps = if info.components.contains(&Component::Specular) {
            Components::of(&[Component::Specular])
        } else {
            info.all_components()
        };
        let set_enum = |mut p: Params, v: &'static str| {
            p.set(cmp.param, ParamValue::Enum(v));
            p
        };
        let base = &support::variants(model)[0];
        let mut sets: Vec<(String, Params)> = Vec::new();
        let mut refused = 0usize;
        match cmp.fits {
            Some(csv) => {
                for (name, input) in fits_from_csv(csv, model) {
                    match Params::resolve(
                        info.parameters,
                        input.iter().map(|(n, v)| (n.as_str(), v)),
                    ) {
                        Ok(p) => sets.push((name, p)),
                        Err(_) => refused += 1,
                    }
                }
                sets.push((String::from("defaults"), base.defaults()));
            }
            None => sets = param_sets(base, SEED + 4, cfg.random_sets),
        }
        let mut stats = ErrStats::default();
        let started = Instant::now();
        for (name, p) in &sets {
            let (Some(a), Some(e)) = (
                model.prepare(&set_enum(p.clone(), cmp.approx)).ok(),
                model.prepare(&set_enum(p.clone(), cmp.exact)).ok(),
            ) else {
                refused += 1;
                continue;
            };
            let opts = options(comps, Precision::Reference);
            if let (Some(va), Some(ve)) = (
                eval_f64(a.as_ref(), &dirs, &opts),
                eval_f64(e.as_ref(), &dirs, &opts),
            ) {
                stats.add(&ve, &va, &awi, &awo, name, &|| support::describe(model, p));
            }
        }
        let defaults = base.defaults();
        let ns = |v: &'static str| {
            model
                .prepare(&set_enum(defaults.clone(), v))
                .ok()
                .and_then(|b| {
                    ns_per_eval(
                        b.as_ref(),
                        Precision::Reference,
                        comps,
                        &twi,
                        &two,
                        cfg.repeats,
                    )
                })
                .map_or(String::from("—"), |x| format!("{x:.2}"))
        };
        eprintln!("{label}: {:.1} s", started.elapsed().as_secs_f64());
        println!(
            "| {label} | {}; {} sets × {} pairs{} | {} | {} | {} | {} | {} |",
            cmp.note,
            sets.len(),
            awi.len(),
            if refused > 0 {
                format!(" ({refused} sets refused)")
            } else {
                String::new()
            },
            ns(cmp.approx),
            ns(cmp.exact),
            sci(stats.max),
            sci(stats.median()),
            stats.rels.len()
        );
        if let Some(w) = &stats.worst {
            worst_notes.push(format!(
                "- {label}: {} at {} wi {} wo {} channel {}: exact {:.9e}, approximation {:.9e}. \
                 Parameters: {}",
                sci(stats.max),
                w.set,
                angles_deg(w.wi),
                angles_deg(w.wo),
                ["r", "g", "b"][w.channel],
                w.reference,
                w.approx,
                w.params
            ));
        }
    }
}

/// Section 3: formula-level approximations.
fn approximation_table(cfg: &Config, worst_notes: &mut Vec<String>) {
    println!("## Formula-level approximations against the exact formula\n");
    println!(
        "Relative error |approx − exact| / exact where exact > 1e-30; ns per call of each \
         formula alone (one core, f64, thread CPU time) or, for model rows, ns/eval (CPU time) of the model with each \
         value (defaults). Model rows go through the registry and list every parameter set's \
         directions as in the first table.\n"
    );
    println!("| approximation | over | ns approx | ns exact | max rel. error | median rel. error | values counted |");
    println!("|---|---|---:|---:|---:|---:|---:|");
    // Schlick against the exact unpolarised dielectric Fresnel, c = cos θd on a uniform grid.
    let cs: Vec<f64> = (0..=100_000).map(|i| i as f64 / 100_000.0).collect();
    for f0 in [0.02, 0.04, 0.1, 0.25, 0.5, 0.9] {
        let exact = Dielectric::from_f0(f0);
        let (max, med, at, na, ne) =
            formula_row(&cs, |c| schlick(f0, c), |c| exact.eval(c), cfg.repeats);
        // Cosine-weighted averages 2∫F(μ)μ dμ by the midpoint rule, as a check on the spec.
        let avg = |f: &dyn Fn(f64) -> f64| {
            let n = 200_000;
            (0..n)
                .map(|i| {
                    let mu = (i as f64 + 0.5) / n as f64;
                    2.0 * f(mu) * mu / n as f64
                })
                .sum::<f64>()
        };
        println!(
            "| Schlick Fresnel against dielectric, f0 = {f0} | c ∈ [0, 1], 100,001 points; \
             worst at c = {at:.4}; F_avg exact {:.6}, Schlick {:.6} | {na:.2} | {ne:.2} | {} | {} | {} |",
            avg(&|c| exact.eval(c)),
            avg(&|c| schlick(f0, c)),
            sci(max),
            sci(med),
            cs.len()
        );
    }
    // Walter's rational G1 against 1/(1 + Λ) with the erfc Λ (a = 1/(m tan θ), so m = 1 and
    // tan²θ = 1/a²).
    let beckmann = Beckmann::new(1.0);
    let a_values: Vec<f64> = (0..=200_000)
        .map(|i| 10f64.powf(-4.0 + 6.0 * i as f64 / 200_000.0))
        .collect();
    let (max, med, at, na, ne) = formula_row(
        &a_values,
        beckmann_rational::g1_of_a,
        |a| 1.0 / (1.0 + beckmann.lambda(1.0 / (a * a))),
        cfg.repeats,
    );
    println!(
        "| Walter's rational Beckmann G1 against the erfc form | a = 1/(m tan θ) ∈ [1e-4, 1e2] \
         log-spaced, 200,001 points; worst at a = {at:.4} | {na:.2} | {ne:.2} | {} | {} | {} |",
        sci(max),
        sci(med),
        a_values.len()
    );
    // The same fit as Λ inside the height-correlated G2, over the accuracy directions and
    // roughness log-uniform over cook_torrance's range.
    {
        let (awi, awo) = accuracy_pairs(SEED + 5, cfg.accuracy_pairs);
        let mut rng = Rng::new(SEED + 6);
        let mut rels = Vec::new();
        let (mut max, mut worst) = (0.0f64, String::new());
        let mut t_rational = 0.0;
        let mut t_exact = 0.0;
        for _ in 0..8 {
            let m = rng.log_range(1e-4, 2.0);
            let exact = Beckmann::new(m);
            let rational = BeckmannRational { roughness: m };
            let floored: Vec<(DVec3, DVec3)> = awi
                .iter()
                .zip(&awo)
                .filter_map(|(a, b)| brdf::evaluate::above_horizon(*a, *b))
                .collect();
            for (a, b) in &floored {
                let e = smith_correlated(&exact, *a, *b);
                let r = smith_correlated(&rational, *a, *b);
                if e > FLOOR {
                    let rel = (r - e).abs() / e;
                    if rel > max {
                        max = rel;
                        worst = format!(
                            "m = {m:.4e}, wi {}, wo {}: exact {e:.9e}, rational {r:.9e}",
                            angles_deg(*a),
                            angles_deg(*b)
                        );
                    }
                    rels.push(rel);
                }
            }
            let time = |l: &dyn SmithLambda| {
                let start = Instant::now();
                let mut s = 0.0;
                for (a, b) in &floored {
                    s += smith_correlated(l, black_box(*a), black_box(*b));
                }
                black_box(s);
                start.elapsed().as_secs_f64() * 1e9 / floored.len() as f64
            };
            t_rational += time(&rational) / 8.0;
            t_exact += time(&exact) / 8.0;
        }
        println!(
            "| Rational Λ in height-correlated Smith G2 against the erfc Λ | the accuracy \
             directions × 8 roughness values log-uniform in [1e-4, 2] | {t_rational:.2} | \
             {t_exact:.2} | {} | {} | {} |",
            sci(max),
            sci(median(&mut rels)),
            rels.len()
        );
        worst_notes.push(format!("- Rational Λ in G2: {} at {worst}", sci(max)));
    }
    sgd_g1_row(cfg, worst_notes);
    comparison_rows(cfg, worst_notes);
    println!();
}

/// The SGD fitted G1 against the exact Smith G1 of the same (α, p), per published channel fit,
/// on θ ∈ [0°, 89.5°] (the range over which `docs/models/bagher_sgd.md` quotes max |ΔG1| = 6.5e-3).
fn sgd_g1_row(cfg: &Config, worst_notes: &mut Vec<String>) {
    use brdf::microfacet::sgd::Sgd;
    use brdf::microfacet::sgd_fitted_g1::FittedG1;
    use brdf::microfacet::sgd_smith::SgdSmith;
    let csv = include_str!("../data/bagher2012_merl_sgd_fits.csv");
    let mut lines = csv.lines();
    let Some(header) = lines.next() else { return };
    let cols: Vec<&str> = header.split(',').collect();
    let col = |n: &str| cols.iter().position(|c| *c == n);
    let (Some(ia), Some(ip), Some(il), Some(ic), Some(ik), Some(it)) = (
        col("alpha"),
        col("p"),
        col("lambda"),
        col("c"),
        col("k"),
        col("theta0"),
    ) else {
        return;
    };
    let thetas: Vec<f64> = (0..=895).map(|i| (i as f64 * 0.1).to_radians()).collect();
    let (mut max_abs, mut max_rel) = (0.0f64, 0.0f64);
    let mut abs_all = Vec::new();
    let mut worst = String::new();
    let (mut t_fit, mut t_exact, mut calls) = (0.0, 0.0, 0usize);
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        let num = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok());
        let (Some(alpha), Some(p), Some(lambda), Some(c), Some(k), Some(theta0)) =
            (num(ia), num(ip), num(il), num(ic), num(ik), num(it))
        else {
            continue;
        };
        let exact = SgdSmith::new(&Sgd::new(alpha, p));
        let fitted = FittedG1::new(lambda, c, k, theta0);
        let c0 = Instant::now();
        let ge: Vec<f64> = thetas
            .iter()
            .map(|t| exact.g1_mu(black_box(t.cos() / t.sin())))
            .collect();
        let c1 = Instant::now();
        let gf: Vec<f64> = thetas.iter().map(|t| fitted.g1(black_box(*t))).collect();
        t_exact += (c1 - c0).as_secs_f64();
        t_fit += c1.elapsed().as_secs_f64();
        calls += thetas.len();
        for ((t, e), g) in thetas.iter().zip(&ge).zip(&gf) {
            let d = (g - e).abs();
            abs_all.push(d);
            if d > max_abs {
                max_abs = d;
                worst = format!(
                    "{} {} at θ = {:.1}°: exact {e:.6}, fitted {g:.6}",
                    f[0],
                    f.get(1).unwrap_or(&"?"),
                    t.to_degrees()
                );
            }
            if *e > FLOOR {
                max_rel = max_rel.max(d / e);
            }
        }
    }
    let _ = cfg;
    println!(
        "| SGD fitted G1 against the exact Smith G1 (pieces) | the 300 published channel fits × \
         θ ∈ [0°, 89.5°] in 0.1° steps; largest ΔG1 = {} ({worst}); the median column is the absolute ΔG1 | {:.2} | {:.2} | {} | {} | {} |",
        sci(max_abs),
        t_fit * 1e9 / calls.max(1) as f64,
        t_exact * 1e9 / calls.max(1) as f64,
        sci(max_rel),
        sci(median(&mut abs_all)),
        calls
    );
    worst_notes.push(format!(
        "- SGD fitted G1: max |ΔG1| {} at {worst}; the median column of that row is |ΔG1|, \
         not relative",
        sci(max_abs)
    ));
}

/// `--model NAME` (repeatable) limits the model table to those models; without it, all.
fn selected(name: &str) -> bool {
    let args: Vec<String> = std::env::args().collect();
    let wanted: Vec<&str> = args
        .windows(2)
        .filter(|w| w[0] == "--model")
        .map(|w| w[1].as_str())
        .collect();
    wanted.is_empty() || wanted.contains(&name)
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let cfg = if quick {
        Config {
            timing_pairs: 16_384,
            accuracy_pairs: 4_096,
            random_sets: 8,
            repeats: 3,
            merl_repeats: 1,
        }
    } else {
        Config {
            timing_pairs: 65_536,
            accuracy_pairs: 16_384,
            random_sets: 24,
            repeats: 7,
            merl_repeats: 3,
        }
    };
    let started = Instant::now();
    let (cpu, cores) = machine_info();
    println!("# Speed and accuracy trade-off\n");
    println!(
        "- Machine: {cpu}, {cores} logical cores (rayon pool: {} threads)",
        rayon::current_num_threads()
    );
    println!(
        "- Run: {}; load average at start: {}",
        utc_now(),
        std::fs::read_to_string("/proc/loadavg")
            .ok()
            .map(|l| l.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
            .unwrap_or_default()
    );
    println!(
        "- Command: `cargo run -p brdf --release --example tradeoff{}`",
        if quick { " -- --quick" } else { "" }
    );
    println!(
        "- Models in the registry: {}\n",
        brdf::models::MODELS
            .iter()
            .map(|m| m.info().name)
            .collect::<Vec<_>>()
            .join(", ")
    );
    let mut worst_notes = Vec::new();
    let mut sections = Vec::new();
    let t = Instant::now();
    model_table(&cfg, &mut worst_notes);
    sections.push(("models", t.elapsed().as_secs_f64()));
    let t = Instant::now();
    if !std::env::args().any(|a| a == "--no-merl") {
        merl_table(&cfg, cores);
    }
    sections.push(("MERL", t.elapsed().as_secs_f64()));
    let t = Instant::now();
    approximation_table(&cfg, &mut worst_notes);
    sections.push(("approximations", t.elapsed().as_secs_f64()));
    println!("## Where the worst errors are\n");
    for note in &worst_notes {
        println!("{note}");
    }
    println!(
        "\nThe machine is shared: timings carry noise from other processes; compare ratios \
         within one run. Report generated in {:.1} s ({}).",
        started.elapsed().as_secs_f64(),
        sections
            .iter()
            .map(|(n, t)| format!("{n} {t:.1} s"))
            .collect::<Vec<_>>()
            .join(", ")
    );
}
