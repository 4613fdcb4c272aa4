//! Walter's rational fit of the Beckmann Smith G1 (Walter, Marschner, Li, Torrance, EGSR 2007,
//! eq. 27), and the same fit written as Λ for a height-correlated G (pbrt-v3's form);
//! `cook_torrance.md`, "Approximations". A formula-level approximation, measured by the
//! trade-off report against the erfc form of [`super::beckmann::Beckmann`]; it is not a value
//! of the public `geometry` enum.

use super::SmithLambda;

/// Above this a the fit is cut to G1 = 1 (Λ = 0).
pub const A_CUT: f64 = 1.6;

/// G1 ≈ (3.535a + 2.181a²)/(1 + 2.276a + 2.577a²) for a < 1.6, else 1; a = 1/(m tan θ).
#[inline]
pub fn g1(a: f64) -> f64 {
    if a >= A_CUT {
        return 1.0;
    }
    (3.535 * a + 2.181 * a * a) / (1.0 + 2.276 * a + 2.577 * a * a)
}

/// Λ ≈ (1 − 1.259a + 0.396a²)/(3.535a + 2.181a²) for a < 1.6, else 0; 1/(1 + Λ) is [`g1`].
#[inline]
pub fn lambda(a: f64) -> f64 {
    if a >= A_CUT {
        return 0.0;
    }
    (1.0 - 1.259 * a + 0.396 * a * a) / (3.535 * a + 2.181 * a * a)
}

/// The fit as a [`SmithLambda`] of a Beckmann surface with RMS slope `roughness`.
#[derive(Clone, Copy, Debug)]
pub struct BeckmannRational {
    pub roughness: f64,
}

impl SmithLambda for BeckmannRational {
    #[inline]
    fn lambda(&self, tan2_theta: f64) -> f64 {
        if tan2_theta <= 0.0 {
            return 0.0;
        }
        let a = 1.0 / (self.roughness * tan2_theta.sqrt());
        if a == 0.0 {
            return f64::MAX;
        }
        lambda(a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_values_of_cook_torrance_md() {
        // reference: cook_torrance.md "Approximations", G1 rational printed to 6 digits.
        for (a, expected) in [
            (0.1, 0.299441),
            (0.2, 0.509690),
            (0.5, 0.831252),
            (1.0, 0.976593),
            (1.6, 1.0),
        ] {
            assert!((g1(a) - expected).abs() < 1e-6, "a = {a}: {}", g1(a));
            assert!((1.0 / (1.0 + lambda(a)) - g1(a)).abs() < 1e-14);
        }
        // "It exceeds 1 just below the cut (1.000061 at a = 1.59)".
        assert!((g1(1.59) - 1.000061).abs() < 1e-6);
    }
}
