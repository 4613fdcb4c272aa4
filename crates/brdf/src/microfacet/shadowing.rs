//! Masking-shadowing terms G: the V-cavity of Torrance–Sparrow (Cook–Torrance 1982) and Smith's
//! height-correlated and separable forms (Heitz 2014, eqs. 99 and 98).

use super::{tan2_theta, HalfVector, SmithLambda};
use glam::DVec3;

/// G = min(1, 2 cos θh min(cos θi, cos θo)/cos θd): symmetric, so reciprocal by construction.
#[inline]
pub fn v_cavity(wi: DVec3, wo: DVec3, hv: &HalfVector) -> f64 {
    (2.0 * hv.h.z * wi.z.min(wo.z) / hv.cos_theta_d).min(1.0)
}

/// Height-correlated Smith G2 = 1/(1 + Λ(wi) + Λ(wo)). The two Λ are summed first so that
/// swapping wi and wo gives the same bits (reciprocity).
#[inline]
pub fn smith_correlated<L: SmithLambda + ?Sized>(lambda: &L, wi: DVec3, wo: DVec3) -> f64 {
    1.0 / (1.0 + (lambda.lambda(tan2_theta(wi)) + lambda.lambda(tan2_theta(wo))))
}

/// Smith G1 = 1/(1 + Λ).
#[inline]
pub fn smith_g1<L: SmithLambda + ?Sized>(lambda: &L, w: DVec3) -> f64 {
    1.0 / (1.0 + lambda.lambda(tan2_theta(w)))
}

/// Separable Smith G1(wi)·G1(wo) (Mitsuba 3, pbrt-v3).
#[inline]
pub fn smith_separable<L: SmithLambda + ?Sized>(lambda: &L, wi: DVec3, wo: DVec3) -> f64 {
    smith_g1(lambda, wi) * smith_g1(lambda, wo)
}
