//! Branch-free f32 log2 and exp2 for the `fast` paths (Löw models' (1 + y)^(−C)).
//!
//! Plain arithmetic and bit manipulation only (no calls into libm), so a loop over them can be
//! vectorised. Both are accurate to a few f32 ulps over the ranges used: log2 for positive
//! normal arguments, exp2 for any argument (results below 2^−126 are returned as 0).

/// log2(x) for positive, normal, finite x: exponent from the bits, and
/// ln m = 2 atanh(s), s = (m − 1)/(m + 1), on the mantissa m ∈ [√½, √2).
#[inline(always)]
pub fn log2_f32(x: f32) -> f32 {
    let bits = x.to_bits();
    let mut e = (((bits >> 23) & 0xff) as i32).wrapping_sub(127);
    let mut m = f32::from_bits((bits & 0x007f_ffff) | 0x3f80_0000);
    // Centre the mantissa on 1 so that |s| ≤ 0.172.
    let big = m > std::f32::consts::SQRT_2;
    m = if big { 0.5 * m } else { m };
    e = e.wrapping_add(big as i32);
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    let series = 1.0 + s2 * (1.0 / 3.0 + s2 * (1.0 / 5.0 + s2 * (1.0 / 7.0 + s2 * (1.0 / 9.0))));
    e as f32 + (2.0 * std::f32::consts::LOG2_E) * s * series
}

/// 2^t: nearest-integer split t = n + f (|f| ≤ ½) by the 1.5·2²³ rounding trick, a degree-7
/// Taylor polynomial for e^(f ln 2), and the exponent written into the bits. Arguments below
/// −126 give exactly 0 (never a subnormal with lost digits); above 127 they are clamped.
#[inline(always)]
pub fn exp2_f32(t: f32) -> f32 {
    const ROUND: f32 = 12_582_912.0; // 1.5·2²³
    let tc = t.clamp(-126.0, 127.0);
    let shifted = tc + ROUND;
    let n = shifted - ROUND;
    let n_int = (shifted.to_bits() as i32).wrapping_sub(0x4b40_0000);
    let z = (tc - n) * std::f32::consts::LN_2;
    let p = 1.0
        + z * (1.0
            + z * (0.5
                + z * (1.0 / 6.0
                    + z * (1.0 / 24.0
                        + z * (1.0 / 120.0 + z * (1.0 / 720.0 + z * (1.0 / 5040.0)))))));
    let scale = f32::from_bits((n_int.wrapping_add(127) as u32) << 23);
    if t < -126.0 {
        0.0
    } else {
        p * scale
    }
}

/// (1 + y)^(−c) = 2^(−c·log2(1 + y)) for y ≥ 0. Rounding 1 + y to f32 changes ln(1 + y) by at
/// most one unit roundoff, so the relative error of the power stays ≈ c·6e-8 even as y → 0.
#[inline(always)]
pub fn inv_pow1p_f32(y: f32, c: f32) -> f32 {
    exp2_f32(-c * log2_f32(1.0 + y))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log2_and_exp2_match_f64() {
        let mut worst = 0.0f64;
        let mut x = 1.0f32;
        while x < 1e9 {
            let got = log2_f32(x) as f64;
            let want = (x as f64).log2();
            worst = worst.max((got - want).abs());
            x *= 1.000_37;
        }
        assert!(worst < 2e-6, "log2 abs error {worst}");
        let mut worst = 0.0f64;
        let mut t = -125.9f32;
        while t < 126.0 {
            let got = exp2_f32(t) as f64;
            let want = (t as f64).exp2();
            worst = worst.max((got - want).abs() / want);
            t += 0.0123;
        }
        assert!(worst < 3e-7, "exp2 rel error {worst}");
        assert_eq!(exp2_f32(-200.0), 0.0);
        assert!(exp2_f32(200.0).is_finite());
    }
}
