//! Helpers shared by the integration tests (`mod common;`): construction, component
//! selection, directions, the extreme direction pairs of `docs/models/README.md` §5, the
//! fast-versus-reference sweep and an independent Gauss–Legendre rule for reference integrals.
#![allow(dead_code)]

use brdf::evaluate::above_horizon;
use brdf::geometry::from_angles;
use brdf::{eval_pair, Brdf, Component, Components, ParamInput};
use glam::DVec3;
use proptest::prelude::*;

pub fn num(x: f64) -> ParamInput {
    ParamInput::Number(x)
}

pub fn rgb(r: f64, g: f64, b: f64) -> ParamInput {
    ParamInput::Array(vec![r, g, b])
}

pub fn name(s: &str) -> ParamInput {
    ParamInput::Name(s.to_string())
}

/// Prepares a registered model; parameters must be valid.
pub fn make(model: &str, params: &[(&str, ParamInput)]) -> Box<dyn Brdf> {
    let m = brdf::models::find(model).expect("model registered");
    match brdf::prepare(m, params.iter().map(|(k, v)| (*k, v))) {
        Ok(b) => b,
        Err(e) => panic!("parameters refused: {e:?}"),
    }
}

/// Direction from (θ, φ) in degrees.
pub fn deg(theta: f64, phi: f64) -> DVec3 {
    from_angles(theta.to_radians(), phi.to_radians())
}

pub fn specular() -> Components {
    Components::of(&[Component::Specular])
}

pub fn diffuse() -> Components {
    Components::of(&[Component::Diffuse])
}

pub fn all() -> Components {
    Components::of(&[Component::Diffuse, Component::Specular])
}

/// Channel 0 of f(wi, wo) with the driver's rules applied.
pub fn f0(b: &dyn Brdf, wi: DVec3, wo: DVec3, comps: Components) -> f64 {
    eval_pair(b, wi, wo, comps)[0]
}

pub fn assert_rel(actual: f64, expected: f64, tol: f64, what: &str) {
    let err = ((actual - expected) / expected).abs();
    assert!(
        err <= tol,
        "{what}: got {actual:.17e}, expected {expected:.17e}, rel. error {err:.3e} > {tol:.0e}"
    );
}

/// The fast path for one pair, with the driver's horizon rule and floor.
pub fn fast_pair(b: &dyn Brdf, wi: DVec3, wo: DVec3, comps: Components) -> [f32; 3] {
    let fast = b.fast().expect("model has a fast path");
    match above_horizon(wi, wo) {
        Some((a, c)) => {
            let mut out = [[0.0f32; 3]];
            fast.eval_batch_f32(&[a], &[c], comps, &mut out);
            out[0]
        }
        None => [0.0; 3],
    }
}

pub fn assert_finite_nonneg(v: &[f64], what: &str) {
    for x in v {
        assert!(x.is_finite() && *x >= 0.0, "{what}: value {x}");
    }
}

pub fn assert_finite_nonneg_f32(v: &[f32], what: &str) {
    for x in v {
        assert!(x.is_finite() && *x >= 0.0, "{what}: fast value {x}");
    }
}

/// Exactly on the horizon (z = 0; `deg(90.0, φ)` has z = 6e-17).
pub fn horizon(phi: f64) -> DVec3 {
    let (s, c) = phi.to_radians().sin_cos();
    DVec3::new(c, s, 0.0)
}

/// 90° − 1e-9 rad: cos θ = 1e-9, below the cosine floor, so the driver raises it to 1e-6.
pub const AT_FLOOR_DEG: f64 = 90.0 - 1e-9 * 180.0 / std::f64::consts::PI;

/// The extreme direction pairs of `docs/models/README.md` §5, "Properties every model is tested
/// for", as (label, wi, wo, expected to be exactly 0).
pub fn extreme_pairs() -> Vec<(String, DVec3, DVec3, bool)> {
    let mut v = Vec::new();
    for phi in [0.0, 37.0, 90.0, 180.0] {
        v.push((
            format!("grazing wi, phi {phi}"),
            deg(89.9999, phi),
            deg(30.0, 180.0),
            false,
        ));
        v.push((
            format!("grazing wo, phi {phi}"),
            deg(30.0, 0.0),
            deg(89.9999, phi),
            false,
        ));
        v.push((
            format!("floor wi, phi {phi}"),
            deg(AT_FLOOR_DEG, phi),
            deg(45.0, 180.0),
            false,
        ));
        v.push((
            format!("90 deg wi, phi {phi}"),
            horizon(phi),
            deg(30.0, 0.0),
            true,
        ));
        v.push((
            format!("90 deg wo, phi {phi}"),
            deg(30.0, 0.0),
            horizon(phi),
            true,
        ));
        v.push((
            format!("90 deg both, phi {phi}"),
            horizon(phi),
            horizon(phi + 180.0),
            true,
        ));
        v.push((
            format!("below wi, phi {phi}"),
            deg(120.0, phi),
            deg(30.0, 0.0),
            true,
        ));
        v.push((
            format!("below wo, phi {phi}"),
            deg(30.0, 0.0),
            deg(95.0, phi),
            true,
        ));
        // Both grazing in opposite azimuths: H nearly tangent (Hz tiny).
        v.push((
            format!("opposite grazing, phi {phi}"),
            deg(89.9999, phi),
            deg(89.9999, phi + 180.0),
            false,
        ));
        v.push((
            format!("opposite at floor, phi {phi}"),
            deg(AT_FLOOR_DEG, phi),
            deg(AT_FLOOR_DEG, phi + 180.0),
            false,
        ));
        // Both grazing, same azimuth (wi = wo at the horizon) and mirror at the horizon.
        v.push((
            format!("grazing wi = wo, phi {phi}"),
            deg(89.9999, phi),
            deg(89.9999, phi),
            false,
        ));
        v.push((
            format!("grazing mirror, phi {phi}"),
            deg(89.9999, phi),
            deg(89.9999, phi + 180.0 - 1e-4),
            false,
        ));
        v.push((
            format!("floor mirror, phi {phi}"),
            deg(AT_FLOOR_DEG, phi),
            deg(AT_FLOOR_DEG, phi + 180.0 - 1e-7),
            false,
        ));
        for theta in [0.0, 1e-4, 30.0, 60.0, 89.0] {
            v.push((
                format!("wi = wo, theta {theta} phi {phi}"),
                deg(theta, phi),
                deg(theta, phi),
                false,
            ));
            v.push((
                format!("mirror, theta {theta} phi {phi}"),
                deg(theta, phi),
                deg(theta, phi + 180.0),
                false,
            ));
        }
    }
    v.push(("normal pair".into(), DVec3::Z, DVec3::Z, false));
    v.push(("below both".into(), deg(100.0, 0.0), deg(170.0, 0.0), true));
    v.push(("antipodal in plane".into(), DVec3::X, -DVec3::X, true));
    v
}

/// Every extreme pair: finite, ≥ 0 (both precisions), exact 0 at or below the horizon.
pub fn check_extremes(b: &dyn Brdf, label: &str) {
    for (what, wi, wo, zero) in extreme_pairs() {
        for comps in [specular(), diffuse(), all()] {
            let v = eval_pair(b, wi, wo, comps);
            assert_finite_nonneg(&v, &format!("{label}, {what}"));
            let fv = fast_pair(b, wi, wo, comps);
            assert_finite_nonneg_f32(&fv, &format!("{label}, {what}"));
            if zero {
                assert_eq!(v, [0.0; 3], "{label}, {what}: must be 0");
                assert_eq!(fv, [0.0; 3], "{label}, {what}: fast must be 0");
            }
        }
    }
}

/// Continuity between 89.9999° and the floor: the step from 89.9999° to the floor is no
/// larger than twice the model's own variation between 89.999° and 89.9999° (1/cos growth
/// gives a ratio of 0.83, smooth limits give ~0.05), plus 1e-5 relative: the floor leaves
/// x and y alone, so |w|² = 1 + 1e-12 there, which shifts component forms such as
/// d = |R(wi) − wo|²/2 by ~5e-13 (a relative 1e-6 when the lobe's c is itself ~cos θi).
pub fn check_floor_continuity(b: &dyn Brdf, label: &str, wo: DVec3, phi_i: f64) {
    for comps in [specular(), all()] {
        let a = f0(b, deg(89.999, phi_i), wo, comps);
        let m = f0(b, deg(89.9999, phi_i), wo, comps);
        let z = f0(b, deg(AT_FLOOR_DEG, phi_i), wo, comps);
        let own = (m - a).abs();
        let jump = (z - m).abs();
        assert!(
            jump <= 2.0 * own + 1e-5 * m.abs() + 1e-300,
            "{label}: jump {jump:e} at the floor against variation {own:e} (values {a:e}, {m:e}, {z:e})"
        );
    }
}

/// The cosine-weighted value f·cos θi → 0 as θi → 90° (wo fixed above the horizon).
pub fn check_cosine_weighted_vanishes(b: &dyn Brdf, label: &str, wo: DVec3, phi_i: f64) {
    let fc = |theta: f64| f0(b, deg(theta, phi_i), wo, all()) * theta.to_radians().cos();
    let peak = (0..90).map(|t| fc(t as f64)).fold(0.0, f64::max);
    let graze = fc(89.9999);
    assert!(
        graze <= 1e-2 * peak,
        "{label}: f cos(theta_i) at 89.9999 deg is {graze:e}, peak {peak:e}"
    );
    let floor = fc(AT_FLOOR_DEG);
    assert!(
        floor <= graze + 1e-300,
        "{label}: f cos at the floor {floor:e} > {graze:e}"
    );
}

/// splitmix64: a small deterministic generator for the sweeps.
pub struct SplitMix(u64);

impl SplitMix {
    pub fn new(seed: u64) -> SplitMix {
        SplitMix(seed)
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
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Log-uniform in [lo, hi].
    pub fn log_uniform(&mut self, lo: f64, hi: f64) -> f64 {
        (lo.ln() + self.uniform() * (hi.ln() - lo.ln())).exp()
    }

    /// A direction uniform over the upper hemisphere in solid angle.
    pub fn hemisphere(&mut self) -> DVec3 {
        let z: f64 = self.uniform();
        let phi = 2.0 * std::f64::consts::PI * self.uniform();
        let s = (1.0 - z * z).max(0.0).sqrt();
        DVec3::new(s * phi.cos(), s * phi.sin(), z)
    }

    /// A direction at angle `delta` from `axis`, in a uniformly random azimuth about it.
    pub fn around(&mut self, axis: DVec3, delta: f64) -> DVec3 {
        let t = axis.any_orthonormal_vector();
        let u = axis.cross(t);
        let psi = 2.0 * std::f64::consts::PI * self.uniform();
        let side = t * psi.cos() + u * psi.sin();
        (axis * delta.cos() + side * delta.sin()).normalize()
    }
}

/// Mirror direction R(w) = (−wx, −wy, wz).
pub fn mirror(w: DVec3) -> DVec3 {
    DVec3::new(-w.x, -w.y, w.z)
}

/// The worst fast-versus-reference relative error over the pairs, where the reference
/// exceeds 1e-30, as (error, wi, wo, reference, fast).
#[derive(Clone, Copy, Debug)]
pub struct Worst {
    pub err: f64,
    pub wi: DVec3,
    pub wo: DVec3,
    pub reference: f64,
    pub fast: f64,
}

impl Default for Worst {
    fn default() -> Self {
        Worst {
            err: 0.0,
            wi: DVec3::Z,
            wo: DVec3::Z,
            reference: 0.0,
            fast: 0.0,
        }
    }
}

pub fn fast_vs_reference(b: &dyn Brdf, pairs: &[(DVec3, DVec3)], comps: Components) -> Worst {
    let mut worst = Worst::default();
    let mut wi = Vec::new();
    let mut wo = Vec::new();
    for (a, c) in pairs {
        if let Some((a, c)) = above_horizon(*a, *c) {
            wi.push(a);
            wo.push(c);
        }
    }
    let mut out = vec![[0.0f32; 3]; wi.len()];
    b.fast()
        .expect("model has a fast path")
        .eval_batch_f32(&wi, &wo, comps, &mut out);
    for k in 0..wi.len() {
        let r = b.eval(wi[k], wo[k], comps);
        for ch in 0..3 {
            let fv = out[k][ch] as f64;
            assert!(
                fv.is_finite() && fv >= 0.0,
                "fast value {fv} at {:?} {:?}",
                wi[k],
                wo[k]
            );
            if r[ch] > 1e-30 {
                let err = ((fv - r[ch]) / r[ch]).abs();
                if err > worst.err {
                    worst = Worst {
                        err,
                        wi: wi[k],
                        wo: wo[k],
                        reference: r[ch],
                        fast: fv,
                    };
                }
            } else {
                // Where the reference is negligible the fast value must be negligible too.
                assert!(fv <= 1e-20, "fast {fv:e} where reference {:e}", r[ch]);
            }
        }
    }
    worst
}

/// Random pairs for a lobe of angular width `width` about the mirror direction: a third
/// uniform, the rest within a few widths of the mirror (where the lobe is not negligible),
/// some of them grazing.
pub fn lobe_pairs(rng: &mut SplitMix, count: usize, width: f64) -> Vec<(DVec3, DVec3)> {
    let mut pairs = Vec::with_capacity(count);
    for k in 0..count {
        let wi = if k % 7 == 0 {
            // Grazing incidence.
            let theta = std::f64::consts::FRAC_PI_2 - rng.log_uniform(1e-7, 0.1);
            from_angles(theta, 2.0 * std::f64::consts::PI * rng.uniform())
        } else {
            rng.hemisphere()
        };
        let wo = if k % 3 == 0 {
            rng.hemisphere()
        } else {
            let delta = (width * 8.0 * rng.uniform()).min(3.0);
            rng.around(mirror(wi), delta)
        };
        pairs.push((wi, wo));
    }
    pairs
}

/// ln cos θ = ½ log1p(−sin²θ), accurate near θ = 0 where cos θ rounds near 1 (at θ = 1e-3,
/// ln(cos θ) from the rounded cosine is off by 2e-10 relative, 1e-7 in a lobe of 1e6).
pub fn ln_cos(theta: f64) -> f64 {
    let s = theta.sin();
    0.5 * (-s * s).ln_1p()
}

/// Gauss–Legendre nodes and weights on [−1, 1] by Newton on Pₙ (computed here, independently
/// of `brdf::quadrature`).
pub fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    for i in 0..n {
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, z);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * z * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            let dp = n as f64 * (z * p1 - p0) / (z * z - 1.0);
            let dz = p1 / dp;
            z -= dz;
            if dz.abs() < 1e-16 {
                let dp = {
                    let (mut p0, mut p1) = (1.0, z);
                    for k in 2..=n {
                        let p2 = ((2 * k - 1) as f64 * z * p1 - (k - 1) as f64 * p0) / k as f64;
                        p0 = p1;
                        p1 = p2;
                    }
                    n as f64 * (z * p1 - p0) / (z * z - 1.0)
                };
                x[i] = z;
                w[i] = 2.0 / ((1.0 - z * z) * dp * dp);
                break;
            }
        }
    }
    (x, w)
}

/// Polar angles above and below the horizon, with extra weight within 1e-2 rad of 90°.
pub fn theta_strategy() -> impl Strategy<Value = f64> {
    prop_oneof![
        0.0..std::f64::consts::PI,
        (1e-9f64..1e-2).prop_map(|e| std::f64::consts::FRAC_PI_2 - e),
    ]
}

/// Lobe exponents over their whole range 0..1e6, log-uniform, with both ends exactly.
pub fn exponent_strategy() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(0.0),
        Just(1e6),
        (-4.0f64..6.0).prop_map(|l| 10f64.powf(l))
    ]
}

/// Relative error of each channel, against a tolerance (for values that may be 0).
pub fn assert_rel3(got: [f64; 3], want: [f64; 3], tol: f64, what: &str) {
    for ch in 0..3 {
        let err = (got[ch] - want[ch]).abs() / want[ch].abs().max(1e-300);
        assert!(
            err <= tol,
            "{what} channel {ch}: got {:.15e}, want {:.15e}, rel err {err:.2e}",
            got[ch],
            want[ch]
        );
    }
}

pub fn finite_nonneg(v: [f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite() && *x >= 0.0)
}

/// One published fit of the Löw models: (ρd, A, B, C, η).
pub struct Fit {
    pub rho_d: [f64; 3],
    pub a: [f64; 3],
    pub b: f64,
    pub c: f64,
    pub eta: f64,
}

impl Fit {
    /// The fit's parameters plus the model's option parameter.
    pub fn params(
        &self,
        option_param: &'static str,
        option: &str,
    ) -> Vec<(&'static str, ParamInput)> {
        let rgb3 = |x: [f64; 3]| ParamInput::Array(x.to_vec());
        vec![
            ("rho_d", rgb3(self.rho_d)),
            ("a", rgb3(self.a)),
            ("b", num(self.b)),
            ("c", num(self.c)),
            ("eta", num(self.eta)),
            (option_param, name(option)),
        ]
    }
}

/// The per-pair properties of the proptests: both precisions finite and ≥ 0, exactly 0 at or
/// below the horizon, and f(wi, wo) = f(wo, wi) to 1e-12 relative wherever the prepared BRDF
/// claims reciprocity (`must_be_reciprocal`: it has to claim it).
pub fn check_pair(
    b: &dyn Brdf,
    wi: DVec3,
    wo: DVec3,
    must_be_reciprocal: bool,
) -> Result<(), TestCaseError> {
    let f = eval_pair(b, wi, wo, all());
    let fast = fast_pair(b, wi, wo, all());
    for ch in 0..3 {
        prop_assert!(f[ch].is_finite() && f[ch] >= 0.0, "{:?}", f);
        prop_assert!(fast[ch].is_finite() && fast[ch] >= 0.0, "{:?}", fast);
    }
    if wi.z <= 0.0 || wo.z <= 0.0 {
        prop_assert_eq!(f, [0.0; 3]);
    }
    if must_be_reciprocal {
        prop_assert!(b.reciprocal());
    }
    if b.reciprocal() {
        let g = eval_pair(b, wo, wi, all());
        for ch in 0..3 {
            prop_assert!(
                (f[ch] - g[ch]).abs() <= 1e-12 * f[ch].abs(),
                "{:?} {:?}",
                f,
                g
            );
        }
    }
    Ok(())
}
