//! A smooth air–dielectric interface of relative index η > 1: Snell refraction into the
//! medium, the exact unpolarised transmittance T = 1 − F, and the hemispherical averages of F
//! used for light trapped under the interface (Guo, Guo & Pan 2018, eqs. 15 and 16;
//! `docs/models/guo_retro.md`, "Diffuse").

use super::fresnel::Dielectric;
use crate::quadrature::GaussLegendre;

/// The interface seen from air, with its per-request constants.
#[derive(Clone, Copy, Debug)]
pub struct Interface {
    pub eta: f64,
    pub eta2: f64,
    /// η² − 1, formed as (η − 1)(η + 1).
    pub eta2_minus_1: f64,
    pub fresnel: Dielectric,
}

impl Interface {
    /// For η > 1 (η = 1 would make every transmitted quantity degenerate; callers keep η ≥ 1.1).
    pub fn new(eta: f64) -> Interface {
        Interface {
            eta,
            eta2: eta * eta,
            eta2_minus_1: (eta - 1.0) * (eta + 1.0),
            fresnel: Dielectric::from_eta(eta),
        }
    }

    /// η cos θt = sqrt(η² − sin²θi) for a direction with sin²θi = x² + y² (never 0 for η > 1:
    /// there is no total internal reflection going in).
    #[inline]
    pub fn eta_cos_t(&self, sin2_i: f64) -> f64 {
        (self.eta2 - sin2_i).sqrt()
    }

    /// tan²θt = sin²θi/(η² − sin²θi).
    #[inline]
    pub fn tan2_t(&self, sin2_i: f64) -> f64 {
        sin2_i / (self.eta2 - sin2_i)
    }

    /// θt = atan2(sin θi/η, cos θt) in radians.
    #[inline]
    pub fn theta_t(&self, sin2_i: f64) -> f64 {
        // The common factor 1/η cancels in atan2.
        sin2_i.sqrt().atan2(self.eta_cos_t(sin2_i))
    }

    /// Fresnel reflectance F(c) from air at cosine c.
    #[inline]
    pub fn reflectance(&self, c: f64) -> f64 {
        self.fresnel.eval(c)
    }

    /// T(c) = 1 − F(c) without the cancellation near grazing, from the s and p amplitudes with
    /// g = η cos θt = sqrt(η² − 1 + c²):  T = 2cg [1/(c + g)² + η²/(η²c + g)²].
    #[inline]
    pub fn transmittance(&self, c: f64) -> f64 {
        let g = (self.eta2_minus_1 + c * c).sqrt();
        let s = c + g;
        let p = self.eta2 * c + g;
        2.0 * c * g * (1.0 / (s * s) + self.eta2 / (p * p))
    }

    /// F̄ = 2 ∫₀¹ F(μ) μ dμ, the cosine-weighted mean reflectance from air (64-point
    /// Gauss–Legendre; F is analytic on [0, 1] for η > 1, so the error is far below 1e-16).
    pub fn mean_reflectance(&self) -> f64 {
        2.0 * GaussLegendre::get(64)
            .on(0.0, 1.0)
            .map(|(mu, w)| w * self.reflectance(mu) * mu)
            .sum::<f64>()
    }

    /// F_d = 1 − (1 − F̄)/η²: the diffuse reflectance of the interface seen from inside, total
    /// internal reflection included (eq. 16 turned into the air-side average by reciprocity).
    pub fn internal_diffuse_reflectance(&self) -> f64 {
        1.0 - (1.0 - self.mean_reflectance()) / self.eta2
    }
}
