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

/// The f32 form of a Fresnel term (`fast` paths): one channel's per-request constants, used
/// as a type parameter of the models' f32 loops.
pub trait FastFresnel: Copy + Send + Sync {
    /// Whether [`FastFresnel::eval`] reads 1 − cos θd (which the caller must then form in
    /// f64: near c = 1, 1 − c in f32 has no correct digits).
    const USES_ONE_MINUS_C: bool;

    /// F from c² = cos²θd and m = 1 − cos θd.
    fn eval(&self, c2: f32, one_minus_c: f32) -> f32;
}

/// Largest η² − 1 for [`DielectricF32`] (η ≤ 1e4, f0 ≤ 0.9996), where its parts are normal
/// f32 (see [`dielectric_f32_parts`]).
pub const DIELECTRIC_F32_MAX: f32 = 1e8;

/// [`Dielectric`] in f32 with one division and one square root, for η² − 1 up to
/// [`DIELECTRIC_F32_MAX`] (see [`dielectric_f32_parts`]).
#[derive(Clone, Copy, Debug)]
pub struct DielectricF32 {
    eta2_minus_1: f32,
    /// 1 for η = ∞ (F forced to 1), else 0.
    f_min: f32,
}

/// [`Dielectric`] in f32 with two divisions, for η² − 1 up to ~1e33 (f0 within 4e-6 of 1).
#[derive(Clone, Copy, Debug)]
pub struct DielectricWideF32(DielectricF32);

impl DielectricF32 {
    /// `None` when η² − 1 exceeds [`DIELECTRIC_F32_MAX`] (use [`DielectricWideF32`]).
    pub fn new(d: &Dielectric) -> Option<Self> {
        let v = DielectricWideF32::new(d).0;
        (v.eta2_minus_1 <= DIELECTRIC_F32_MAX).then_some(v)
    }
}

impl DielectricWideF32 {
    pub fn new(d: &Dielectric) -> Self {
        let (eta2_minus_1, f_min) = match *d {
            Dielectric::Zero => (0.0, 0.0),
            // Any index works: `f_min` forces F = 1.
            Dielectric::One => (1.0, 1.0),
            Dielectric::Index { eta2_minus_1 } => (eta2_minus_1 as f32, 0.0),
        };
        DielectricWideF32(DielectricF32 {
            eta2_minus_1,
            f_min,
        })
    }
}

impl FastFresnel for DielectricF32 {
    const USES_ONE_MINUS_C: bool = false;

    #[inline(always)]
    fn eval(&self, c2: f32, _one_minus_c: f32) -> f32 {
        let (num, den) = dielectric_f32_parts(self.eta2_minus_1, c2);
        (num / den).max(self.f_min)
    }
}

impl FastFresnel for DielectricWideF32 {
    const USES_ONE_MINUS_C: bool = false;

    /// The form of [`Dielectric::eval`] with g − c = (η² − 1)/(g + c).
    #[inline(always)]
    fn eval(&self, c2: f32, _one_minus_c: f32) -> f32 {
        let DielectricF32 {
            eta2_minus_1,
            f_min,
        } = self.0;
        let c = c2.sqrt();
        let g = (eta2_minus_1 + c * c).sqrt();
        let g_plus_c = g + c;
        let inv = 1.0 / g_plus_c;
        let g_minus_c = eta2_minus_1 * inv;
        let a = g_minus_c * inv;
        let b = (c * g_plus_c - 1.0) / (c * g_minus_c + 1.0);
        (0.5 * a * a * (1.0 + b * b)).max(f_min)
    }
}

/// F ≡ 1: every channel's f0 is 1 (a perfect mirror), where both forms above give exactly 1
/// at every angle; nothing is computed per pair.
#[derive(Clone, Copy, Debug)]
pub struct FresnelOneF32;

impl FastFresnel for FresnelOneF32 {
    const USES_ONE_MINUS_C: bool = false;

    #[inline(always)]
    fn eval(&self, _c2: f32, _one_minus_c: f32) -> f32 {
        1.0
    }
}

/// [`schlick`] in f32, from m = 1 − c formed in f64 by the caller: with f0 → 0 the value is
/// (1 − c)⁵ alone, which needs m's relative digits.
#[derive(Clone, Copy, Debug)]
pub struct SchlickF32 {
    f0: f32,
}

impl SchlickF32 {
    pub fn new(f0: f64) -> Self {
        SchlickF32 { f0: f0 as f32 }
    }
}

impl FastFresnel for SchlickF32 {
    const USES_ONE_MINUS_C: bool = true;

    #[inline(always)]
    fn eval(&self, _c2: f32, one_minus_c: f32) -> f32 {
        let m = one_minus_c.max(0.0);
        let m2 = m * m;
        self.f0 + (1.0 - self.f0) * (m2 * m2 * m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// cos θd from the cosine floor to 1 in geometric steps.
    fn cosines() -> impl Iterator<Item = f64> {
        (0..=2000).map(|i| 1e-6f64.powf(1.0 - i as f64 / 2000.0))
    }

    /// Both f32 dielectric forms against the f64 piece (the reference, itself checked against
    /// the spec's values), for η² − 1 from 1e-6 to the one-division limit and, for the
    /// two-division form, far past it; c from the cosine floor to 1.
    #[test]
    fn f32_dielectric_forms_match_f64() {
        let mut worst = [0.0f64; 2];
        for e in [
            1e-6, 1e-3, 0.5, 1.25, 40.0, 1443.0, 1e6, 0.99e8, 1e8, 1e10, 1e14,
        ] {
            let exact = Dielectric::Index { eta2_minus_1: e };
            let one = DielectricF32::new(&exact);
            assert_eq!(one.is_some(), e <= f64::from(DIELECTRIC_F32_MAX), "{e}");
            let wide = DielectricWideF32::new(&exact);
            for c64 in cosines() {
                let c = c64 as f32;
                let want = exact.eval(f64::from(c));
                if let Some(one) = one {
                    let got = one.eval(c * c, 0.0);
                    worst[0] = worst[0].max((f64::from(got) / want - 1.0).abs());
                }
                let got = wide.eval(c * c, 0.0);
                worst[1] = worst[1].max((f64::from(got) / want - 1.0).abs());
            }
        }
        // η² − 1 itself is rounded to f32 here, which moves F by up to ~2 ulp near grazing;
        // the forms add a few more.
        assert!(worst[0] < 1.5e-6 && worst[1] < 1.5e-6, "{worst:?}");
        for d in [Dielectric::Zero, Dielectric::One] {
            let want = d.eval(0.5) as f32;
            assert_eq!(
                DielectricF32::new(&d).map(|f| f.eval(0.25, 0.0)),
                Some(want)
            );
            assert_eq!(DielectricWideF32::new(&d).eval(0.25, 0.0), want);
        }
    }

    /// Schlick in f32 against the f64 form, f0 from 0 to 1, c from the floor to 1 (1 − c given
    /// exactly, as the models form it in f64).
    #[test]
    fn f32_schlick_matches_f64() {
        let mut worst = 0.0f64;
        for f0 in [0.0, 1e-6, 0.04, 0.5, 0.9, 1.0] {
            let fast = SchlickF32::new(f0);
            for c in cosines() {
                let m = 1.0 - c;
                let want = schlick(f64::from(f0 as f32), c);
                if want > 1e-30 {
                    let got = f64::from(fast.eval(0.0, m as f32));
                    worst = worst.max((got / want - 1.0).abs());
                }
            }
        }
        assert!(worst < 1e-6, "worst relative error {worst:e}");
    }
}
