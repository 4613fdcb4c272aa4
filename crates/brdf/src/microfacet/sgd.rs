//! The Shifted Gamma Distribution of microfacet normals (M. M. Bagher, C. Soler, N. Holzschuch,
//! "Accurate fitting of measured reflectances using a Shifted Gamma micro-facet distribution",
//! CGF 31(4), 2012; `docs/models/bagher_sgd.md`, "Formula"):
//!
//! ```text
//! D = K e^(−t) / (π t^p cos⁴θh),  t = α + tan²θh/α,  K = 1/(α Γ(1 − p, α)),
//! ```
//!
//! normalised so that ∫ D cos θh dω = 1. Its slope density is P22(u) = D cos⁴θh with u = tan²θh.

use super::logit_map::{logistic, logit, LogitHermite};
use super::{gauss_legendre, Distribution};
use crate::models::{f32_lobe_unbias, F32_LOBE_BIAS};
use crate::special::f32_math;
use crate::special::gamma::{ln_upper_gamma, upper_gamma, x_pow_s_exp_minus_x};
use std::f64::consts::PI;
use std::sync::OnceLock;

/// Above this t, e^(−t) beats every polynomial factor of D (`docs/models/bagher_sgd.md`, "D in
/// logs").
pub const T_MAX: f64 = 800.0;

#[derive(Clone, Debug)]
pub struct Sgd {
    pub alpha: f64,
    pub p: f64,
    /// s = 1 − p, the order of the incomplete gamma function.
    s: f64,
    /// Γ(1 − p, α).
    gamma_s_alpha: f64,
    /// ln K.
    ln_k: f64,
    /// ln(K/π), the constant of ln D and ln P22.
    ln_k_over_pi: f64,
    /// The exact w at the logits of [`SAMPLE_GRID`] and their interpolant, built on the first
    /// sample: a table's row samples its distribution at every ring of every texel. The
    /// interpolant starts the exact sampler's Newton iteration inside the grid cell's bracket,
    /// and is the map the quadrature places its rings with ([`Distribution::ring_map`]).
    sample_grid: OnceLock<LogitHermite>,
}

/// The sampler's grid: logit(u) = ln(u/(1 − u)) from −36 to 24 in steps of ¼ (u from 2.3e-16
/// to 1 − 3.8e-11, past the rings' tail grading at 1 − 1e-9; closer to 1, u itself is too
/// coarse for knots a quarter apart, and the map continues linearly).
const SAMPLE_GRID: (f64, f64, usize) = (-36.0, 0.25, 241);

impl Sgd {
    /// α > 0 (α ∈ [1e-6, 2] in the catalogue), p ∈ [0, 1.99].
    pub fn new(alpha: f64, p: f64) -> Self {
        let s = 1.0 - p;
        let gamma_s_alpha = upper_gamma(s, alpha);
        let ln_k = -(alpha.ln() + gamma_s_alpha.ln());
        Sgd {
            alpha,
            p,
            s,
            gamma_s_alpha,
            ln_k,
            ln_k_over_pi: ln_k - PI.ln(),
            sample_grid: OnceLock::new(),
        }
    }

    /// K = 1/(α Γ(1 − p, α)).
    pub fn k(&self) -> f64 {
        self.ln_k.exp()
    }

    pub fn ln_k(&self) -> f64 {
        self.ln_k
    }

    /// ln(K/π).
    pub fn ln_k_over_pi(&self) -> f64 {
        self.ln_k_over_pi
    }

    /// The CDF of D cos θh in tan²θh: 1 − Γ(1 − p, t)/Γ(1 − p, α).
    pub fn cdf(&self, tan2_theta_h: f64) -> f64 {
        (self.lower_part(tan2_theta_h / self.alpha) / self.gamma_s_alpha).clamp(0.0, 1.0)
    }

    /// ∫_α^(α+w) t^(s−1) e^(−t) dt = Γ(s, α) − Γ(s, α + w), formed without cancelling when it
    /// is small against Γ(s, α).
    fn lower_part(&self, w: f64) -> f64 {
        let (s, a) = (self.s, self.alpha);
        if w <= 0.0 {
            return 0.0;
        }
        let b = a + w;
        if b <= 1.5 {
            // Term-wise difference of the small-x series: Σₙ (−1)ⁿ/n! ∫_a^b t^(n+s−1) dt, each
            // integral a^(n+s)·expm1((n+s) ln(1 + w/a))/(n+s).
            // a^(n+s) and expm1((n+s)·l) by recurrences, not two library calls per term:
            // a^(n+s+1) = a·a^(n+s), and with r = w/a = expm1(l),
            // expm1(y + l) = expm1(y)(1 + r) + r, whose terms are all positive from n = 1
            // (n + s > 0), so it adds a rounding per term and cancels nothing.
            let l = (w / a).ln_1p();
            let r = w / a;
            let mut a_pow = (s * a.ln()).exp();
            let mut em1 = (s * l).exp_m1();
            let mut sum = 0.0;
            let mut fact = 1.0;
            for n in 0..200 {
                let e = n as f64 + s;
                if n == 1 {
                    // s may be near −1: the first positive exponent directly.
                    em1 = (e * l).exp_m1();
                }
                let integral = if em1 == 0.0 || e == 0.0 {
                    a_pow * l
                } else {
                    a_pow * em1 / e
                };
                a_pow *= a;
                em1 = em1 * (1.0 + r) + r;
                let term = integral / fact;
                let add = if n % 2 == 0 { term } else { -term };
                sum += add;
                if n > 0 && term.abs() < 1e-17 * sum.abs() {
                    break;
                }
                fact *= (n + 1) as f64;
            }
            sum
        } else if w <= 1.0 {
            // a > 0.5 here: the integrand is smooth over [a, b].
            gauss_legendre::integrate_width(a, w, |t| x_pow_s_exp_minus_x(s - 1.0, t))
        } else {
            self.gamma_s_alpha - upper_gamma(s, b)
        }
    }

    /// The knots' exact w and dw/dy and their interpolant ([`Self::sample_grid`]).
    fn grid(&self) -> &LogitHermite {
        self.sample_grid.get_or_init(|| {
            let (y0, dy, n) = SAMPLE_GRID;
            LogitHermite::new(
                y0,
                dy,
                (0..n).scan(None, |previous: &mut Option<(f64, f64)>, k| {
                    let u = logistic(y0 + dy * k as f64);
                    // From the previous knot: above its w, starting on its tangent in ln w.
                    let from = previous.map(|(w, slope)| Start::Above {
                        lo: w,
                        start: w * (dy * slope / w).exp(),
                    });
                    let w = self.solve_w_from(u, from.unwrap_or(Start::Search));
                    // dw/dy = u(1 − u)/p(w), p the density of w.
                    let density =
                        x_pow_s_exp_minus_x(self.s - 1.0, self.alpha + w) / self.gamma_s_alpha;
                    let knot = (w, u * (1.0 - u) / density);
                    *previous = Some(knot);
                    Some(knot)
                }),
            )
        })
    }

    /// The solution w = t − α of CDF = u: safeguarded Newton iteration from the grid's
    /// interpolant, inside the bracket of the grid cell that holds u (widened by 1e-9 relative
    /// against the grid's own rounding), or from a search outside the grid.
    fn solve_w(&self, u: f64) -> f64 {
        let y = logit(u);
        let grid = self.grid();
        if let Some((lo, hi)) = grid.bracket(y) {
            let start = grid.ln_w(y).0.exp();
            let (lo, hi) = (lo * (1.0 - 1e-9), hi * (1.0 + 1e-9));
            let start = if start > lo && start < hi {
                start
            } else {
                0.5 * (lo + hi)
            };
            return self.solve_w_from(u, Start::Bracket { lo, hi, start });
        }
        self.solve_w_from(u, Start::Search)
    }

    /// [`Self::solve_w`] from a bracket and a start, from a lower bound and a start, or from a
    /// search.
    fn solve_w_from(&self, u: f64, from: Start) -> f64 {
        let (s, a) = (self.s, self.alpha);
        let ln_g_a = self.gamma_s_alpha.ln();
        let ln_tail_target = (-u).ln_1p();
        // Decreasing residual r(w) and its derivative: for u ≤ ½ in the lower part (relative
        // accuracy where the CDF is small), above in logs of the tail (where 1 − CDF is small).
        let residual = |w: f64| -> (f64, f64) {
            let density = x_pow_s_exp_minus_x(s - 1.0, a + w) / self.gamma_s_alpha;
            if u <= 0.5 {
                (u - self.lower_part(w) / self.gamma_s_alpha, -density)
            } else {
                let ln_tail = ln_upper_gamma(s, a + w) - ln_g_a;
                (ln_tail - ln_tail_target, -density / ln_tail.exp())
            }
        };
        // The root is above `lo`: double from `hi` until the residual changes sign.
        let search = |mut lo: f64, mut hi: f64| {
            while residual(hi).0 > 0.0 && hi < 1e4 {
                lo = hi;
                hi *= 2.0;
            }
            (lo, hi)
        };
        let (mut lo, mut hi, mut w) = match from {
            Start::Bracket { lo, hi, start } => (lo, hi, start),
            Start::Above { lo, start } => {
                let (lo, hi) = search(lo, (2.0 * start).max(lo * 2.0));
                let inside = start > lo && start < hi;
                (lo, hi, if inside { start } else { 0.5 * (lo + hi) })
            }
            Start::Search => {
                let (lo, hi) = search(0.0, a.max(1.0));
                (lo, hi, 0.5 * (lo + hi))
            }
        };
        for _ in 0..200 {
            let (r, dr) = residual(w);
            if r == 0.0 {
                return w;
            }
            if r > 0.0 {
                lo = w;
            } else {
                hi = w;
            }
            let newton = w - r / dr;
            let is_newton = newton.is_finite() && newton > lo && newton < hi;
            let next = if is_newton { newton } else { 0.5 * (lo + hi) };
            // Newton converges quadratically: after a step of 1e-8 relative the error is of
            // order its square, below the 1e-15 asked for, so no further residual is needed.
            let step = (next - w).abs();
            let done = if is_newton { 1e-8 } else { 1e-15 };
            if step <= done * next.abs() || hi - lo <= 1e-15 * hi {
                return next;
            }
            w = next;
        }
        w
    }
}

/// Where [`Sgd::solve_w_from`] starts.
#[derive(Clone, Copy, Debug)]
enum Start {
    /// The root is in [lo, hi]; Newton starts at `start`.
    Bracket { lo: f64, hi: f64, start: f64 },
    /// The root is above `lo` (found by doubling); Newton starts at `start` if inside.
    Above { lo: f64, start: f64 },
    /// From [0, max(α, 1)], doubling.
    Search,
}

impl Distribution for Sgd {
    /// D from ln D = ln K − ln π − t − p ln t + 2 ln(1 + tan²θh), 0 once t > 800.
    #[inline]
    fn d(&self, tan2_theta_h: f64) -> f64 {
        let t = self.alpha + tan2_theta_h / self.alpha;
        if t > T_MAX {
            return 0.0;
        }
        (self.ln_k_over_pi - t - self.p * t.ln() + 2.0 * tan2_theta_h.ln_1p()).exp()
    }

    /// Solves Γ(1 − p, t) = (1 − u) Γ(1 − p, α) for t and returns α(t − α).
    fn cdf_tan2(&self, tan2_theta_h: f64) -> Option<f64> {
        Some(self.cdf(tan2_theta_h))
    }

    fn sample_tan2(&self, u: f64) -> f64 {
        if u <= 0.0 {
            return 0.0;
        }
        if u >= 1.0 {
            return f64::INFINITY;
        }
        self.alpha * self.solve_w(u)
    }

    /// The grid's interpolant: no incomplete gamma function per ring.
    fn ring_map(&self, u: f64) -> Option<(f64, f64)> {
        let (w, dw_du) = self.grid().ring_map(u)?;
        Some((self.alpha * w, self.alpha * dw_du))
    }

    fn ring_map_inverse(&self, tan2_theta_h: f64) -> Option<f64> {
        self.grid().ring_map_inverse(tan2_theta_h / self.alpha)
    }
}

/// Below this (unbiased) exponent the f32 D is 0 (`docs/models/README.md` §3, rule 3).
const EXP_MIN_F32: f32 = -104.0;

/// The f32 form of [`Sgd`] (`fast` paths): D·e^bias from ln D + bias =
/// ln(K/π) + bias − t − p ln t + 2 ln(1 + tan²θh), with t = α + tan²θh/α and ln(K/π) + bias − t
/// formed in f64 (t reaches 800) and split into an exact f32 head and a tail, the rest in f32.
/// The bias [`F32_LOBE_BIAS`] keeps D a normal f32 down to the 1e-30 that the other factors
/// (up to ~1e24) can still lift; a model undoes it with [`SgdF32::amplitude_scale`].
#[derive(Clone, Copy, Debug)]
pub struct SgdF32 {
    alpha: f64,
    inv_alpha: f64,
    ln_k_over_pi_biased: f64,
    p: f32,
}

impl SgdF32 {
    pub fn new(sgd: &Sgd) -> Self {
        SgdF32 {
            alpha: sgd.alpha,
            inv_alpha: 1.0 / sgd.alpha,
            ln_k_over_pi_biased: sgd.ln_k_over_pi + F32_LOBE_BIAS as f64,
            p: sgd.p as f32,
        }
    }

    /// The factor the amplitude takes: e^(−bias).
    pub fn amplitude_scale(&self) -> f64 {
        f32_lobe_unbias()
    }

    /// 2 ln(1 + tan²θh) = −ln cos⁴θh, from tan²θh rounded to f32 and 1 + tan²θh rounded (an
    /// absolute 1.2e-7 on ln D); the same for every channel, so a model forms it once per
    /// pair.
    #[inline(always)]
    pub fn ln_sec4(tan2_theta_h: f32) -> f32 {
        2.0 * f32_math::ln(1.0 + tan2_theta_h)
    }

    /// The part of D formed in f64: t = α + tan²θh/α, and ln(K/π) + bias − t (up to ~800)
    /// split into an exact f32 head and its tail. A caller may form these for a block in one
    /// f64 loop and finish D in f32 lanes ([`SgdF32::d_from_head`]).
    #[inline(always)]
    pub fn d_head(&self, tan2_theta_h: f64) -> DHead {
        let tt = self.alpha + tan2_theta_h * self.inv_alpha;
        let head64 = self.ln_k_over_pi_biased - tt;
        let head = head64 as f32;
        DHead {
            head,
            tail: (head64 - head as f64) as f32,
            t: tt as f32,
        }
    }

    /// D / [`SgdF32::amplitude_scale`] from [`SgdF32::d_head`], all in f32: 0 once t > 800
    /// (the reference's cut) or below e^−104.
    #[inline(always)]
    pub fn d_from_head(&self, h: DHead, ln_sec4: f32) -> f32 {
        let lo = h.tail - self.p * f32_math::ln(h.t) + ln_sec4;
        let hi = h.head.max(-150.0);
        if h.t <= T_MAX as f32 && hi + lo >= EXP_MIN_F32 + F32_LOBE_BIAS {
            f32_math::exp_split(hi, lo.clamp(-64.0, 64.0))
        } else {
            0.0
        }
    }

    /// D / [`SgdF32::amplitude_scale`]: [`SgdF32::d_head`] then [`SgdF32::d_from_head`].
    #[inline(always)]
    pub fn d(&self, tan2_theta_h: f64, ln_sec4: f32) -> f32 {
        self.d_from_head(self.d_head(tan2_theta_h), ln_sec4)
    }
}

/// The f64-formed part of the f32 SGD D ([`SgdF32::d_head`]), as f32s.
#[derive(Clone, Copy, Debug, Default)]
pub struct DHead {
    /// ln(K/π) + bias − t, rounded to f32.
    pub head: f32,
    /// Its rounding error.
    pub tail: f32,
    /// t rounded to f32.
    pub t: f32,
}

#[cfg(test)]
mod f32_tests {
    use super::*;

    /// The f32 D against the f64 one (the reference) for α from 1e-6 to 2, p from 0 to 1.99
    /// and tan²θh from 1e-12 to 1e6, wherever the f64 D exceeds 1e-30 and t < 799 (at the cut
    /// the two roundings of t may disagree): ≤ 4e-6 relative, the f32 terms p·ln t and
    /// 2 ln(1 + tan²θh) reaching ~30 at the largest tan²θh (1.9e-6 per ulp there).
    #[test]
    fn d_f32_matches_f64() {
        let mut worst = 0.0f64;
        for i in 0..=24 {
            let alpha = 1e-6 * (2e6f64).powf(i as f64 / 24.0);
            for p in [0.0, 0.3, 0.781093, 1.2, 1.99] {
                let sgd = Sgd::new(alpha, p);
                let fast = SgdF32::new(&sgd);
                for j in 0..=600 {
                    let t = 1e-12 * (1e18f64).powf(j as f64 / 600.0);
                    let want = sgd.d(t);
                    let got =
                        f64::from(fast.d(t, SgdF32::ln_sec4(t as f32))) * fast.amplitude_scale();
                    if want > 1e-30 && alpha + t / alpha < 799.0 {
                        worst = worst.max((got / want - 1.0).abs());
                    } else if want == 0.0 {
                        assert_eq!(got, 0.0, "α {alpha} p {p} t {t}");
                    }
                }
            }
        }
        assert!(worst < 4e-6, "worst relative error {worst:e}");
    }
}

#[cfg(test)]
mod sampler_tests {
    use super::*;

    /// ∫_α^(α+w) t^(s−1) e^(−t) dt against an independent quadrature of the integrand (30
    /// geometric panels from α, 24-point Gauss–Legendre each, summed from the start), for
    /// the small-x series (α + w ≤ 1.5, whose terms come from recurrences) and the panels
    /// above it, over fits from sharp to broad.
    #[test]
    fn lower_part_matches_a_quadrature_of_the_density() {
        let mut worst = 0.0f64;
        for (alpha, p) in [
            (3.1e-5, 1.776),
            (0.01, 0.0),
            (0.127954, 0.781093),
            (0.3, 1.0),
            (0.5, 1.99),
            (1.2, 0.2),
        ] {
            let d = Sgd::new(alpha, p);
            let s = d.s;
            for k in 1..=40 {
                let w = 2.0 * k as f64 / 40.0;
                // Panels [α + w·2^(j−30), α + w·2^(j−29)] and [α, α + w·2^(−30)].
                let mut want = 0.0;
                let mut lo = 0.0f64;
                for j in 0..=30 {
                    let hi = w * 0.5f64.powi(30 - j);
                    want += gauss_legendre::integrate(alpha + lo, alpha + hi, |t| {
                        x_pow_s_exp_minus_x(s - 1.0, t)
                    });
                    lo = hi;
                }
                let got = d.lower_part(w);
                worst = worst.max(((got - want) / want).abs());
            }
        }
        assert!(worst < 1e-13, "worst relative difference {worst:e}");
    }

    /// The quadrature's ring map (the grid's interpolant, [`Distribution::ring_map`]) is an
    /// exact change of variables: D cos θh integrates to 1 through it (K normalises D; the
    /// closed form of the model), to 1e-12, over panels that are the grid's cells (the
    /// interpolant is a cubic on each) and its continuation beyond. And it stays close to the exact inverse CDF, which is
    /// what keeps the integrand the rules see flat.
    #[test]
    fn ring_map_is_a_change_of_variables_close_to_the_sampler() {
        use crate::microfacet::logit_map::ring_map_integral;
        let mut worst_gap = 0.0f64;
        for alpha in [1e-6, 0.01, 0.3, 2.0] {
            for p in [0.0, 0.781093, 1.5, 1.99] {
                let sgd = Sgd::new(alpha, p);
                let (y0, dy, _) = SAMPLE_GRID;
                // The grid's cells from 6 below its first knot to y = 42 (its linear
                // continuation beyond the last knot).
                let total = ring_map_integral(&sgd, y0 - 6.0, dy, (84.0 / dy) as usize);
                assert!((total - 1.0).abs() < 1e-12, "α {alpha} p {p}: {total}");
                // Inside the knots: up to 1 − u = 8e-11 (the rings' tail grading stops at
                // 1e-9).
                for j in 0..=58 {
                    let u = 1.0 / (1.0 + (-(-35.0 + j as f64 + 0.25)).exp());
                    let exact = sgd.sample_tan2(u);
                    let mapped = sgd.ring_map(u).expect("monotone map").0;
                    worst_gap = worst_gap.max((mapped / exact - 1.0).abs());
                }
            }
        }
        eprintln!("worst relative gap of the map to the sampler: {worst_gap:e}");
        assert!(worst_gap < 1e-3, "{worst_gap:e}");
    }

    /// The grid-bracketed Newton sampler against plain bisection on the CDF (an independent
    /// path: `cdf` only, 200 halvings, no Newton, no grid) for α from 1e-6 to 2 and p from 0
    /// to 1.99, over u from 1e-15 to 1 − 1e-12 (inside the grid and beyond it).
    #[test]
    fn sampler_matches_bisection_on_the_cdf() {
        let mut worst = 0.0f64;
        for alpha in [1e-6, 3.1e-5, 0.01, 0.05, 0.3, 1.0, 2.0] {
            for p in [0.0, 0.5, 0.781093, 1.0, 1.5, 1.99] {
                let sgd = Sgd::new(alpha, p);
                for j in 0..=60 {
                    let y = -36.0 + 1.2 * j as f64 + 0.0137;
                    let u = 1.0 / (1.0 + (-y).exp());
                    if !(1e-15..=1.0 - 1e-12).contains(&u) {
                        continue;
                    }
                    let got = sgd.sample_tan2(u);
                    // Bisection in tan²θh on a log scale, then linear.
                    let (mut lo, mut hi) = (0.0f64, 1e300f64);
                    for _ in 0..2000 {
                        let mid = if hi > 1e3 * lo.max(1e-300) {
                            (lo.max(1e-300) * hi).sqrt()
                        } else {
                            0.5 * (lo + hi)
                        };
                        if mid <= lo || mid >= hi {
                            break;
                        }
                        if sgd.cdf(mid) < u {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                    // The CDF's own rounding (1e-16 absolute in u) limits both: compare in u,
                    // relative to the smaller of u and 1 − u, as the sampler's contract does.
                    let want = 0.5 * (lo + hi);
                    let du = (sgd.cdf(got) - sgd.cdf(want)).abs();
                    let scale = u.min(1.0 - u);
                    worst = worst.max(du / scale);
                    assert!(
                        du <= 1e-10 * scale + 3e-16,
                        "α {alpha} p {p} u {u}: sampled {got}, bisection {want}"
                    );
                }
            }
        }
        eprintln!("worst |ΔCDF|/min(u, 1 − u): {worst:e}");
    }
}
