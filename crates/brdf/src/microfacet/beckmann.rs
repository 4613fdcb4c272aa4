//! Beckmann distribution and its Smith Λ (Walter et al. 2007, eqs. 25 and 27;
//! `docs/models/cook_torrance.md`). `roughness` is the RMS slope m.

use super::{Distribution, FastDistribution, LambdaF32, SmithLambda};
use crate::models::{f32_lobe_unbias, F32_LOBE_BIAS};
use crate::special::f32_math;
use std::f64::consts::PI;

#[derive(Clone, Copy, Debug)]
pub struct Beckmann {
    pub roughness: f64,
    inv_r2: f64,
}

impl Beckmann {
    pub fn new(roughness: f64) -> Self {
        Beckmann {
            roughness,
            inv_r2: 1.0 / (roughness * roughness),
        }
    }
}

impl Distribution for Beckmann {
    /// exp(−t/r²)(1 + t)²/(π r²), with the exponent tested first so that a lobe that
    /// underflows is 0 and never ∞·0.
    #[inline]
    fn d(&self, tan2_theta_h: f64) -> f64 {
        let e = tan2_theta_h * self.inv_r2;
        if e > 745.0 {
            return 0.0;
        }
        let one_t = 1.0 + tan2_theta_h;
        (-e).exp() * one_t * one_t * self.inv_r2 / PI
    }

    /// tan²θh = −r² ln(1 − u).
    fn sample_tan2(&self, u: f64) -> f64 {
        -self.roughness * self.roughness * (-u).ln_1p()
    }

    /// u = 1 − exp(−tan²θh/r²).
    fn cdf_tan2(&self, tan2_theta_h: f64) -> Option<f64> {
        Some(-(-tan2_theta_h * self.inv_r2).exp_m1())
    }

    /// The inverse CDF itself with its derivative d tan²θh/du = r²/(1 − u): the rings'
    /// weights then need no D.
    fn ring_map(&self, u: f64) -> Option<(f64, f64)> {
        let r2 = self.roughness * self.roughness;
        Some((self.sample_tan2(u), r2 / (1.0 - u)))
    }

    fn ring_map_inverse(&self, tan2_theta_h: f64) -> Option<f64> {
        self.cdf_tan2(tan2_theta_h)
    }
}

impl SmithLambda for Beckmann {
    /// Λ = (exp(−a²)/(a√π) − erfc(a))/2 with a = 1/(r tan θ); the erfc form does not cancel.
    #[inline]
    fn lambda(&self, tan2_theta: f64) -> f64 {
        if tan2_theta <= 0.0 {
            return 0.0;
        }
        let a = 1.0 / (self.roughness * tan2_theta.sqrt());
        if a > 6.0 {
            return 0.0;
        }
        let v = 0.5 * ((-a * a).exp() / (a * PI.sqrt()) - libm::erfc(a));
        v.max(0.0)
    }
}

/// Below this (unbiased) exponent the f32 D is 0 (`docs/models/README.md` §3, rule 3).
const EXP_MIN_F32: f32 = -104.0;
const FRAC_1_SQRT_PI_F32: f32 = 0.564_189_6;

/// The f32 form of [`Beckmann`] (`fast` paths). D is evaluated as
/// e^(ln(1/(π r²)) − tan²θh/r² + bias)(1 + tan²θh)² with the exponent formed in f64 (it
/// reaches ~100 and needs tan²θh to ~1e-9) and the bias [`F32_LOBE_BIAS`] undone in the
/// amplitude: the biased exponent lies in [−84, 37.3] for every roughness in range, so D is a
/// normal f32 wherever the product can still exceed 1e-30.
#[derive(Clone, Copy, Debug)]
pub struct BeckmannF32 {
    /// ln(1/(π r²)) + bias.
    ln_d0_biased: f64,
    inv_r2_f64: f64,
    inv_r2: f32,
}

impl BeckmannF32 {
    pub fn new(roughness: f64) -> Self {
        let r2 = roughness * roughness;
        BeckmannF32 {
            ln_d0_biased: -(PI * r2).ln() + f64::from(F32_LOBE_BIAS),
            inv_r2_f64: 1.0 / r2,
            inv_r2: (1.0 / r2) as f32,
        }
    }
}

impl FastDistribution for BeckmannF32 {
    const STAGED: bool = true;

    fn amplitude_scale(&self) -> f64 {
        f32_lobe_unbias()
    }

    #[inline(always)]
    fn stage(&self, s2: f64, hz2: f64) -> (f32, f32) {
        let t = s2 / hz2;
        (t as f32, (self.ln_d0_biased - t * self.inv_r2_f64) as f32)
    }

    #[inline(always)]
    fn d(&self, tan2_theta_h: f32, exponent: f32) -> f32 {
        let one_t = 1.0 + tan2_theta_h;
        let v = f32_math::exp_d5(exponent) * (one_t * one_t);
        if exponent < EXP_MIN_F32 + F32_LOBE_BIAS {
            0.0
        } else {
            v
        }
    }

    /// a² = z²/(r² s) (capped at 36, where Λ < 1e-17) for both directions from one division,
    /// and 1/(a(2 + a)) of both from one more (see [`lambda_f32`]). With s floored at 1e-18
    /// the product of the s is a normal f32; where r²·s_i·s_o is so small that the quotient
    /// overflows, each a² is ∞ and capped (z ≥ 1e-6, so no 0·∞); a(2 + a) ∈ [1e-6, 48], so
    /// their product is normal too.
    #[inline(always)]
    fn lambda_pair(&self, sin2_i: f32, z_i: f32, sin2_o: f32, z_o: f32) -> (LambdaF32, LambdaF32) {
        let (s_i, s_o) = (sin2_i.max(1e-18), sin2_o.max(1e-18));
        let q = self.inv_r2 / (s_i * s_o);
        let a2_i = (z_i * z_i * s_o * q).min(36.0);
        let a2_o = (z_o * z_o * s_i * q).min(36.0);
        let (a_i, a_o) = (a2_i.sqrt(), a2_o.sqrt());
        let (d_i, d_o) = (a_i * (2.0 + a_i), a_o * (2.0 + a_o));
        let r = 1.0 / (d_i * d_o);
        let (inv_di, inv_do) = (d_o * r, d_i * r);
        let lambda = |a2: f32, a: f32, inv_d: f32| LambdaF32 {
            num: lambda_f32(a2, (2.0 + a) * inv_d, 2.0 * a * inv_d),
            den: 1.0,
        };
        (lambda(a2_i, a_i, inv_di), lambda(a2_o, a_o, inv_do))
    }
}

/// Beckmann's D in f32 without its constant 1/(π r²) (for models that fold the constant, and
/// the bias, into their own): e^(bias − tan²θh/r²)(1 + tan²θh)², from the exponent as an f32
/// head and tail formed in f64 by the caller (so its rounding never enters; head clamped at
/// −84, where the biased value is still a normal f32) and 1 + tan²θh.
#[inline(always)]
pub fn shape_f32_split(head: f32, tail: f32, one_plus_tan2: f32) -> f32 {
    f32_math::exp_split(head.max(-84.0), tail) * (one_plus_tan2 * one_plus_tan2)
}

/// Beckmann Λ = ½ e^(−a²) (1/(a√π) − e^(a²) erfc(a)) in f32 for a = 1/(r tan θ) ≤ 6 (callers
/// cap a: Λ < 1e-17 beyond), from a², 1/a and t = 2/(2 + a) (the erfcx variable), which a
/// caller forms with divisions shared between directions.
#[inline(always)]
pub fn lambda_f32(a2: f32, inv_a: f32, t: f32) -> f32 {
    let v = 0.5 * f32_math::exp_d5(-a2) * (FRAC_1_SQRT_PI_F32 * inv_a - f32_math::erfcx_from_t(t));
    v.max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The f32 D against the f64 one (the reference), wherever the f64 D exceeds 1e-30 and
    /// the f32 one has not cut it (below e^−104 relative to its peak): ≤ 5e-6 relative, the
    /// rounding of an exponent of magnitude up to 84 to f32 (ulp/2 = 3.8e-6) plus exp_d5's.
    #[test]
    fn d_f32_matches_f64() {
        let mut worst = 0.0f64;
        for (r, t) in super::super::roughness_tan2_sweep() {
            let want = Beckmann::new(r).d(t);
            let fast = BeckmannF32::new(r);
            let (t32, x) = fast.stage(t, 1.0);
            let got = f64::from(fast.d(t32, x)) * fast.amplitude_scale();
            if t / (r * r) < 104.0 && want > 1e-30 {
                worst = worst.max((got / want - 1.0).abs());
            } else if t / (r * r) > 105.0 {
                assert!(got <= want.max(1e-30), "r {r} t {t}: {got} vs {want}");
            }
        }
        assert!(worst < 5e-6, "worst relative error {worst:e}");
    }

    /// The split-exponent shape against the f64 D (the reference) over the same sweep, with
    /// the constant 1/(π r²) and the bias applied in f64 as a model does: ≤ 1e-6 relative
    /// (the exponent's rounding never enters), down to e^−104.
    #[test]
    fn shape_f32_split_matches_f64() {
        let mut worst = 0.0f64;
        for (r, t) in super::super::roughness_tan2_sweep() {
            let e = t / (r * r);
            if e > 104.0 {
                continue;
            }
            let x = f64::from(F32_LOBE_BIAS) - e;
            let (head, tail) = (x as f32, (x - f64::from(x as f32)) as f32);
            let shape = shape_f32_split(head, tail, (1.0 + t) as f32);
            let got = f64::from(shape) * f32_lobe_unbias() / (PI * r * r);
            let want = Beckmann::new(r).d(t);
            worst = worst.max((got / want - 1.0).abs());
        }
        assert!(worst < 1e-6, "worst relative error {worst:e}");
    }

    /// The f32 Λ against the f64 one over the same sweep (each direction's tan²θ), through
    /// G1 = 1/(1 + Λ), the quantity the models use: ≤ 1e-6 relative; and Λ itself to 1e-5
    /// relative where Λ > 1e-6 (deeper, Λ is invisible next to 1).
    #[test]
    fn lambda_f32_matches_f64() {
        let (mut worst_g1, mut worst_lambda) = (0.0f64, 0.0f64);
        for (r, t) in super::super::roughness_tan2_sweep() {
            // A direction with tan²θ = t: z = 1/√(1 + t), x² + y² = t z².
            let (s, z) = super::super::direction_of_tan2(t);
            if z < 1e-6 {
                continue;
            }
            let want = Beckmann::new(r).lambda(t);
            let (li, lo) = BeckmannF32::new(r).lambda_pair(s as f32, z as f32, 0.5, 0.5f32.sqrt());
            let got = f64::from(li.num / li.den);
            worst_g1 = worst_g1.max(((1.0 + want) / (1.0 + got) - 1.0).abs());
            if want > 1e-6 {
                worst_lambda = worst_lambda.max((got / want - 1.0).abs());
            }
            // The second direction of the pair (tan²θ = 1) must not depend on the first.
            let other = f64::from(lo.num / lo.den);
            let want_other = Beckmann::new(r).lambda(1.0);
            assert!(
                (other - want_other).abs() <= 1e-6 * (1.0 + want_other),
                "r {r}"
            );
        }
        assert!(worst_g1 < 1e-6, "G1 worst relative error {worst_g1:e}");
        assert!(
            worst_lambda < 1e-5,
            "Λ worst relative error {worst_lambda:e}"
        );
    }
}
