//! The fitted SGD shadowing term of Bagher, Soler, Holzschuch 2012 (`docs/models/bagher_sgd.md`,
//! "shadowing = fitted"): G1(θ) = 1 for θ ≤ θ0, else clamp(1 − λ·expm1(c (θ − θ0)^k), 0, 1),
//! with θ the polar angle of wi or wo. The exponent is formed in logs so that neither c nor
//! (θ − θ0)^k is ever formed alone (c reaches 1.6e109 in the fits).

use glam::DVec3;

/// Cap on ln of the inner exponent: e^700 is finite in f64, and expm1 of it is ∞ (so G1 → 0).
const LN_INNER_MAX: f64 = 700.0;

#[derive(Clone, Copy, Debug)]
pub struct FittedG1 {
    pub lambda: f64,
    /// ln c (−∞ when c = 0, but then `active` is false).
    pub ln_c: f64,
    pub k: f64,
    pub theta0: f64,
    /// False when λ = 0 or c = 0: G1 ≡ 1.
    pub active: bool,
}

impl FittedG1 {
    pub fn new(lambda: f64, c: f64, k: f64, theta0: f64) -> Self {
        let active = lambda > 0.0 && c > 0.0;
        FittedG1 {
            lambda,
            ln_c: if active { c.ln() } else { 0.0 },
            k,
            theta0,
            active,
        }
    }

    /// θ = atan2(√(x² + y²), z): accurate near the normal, where acos(z) loses digits.
    #[inline]
    pub fn theta_of(w: DVec3) -> f64 {
        (w.x * w.x + w.y * w.y).sqrt().atan2(w.z)
    }

    /// G1 at polar angle θ (radians).
    #[inline]
    pub fn g1(&self, theta: f64) -> f64 {
        if !self.active || theta <= self.theta0 {
            return 1.0;
        }
        let ln_inner = (self.ln_c + self.k * (theta - self.theta0).ln()).min(LN_INNER_MAX);
        (1.0 - self.lambda * ln_inner.exp().exp_m1()).clamp(0.0, 1.0)
    }
}
