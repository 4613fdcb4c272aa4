//! GGX (Trowbridge–Reitz) distribution and its Smith Λ (Walter et al. 2007, eqs. 33 and 34;
//! `docs/models/cook_torrance.md`). `roughness` is α.

use super::{Distribution, FastDistribution, LambdaF32, SmithLambda};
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

    /// The inverse CDF itself with its derivative d tan²θh/du = α²/(1 − u)²: the rings'
    /// weights then need no D.
    fn ring_map(&self, u: f64) -> Option<(f64, f64)> {
        let one_minus_u = 1.0 - u;
        Some((self.sample_tan2(u), self.r2 / (one_minus_u * one_minus_u)))
    }

    /// tan²θh = α²u/(1 − u) = α²(e⁻ˢ − 1) with s = ln(1 − u): analytic in s.
    fn log_tail(&self) -> bool {
        true
    }

    fn ring_map_inverse(&self, tan2_theta_h: f64) -> Option<f64> {
        self.cdf_tan2(tan2_theta_h)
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

/// The f32 form of [`Ggx`] (`fast` paths). D is a rational function of tan²θh, so the f32
/// quotient of the rounded parts of H suffices; Λ = x/(2P) with x = r² tan²θ and
/// P = 1 + sqrt(1 + x), as a quotient (a Smith form then divides once for both directions).
#[derive(Clone, Copy, Debug)]
pub struct GgxF32 {
    r2: f32,
    /// r²/π.
    d0: f32,
}

impl GgxF32 {
    pub fn new(roughness: f64) -> Self {
        let r2 = roughness * roughness;
        GgxF32 {
            r2: r2 as f32,
            d0: (r2 / PI) as f32,
        }
    }
}

impl FastDistribution for GgxF32 {
    const STAGED: bool = false;

    fn amplitude_scale(&self) -> f64 {
        1.0
    }

    #[inline(always)]
    fn stage(&self, s2: f64, hz2: f64) -> (f32, f32) {
        (s2 as f32 / hz2 as f32, 0.0)
    }

    #[inline(always)]
    fn d(&self, tan2_theta_h: f32, _staged: f32) -> f32 {
        let q = (1.0 + tan2_theta_h) / (self.r2 + tan2_theta_h);
        self.d0 * (q * q)
    }

    /// x = r² s/z² of both directions from one division of r² by z_i² z_o² ≥ 1e-24; x ≤ 4e12,
    /// so every product a Smith form takes of these stays below 1e27.
    #[inline(always)]
    fn lambda_pair(&self, sin2_i: f32, z_i: f32, sin2_o: f32, z_o: f32) -> (LambdaF32, LambdaF32) {
        let (zi2, zo2) = (z_i * z_i, z_o * z_o);
        let q = self.r2 / (zi2 * zo2);
        let (x_i, x_o) = (sin2_i * zo2 * q, sin2_o * zi2 * q);
        let lambda = |x: f32| LambdaF32 {
            num: x,
            den: 2.0 * (1.0 + (1.0 + x).sqrt()),
        };
        (lambda(x_i), lambda(x_o))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The f32 D against the f64 one (the reference) from roughness 1e-4 to 2 and tan²θh
    /// from 1e-12 to 1e12: a few ulp (≤ 1e-6 relative).
    #[test]
    fn d_f32_matches_f64() {
        let mut worst = 0.0f64;
        for (r, t) in super::super::roughness_tan2_sweep() {
            let want = Ggx::new(r).d(t);
            let fast = GgxF32::new(r);
            let (t32, staged) = fast.stage(t, 1.0);
            let got = f64::from(fast.d(t32, staged)) * fast.amplitude_scale();
            worst = worst.max((got / want - 1.0).abs());
        }
        assert!(worst < 1e-6, "worst relative error {worst:e}");
    }

    /// The f32 Λ against the f64 one over the same sweep, directions down to the cosine floor.
    #[test]
    fn lambda_f32_matches_f64() {
        let mut worst = 0.0f64;
        for (r, t) in super::super::roughness_tan2_sweep() {
            let (s, z) = super::super::direction_of_tan2(t);
            let want = Ggx::new(r).lambda(t);
            let (li, lo) = GgxF32::new(r).lambda_pair(s as f32, z as f32, 0.5, 0.5f32.sqrt());
            let got = f64::from(li.num / li.den);
            worst = worst.max((got / want - 1.0).abs());
            let want_other = Ggx::new(r).lambda(1.0);
            let other = f64::from(lo.num / lo.den);
            assert!((other / want_other - 1.0).abs() < 1e-6, "r {r}");
        }
        assert!(worst < 1e-6, "worst relative error {worst:e}");
    }
}
