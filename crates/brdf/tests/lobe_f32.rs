//! Accuracy of the branch-free f32 functions of `special::lobe_f32` against f64.

use brdf::special::lobe_f32::{exp, ln, ln_1p};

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
