//! Accuracy of the branch-free f32 functions of `special::f32_math` against f64 (log2 and
//! exp2 are tested in the module itself).

use brdf::special::f32_math::{
    erfc, erfc_scaled_tail, erfcx_small, exp, exp_d5, exp_wide, ln, ln_1p, ln_complement_f64,
};

fn ulps(got: f32, want: f64) -> f64 {
    let ulp = (want.abs() as f32).max(f32::MIN_POSITIVE);
    let spacing = (f32::from_bits(ulp.to_bits() + 1) - ulp) as f64;
    (got as f64 - want).abs() / spacing
}

#[test]
fn exp_accuracy() {
    let mut worst: f64 = 0.0;
    for i in 0..=200_000 {
        let x = -87.0 + 175.0 * i as f32 / 200_000.0;
        worst = worst.max(ulps(exp(x), (x as f64).exp()));
    }
    assert!(worst <= 2.0, "exp: {worst} ulp");
    assert_eq!(exp(0.0), 1.0);
    assert!(exp(f32::NEG_INFINITY).is_finite() && exp(f32::INFINITY).is_finite());
}

/// The degree-5 exp: relative error against f64 `exp` of the same f32 argument (reference:
/// the f64 library function, ~1e-16, far below what is asserted) over its whole range.
#[test]
fn exp_d5_accuracy() {
    let mut worst: f64 = 0.0;
    for i in 0..=400_000 {
        let x = -87.0 + 175.0 * i as f32 / 400_000.0;
        let want = (x as f64).exp();
        worst = worst.max((exp_d5(x) as f64 / want - 1.0).abs());
    }
    assert!(worst <= 2.5e-7, "exp_d5 worst relative error {worst:.3e}");
    assert!(worst > 0.0);
    assert!(exp_d5(-1e9) > 0.0 && exp_d5(-1e9).is_normal() && exp_d5(1e9).is_finite());
    println!("exp_d5 worst relative error {worst:.3e}");
}

#[test]
fn ln_accuracy() {
    let mut worst: f64 = 0.0;
    let mut u = 1e-43f32; // subnormal, but far enough above 1.4e-45 that u *= 1.37 moves
    while u < 1e30 {
        for m in [1.0f32, 1.1, 1.3, 1.41, 1.42, 1.7, 1.99] {
            let v = u * m;
            let want = (v as f64).ln();
            // Relative for |ln| ≥ 1e-3, absolute near u = 1 (ln_1p covers that side).
            let err = if want.abs() > 1e-3 {
                ulps(ln(v), want)
            } else {
                (ln(v) as f64 - want).abs() / f32::EPSILON as f64
            };
            worst = worst.max(err);
        }
        u *= 1.37;
    }
    assert!(worst <= 2.0, "ln: {worst} ulp");
}

#[test]
fn ln_1p_accuracy() {
    let mut worst: f64 = 0.0;
    for i in 0..=100_000 {
        let x = -0.5 + i as f32 / 100_000.0;
        if x == 0.0 {
            continue;
        }
        worst = worst.max(ulps(ln_1p(x), (x as f64).ln_1p()));
    }
    for k in 0..140 {
        let x = -(2f32.powi(-k));
        if x < -0.5 {
            continue;
        }
        worst = worst.max(ulps(ln_1p(x), (x as f64).ln_1p()));
        worst = worst.max(ulps(ln_1p(-x), (-x as f64).ln_1p()));
    }
    assert!(worst <= 2.0, "ln_1p: {worst} ulp");
}

/// The wide exp (subnormal results, used by `cook_torrance`) and the erfc family.
#[test]
fn exp_wide_and_erfc_accuracy() {
    let mut worst_exp: f64 = 0.0;
    for k in 0..=200_000 {
        let x = -104.0 + k as f64 * (192.0 / 200_000.0);
        let got = exp_wide(x as f32) as f64;
        let want = (x as f32 as f64).exp();
        if want > 1.2e-38 {
            worst_exp = worst_exp.max((got / want - 1.0).abs());
        }
    }
    let (mut worst_erfc, mut worst_erfcx, mut worst_libm): (f64, f64, f64) = (0.0, 0.0, 0.0);
    let (mut worst_fit, mut worst_fit6): (f64, f64) = (0.0, 0.0);
    for k in 0..=40_000 {
        let zf = (k as f64 * 1e-4) as f32;
        let want = libm::erfc(zf as f64);
        worst_erfc = worst_erfc.max((erfc(zf) as f64 / want - 1.0).abs());
        worst_libm = worst_libm.max((libm::erfcf(zf) as f64 / want - 1.0).abs());
        // The scaled part t·e^P(t) = e^(z²) erfc(z) that Beckmann's Λ uses.
        let (t, p) = erfc_scaled_tail(zf);
        let z = zf as f64;
        let want_x = want * (z * z).exp();
        worst_erfcx = worst_erfcx.max(((t * exp_wide(p)) as f64 / want_x - 1.0).abs());
        worst_fit = worst_fit.max((erfcx_small(zf) as f64 / want_x - 1.0).abs());
    }
    // The fitted e^(z²) erfc(z) up to its end at z = 6.
    for k in 40_000..=60_000 {
        let zf = (k as f64 * 1e-4) as f32;
        let z = zf as f64;
        let want_x = libm::erfc(z) * (z * z).exp();
        worst_fit6 = worst_fit6.max((erfcx_small(zf) as f64 / want_x - 1.0).abs());
    }
    println!(
        "exp_wide worst rel err {worst_exp:.3e}; erfc (z ≤ 4) {worst_erfc:.3e}; \
         e^(z²) erfc {worst_erfcx:.3e}; libm::erfcf {worst_libm:.3e}; \
         fitted e^(z²) erfc {worst_fit:.3e} (z ≤ 4), {worst_fit6:.3e} (4 < z ≤ 6)"
    );
    assert!(
        worst_fit < 4e-7 && worst_fit6 < 4e-7,
        "erfcx fit {worst_fit:e} {worst_fit6:e}"
    );
    assert!(worst_exp < 4e-7, "exp {worst_exp:e}");
    assert!(worst_erfc < 5e-7, "erfc {worst_erfc:e}");
    assert!(worst_erfcx < 5e-7, "erfcx {worst_erfcx:e}");
}

/// ln c from (d, c = 1 − d) in f64 against libm's ln_1p(−d) and ln(c) in f64: ~1e-11
/// relative from d → 0 (where c rounds to 1) to c → 0 (the lobes' exponents n·ln c reach
/// ~100, so 1e-11 leaves their f32 exponential as the only visible error).
#[test]
fn ln_complement_f64_accuracy() {
    let err = |d: f64| -> f64 {
        let c = 1.0 - d;
        let want = (-d).ln_1p();
        (ln_complement_f64(d, c) - want).abs() / want.abs()
    };
    let mut worst: f64 = 0.0;
    // d from 1e-30 up to 1/2, log-spaced.
    let mut d = 1e-30f64;
    while d < 0.5 {
        worst = worst.max(err(d));
        d *= 1.0 + 1.7e-3;
    }
    // d from 1/2 to 1.
    for i in 0..100_000 {
        worst = worst.max(err(0.5 + 0.5 * i as f64 / 100_000.0));
    }
    // c from 1/2 down to 1e-300 (1 − c is not exact for c < 2^−53, so d = 1 is passed and
    // the reference is ln c).
    let mut c = 0.5f64;
    while c > 1e-300 {
        worst = worst.max((ln_complement_f64(1.0, c) - c.ln()).abs() / c.ln().abs());
        c *= 0.77;
    }
    assert_eq!(ln_complement_f64(0.0, 1.0), 0.0);
    println!("ln_complement_f64 worst rel. err {worst:.3e}");
    assert!(worst < 5e-11, "ln_complement_f64: {worst:e}");
}

#[test]
fn exp_m1_accuracy() {
    use brdf::special::f32_math::exp_m1;
    let mut worst: f64 = 0.0;
    for i in 0..=200_000 {
        let x = -87.0 + 175.0 * i as f32 / 200_000.0;
        worst = worst.max(ulps(exp_m1(x), (x as f64).exp_m1()));
    }
    // Near 0, where e^x − 1 would cancel: relative digits kept down to the smallest normal.
    for k in 0..126 {
        for sign in [1.0f32, -1.0] {
            let x = sign * 2f32.powi(-k) * 1.37;
            worst = worst.max(ulps(exp_m1(x), (x as f64).exp_m1()));
        }
    }
    assert!(worst <= 3.0, "exp_m1: {worst} ulp");
    assert_eq!(exp_m1(0.0), 0.0);
    assert!(exp_m1(f32::INFINITY).is_finite() && exp_m1(f32::NEG_INFINITY) == -1.0);
}
