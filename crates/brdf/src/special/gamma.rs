//! The upper incomplete gamma function Γ(s, x) = ∫ₓ^∞ u^(s−1) e^(−u) du for s ∈ [−0.999, 1] and
//! x > 0, as `docs/models/bagher_sgd.md` ("The upper incomplete gamma Γ(s, x)") prescribes:
//!
//! - (a) x ≤ 1.5, s ≥ −0.5: Temme's small-x form Γ = A(s) − B(s, x) − x^s Σ (−x)ⁿ/(n!(n + s)),
//!   with A = (Γ(1 + s) − 1)/s from the ζ-series of ln Γ(1 + s), uniform through s = 0
//!   (N. M. Temme, "The asymptotic expansion of the incomplete gamma functions", 1979; DLMF 8.7.3);
//! - (b) x > 1.5: Legendre's continued fraction (DLMF 8.9.2) by the modified Lentz method;
//! - (c) x ≤ 1.5, s < −0.5: the recurrence Γ(s, x) = (Γ(s + 1, x) − x^s e^(−x))/s (DLMF 8.8.2).

/// Euler's constant γ.
pub const EULER_GAMMA: f64 = 0.5772156649015329;

/// ζ(k) for k = 2, 3, …, 57 (Riemann zeta at the integers, rounded to double).
pub const ZETA_FROM_2: [f64; 56] = [
    1.6449340668482264,
    1.2020569031595942,
    1.0823232337111381,
    1.03692775514337,
    1.0173430619844492,
    1.008349277381923,
    1.0040773561979444,
    1.0020083928260821,
    1.000994575127818,
    1.0004941886041194,
    1.000246086553308,
    1.0001227133475785,
    1.0000612481350588,
    1.000030588236307,
    1.0000152822594086,
    1.0000076371976379,
    1.000003817293265,
    1.0000019082127165,
    1.0000009539620338,
    1.0000004769329869,
    1.0000002384505027,
    1.000000119219926,
    1.000000059608189,
    1.0000000298035034,
    1.0000000149015549,
    1.0000000074507118,
    1.000000003725334,
    1.0000000018626598,
    1.0000000009313275,
    1.0000000004656628,
    1.000000000232831,
    1.0000000001164155,
    1.0000000000582077,
    1.0000000000291038,
    1.000000000014552,
    1.000000000007276,
    1.000000000003638,
    1.000000000001819,
    1.0000000000009095,
    1.0000000000004547,
    1.0000000000002274,
    1.0000000000001137,
    1.0000000000000568,
    1.0000000000000284,
    1.0000000000000142,
    1.000000000000007,
    1.0000000000000036,
    1.0000000000000018,
    1.0000000000000009,
    1.0000000000000004,
    1.0000000000000002,
    1.0000000000000002,
    1.0,
    1.0,
    1.0,
    1.0,
];

/// Below this x the series (a)/(c) is used, above it the continued fraction (b).
const SERIES_MAX_X: f64 = 1.5;

/// ln Γ(1 + s) / s for |s| ≤ ½, from ln Γ(1 + s) = −γ s + Σ_{k≥2} (−1)^k ζ(k) s^k / k
/// (DLMF 5.7.3). Dividing the series by s term by term keeps s = 0 exact (−γ).
pub fn ln_gamma_1p_over_s(s: f64) -> f64 {
    debug_assert!(s.abs() <= 0.5 + 1e-12);
    let mut sum = 0.0;
    // s^(k−1) with the sign (−1)^k folded in: (−s)^(k−1) · (−1) = (−1)^k s^(k−1).
    let mut power = -s;
    for (i, zeta) in ZETA_FROM_2.iter().enumerate() {
        let k = (i + 2) as f64;
        let term = -power * zeta / k;
        sum += term;
        if term.abs() < 1e-18 {
            break;
        }
        power *= -s;
    }
    sum - EULER_GAMMA
}

/// expm1(y)/y, 1 at y = 0.
#[inline]
fn expm1_over(y: f64) -> f64 {
    if y == 0.0 {
        1.0
    } else {
        y.exp_m1() / y
    }
}

/// A(s) = (Γ(1 + s) − 1)/s for s ∈ [−½, 1], without cancellation at s = 0 or s = 1.
pub fn gamma_1p_minus_1_over_s(s: f64) -> f64 {
    debug_assert!((-0.5..=1.0).contains(&s));
    if s.abs() <= 0.5 {
        // A = (expm1(L)/L)·(L/s), L = ln Γ(1 + s).
        let l_over_s = ln_gamma_1p_over_s(s);
        expm1_over(s * l_over_s) * l_over_s
    } else {
        // Γ(1 + s) = s·Γ(s) = s·e^L(r) with r = s − 1 ∈ (−½, 0], so
        // Γ(1 + s) − 1 = s·expm1(L(r)) + (s − 1) and A = expm1(L(r)) + (s − 1)/s.
        let r = s - 1.0;
        let l = r * ln_gamma_1p_over_s(r);
        l.exp_m1() + r / s
    }
}

/// Γ(1 + s) for s ∈ [−½, 1], from the same series.
pub fn gamma_1p(s: f64) -> f64 {
    1.0 + s * gamma_1p_minus_1_over_s(s)
}

/// (a): Γ(s, x) for 0 < x ≤ 1.5 and −½ ≤ s ≤ 1.
fn upper_gamma_small_x(s: f64, x: f64) -> f64 {
    let ln_x = x.ln();
    let y = s * ln_x;
    let x_pow_s = y.exp();
    // B = (x^s − 1)/s = (expm1(y)/y)·ln x, ln x at s = 0.
    let b = expm1_over(y) * ln_x;
    let mut term = 1.0;
    let mut sum = 0.0;
    for n in 1..200 {
        let nf = n as f64;
        term *= -x / nf;
        let add = term / (nf + s);
        sum += add;
        if add.abs() < 1e-17 * sum.abs() {
            break;
        }
    }
    gamma_1p_minus_1_over_s(s) - b - x_pow_s * sum
}

/// (b): h = Γ(s, x)·eˣ·x^(−s) for x > 1.5 by the modified Lentz method on Legendre's continued
/// fraction h = 1/(x + 1 − s − 1·(1 − s)/(x + 3 − s − 2·(2 − s)/(x + 5 − s − …))).
pub fn upper_gamma_cf_scaled(s: f64, x: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let mut b = x + 1.0 - s;
    let mut c = 1.0 / TINY;
    let mut d = 1.0 / b;
    let mut h = d;
    for n in 1..2000 {
        let nf = n as f64;
        let a = -nf * (nf - s);
        b += 2.0;
        d = a * d + b;
        if d.abs() < TINY {
            d = TINY;
        }
        c = b + a / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        let delta = d * c;
        h *= delta;
        if (delta - 1.0).abs() < 1e-16 {
            break;
        }
    }
    h
}

/// x^s e^(−x). Below 700 the two factors are formed apart: exp(s ln x − x) would carry the
/// rounding of a large argument (x·1e-16 relative); above, e^(−x) alone would underflow.
#[inline]
pub fn x_pow_s_exp_minus_x(s: f64, x: f64) -> f64 {
    if x < 700.0 {
        (s * x.ln()).exp() * (-x).exp()
    } else {
        (s * x.ln() - x).exp()
    }
}

/// Γ(s, x) for s ∈ [−0.999, 1] and x > 0 (≈ 1e-13 relative; 0 where it underflows).
pub fn upper_gamma(s: f64, x: f64) -> f64 {
    debug_assert!(x > 0.0 && (-1.0..=1.0).contains(&s));
    if x > SERIES_MAX_X {
        x_pow_s_exp_minus_x(s, x) * upper_gamma_cf_scaled(s, x)
    } else if s >= -0.5 {
        upper_gamma_small_x(s, x)
    } else {
        // (c): s + 1 ∈ (0, ½) and s is far from 0, so the recurrence is stable here.
        (upper_gamma_small_x(s + 1.0, x) - x_pow_s_exp_minus_x(s, x)) / s
    }
}

/// ln Γ(s, x), finite where Γ(s, x) itself underflows (large x).
pub fn ln_upper_gamma(s: f64, x: f64) -> f64 {
    if x > SERIES_MAX_X {
        s * x.ln() - x + upper_gamma_cf_scaled(s, x).ln()
    } else {
        upper_gamma(s, x).ln()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn e1_and_exponential() {
        // Γ(1, x) = e^(−x) exactly.
        for x in [1e-6, 0.3, 1.5, 1.6, 10.0, 300.0] {
            let g = upper_gamma(1.0, x);
            assert!((g / (-x).exp() - 1.0).abs() < 1e-14, "x = {x}: {g}");
        }
        // Γ(½, x) = √π erfc(√x).
        for x in [1e-4, 0.5, 1.5, 2.0, 20.0] {
            let g = upper_gamma(0.5, x);
            let want = std::f64::consts::PI.sqrt() * libm::erfc(x.sqrt());
            assert!((g / want - 1.0).abs() < 1e-13, "x = {x}: {g} vs {want}");
        }
        assert!((gamma_1p(0.5) - 0.886_226_925_452_758).abs() < 1e-15);
        assert!((gamma_1p(1.0) - 1.0).abs() < 1e-16);
    }
}
