//! 24-point Gauss–Legendre rule on [−1, 1] (nodes: the roots of P₂₄; weights 2/((1 − x²)P₂₄'(x)²),
//! computed to 40 digits and rounded), used by the SGD pieces for their graded quadratures.

/// Positive nodes; the rule is symmetric.
pub const NODES: [f64; 12] = [
    0.06405689286260563,
    0.1911188674736163,
    0.3150426796961634,
    0.4337935076260451,
    0.5454214713888396,
    0.6480936519369755,
    0.7401241915785544,
    0.820001985973903,
    0.8864155270044011,
    0.9382745520027328,
    0.9747285559713095,
    0.9951872199970213,
];

/// Weights of [`NODES`] (and of their negatives).
pub const WEIGHTS: [f64; 12] = [
    0.12793819534675216,
    0.1258374563468283,
    0.12167047292780339,
    0.1155056680537256,
    0.10744427011596563,
    0.09761865210411388,
    0.08619016153195327,
    0.0733464814110803,
    0.05929858491543678,
    0.04427743881741981,
    0.028531388628933663,
    0.0123412297999872,
];

/// ∫ₐᵇ f with the 24-point rule.
#[inline]
pub fn integrate<F: FnMut(f64) -> f64>(a: f64, b: f64, mut f: F) -> f64 {
    let half = 0.5 * (b - a);
    let mid = 0.5 * (a + b);
    let mut sum = 0.0;
    for (x, w) in NODES.iter().zip(WEIGHTS.iter()) {
        let dx = half * x;
        sum += w * (f(mid - dx) + f(mid + dx));
    }
    sum * half
}

/// ∫ from a to a + width, with the width given exactly (b − a would round when width ≪ a).
#[inline]
pub fn integrate_width<F: FnMut(f64) -> f64>(a: f64, width: f64, mut f: F) -> f64 {
    let half = 0.5 * width;
    let mut sum = 0.0;
    for (x, w) in NODES.iter().zip(WEIGHTS.iter()) {
        sum += w * (f(a + half * (1.0 - x)) + f(a + half * (1.0 + x)));
    }
    sum * half
}
