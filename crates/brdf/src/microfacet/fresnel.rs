//! Fresnel terms: the exact unpolarised dielectric form in Cook & Torrance's notation
//! (Cook–Torrance 1982, eq. in section 4.2; `docs/models/cook_torrance.md`) and Schlick's
//! approximation (Schlick 1994).

/// Exact dielectric Fresnel with the per-request constant η² − 1 computed once.
#[derive(Clone, Copy, Debug)]
pub enum Dielectric {
    /// η = 1: no reflection at all (the Cook form is 0/0 at c = 0).
    Zero,
    /// η = ∞: total reflection.
    One,
    /// η² − 1 > 0.
    Index { eta2_minus_1: f64 },
}

impl Dielectric {
    /// From the normal-incidence reflectance: η = (1 + √f0)/(1 − √f0), with
    /// η² − 1 = 4√f0/(1 − √f0)² formed without subtracting.
    pub fn from_f0(f0: f64) -> Self {
        let s = f0.sqrt();
        if f0 <= 0.0 {
            Dielectric::Zero
        } else if s >= 1.0 {
            Dielectric::One
        } else {
            let d = 1.0 - s;
            Dielectric::Index {
                eta2_minus_1: 4.0 * s / (d * d),
            }
        }
    }

    /// From a relative index of refraction η ≥ 1.
    pub fn from_eta(eta: f64) -> Self {
        if eta <= 1.0 {
            Dielectric::Zero
        } else if !eta.is_finite() {
            Dielectric::One
        } else {
            Dielectric::Index {
                eta2_minus_1: (eta - 1.0) * (eta + 1.0),
            }
        }
    }

    /// F(c), c = cos θd ∈ [0, 1]:
    /// g = sqrt(η² − 1 + c²), F = ½((g − c)/(g + c))²[1 + ((c(g + c) − 1)/(c(g − c) + 1))²],
    /// with g − c = (η² − 1)/(g + c) so nothing cancels as η → 1.
    #[inline]
    pub fn eval(&self, c: f64) -> f64 {
        match *self {
            Dielectric::Zero => 0.0,
            Dielectric::One => 1.0,
            Dielectric::Index { eta2_minus_1 } => {
                let g = (eta2_minus_1 + c * c).sqrt();
                let g_plus_c = g + c;
                let g_minus_c = eta2_minus_1 / g_plus_c;
                let a = g_minus_c / g_plus_c;
                let b = (c * g_plus_c - 1.0) / (c * g_minus_c + 1.0);
                0.5 * a * a * (1.0 + b * b)
            }
        }
    }
}

/// Cook's exact dielectric F as a numerator and a denominator, from c² (no square root of
/// |H|² needed) and e = η² − 1: with g² = e + c² and gc = sqrt(c² g²) (the one square root),
/// (g − c)/(g + c) = e/(g + c)² = e/(e + 2c² + 2gc) and
/// (c(g + c) − 1)/(c(g − c) + 1) = (gc + c² − 1)/(gc − c² + 1), so
/// F = ½ e² (M² + N²)/(S² M²) with S = e + 2c² + 2gc, N = gc + c² − 1, M = gc − c² + 1 ≥ 1.
/// Every sum that could cancel (N) only enters squared next to M² ≥ 1. For the f32 fast
/// paths (one division, one square root): with c ≥ 1e-6 (the cosine floor) and e ≤ 1e8 both
/// parts are normal f32 (the denominator lies in [1e-23, 1e24]) or the numerator is 0 (e = 0).
#[inline(always)]
pub(crate) fn dielectric_f32_parts(e: f32, c2: f32) -> (f32, f32) {
    let gc = (c2 * (e + c2)).sqrt();
    let s = e + 2.0 * c2 + 2.0 * gc;
    let n = (gc + c2) - 1.0;
    let m = (gc - c2) + 1.0;
    let m2 = m * m;
    (0.5 * (e * e) * (m2 + n * n), (s * s) * m2)
}

/// Schlick: F = f0 + (1 − f0)(1 − c)⁵.
#[inline]
pub fn schlick(f0: f64, c: f64) -> f64 {
    let m = (1.0 - c).clamp(0.0, 1.0);
    let m2 = m * m;
    f0 + (1.0 - f0) * m2 * m2 * m
}
