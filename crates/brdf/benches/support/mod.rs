//! Shared by `benches/eval.rs` and the examples (`tradeoff` and the profiling ones): every model × variant of the
//! registry (enum combinations read from each catalogue, so models appear as they are added),
//! a seeded generator, fixed direction sets and parameter sampling over the documented ranges.
#![allow(dead_code)]

use brdf::evaluate::above_horizon;
use brdf::geometry::from_angles;
use brdf::model::{Brdf, Model};
use brdf::params::{ParamKind, ParamSpec, ParamValue, Params};
use glam::DVec3;
use std::f64::consts::{FRAC_PI_2, PI};
use std::time::Instant;

/// SplitMix64: tiny, seedable, and good enough for test inputs.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Log-uniform in [lo, hi], lo > 0.
    pub fn log_range(&mut self, lo: f64, hi: f64) -> f64 {
        (lo.ln() + (hi.ln() - lo.ln()) * self.uniform()).exp()
    }
}

/// One enum combination of one model.
#[derive(Clone)]
pub struct Variant {
    pub model: &'static dyn Model,
    pub choices: Vec<(&'static str, &'static str)>,
}

impl Variant {
    pub fn name(&self) -> &'static str {
        self.model.info().name
    }

    /// The enum values joined by `/` (`default` when the model has no enum parameter).
    pub fn label(&self) -> String {
        if self.choices.is_empty() {
            String::from("default")
        } else {
            self.choices
                .iter()
                .map(|(_, v)| *v)
                .collect::<Vec<_>>()
                .join("/")
        }
    }

    /// True when every enum takes its catalogue default.
    pub fn is_default(&self) -> bool {
        self.choices.iter().all(|(name, value)| {
            self.model
                .info()
                .parameters
                .iter()
                .find(|s| s.name == *name)
                .and_then(|s| s.values)
                .is_some_and(|v| v[0] == *value)
        })
    }

    /// `params` with this variant's enum values written over it.
    pub fn apply(&self, mut params: Params) -> Params {
        for (name, value) in &self.choices {
            params.set(name, ParamValue::Enum(value));
        }
        params
    }

    /// Defaults with this variant's enum values.
    pub fn defaults(&self) -> Params {
        self.apply(Params::defaults(self.model.info().parameters))
    }

    pub fn prepare(&self, params: &Params) -> Option<Box<dyn Brdf>> {
        self.model.prepare(params).ok()
    }
}

/// Every combination of a model's enum parameters, in catalogue order (first = defaults).
pub fn variants(model: &'static dyn Model) -> Vec<Variant> {
    let mut combos: Vec<Vec<(&'static str, &'static str)>> = vec![Vec::new()];
    for spec in model.info().parameters {
        if let (ParamKind::Enum, Some(values)) = (spec.kind, spec.values) {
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
    }
    combos
        .into_iter()
        .map(|choices| Variant { model, choices })
        .collect()
}

/// Every variant of every registered model.
pub fn all_variants() -> Vec<Variant> {
    brdf::models::MODELS
        .iter()
        .flat_map(|m| variants(*m))
        .collect()
}

/// Unit vector uniform on the upper hemisphere (z in (0, 1]).
pub fn hemisphere(rng: &mut Rng) -> DVec3 {
    let z = 1.0 - rng.uniform();
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = rng.range(0.0, 2.0 * PI);
    DVec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// `v` turned by `delta` radians towards a random azimuth about itself.
pub fn perturb(rng: &mut Rng, v: DVec3, delta: f64) -> DVec3 {
    let (t1, t2) = v.any_orthonormal_pair();
    let psi = rng.range(0.0, 2.0 * PI);
    (v * delta.cos() + (t1 * psi.cos() + t2 * psi.sin()) * delta.sin()).normalize()
}

pub fn mirror(v: DVec3) -> DVec3 {
    DVec3::new(-v.x, -v.y, v.z)
}

/// The timing batch: `n` pairs uniform on the hemisphere, horizon rule and cosine floor
/// already applied (as the driver would before calling a model).
pub fn timing_pairs(seed: u64, n: usize) -> (Vec<DVec3>, Vec<DVec3>) {
    let mut rng = Rng::new(seed);
    (0..n)
        .map(|_| {
            let (a, b) = (hemisphere(&mut rng), hemisphere(&mut rng));
            above_horizon(a, b).unwrap_or((DVec3::Z, DVec3::Z))
        })
        .unzip()
}

/// The accuracy set: fixed special configurations (normal incidence, wi = wo, mirror, grazing
/// at 89.9°, 89.9999° and below the cosine floor, opposite and perpendicular azimuths), then
/// random pairs: uniform, near the mirror direction and near retro-reflection at offsets from
/// 1e-7 to 0.5 rad (so that the sharpest lobes are sampled), and grazing.
pub fn accuracy_pairs(seed: u64, n: usize) -> (Vec<DVec3>, Vec<DVec3>) {
    let mut wi = Vec::with_capacity(n);
    let mut wo = Vec::with_capacity(n);
    let grazing = [
        89.9f64.to_radians(),
        89.9999f64.to_radians(),
        FRAC_PI_2 - 1e-7,
        FRAC_PI_2 - 1e-9,
    ];
    let thetas = [0.0, 1e-6, 0.3, 0.8, 1.2, 1.45]
        .into_iter()
        .chain(grazing)
        .collect::<Vec<_>>();
    for &ti in &thetas {
        let a = from_angles(ti, 0.0);
        for &to in &thetas {
            for phi_o in [0.0, FRAC_PI_2, PI] {
                wi.push(a);
                wo.push(from_angles(to, phi_o));
            }
        }
    }
    let mut rng = Rng::new(seed);
    while wi.len() < n {
        let k = wi.len() % 6;
        let (a, b) = match k {
            0 | 1 => (hemisphere(&mut rng), hemisphere(&mut rng)),
            2 | 3 => {
                let a = hemisphere(&mut rng);
                let d = rng.log_range(1e-7, 0.5);
                (a, perturb(&mut rng, mirror(a), d))
            }
            4 => {
                let a = hemisphere(&mut rng);
                let d = rng.log_range(1e-7, 0.5);
                (a, perturb(&mut rng, a, d))
            }
            _ => {
                let ti = FRAC_PI_2 - rng.log_range(1e-9, 0.2);
                let to = if rng.uniform() < 0.5 {
                    FRAC_PI_2 - rng.log_range(1e-9, 0.2)
                } else {
                    rng.range(0.0, FRAC_PI_2)
                };
                let phi_i = rng.range(0.0, 2.0 * PI);
                (
                    from_angles(ti, phi_i),
                    from_angles(to, phi_i + rng.range(0.0, 2.0 * PI)),
                )
            }
        };
        wi.push(a);
        wo.push(b);
    }
    wi.truncate(n);
    wo.truncate(n);
    (wi, wo)
}

fn numeric(spec: &ParamSpec) -> bool {
    matches!(spec.kind, ParamKind::Scalar | ParamKind::Rgb)
}

/// A value of a numeric parameter: its min or max 8 % of the time each, otherwise log-uniform
/// over wide positive ranges (exponents, amplitudes, roughness), else uniform.
pub fn sample_number(spec: &ParamSpec, rng: &mut Rng) -> f64 {
    let lo = spec.min.unwrap_or(-1.0);
    let hi = spec.max.unwrap_or(1.0);
    let u = rng.uniform();
    if u < 0.08 {
        lo
    } else if u < 0.16 {
        hi
    } else if lo > 0.0 && hi / lo >= 100.0 {
        rng.log_range(lo, hi)
    } else if lo == 0.0 && hi >= 100.0 {
        rng.log_range(1e-3, hi)
    } else {
        rng.range(lo, hi)
    }
}

/// Random numeric parameters (per channel for rgb), this variant's enums.
pub fn random_params(variant: &Variant, rng: &mut Rng) -> Params {
    let mut p = variant.defaults();
    for spec in variant.model.info().parameters {
        match spec.kind {
            ParamKind::Scalar => p.set(spec.name, ParamValue::Scalar(sample_number(spec, rng))),
            ParamKind::Rgb => {
                let v = [(); 3].map(|_| sample_number(spec, rng));
                p.set(spec.name, ParamValue::Rgb(v));
            }
            ParamKind::Enum => {}
        }
    }
    p
}

/// Labelled parameter sets: the defaults, each numeric parameter alone at its min and at its
/// max, then `random` random sets (seeded).
pub fn param_sets(variant: &Variant, seed: u64, random: usize) -> Vec<(String, Params)> {
    let mut sets = vec![(String::from("defaults"), variant.defaults())];
    for spec in variant
        .model
        .info()
        .parameters
        .iter()
        .filter(|s| numeric(s))
    {
        for (end, v) in [("min", spec.min), ("max", spec.max)] {
            let Some(v) = v else { continue };
            let mut p = variant.defaults();
            p.set(
                spec.name,
                match spec.kind {
                    ParamKind::Rgb => ParamValue::Rgb([v; 3]),
                    _ => ParamValue::Scalar(v),
                },
            );
            sets.push((format!("{}={end}", spec.name), p));
        }
    }
    let mut rng = Rng::new(seed);
    for i in 0..random {
        sets.push((format!("random#{i}"), random_params(variant, &mut rng)));
    }
    sets
}

/// The numeric values of a parameter set, `name=value` joined by spaces.
pub fn describe(model: &dyn Model, params: &Params) -> String {
    let mut out = Vec::new();
    for spec in model.info().parameters {
        let text = match params.get(spec.name) {
            Some(ParamValue::Scalar(x)) => format!("{x:.6e}"),
            Some(ParamValue::Rgb([r, g, b])) => format!("[{r:.6e},{g:.6e},{b:.6e}]"),
            Some(ParamValue::Enum(n)) => n.to_string(),
            None => continue,
        };
        out.push(format!("{}={text}", spec.name));
    }
    out.join(" ")
}

/// Seconds this thread has spent on a CPU (`clock_gettime(CLOCK_THREAD_CPUTIME_ID)`, exact
/// to the nanosecond, unlike `/proc/thread-self/schedstat`, which moves in scheduler ticks).
/// On a shared machine it is inflated far less than wall time by other processes.
#[cfg(all(target_os = "linux", target_pointer_width = "64"))]
pub fn thread_cpu_secs() -> Option<f64> {
    #[repr(C)]
    struct Timespec {
        tv_sec: i64,
        tv_nsec: i64,
    }
    extern "C" {
        fn clock_gettime(clock: i32, tp: *mut Timespec) -> i32;
    }
    const CLOCK_THREAD_CPUTIME_ID: i32 = 3;
    let mut t = Timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `t` is a valid, writable timespec of the platform's layout (two 64-bit fields
    // on 64-bit Linux); the call only writes it.
    let rc = unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut t) };
    (rc == 0).then_some(t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9)
}

#[cfg(not(all(target_os = "linux", target_pointer_width = "64")))]
pub fn thread_cpu_secs() -> Option<f64> {
    None
}

/// Thread CPU seconds, or wall seconds since `epoch` where the system does not report them.
pub fn cpu_or_wall_secs(epoch: Instant) -> f64 {
    thread_cpu_secs().unwrap_or_else(|| epoch.elapsed().as_secs_f64())
}

/// Medians of `repeats` timings of `f` in seconds, (thread CPU time, wall time), after one
/// untimed warm-up call; the CPU time is the wall time where the system does not report it.
pub fn median_times<F: FnMut()>(repeats: usize, mut f: F) -> (f64, f64) {
    f();
    let mut cpu = Vec::new();
    let mut wall = Vec::new();
    for _ in 0..repeats.max(1) {
        let c0 = thread_cpu_secs();
        let start = Instant::now();
        f();
        let w = start.elapsed().as_secs_f64();
        wall.push(w);
        cpu.push(match (c0, thread_cpu_secs()) {
            (Some(a), Some(b)) => b - a,
            _ => w,
        });
    }
    (median(&mut cpu), median(&mut wall))
}

/// Median wall time of `repeats` timings of `f`, in seconds (one untimed warm-up call first).
pub fn median_time<F: FnMut()>(repeats: usize, f: F) -> f64 {
    median_times(repeats, f).1
}

/// Median of a slice (reorders it); NaN for an empty slice.
pub fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mid = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    *m
}
