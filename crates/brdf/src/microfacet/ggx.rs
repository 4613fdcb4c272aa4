//! GGX (Trowbridge–Reitz) distribution and its Smith Λ (Walter et al. 2007, eqs. 33 and 34;
//! `docs/models/cook_torrance.md`). `roughness` is α.

use super::{Distribution, SmithLambda};
use std::f64::consts::PI;

#[derive(Clone, Copy, Debug)]
pub struct Ggx {
    pub roughness: f64,
    r2: f64,
}

impl Ggx {
    pub fn new(roughness: f64) -> Self {
        Ggx {
            roughness,
            r2: roughness * roughness,
        }
    }
}

impl Distribution for Ggx {
    /// r²(1 + t)²/(π (r² + t)²), which tends to r²/π as θh → 90°.
    #[inline]
    fn d(&self, tan2_theta_h: f64) -> f64 {
        if !tan2_theta_h.is_finite() {
            return self.r2 / PI;
        }
        let q = (1.0 + tan2_theta_h) / (self.r2 + tan2_theta_h);
        self.r2 * q * q / PI
    }

    /// cos²θh = (1 − u)/(1 + (α² − 1)u), i.e. tan²θh = α² u/(1 − u).
    fn sample_tan2(&self, u: f64) -> f64 {
        self.r2 * u / (1.0 - u)
    }

    /// u = tan²θh/(α² + tan²θh).
    fn cdf_tan2(&self, tan2_theta_h: f64) -> Option<f64> {
        if !tan2_theta_h.is_finite() {
            return Some(1.0);
        }
        Some(tan2_theta_h / (self.r2 + tan2_theta_h))
    }
}

impl SmithLambda for Ggx {
    /// Λ = r²t/(2(1 + sqrt(1 + r²t))), free of the cancellation in (−1 + sqrt(1 + r²t))/2.
    #[inline]
    fn lambda(&self, tan2_theta: f64) -> f64 {
        let x = self.r2 * tan2_theta;
        if !x.is_finite() {
            return f64::MAX;
        }
        x / (2.0 * (1.0 + (1.0 + x).sqrt()))
    }
}
