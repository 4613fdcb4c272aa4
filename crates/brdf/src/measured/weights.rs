//! The solid-angle measure a MERL bin stands for (`docs/api.md`, `POST /v1/fit`, weights):
//! dωi dωo = 4 cos θd sin θh sin θd dθh dφh dθd dφd integrated over the bin, φh over [0, 2π),
//! θh between the bin's edges of the squared mapping, ×2 for the φd half MERL does not store.

use crate::geometry::merl::{N_PHI_D, N_THETA_D, N_THETA_H};
use std::f64::consts::{FRAC_PI_2, PI};

/// θh edges of bin i: (i/90)² π/2 and ((i+1)/90)² π/2.
fn theta_h_edges(i_h: usize) -> (f64, f64) {
    let e = |i: usize| {
        let t = i as f64 / N_THETA_H as f64;
        t * t * FRAC_PI_2
    };
    (e(i_h), e(i_h + 1))
}

/// θd edges of bin j: linear 1° bins.
fn theta_d_edges(i_d: usize) -> (f64, f64) {
    let e = |j: usize| j as f64 / N_THETA_D as f64 * FRAC_PI_2;
    (e(i_d), e(i_d + 1))
}

/// The measure of bin (i_h, i_d, any i_φ), in sr². In closed form per factor:
/// ∫ sin θh dθh = cos a − cos b = 2 sin((a+b)/2) sin((b−a)/2) (no cancellation near 0),
/// ∫ cos θd sin θd dθd = (sin² d − sin² c)/2 = sin(d+c) sin(d−c)/2, ∫ dφh = 2π, and
/// ∫ dφd = π/180 per stored bin, doubled.
pub fn merl_bin_weight(i_h: usize, i_d: usize) -> f64 {
    let (a, b) = theta_h_edges(i_h);
    let (c, d) = theta_d_edges(i_d);
    let theta_h_part = 2.0 * (0.5 * (a + b)).sin() * (0.5 * (b - a)).sin();
    let theta_d_part = 0.5 * (d + c).sin() * (d - c).sin();
    let phi_d_part = 2.0 * PI / N_PHI_D as f64;
    4.0 * theta_h_part * 2.0 * PI * theta_d_part * phi_d_part
}

/// [`merl_bin_weight`] for every (i_h, i_d), row-major: the weight of flat bin `ind` is
/// `table[ind / 180]`.
pub fn merl_weight_table() -> Vec<f64> {
    let mut t = Vec::with_capacity(N_THETA_H * N_THETA_D);
    for i_h in 0..N_THETA_H {
        for i_d in 0..N_THETA_D {
            t.push(merl_bin_weight(i_h, i_d));
        }
    }
    t
}
