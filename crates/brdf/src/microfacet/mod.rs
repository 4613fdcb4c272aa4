//! Microfacet pieces, combined by the microfacet models (`cook_torrance`, `bagher_sgd`,
//! `low_microfacet`, `guo_retro`): a normal distribution D, a masking-shadowing term G and a
//! Fresnel term F, each in its own file. A better distribution is one new piece.
//!
//! The common form (Walter et al. 2007, eq. 20) is f = F·D·G / (4 cos θi cos θo).

pub mod abc;
pub mod beckmann;
pub mod beckmann_rational;
pub mod corner_cube;
pub mod fresnel;
pub mod fresnel_bagher;
pub mod gauss_legendre;
pub mod ggx;
pub mod refraction;
pub mod sgd;
pub mod sgd_fitted_g1;
pub mod sgd_smith;
pub mod shadowing;

use glam::DVec3;

/// The half-vector quantities of one direction pair, formed stably once per pair
/// (`docs/models/cook_torrance.md`, "Stable evaluation").
#[derive(Clone, Copy, Debug)]
pub struct HalfVector {
    /// Unit half vector.
    pub h: DVec3,
    /// tan²θh = (Hx² + Hy²)/Hz² from the unnormalised H, never from (1 − cos²)/cos².
    pub tan2_theta_h: f64,
    /// cos θd = ½(wi·h + wo·h), symmetric in wi and wo so reciprocity survives rounding.
    pub cos_theta_d: f64,
}

impl HalfVector {
    /// For directions above the horizon (z ≥ the cosine floor).
    #[inline]
    pub fn new(wi: DVec3, wo: DVec3) -> HalfVector {
        let big_h = wi + wo;
        let h = big_h.normalize();
        let tan2_theta_h = (big_h.x * big_h.x + big_h.y * big_h.y) / (big_h.z * big_h.z);
        let cos_theta_d = 0.5 * (wi.dot(h) + wo.dot(h));
        HalfVector {
            h,
            tan2_theta_h,
            cos_theta_d,
        }
    }
}

/// tan²θ of a direction from its components.
#[inline]
pub fn tan2_theta(w: DVec3) -> f64 {
    (w.x * w.x + w.y * w.y) / (w.z * w.z)
}

/// An isotropic microfacet normal distribution.
pub trait Distribution: Send + Sync {
    /// D(h) in 1/sr as a function of tan²θh (cos⁴θh = 1/(1 + tan²θh)²).
    fn d(&self, tan2_theta_h: f64) -> f64;

    /// ∫ D cos θh dωh over the upper hemisphere: 1 for a normalised distribution.
    fn projected_area(&self) -> f64 {
        1.0
    }

    /// The inverse CDF of the density D cos θh / projected_area over θh: u ∈ [0, 1) ↦ tan²θh.
    /// Quadrature integrates in u (`docs/formats.md` §4).
    fn sample_tan2(&self, u: f64) -> f64;

    /// The CDF of D cos θh / projected_area at tan²θh (the inverse of `sample_tan2`), where a
    /// closed form exists; quadrature finds panel edges with it (else by bisection).
    fn cdf_tan2(&self, tan2_theta_h: f64) -> Option<f64> {
        let _ = tan2_theta_h;
        None
    }
}

/// Smith's Λ for distributions that have one (Heitz 2014, eq. 72 onwards).
pub trait SmithLambda: Send + Sync {
    /// Λ of a direction with this tan²θ (0 at the normal).
    fn lambda(&self, tan2_theta: f64) -> f64;
}
