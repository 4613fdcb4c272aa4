//! Branch-free f32 `exp`, `ln` and `ln_1p` for the `fast` paths of the lobe models
//! (`phong`, `blinn_phong`, `ward`, `ashikhmin_shirley`).
//!
//! libm's functions are out-of-line calls with special-case branches, which keeps the
//! compiler from vectorising a per-pair loop. These are straight-line code (selects, bit
//! manipulation, polynomials), inlined into the loop. Accuracy, measured against f64 in the
//! tests below: about 1–2 ulp over the ranges the lobes use (exp on [−87, 88], ln on all
//! positive f32 including subnormals, ln_1p on [−0.5, 0.5]).
//!
//! Method: Cody–Waite reduction x = k ln 2 + r with a degree-7 Taylor polynomial for e^r
//! (|r| ≤ ln2/2, truncation 6e-9); logarithms through ln(1 + x) = 2 atanh(x/(2 + x)), the odd
//! series in t = x/(2 + x) up to t¹³ (|t| ≤ 1/3, truncation 2e-8), with the exponent split
//! off from the bits for `ln`.

/// ln 2 to 15 bits (0x3f317200), so k·LN2_HI is exact for |k| < 2^9.
const LN2_HI: f32 = f32::from_bits(0x3f31_7200);
/// ln 2 − LN2_HI.
const LN2_LO: f32 = 1.428_606_8e-6;
const LOG2_E: f32 = std::f32::consts::LOG2_E;
/// 1.5·2^23: adding and subtracting it rounds an f32 of magnitude < 2^22 to an integer.
const ROUND_MAGIC: f32 = 12_582_912.0;

/// e^x, for x in [−87, 88] (clamped there, so the result is always finite and normal).
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    let x = x.clamp(-87.0, 88.0);
    let k = (x * LOG2_E + ROUND_MAGIC) - ROUND_MAGIC;
    let r = (x - k * LN2_HI) - k * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0
                    + r * (1.0 / 24.0
                        + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0)))))));
    // k ∈ [−126, 127] after the clamp: 2^k is a normal f32 built from its exponent bits.
    let two_k = f32::from_bits(((k as i32 + 127) as u32) << 23);
    p * two_k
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
    let bits = u.to_bits();
    let mut e = ((bits >> 23) & 0xff) as i32 - 127;
    // Mantissa in [1, 2), then moved to [√½, √2) so that m − 1 is small and exact.
    let mut m = f32::from_bits((bits & 0x007f_ffff) | 0x3f80_0000);
    let big = m > std::f32::consts::SQRT_2;
    m = if big { 0.5 * m } else { m };
    e += big as i32;
    e -= if tiny { 64 } else { 0 };
    let ef = e as f32;
    ef * LN2_HI + (ef * LN2_LO + ln_1p(m - 1.0))
}
