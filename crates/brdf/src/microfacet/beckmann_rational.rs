//! Walter's rational fit of the Beckmann Smith G1 (Walter, Marschner, Li, Torrance, EGSR 2007,
//! eq. 27; `docs/models/cook_torrance.md`, "Approximations"):
//! G1 ≈ (3.535a + 2.181a²)/(1 + 2.276a + 2.577a²) for a < 1.6, else 1, with a = 1/(r tan θ);
//! equivalently Λ ≈ (1 − 1.259a + 0.396a²)/(3.535a + 2.181a²) for a < 1.6, else 0.
//!
//! Not part of the public `geometry` enum: it is kept so that the speed/accuracy report can
//! measure it against the exact erfc form of [`super::beckmann::Beckmann`]. Its largest
//! relative error in G1 is 0.313 % (at a ≈ 1.336); it exceeds 1 slightly just below the cut.

use super::SmithLambda;

/// Where the fit switches to G1 = 1.
pub const A_CUT: f64 = 1.6;

/// The fitted G1 as a function of a = cos θ/(r sin θ).
#[inline]
pub fn g1_of_a(a: f64) -> f64 {
    if a >= A_CUT {
        1.0
    } else {
        (3.535 * a + 2.181 * a * a) / (1.0 + 2.276 * a + 2.577 * a * a)
    }
}

/// The fitted Λ = 1/G1 − 1, written with its own numerator so that it is not a difference.
#[inline]
pub fn lambda_of_a(a: f64) -> f64 {
    if a >= A_CUT {
        0.0
    } else {
        (1.0 - 1.259 * a + 0.396 * a * a) / (3.535 * a + 2.181 * a * a)
    }
}

/// Beckmann with Walter's rational Λ; `roughness` is the RMS slope m.
#[derive(Clone, Copy, Debug)]
pub struct BeckmannRational {
    pub roughness: f64,
}

impl BeckmannRational {
    pub fn new(roughness: f64) -> Self {
        BeckmannRational { roughness }
    }
}

impl SmithLambda for BeckmannRational {
    #[inline]
    fn lambda(&self, tan2_theta: f64) -> f64 {
        if tan2_theta <= 0.0 {
            return 0.0;
        }
        lambda_of_a(1.0 / (self.roughness * tan2_theta.sqrt()))
    }
}
