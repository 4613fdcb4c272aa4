//! The 24-point Gauss–Legendre rule used by the SGD pieces for their graded quadratures:
//! the nodes and weights of [`crate::quadrature::GaussLegendre`], summed in symmetric pairs.

use crate::quadrature::GaussLegendre;
use std::sync::OnceLock;

/// Points of the rule.
const POINTS: usize = 24;
const HALF: usize = POINTS / 2;

/// (positive nodes ascending, their weights) on [−1, 1]; the rule is symmetric.
fn half_rule() -> &'static ([f64; HALF], [f64; HALF]) {
    static RULE: OnceLock<([f64; HALF], [f64; HALF])> = OnceLock::new();
    RULE.get_or_init(|| {
        let rule = GaussLegendre::get(POINTS);
        let mut nodes = [0.0; HALF];
        let mut weights = [0.0; HALF];
        nodes.copy_from_slice(&rule.nodes[HALF..]);
        weights.copy_from_slice(&rule.weights[HALF..]);
        (nodes, weights)
    })
}

/// ∫ₐᵇ f with the 24-point rule.
#[inline]
pub fn integrate<F: FnMut(f64) -> f64>(a: f64, b: f64, mut f: F) -> f64 {
    let (nodes, weights) = half_rule();
    let half = 0.5 * (b - a);
    let mid = 0.5 * (a + b);
    let mut sum = 0.0;
    for (x, w) in nodes.iter().zip(weights) {
        let dx = half * x;
        sum += w * (f(mid - dx) + f(mid + dx));
    }
    sum * half
}

/// ∫ from a to a + width, with the width given exactly (b − a would round when width ≪ a).
#[inline]
pub fn integrate_width<F: FnMut(f64) -> f64>(a: f64, width: f64, mut f: F) -> f64 {
    let (nodes, weights) = half_rule();
    let half = 0.5 * width;
    let mut sum = 0.0;
    for (x, w) in nodes.iter().zip(weights) {
        sum += w * (f(a + half * (1.0 - x)) + f(a + half * (1.0 + x)));
    }
    sum * half
}
