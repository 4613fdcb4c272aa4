//! Directional albedo of a measured material, E(θo) = ∫ f(wi, wo) cos θi dωi over the measured
//! bins only, with the share of the integration weight that fell in unmeasured bins.

use super::lookup::Interpolation;
use super::merl_file::MeasuredMaterial;
use crate::geometry::from_angles;
use crate::quadrature::GaussLegendre;
use serde::Serialize;
use std::f64::consts::PI;

/// One albedo value of a measured material.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct MeasuredAlbedo {
    /// ∫ f cos θi dωi over the quadrature nodes whose bins were measured, per channel.
    pub value: [f64; 3],
    /// The share (0..1) of the quadrature weight ∫ cos θi dωi = π that fell in unmeasured bins.
    pub unmeasured_share: f64,
}

/// Nodes of the albedo rule: Gauss–Legendre in cos θi, and the periodic trapezoid rule in φi
/// (exact for trigonometric polynomials). The table is piecewise constant (nearest) or
/// piecewise linear in bin coordinates, so the rule is dense rather than high-order: 1° in φ
/// and 1° bins in θd are resolved by 128 × 360 nodes.
pub const ALBEDO_NODES_COS: usize = 128;
pub const ALBEDO_NODES_PHI: usize = 360;

impl MeasuredMaterial {
    /// E(θo) with wo at azimuth 0 (isotropic data), for each θo.
    pub fn albedo(&self, theta_o: &[f64], interpolation: Interpolation) -> Vec<MeasuredAlbedo> {
        let rule = GaussLegendre::get(ALBEDO_NODES_COS);
        theta_o
            .iter()
            .map(|&t| {
                let wo = from_angles(t, 0.0);
                let mut value = [0.0; 3];
                let (mut missing, mut total) = (0.0, 0.0);
                for (mu, w_mu) in rule.on(0.0, 1.0) {
                    let theta_i = mu.acos();
                    for k in 0..ALBEDO_NODES_PHI {
                        let phi = 2.0 * PI * k as f64 / ALBEDO_NODES_PHI as f64;
                        let w = w_mu * mu * 2.0 * PI / ALBEDO_NODES_PHI as f64;
                        total += w;
                        match self.lookup(from_angles(theta_i, phi), wo, interpolation) {
                            Some(f) => {
                                for ch in 0..3 {
                                    value[ch] += w * f[ch];
                                }
                            }
                            None => missing += w,
                        }
                    }
                }
                MeasuredAlbedo {
                    value,
                    unmeasured_share: if total > 0.0 { missing / total } else { 0.0 },
                }
            })
            .collect()
    }
}
