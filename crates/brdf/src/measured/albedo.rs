//! Directional albedo of a measured material, E(wo) = ∫ f(wi, wo) cos θi dωi (or, integrating
//! over wo, ∫ f(wi, wo) cos θo dωo at a fixed wi), over the measured bins only, with the share
//! of the integration weight that fell in unmeasured bins.

use super::lookup::Interpolation;
use super::merl_file::MeasuredMaterial;
use crate::geometry::from_angles;
use crate::quadrature::GaussLegendre;
use serde::Serialize;
use std::f64::consts::PI;

/// One albedo value of a measured material.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct MeasuredAlbedo {
    /// ∫ f cos θ dω over the quadrature nodes whose bins were measured, per channel.
    pub value: [f64; 3],
    /// |value − the same integral with half the nodes per axis|: the quadrature error
    /// estimate (the table is piecewise constant or linear, so the rule is dense, not
    /// high-order).
    pub error: [f64; 3],
    /// The share (0..1) of the quadrature weight ∫ cos θ dω = π that fell in unmeasured bins.
    pub unmeasured_share: f64,
}

/// Nodes of the albedo rule: Gauss–Legendre in cos θ and the periodic trapezoid rule in φ
/// (exact for trigonometric polynomials); 128 × 360 resolve MERL's 1° bins in θd and φd.
pub const ALBEDO_NODES_COS: usize = 128;
pub const ALBEDO_NODES_PHI: usize = 360;

/// Which direction the albedo integrates over.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Integrate {
    /// E(wo) = ∫ f cos θi dωi (the default of `/v1/albedo`).
    #[default]
    OverWi,
    /// ∫ f cos θo dωo at wi = the given direction.
    OverWo,
}

impl MeasuredMaterial {
    /// The albedo at each fixed direction (θ, φ).
    pub fn albedo(
        &self,
        fixed: &[(f64, f64)],
        over: Integrate,
        interpolation: Interpolation,
    ) -> Vec<MeasuredAlbedo> {
        fixed
            .iter()
            .map(|&(theta, phi)| {
                let (value, share) = self.albedo_rule(theta, phi, over, interpolation, 1);
                let (coarse, _) = self.albedo_rule(theta, phi, over, interpolation, 2);
                MeasuredAlbedo {
                    value,
                    error: [0, 1, 2].map(|c| (value[c] - coarse[c]).abs()),
                    unmeasured_share: share,
                }
            })
            .collect()
    }

    /// The rule with `ALBEDO_NODES_* / thin` nodes per axis: (value, unmeasured share).
    fn albedo_rule(
        &self,
        theta: f64,
        phi: f64,
        over: Integrate,
        interpolation: Interpolation,
        thin: usize,
    ) -> ([f64; 3], f64) {
        let fixed = from_angles(theta, phi);
        let rule = GaussLegendre::get(ALBEDO_NODES_COS / thin);
        let n_phi = ALBEDO_NODES_PHI / thin;
        let mut value = [0.0; 3];
        let (mut missing, mut total) = (0.0, 0.0);
        for (mu, w_mu) in rule.on(0.0, 1.0) {
            let theta_node = mu.acos();
            for k in 0..n_phi {
                let node = from_angles(theta_node, 2.0 * PI * k as f64 / n_phi as f64);
                let w = w_mu * mu * 2.0 * PI / n_phi as f64;
                total += w;
                let (wi, wo) = match over {
                    Integrate::OverWi => (node, fixed),
                    Integrate::OverWo => (fixed, node),
                };
                match self.lookup(wi, wo, interpolation) {
                    Some(f) => {
                        for (v, fc) in value.iter_mut().zip(f) {
                            *v += w * fc;
                        }
                    }
                    None => missing += w,
                }
            }
        }
        (value, if total > 0.0 { missing / total } else { 0.0 })
    }
}
