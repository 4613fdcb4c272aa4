//! Beckmann distribution and its Smith Λ (Walter et al. 2007, eqs. 25 and 27;
//! `docs/models/cook_torrance.md`). `roughness` is the RMS slope m.

use super::{Distribution, SmithLambda};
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
