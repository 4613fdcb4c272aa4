//! f32 special functions for the `fast` paths, written as straight-line code (selects, bit
//! manipulation, polynomials; no table look-ups, no libm calls, no data-dependent branches)
//! so that the per-pair loops calling them are inlined and vectorise.
//!
//! Exponentials share one reduction (x = k ln 2 + r by the 1.5·2²³ rounding trick, a
//! degree-7 Taylor polynomial for e^r, |r| ≤ ln 2/2, truncation ≈ 6e-9, 2^k from exponent
//! bits); logarithms share the split of the exponent off the bits with the mantissa moved to
//! [√½, √2). The variants differ in the range they must cover, which is their contract:
//!
//! - [`exp`]: the lobe models (`phong`, `blinn_phong`, `ward`, `ashikhmin_shirley`): x clamped
//!   to [−87, 88], so the result is always a finite normal f32 (the biased lobe never leaves
//!   that range); about 1–2 ulp.
//! - [`exp_wide`], [`exp_split`]: `cook_torrance`'s Beckmann D and Λ need results down to the
//!   subnormal range (x ≥ −104): 2^k is built in two halves so the exponent field never
//!   overflows; no clamp (callers clamp). [`exp_split`] takes the argument as hi + lo so that
//!   the rounding of the sum never enters.
//! - [`exp2`]: the Löw models' (1 + y)^(−C): any argument, exactly 0 below 2^−126 (never a
//!   subnormal with lost digits), clamped above 127.
//! - [`exp_m1`]: `bagher_sgd`'s fitted G1, 1 − λ·(e^x − 1) with λ up to 1e8: e^x − 1 to full
//!   relative accuracy as x → 0, x clamped to [−87, 88].
//! - [`ln`] (all positive f32, subnormals included) and [`ln_1p`] ([−½, ½], full relative
//!   accuracy at 0) through 2 atanh(t), t = x/(2 + x), to t¹³; about 1–2 ulp.
//! - [`ln_complement_f64`]: the lobe models' ln cos, in f64 (their exponents reach ~100, so
//!   an f32 logarithm's ulp would show in the lobe), with the same reduction.
//! - [`log2`]: positive normal arguments, 2 atanh(s), s = (m − 1)/(m + 1), to s⁹ (absolute
//!   error ≲ 2e-6, which is what the Löw exponents need).
//! - [`erfc`], [`erfc_scaled_tail`]: the Chebyshev-fitted form erfc(z) = t·exp(−z² + P(t)),
//!   t = 1/(1 + z/2), with the coefficients of Press et al., *Numerical Recipes* (2nd ed.,
//!   §6.2, "erfcc"), fractional error below 1.2e-7 for every z ≥ 0.
//! - [`erfcx_small`]: e^(z²) erfc(z) for 0 ≤ z ≤ 6 as t·Q(t) with the same t and Q a degree-9
//!   polynomial fitted for this crate (weighted least squares on Chebyshev nodes against
//!   30-digit mpmath values of (1 + z/2) e^(z²) erfc(z); fit error 4.8e-9, 1.8e-7 with f32
//!   rounding). It needs no exp, which is what Beckmann's Λ wants.

/// 1.5·2^23: adding and subtracting it rounds an f32 of magnitude < 2^22 to an integer.
const ROUND_MAGIC: f32 = 12_582_912.0;
const LOG2_E: f32 = std::f32::consts::LOG2_E;
/// ln 2 to 15 bits (0x3f317200), so k·LN2_HI is exact for |k| < 2^9.
const LN2_HI: f32 = f32::from_bits(0x3f31_7200);
/// ln 2 − LN2_HI.
const LN2_LO: f32 = 1.428_606_8e-6;

/// e^r for |r| ≤ ln 2/2: degree-7 Taylor polynomial (truncation ≈ 6e-9), summed in Estrin's
/// order: half the dependent chain of Horner's, which matters in latency-bound loops.
#[inline(always)]
fn exp_reduced(r: f32) -> f32 {
    let r2 = r * r;
    let r4 = r2 * r2;
    let p01 = 1.0 + r;
    let p23 = 0.5 + r * (1.0 / 6.0);
    let p45 = 1.0 / 24.0 + r * (1.0 / 120.0);
    let p67 = 1.0 / 720.0 + r * (1.0 / 5040.0);
    (p01 + r2 * p23) + r4 * (p45 + r2 * p67)
}

/// 2^k for k in [−126, 127], from the exponent bits.
#[inline(always)]
fn pow2i(k: i32) -> f32 {
    f32::from_bits((k.wrapping_add(127) as u32) << 23)
}

/// The exponent e and mantissa m ∈ [√½, √2) of a positive normal x = 2^e·m.
#[inline(always)]
fn split_exponent(x: f32) -> (i32, f32) {
    let bits = x.to_bits();
    let e = (((bits >> 23) & 0xff) as i32).wrapping_sub(127);
    let m = f32::from_bits((bits & 0x007f_ffff) | 0x3f80_0000);
    let big = m > std::f32::consts::SQRT_2;
    (e.wrapping_add(big as i32), if big { 0.5 * m } else { m })
}

/// e^x, for x in [−87, 88] (clamped there, so the result is always finite and normal).
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    let x = x.clamp(-87.0, 88.0);
    let shifted = x * LOG2_E + ROUND_MAGIC;
    let k = shifted - ROUND_MAGIC;
    let r = (x - k * LN2_HI) - k * LN2_LO;
    // k ∈ [−126, 127] after the clamp: 2^k is a normal f32. k as an integer from the low
    // mantissa bits (as in `exp_split`): `k as i32` saturates, which does not vectorise.
    let k_int = (shifted.to_bits() as i32).wrapping_sub(ROUND_MAGIC.to_bits() as i32);
    exp_reduced(r) * pow2i(k_int)
}

/// e^x for x in [−87, 88] (clamped, so always a finite normal f32) with a degree-5
/// polynomial instead of [`exp`]'s degree 7, evaluated in Estrin's order (a shorter
/// dependency chain): about 1.8e-7 relative (fit 1.06e-7 plus f32 rounding), for callers whose
/// own argument rounding is far larger (an f32 exponent of magnitude ~80 already carries
/// 3.8e-6). The coefficients minimise the relative error of e^r on |r| ≤ ln 2/2 with the
/// first two fixed at 1 (iteratively reweighted least squares on 4000 Chebyshev nodes, checked
/// with mpmath at 40 digits after rounding them to f32).
#[inline(always)]
pub fn exp_d5(x: f32) -> f32 {
    const C2: f32 = 0.499_992_3;
    const C3: f32 = 0.166_671_14;
    const C4: f32 = 0.041_890_12;
    const C5: f32 = 0.008_312_527;
    let x = x.clamp(-87.0, 88.0);
    let shifted = x * LOG2_E + ROUND_MAGIC;
    let kf = shifted - ROUND_MAGIC;
    let k = shifted.to_bits() as i32 - ROUND_MAGIC.to_bits() as i32;
    let r = (x - kf * LN2_HI) - kf * LN2_LO;
    let r2 = r * r;
    let tail = r2 * ((C2 + C3 * r) + r2 * (C4 + C5 * r));
    // k ∈ [−126, 127] after the clamp: 2^k is a normal f32.
    (1.0 + (r + tail)) * pow2i(k)
}

/// e^x for x in [−104, 88] (callers clamp), subnormal results included; about 2 ulp.
#[inline(always)]
pub fn exp_wide(x: f32) -> f32 {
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
    // 2^k as 2^k1 · 2^k2, both normal for k in [−151, 128].
    let k1 = k >> 1;
    exp_reduced(r) * pow2i(k1) * pow2i(k - k1)
}

/// 2^t: t = n + f (|f| ≤ ½), e^(f ln 2) by the polynomial, n into the exponent bits.
/// Arguments below −126 give exactly 0 (never a subnormal with lost digits); above 127 they
/// are clamped.
#[inline(always)]
pub fn exp2(t: f32) -> f32 {
    let tc = t.clamp(-126.0, 127.0);
    let shifted = tc + ROUND_MAGIC;
    let n = shifted - ROUND_MAGIC;
    let n_int = (shifted.to_bits() as i32).wrapping_sub(ROUND_MAGIC.to_bits() as i32);
    let p = exp_reduced((tc - n) * std::f32::consts::LN_2);
    if t < -126.0 {
        0.0
    } else {
        p * pow2i(n_int)
    }
}

/// 2 atanh(t) = ln((1 + t)/(1 − t)) for |t| ≤ 1/3.
#[inline(always)]
fn two_atanh(t: f32) -> f32 {
    let t2 = t * t;
    let tail = t2
        * (1.0 / 3.0
            + t2 * (1.0 / 5.0
                + t2 * (1.0 / 7.0 + t2 * (1.0 / 9.0 + t2 * (1.0 / 11.0 + t2 * (1.0 / 13.0))))));
    2.0 * t + 2.0 * t * tail
}

/// ln(1 + x) for x in [−0.5, 0.5], to full relative accuracy as x → 0.
#[inline(always)]
pub fn ln_1p(x: f32) -> f32 {
    two_atanh(x / (2.0 + x))
}

/// ln(u) for u > 0 (subnormals included); the value for u ≤ 0 is unspecified (callers
/// select it away).
#[inline(always)]
pub fn ln(u: f32) -> f32 {
    // Subnormals: scale by 2^64 first, so the exponent field is meaningful.
    let tiny = u < f32::MIN_POSITIVE;
    let u = if tiny {
        u * 18_446_744_073_709_551_616.0
    } else {
        u
    };
    let (e, m) = split_exponent(u);
    let e = e - if tiny { 64 } else { 0 };
    let ef = e as f32;
    ef * LN2_HI + (ef * LN2_LO + ln_1p(m - 1.0))
}

/// log2(x) for positive, normal, finite x: ln m = 2 atanh(s), s = (m − 1)/(m + 1), |s| ≤ 0.172.
#[inline(always)]
pub fn log2(x: f32) -> f32 {
    let (e, m) = split_exponent(x);
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    let series = 1.0 + s2 * (1.0 / 3.0 + s2 * (1.0 / 5.0 + s2 * (1.0 / 7.0 + s2 * (1.0 / 9.0))));
    e as f32 + (2.0 * std::f32::consts::LOG2_E) * s * series
}

/// (1 + y)^(−c) = 2^(−c·log2(1 + y)) for y ≥ 0. Rounding 1 + y to f32 changes ln(1 + y) by at
/// most one unit roundoff, so the relative error of the power stays ≈ c·6e-8 even as y → 0.
#[inline(always)]
pub fn inv_pow1p(y: f32, c: f32) -> f32 {
    exp2(-c * log2(1.0 + y))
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

/// [`erfcx_small`] from t = 1/(1 + z/2), for a caller that shares the division. Q is summed
/// in Estrin's order (Beckmann's Λ is latency-bound, and this halves the dependent chain).
#[inline(always)]
pub fn erfcx_from_t(t: f32) -> f32 {
    const C: [f32; 10] = [
        2.819_957_5e-1,
        2.841_518_8e-1,
        2.281_713_3e-1,
        2.733_091_3e-1,
        -2.338_061_7e-1,
        6.694_532e-1,
        -9.640_628e-1,
        6.465_965e-1,
        -2.147_750_8e-1,
        2.896_629_5e-2,
    ];
    let t2 = t * t;
    let t4 = t2 * t2;
    let t8 = t4 * t4;
    let p01 = C[0] + C[1] * t;
    let p23 = C[2] + C[3] * t;
    let p45 = C[4] + C[5] * t;
    let p67 = C[6] + C[7] * t;
    let p89 = C[8] + C[9] * t;
    let q = (p01 + t2 * p23) + t4 * (p45 + t2 * p67) + t8 * p89;
    t * q
}

/// ln c for c = 1 − d > 0 in f64, given both d and c as formed in f64 (e.g. d = 1 − cos α
/// from the components and c = 1 − d): ln_1p(−d) for d < 0.29, where c has lost the relative
/// digits of ln c ≈ −d, else ln c (c ≤ 0.71 then carries its full digits). For the lobe
/// models' exponents n·ln c, which reach ~100: an f32 logarithm's 1–2 ulp (and the rounding
/// of d, c and n to f32) would move the lobe by up to ~2.5e-5 there, while this form's ~1e-12
/// relative error leaves only the f32 exponential's. Branch-free f64 (selects, bit
/// manipulation, one division, a polynomial), so the loops calling it vectorise:
/// 2 atanh(t), t = y/(2 + y) with y = −d or the mantissa of c in [√½, √2) minus 1, so
/// |t| ≤ 0.1716, and the series to t¹³ (truncation ≤ t¹⁴/15 ≈ 1.3e-12 relative). The
/// exponent of c is read into an f64 by the 2⁵² trick (no integer conversion, which AVX2
/// lacks for 64-bit lanes). The value for c ≤ 0 is unspecified (callers select it away).
#[inline(always)]
pub fn ln_complement_f64(d: f64, c: f64) -> f64 {
    const TWO_52: f64 = 4_503_599_627_370_496.0;
    let bits = c.max(f64::MIN_POSITIVE).to_bits();
    let m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    let e = f64::from_bits((bits >> 52) | 0x4330_0000_0000_0000) - (TWO_52 + 1023.0);
    let big = m > std::f64::consts::SQRT_2;
    let (e, m) = if big { (e + 1.0, 0.5 * m) } else { (e, m) };
    let near_one = d < 0.29;
    let y = if near_one { -d } else { m - 1.0 };
    let e = if near_one { 0.0 } else { e };
    let t = y / (2.0 + y);
    let t2 = t * t;
    let t4 = t2 * t2;
    // Σ t²ᵏ/(2k + 1) for k = 1 … 6, in Estrin's order (a shorter dependent chain).
    let p12 = 1.0 / 3.0 + t2 * (1.0 / 5.0);
    let p34 = 1.0 / 7.0 + t2 * (1.0 / 9.0);
    let p56 = 1.0 / 11.0 + t2 * (1.0 / 13.0);
    let tail = t2 * ((p12 + t4 * p34) + (t4 * t4) * p56);
    e * std::f64::consts::LN_2 + (2.0 * t + 2.0 * t * tail)
}

/// e^x − 1 for x in [−87, 88] (clamped), keeping its relative digits as x → 0 (about 2 ulp):
/// x = k ln 2 + r as in [`exp`], then 2^k (e^r − 1) + (2^k − 1) with e^r − 1 a degree-8 Taylor
/// polynomial without its leading 1 (truncation ≈ 6e-10 relative), so k = 0 never subtracts.
#[inline(always)]
pub fn exp_m1(x: f32) -> f32 {
    let x = x.clamp(-87.0, 88.0);
    // k from the low mantissa bits of the rounded sum, as in [`exp_split`]: no saturating
    // float-to-int conversion, which does not vectorise.
    let shifted = x * LOG2_E + ROUND_MAGIC;
    let k = shifted - ROUND_MAGIC;
    let k_int = (shifted.to_bits() as i32).wrapping_sub(ROUND_MAGIC.to_bits() as i32);
    let r = (x - k * LN2_HI) - k * LN2_LO;
    let em1_r = r
        * (1.0
            + r * (0.5
                + r * (1.0 / 6.0
                    + r * (1.0 / 24.0
                        + r * (1.0 / 120.0
                            + r * (1.0 / 720.0 + r * (1.0 / 5040.0 + r * (1.0 / 40320.0))))))));
    let two_k = pow2i(k_int);
    two_k * em1_r + (two_k - 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log2_and_exp2_match_f64() {
        let mut worst = 0.0f64;
        let mut x = 1.0f32;
        while x < 1e9 {
            let got = log2(x) as f64;
            let want = (x as f64).log2();
            worst = worst.max((got - want).abs());
            x *= 1.000_37;
        }
        assert!(worst < 2e-6, "log2 abs error {worst}");
        let mut worst = 0.0f64;
        let mut t = -125.9f32;
        while t < 126.0 {
            let got = exp2(t) as f64;
            let want = (t as f64).exp2();
            worst = worst.max((got - want).abs() / want);
            t += 0.0123;
        }
        assert!(worst < 3e-7, "exp2 rel error {worst}");
        assert_eq!(exp2(-200.0), 0.0);
        assert!(exp2(200.0).is_finite());
    }
}
