//! f32 special functions for the `fast` paths, written as straight-line code (no table
//! look-ups, no data-dependent branches) so that loops calling them vectorise.
//!
//! - [`exp`]: Cody–Waite reduction x = k ln 2 + r, |r| ≤ ln 2 / 2, a degree-7 Taylor polynomial
//!   for e^r (truncation 5e-9), and 2^k built from exponent bits in two halves so that results
//!   down to the subnormal range (x ≥ −104) are formed without overflow of the bit field.
//! - [`erfc`]: the Chebyshev-fitted form erfc(z) = t·exp(−z² + P(t)), t = 1/(1 + z/2), with
//!   the coefficients of Press et al., *Numerical Recipes* (2nd ed., §6.2, "erfcc"), whose
//!   fractional error is below 1.2e-7 for every z ≥ 0.
//! - [`erfcx_small`]: e^(z²) erfc(z) for 0 ≤ z ≤ 6 as t·Q(t) with the same t and Q a
//!   degree-9 polynomial fitted for this crate (weighted least squares on Chebyshev nodes
//!   against 30-digit mpmath values of (1 + z/2) e^(z²) erfc(z); fit error 4.8e-9, 1.8e-7 with
//!   f32 rounding). It needs no exp, which is what Beckmann's Λ wants.

/// 1.5·2^23: adding and subtracting it rounds an f32 of magnitude < 2^22 to an integer.
const ROUND_MAGIC: f32 = 12_582_912.0;
const LOG2_E: f32 = std::f32::consts::LOG2_E;
/// ln 2 split so that k·LN2_HI is exact for |k| < 2^9 (LN2_HI has 15 significant bits).
const LN2_HI: f32 = 0.693_145_75;
const LN2_LO: f32 = 1.428_606_8e-6;

/// e^x for x in [−104, 88] (callers clamp); relative error about 2 ulp.
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    exp_split(x, 0.0)
}

/// e^(hi + lo) where hi carries an exactly known large part (e.g. −z² formed exactly) and
/// lo a small correction (|lo| ≲ 2): hi − k ln 2 is exact, so the rounding of hi + lo to one
/// f32 (an absolute error of ulp(hi)) never enters. hi + lo in [−104, 88].
#[inline(always)]
pub fn exp_split(hi: f32, lo: f32) -> f32 {
    // Rounding by the magic constant leaves k in the low mantissa bits, so no float-to-int
    // conversion is needed (it is slow to vectorise with saturation).
    let shifted = (hi + lo) * LOG2_E + ROUND_MAGIC;
    let kf = shifted - ROUND_MAGIC;
    let k = shifted.to_bits() as i32 - ROUND_MAGIC.to_bits() as i32;
    let r = ((hi - kf * LN2_HI) + lo) - kf * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0
                    + r * (1.0 / 24.0
                        + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0)))))));
    // 2^k as 2^k1 · 2^k2, both normal for k in [−151, 128].
    let k1 = k >> 1;
    let k2 = k - k1;
    let s1 = f32::from_bits(((k1 + 127) as u32) << 23);
    let s2 = f32::from_bits(((k2 + 127) as u32) << 23);
    p * s1 * s2
}

/// For z ≥ 0: returns (t, P(t)) with erfc(z) = t·exp(P(t))·exp(−z²), t = 1/(1 + z/2).
/// Keeping exp(−z²) apart lets a caller share it with other terms (Beckmann's Λ).
#[inline(always)]
pub fn erfc_scaled_tail(z: f32) -> (f32, f32) {
    let t = 1.0 / (1.0 + 0.5 * z);
    let p = -1.265_512_2
        + t * (1.000_023_7
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_204
                                + t * (1.488_515_9 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    (t, p)
}

/// erfc(z) for 0 ≤ z ≤ 10; relative error about 2e-7 in f32 for z ≤ 4 (measured in the
/// tests). z² is split as zh² + zl(z + zh) with zh holding z's top 12 bits, so zh² is exact
/// and the rounding of z² (1e-6 relative at z = 4) does not reach the result.
#[inline(always)]
pub fn erfc(z: f32) -> f32 {
    let (t, p) = erfc_scaled_tail(z);
    let zh = f32::from_bits(z.to_bits() & 0xFFFF_F000);
    let zl = z - zh;
    t * exp_split(-(zh * zh), p - zl * (z + zh))
}

/// e^(z²) erfc(z) for 0 ≤ z ≤ 6 (callers clamp), relative error about 2e-7.
#[inline(always)]
pub fn erfcx_small(z: f32) -> f32 {
    erfcx_from_t(1.0 / (1.0 + 0.5 * z))
}

/// [`erfcx_small`] from t = 1/(1 + z/2), for a caller that shares the division.
#[inline(always)]
pub fn erfcx_from_t(t: f32) -> f32 {
    let q = 2.819_957_5e-1
        + t * (2.841_518_8e-1
            + t * (2.281_713_3e-1
                + t * (2.733_091_3e-1
                    + t * (-2.338_061_7e-1
                        + t * (6.694_532e-1
                            + t * (-9.640_628e-1
                                + t * (6.465_965e-1
                                    + t * (-2.147_750_8e-1 + t * 2.896_629_5e-2))))))));
    t * q
}
