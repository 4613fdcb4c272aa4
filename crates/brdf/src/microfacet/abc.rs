//! The ABC distribution of Löw et al. 2012 ("BRDF models for accurate and efficient rendering
//! of glossy surfaces", ACM TOG 31(1), eq. 15; `docs/models/low_microfacet.md`):
//! D = (1 + B(1 − cos θh))^(−C), Church's ABC spectral density with f² = 1 − cos θh.
//!
//! D is **not** normalised (A of the model absorbs the scale), so `projected_area` returns the
//! closed form ∫ D cos θh dωh = (2π/B²)[(1 + B)I₀ − I₁] of `docs/models/low_microfacet.md`, written
//! in exprel form so that C = 1 and C = 2 are not special.
//!
//! Notation used below: x = 1 − cos θh ∈ [0, 1] (dω = dx dφ), w = Bx, and
//! g1(w) = ∫₀ʷ (1 + t)^(−C) dt, g2(w) = ∫₀ʷ (w − t)(1 + t)^(−C) dt, so that
//! ∫ D dω = 2π g1(B)/B and ∫ D cos θh dω = 2π g2(B)/B².

use super::logit_map::{logistic, LogitHermite};
use super::Distribution;
use std::f64::consts::PI;
use std::sync::OnceLock;

/// expm1(δ)/δ, continuous through δ = 0 (the C → 1 and C → 2 limits of the closed forms).
#[inline]
pub fn exprel(delta: f64) -> f64 {
    if delta == 0.0 {
        1.0
    } else {
        delta.exp_m1() / delta
    }
}

#[derive(Clone, Debug)]
pub struct Abc {
    /// Lobe width B (half maximum at 1 − cos θh ≈ 1/B when C = 1).
    pub b: f64,
    /// Tail exponent C.
    pub c: f64,
    /// log1p(B).
    log1p_b: f64,
    /// g2(B): the projected area is 2π g2(B)/B².
    g2_b: f64,
    /// The quadrature's ring map ([`Distribution::ring_map`]): the odds r = x/(1 − x) of the
    /// exact sampler at the logits of [`RING_GRID`] and their interpolant, built on first use
    /// (a table's row places every ring of every texel with it). In these two variables the
    /// CDF is linear at both ends (u ∝ x near 0, 1 − u ∝ (1 − x)² near 1).
    ring_grid: OnceLock<LogitHermite>,
}

/// The ring map's knots: logit(u) from −36 to 20 in steps of ⅛ (u from 2.3e-16 to
/// 1 − 2.1e-9, where the rings' tail grading stops; beyond, the map's linear continuation).
/// Each knot is one exact sample: cheap next to the rings of a table's row.
const RING_GRID: (f64, f64, usize) = (-36.0, 0.125, 449);

impl Abc {
    pub fn new(b: f64, c: f64) -> Self {
        let mut abc = Abc {
            b,
            c,
            log1p_b: b.ln_1p(),
            g2_b: 0.0,
            ring_grid: OnceLock::new(),
        };
        abc.g2_b = abc.g2(b);
        abc
    }

    /// D as a function of x = 1 − cos θh (the form models use: x from H's components).
    #[inline]
    pub fn d_of_one_minus_cos(&self, one_minus_cos: f64) -> f64 {
        let e = -self.c * (self.b * one_minus_cos).ln_1p();
        if e < -745.0 {
            0.0
        } else {
            e.exp()
        }
    }

    /// g1(w) = ((1 + w)^(1−C) − 1)/(1 − C) = L·exprel((1 − C)L), L = log1p(w); no cancellation.
    #[inline]
    fn g1(&self, w: f64) -> f64 {
        let l = w.ln_1p();
        l * exprel((1.0 - self.c) * l)
    }

    /// g2(w) = (1 + w)·g1(w) − L·exprel((2 − C)L). For small w the two terms nearly cancel
    /// (relative loss ≈ 2/w), so below w = 1/4 the binomial series
    /// Σ binom(−C, n) wⁿ⁺²/((n + 1)(n + 2)) is used instead.
    fn g2(&self, w: f64) -> f64 {
        if w < 0.25 {
            self.g2_series(w)
        } else {
            let l = w.ln_1p();
            (1.0 + w) * l * exprel((1.0 - self.c) * l) - l * exprel((2.0 - self.c) * l)
        }
    }

    /// The binomial series of g2 for w < 1/4.
    fn g2_series(&self, w: f64) -> f64 {
        let mut coef = 1.0; // binom(−C, n)
        let mut pow = w * w;
        let mut sum = 0.0;
        for n in 0..400 {
            let nf = n as f64;
            let term = coef * pow / ((nf + 1.0) * (nf + 2.0));
            sum += term;
            if term.abs() <= 1e-18 * sum.abs() {
                break;
            }
            coef *= (-self.c - nf) / (nf + 1.0);
            pow *= w;
        }
        sum
    }

    /// [`Self::cdf_projected`] and its slope dP/dq at q = ln(1 + w), w = expm1(q), from q
    /// itself: L = q needs no logarithm, and exprel((1 − C)q) gives g1 and (1 + w)^(1−C)
    /// = 1 + (1 − C)q·exprel((1 − C)q) alike, so a Newton step costs three exponentials.
    fn cdf_projected_and_slope(&self, q: f64, w: f64) -> (f64, f64) {
        let e1 = exprel((1.0 - self.c) * q);
        let g1 = q * e1;
        let g2 = if w < 0.25 {
            self.g2_series(w)
        } else {
            (1.0 + w) * g1 - q * exprel((2.0 - self.c) * q)
        };
        let cdf = ((self.b - w) * g1 + g2) / self.g2_b;
        // dP/dq = (B − w)(1 + w)^(1−C)/g2(B)
        let power = 1.0 + (1.0 - self.c) * q * e1;
        (cdf, (self.b - w).max(0.0) * power / self.g2_b)
    }

    /// ∫ D dωh over the upper hemisphere (no cosine): 2π·L·exprel((1 − C)L)/B.
    pub fn solid_angle_integral(&self) -> f64 {
        2.0 * PI * self.g1(self.b) / self.b
    }

    /// Closed-form inverse CDF of the density ∝ D over solid angle (no cosine):
    /// u ↦ 1 − cos θh = expm1(L·log1p(u·expm1(δ))/δ)/B, δ = (1 − C)L (limit expm1(uL)/B).
    pub fn sample_solid_angle(&self, u: f64) -> f64 {
        let l = self.log1p_b;
        let delta = (1.0 - self.c) * l;
        let log_y = if delta == 0.0 {
            u * l
        } else {
            l * (u * delta.exp_m1()).ln_1p() / delta
        };
        (log_y.exp_m1() / self.b).clamp(0.0, 1.0)
    }

    /// The CDF of the density ∝ D cos θh at w = B(1 − cos θh):
    /// P(w) = [(B − w)·g1(w) + g2(w)]/g2(B) (both terms ≥ 0, so no cancellation).
    fn cdf_projected(&self, w: f64) -> f64 {
        ((self.b - w) * self.g1(w) + self.g2(w)) / self.g2_b
    }

    /// Inverse of [`Self::cdf_projected`] in x = 1 − cos θh. There is no closed form (the CDF
    /// mixes two powers of 1 + w), so this is a bracketed Newton iteration in q = ln(1 + w),
    /// started from the closed-form solid-angle inverse, with bisection whenever Newton leaves
    /// the bracket.
    pub fn sample_projected_one_minus_cos(&self, u: f64) -> f64 {
        if u <= 0.0 {
            return 0.0;
        }
        if u >= 1.0 {
            return 1.0;
        }
        let (mut lo, mut hi) = (0.0, self.log1p_b);
        let mut q = (self.b * self.sample_solid_angle(u)).ln_1p().clamp(lo, hi);
        for _ in 0..200 {
            let w = q.exp_m1();
            let (cdf, slope) = self.cdf_projected_and_slope(q, w);
            let r = cdf - u;
            if r > 0.0 {
                hi = q;
            } else {
                lo = q;
            }
            let mut next = q - r / slope;
            let newton = next > lo && next < hi;
            if !newton {
                next = 0.5 * (lo + hi);
            }
            let step = (next - q).abs();
            q = next;
            // Newton's error after a step is of the order of the step squared: once a Newton
            // step is below 1e-8 of q, q is good to about 1e-16 and another step (five
            // transcendental calls) would not change it. A bisection step says nothing of
            // the sort.
            let tolerance = if newton { 1e-8 } else { 1e-15 };
            if step <= tolerance * q.max(1e-300) || hi - lo <= 1e-16 * hi {
                break;
            }
        }
        (q.exp_m1() / self.b).clamp(0.0, 1.0)
    }
}

impl Abc {
    /// The exact odds r = x/(1 − x) and dr/dy at the knots, and their interpolant.
    fn ring_grid(&self) -> &LogitHermite {
        self.ring_grid.get_or_init(|| {
            let (y0, dy, n) = RING_GRID;
            LogitHermite::new(
                y0,
                dy,
                (0..n).map(|k| {
                    let y = y0 + dy * k as f64;
                    let (u, one_minus_u) = (logistic(y), logistic(-y));
                    let x = self.sample_projected_one_minus_cos(u);
                    let w = self.b * x;
                    let q = w.ln_1p();
                    // dP/dx = dP/dq · B/(1 + w); dr/dx = 1/(1 − x)²; du/dy = u(1 − u).
                    let dp_dx = self.cdf_projected_and_slope(q, w).1 * self.b / (1.0 + w);
                    let cos = 1.0 - x;
                    (x / cos, u * one_minus_u / (dp_dx * cos * cos))
                }),
            )
        })
    }
}

impl Distribution for Abc {
    /// D from tan²θh through 1 − cos θh = t/(√(1 + t)(1 + √(1 + t))), which does not cancel.
    #[inline]
    fn d(&self, tan2_theta_h: f64) -> f64 {
        if !tan2_theta_h.is_finite() {
            return self.d_of_one_minus_cos(1.0);
        }
        let s = (1.0 + tan2_theta_h).sqrt();
        self.d_of_one_minus_cos(tan2_theta_h / (s * (1.0 + s)))
    }

    /// ∫ D cos θh dωh = 2π g2(B)/B² (the closed form of `docs/models/low_microfacet.md`).
    fn projected_area(&self) -> f64 {
        2.0 * PI * self.g2_b / (self.b * self.b)
    }

    /// The inverse CDF of D cos θh/projected_area: tan²θh = x(2 − x)/(1 − x)², x = 1 − cos θh.
    /// P(w) at w = B(1 − cos θh), 1 − cos θh from tan²θh without cancellation.
    fn cdf_tan2(&self, tan2_theta_h: f64) -> Option<f64> {
        if !tan2_theta_h.is_finite() {
            return Some(1.0);
        }
        let s = (1.0 + tan2_theta_h).sqrt();
        let x = tan2_theta_h / (s * (1.0 + s));
        Some(self.cdf_projected(self.b * x).clamp(0.0, 1.0))
    }

    fn sample_tan2(&self, u: f64) -> f64 {
        let x = self.sample_projected_one_minus_cos(u);
        let cos = 1.0 - x;
        if cos <= 0.0 {
            return f64::INFINITY;
        }
        x * (2.0 - x) / (cos * cos)
    }

    /// The interpolated odds r: tan²θh = r(r + 2), d tan²θh/dr = 2(1 + r).
    fn ring_map(&self, u: f64) -> Option<(f64, f64)> {
        let (r, dr_du) = self.ring_grid().ring_map(u)?;
        Some((r * (r + 2.0), 2.0 * (1.0 + r) * dr_du))
    }

    /// r = √(1 + tan²θh) − 1, formed without cancelling (∞ at the horizon).
    fn ring_map_inverse(&self, tan2_theta_h: f64) -> Option<f64> {
        let r = if tan2_theta_h.is_finite() {
            tan2_theta_h / (1.0 + (1.0 + tan2_theta_h).sqrt())
        } else {
            f64::INFINITY
        };
        self.ring_grid().ring_map_inverse(r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The quadrature's ring map (the interpolated odds, [`Distribution::ring_map`]) is an
    /// exact change of variables: D cos θh integrates through it to the closed-form projected
    /// area (`docs/models/low_microfacet.md`), to 1e-12 relative, over panels that are the
    /// grid's cells (a cubic on each) and the linear continuation beyond. And it stays close
    /// to the exact sampler, which keeps the integrand the rules see flat.
    #[test]
    fn ring_map_is_a_change_of_variables_close_to_the_sampler() {
        use crate::microfacet::logit_map::ring_map_integral;
        let mut worst_gap = 0.0f64;
        for b in [0.2, 10.0, 3.4e4, 1e7] {
            for c in [0.05, 0.7, 1.0, 2.5] {
                let abc = Abc::new(b, c);
                let (y0, dy, _) = RING_GRID;
                // The grid's cells from 24 below its first knot to y = 60 (1 − u = 1e-26; its
                // linear continuation beyond the last knot).
                let total = ring_map_integral(&abc, y0 - 24.0, dy, (120.0 / dy) as usize);
                let area = abc.projected_area();
                assert!(
                    (total / area - 1.0).abs() < 1e-12,
                    "B={b} C={c}: {total} against {area}"
                );
                for k in 1..64 {
                    let u = k as f64 / 64.0;
                    let exact = abc.sample_tan2(u);
                    let mapped = abc.ring_map(u).expect("monotone map").0;
                    worst_gap = worst_gap.max((mapped / exact - 1.0).abs());
                }
            }
        }
        eprintln!("worst relative gap of the map to the sampler: {worst_gap:e}");
        assert!(worst_gap < 1e-3, "{worst_gap:e}");
    }

    /// The sampler's Newton iteration stops early (a step below 1e-8 of q): its answers are
    /// still those of plain bisection on the closed-form CDF (an independent inversion, run to
    /// the last bit) within 1e-12 relative, over lobes from broad to the sharpest LUT rows
    /// and tails from light to heavy.
    #[test]
    fn sampler_matches_bisection_on_the_cdf() {
        for b in [0.2, 10.0, 3.4e4, 1e7] {
            for c in [0.05, 0.7, 1.0, 2.5] {
                let abc = Abc::new(b, c);
                for k in 1..64 {
                    let u = k as f64 / 64.0;
                    let (mut lo, mut hi) = (0.0f64, abc.log1p_b);
                    for _ in 0..2000 {
                        let mid = 0.5 * (lo + hi);
                        if mid <= lo || mid >= hi {
                            break;
                        }
                        if abc.cdf_projected(mid.exp_m1()) > u {
                            hi = mid;
                        } else {
                            lo = mid;
                        }
                    }
                    let want = (0.5 * (lo + hi)).exp_m1() / b;
                    let got = abc.sample_projected_one_minus_cos(u);
                    assert!(
                        (got - want).abs() <= 1e-12 * want,
                        "B={b} C={c} u={u}: {got:e} against {want:e}"
                    );
                }
            }
        }
    }
}
