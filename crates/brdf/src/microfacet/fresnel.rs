//! Fresnel terms: the exact unpolarised dielectric form in Cook & Torrance's notation
//! (Cook–Torrance 1982, eq. in section 4.2; `cook_torrance.md`) and Schlick's approximation
//! (Schlick 1994).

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

/// Schlick: F = f0 + (1 − f0)(1 − c)⁵.
#[inline]
pub fn schlick(f0: f64, c: f64) -> f64 {
    let m = (1.0 - c).clamp(0.0, 1.0);
    let m2 = m * m;
    f0 + (1.0 - f0) * m2 * m2 * m
}
