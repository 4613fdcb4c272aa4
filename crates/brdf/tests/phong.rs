//! Tests of `phong` (`docs/models/phong.md`): reference values, identities, extremes, reciprocity
//! of `normalized`, and the fast path against the reference.

mod common;

use brdf::Brdf;
use common::*;
use glam::DVec3;
use proptest::prelude::*;
use std::f64::consts::PI;

const VARIANTS: [&str; 2] = ["normalized", "original"];

fn phong(kd: f64, ks: f64, n: f64, variant: &str) -> Box<dyn Brdf> {
    make(
        "phong",
        &[
            ("kd", num(kd)),
            ("ks", num(ks)),
            ("exponent", num(n)),
            ("variant", name(variant)),
        ],
    )
}

fn config_a() -> (DVec3, DVec3) {
    (deg(30.0, 0.0), deg(45.0, 150.0))
}

fn config_b() -> (DVec3, DVec3) {
    (deg(75.0, 0.0), deg(80.0, 200.0))
}

#[test]
fn catalogue_matches_spec() {
    let m = brdf::models::find("phong").unwrap();
    let info = m.info();
    let names: Vec<&str> = info.parameters.iter().map(|p| p.name).collect();
    assert_eq!(names, ["kd", "ks", "exponent", "variant"]);
    assert!(!info.reciprocal);
    assert!(info.isotropic);
    let e = &info.parameters[2];
    assert_eq!((e.min, e.max), (Some(0.0), Some(1e6)));
    assert_eq!(
        info.parameters[3].values.unwrap(),
        ["normalized", "original"]
    );
    assert!(phong(0.5, 0.5, 32.0, "normalized").reciprocal());
    assert!(!phong(0.5, 0.5, 32.0, "original").reciprocal());
}

// reference: docs/models/phong.md "Reference values", computed there with mpmath (30–40 digits).
#[test]
fn reference_values() {
    let (a_i, a_o) = config_a();
    let (b_i, b_o) = config_b();
    let tol = 1e-10;
    // R(wi)·wo at A and B, through the lobe at n = 1: with ks = 1, original, f = c / cos θi.
    let c_a = f0(&*phong(0.0, 1.0, 1.0, "original"), a_i, a_o, specular()) * a_i.z;
    assert_rel(c_a, 0.918558653543692, tol, "c at A");
    let c_b = f0(&*phong(0.0, 1.0, 1.0, "original"), b_i, b_o, specular()) * b_i.z;
    assert_rel(c_b, 0.938827228678551, tol, "c at B");

    type Case<'a> = (DVec3, DVec3, f64, f64, f64, &'a str, f64, Option<f64>);
    let cases: [Case; 6] = [
        (
            a_i,
            a_o,
            0.0,
            1.0,
            10.0,
            "normalized",
            0.816714576607668,
            None,
        ),
        (
            a_i,
            a_o,
            0.0,
            1.0,
            10.0,
            "original",
            0.493785459937269,
            None,
        ),
        (
            a_i,
            a_o,
            0.5,
            0.5,
            32.0,
            "normalized",
            0.178521129703,
            Some(0.337676072795),
        ),
        (
            a_i,
            a_o,
            0.5,
            0.5,
            32.0,
            "original",
            0.0380942954775,
            Some(0.197249238569),
        ),
        (
            b_i,
            b_o,
            0.5,
            0.5,
            32.0,
            "normalized",
            0.358930788989,
            Some(0.518085732081),
        ),
        (
            b_i,
            b_o,
            0.5,
            0.5,
            32.0,
            "original",
            0.256280424302,
            Some(0.415435367394),
        ),
    ];
    for (wi, wo, kd, ks, n, variant, spec, total) in cases {
        let b = phong(kd, ks, n, variant);
        let what = format!("{variant} n = {n}");
        assert_rel(
            f0(&*b, wi, wo, specular()),
            spec,
            tol,
            &format!("{what} specular"),
        );
        if let Some(t) = total {
            assert_rel(f0(&*b, wi, wo, all()), t, tol, &format!("{what} total"));
        }
    }
    // The stable form at n = 1e6: lobe = cos(1e-3)^(1e6) = 0.606530609168.
    let b = phong(0.0, 1.0, 1e6, "normalized");
    let wo = brdf::geometry::from_angles(1e-3, 0.0);
    assert_rel(
        f0(&*b, DVec3::Z, wo, specular()),
        96532.5376504,
        tol,
        "n = 1e6",
    );
    let lobe = f0(&*phong(0.0, 1.0, 1e6, "original"), DVec3::Z, wo, specular());
    assert_rel(lobe, 0.606530609168, 1e-11 / 0.6, "lobe at n = 1e6");
}

/// The defaults are the spec's defaults (kd = ks = 0.5, n = 32, normalized).
#[test]
fn defaults() {
    let (wi, wo) = config_a();
    let b = make("phong", &[]);
    assert_rel(
        f0(&*b, wi, wo, all()),
        0.337676072795,
        1e-10,
        "defaults total at A",
    );
}

/// Closed forms: the diffuse part is kd/π per channel; the normalized lobe at its peak is
/// ks (n + 2)/(2π) and original's is ks / cos θi; the lobe is 0 once c ≤ 0 (n = 0 too).
#[test]
fn closed_forms() {
    let b = make(
        "phong",
        &[
            ("kd", rgb(0.1, 0.2, 0.3)),
            ("ks", rgb(0.4, 0.5, 0.6)),
            ("exponent", num(7.0)),
        ],
    );
    let (wi, wo) = config_b();
    let d = brdf::eval_pair(&*b, wi, wo, diffuse());
    for (ch, kd) in [0.1, 0.2, 0.3].into_iter().enumerate() {
        assert_rel(d[ch], kd / PI, 1e-15, "diffuse");
    }
    for theta in [0.0, 20.0, 60.0, 89.0] {
        let wi = deg(theta, 30.0);
        let s = brdf::eval_pair(&*b, wi, mirror(wi), specular());
        for (ch, ks) in [0.4, 0.5, 0.6].into_iter().enumerate() {
            assert_rel(s[ch], ks * 9.0 / (2.0 * PI), 1e-14, "normalized peak");
        }
        let o = phong(0.0, 1.0, 1e6, "original");
        assert_rel(
            f0(&*o, wi, mirror(wi), specular()),
            1.0 / wi.z,
            1e-14,
            "original peak",
        );
    }
    // cⁿ along a path in the plane of incidence, against the closed form cos(Δ)ⁿ.
    for n in [0.0, 0.5, 3.0, 1e3, 1e6] {
        let b = phong(0.0, 1.0, n, "normalized");
        for delta in [1e-6, 1e-4, 1e-3, 0.1, 1.0] {
            let wi = deg(10.0, 0.0);
            let wo = brdf::geometry::from_angles(10f64.to_radians() + delta, PI);
            let expected = (n + 2.0) / (2.0 * PI) * (n * ln_cos(delta)).exp();
            let got = f0(&*b, wi, wo, specular());
            if expected > 1e-300 {
                assert_rel(
                    got,
                    expected,
                    1e-9,
                    &format!("lobe n = {n} delta = {delta}"),
                );
            }
        }
        // c ≤ 0: wo at 90° of angle from R(wi) or more.
        let wi = deg(10.0, 0.0);
        for wo in [deg(85.0, 0.0), deg(85.0, 10.0)] {
            assert!(mirror(wi).dot(wo) <= 0.0);
            assert_eq!(f0(&*b, wi, wo, specular()), 0.0, "c <= 0 at n = {n}");
        }
    }
}

/// Normal incidence, normalized, ks = 1: the albedo is 1 for every n. In the variable
/// u = μ^(n+2) (the lobe's own inverse CDF, μ = cos θo) the integrand is f·2π μ/((n+2) μ^(n+1)),
/// which is 1 where f has its closed form; a midpoint rule in u then gives 1.
#[test]
fn normal_incidence_albedo_is_one() {
    for n in [0.0, 1.0, 10.0, 100.0, 1e3, 1e6] {
        let b = phong(0.0, 1.0, n, "normalized");
        let m = 2000;
        let mut sum = 0.0;
        for j in 0..m {
            let u = (j as f64 + 0.5) / m as f64;
            let mu = u.powf(1.0 / (n + 2.0));
            let wo = DVec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
            let f = f0(&*b, DVec3::Z, wo, specular());
            sum += f * 2.0 * PI * mu / ((n + 2.0) * mu.powf(n + 1.0));
        }
        let albedo = sum / m as f64;
        assert!((albedo - 1.0).abs() < 1e-9, "n = {n}: albedo {albedo}");
    }
}

#[test]
fn extremes() {
    for variant in VARIANTS {
        for n in [0.0, 1e-3, 1.0, 32.0, 1e6] {
            for (kd, ks) in [(0.0, 0.0), (1.0, 1.0), (0.5, 0.5)] {
                let b = phong(kd, ks, n, variant);
                let label = format!("{variant} n = {n} kd = {kd} ks = {ks}");
                check_extremes(&*b, &label);
                for (wo, phi) in [
                    (deg(30.0, 180.0), 0.0),
                    (deg(80.0, 180.0), 0.0),
                    (deg(60.0, 90.0), 0.0),
                ] {
                    check_floor_continuity(&*b, &label, wo, phi);
                }
                if variant == "normalized" {
                    for (wo, phi) in [(deg(30.0, 180.0), 0.0), (deg(80.0, 180.0), 0.0)] {
                        check_cosine_weighted_vanishes(&*b, &label, wo, phi);
                    }
                }
            }
        }
    }
    // original at the floor: at most ks·1e6, and f·cos θi stays finite but is not small.
    let b = phong(0.0, 1.0, 1e6, "original");
    let wi = deg(AT_FLOOR_DEG, 0.0);
    let v = f0(&*b, wi, mirror(wi), specular());
    assert!(v.is_finite() && v <= 1e6 * (1.0 + 1e-12), "{v}");
    let wi = deg(89.9999, 0.0);
    let fc = f0(&*b, wi, mirror(wi), specular()) * wi.z;
    assert!(
        (fc - 1.0).abs() < 1e-6,
        "original f cos at the grazing mirror: {fc}"
    );
}

/// n = 0: lobe 1 where c > 0 and 0 where c ≤ 0 (no pow(0, 0) = 1 past the clamp).
#[test]
fn exponent_zero() {
    for variant in VARIANTS {
        let b = phong(0.0, 1.0, 0.0, variant);
        let wi = deg(40.0, 0.0);
        let inside = f0(&*b, wi, deg(40.0, 90.0), specular());
        let expect = if variant == "normalized" {
            1.0 / PI
        } else {
            1.0 / wi.z
        };
        assert_rel(inside, expect, 1e-15, "n = 0 inside");
        // c < 0 (wo 110° and about 100° from R(wi)).
        assert_eq!(f0(&*b, wi, deg(70.0, 0.0), specular()), 0.0);
        assert_eq!(f0(&*b, wi, deg(60.0, 20.0), specular()), 0.0);
        let fv = fast_pair(&*b, wi, deg(70.0, 0.0), specular());
        assert_eq!(fv, [0.0; 3]);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn finite_nonnegative_reciprocal(
        ti in theta_strategy(), pi in 0.0..2.0 * PI,
        to in theta_strategy(), po in 0.0..2.0 * PI,
        n in exponent_strategy(), kd in 0.0..=1.0f64, ks in 0.0..=1.0f64,
        v in 0usize..2,
    ) {
        let b = phong(kd, ks, n, VARIANTS[v]);
        let wi = brdf::geometry::from_angles(ti, pi);
        let wo = brdf::geometry::from_angles(to, po);
        check_pair(&*b, wi, wo, false)?;
    }
}

/// `original` really is not reciprocal (the 1/cos θi factor).
#[test]
fn original_is_not_reciprocal() {
    let b = phong(0.0, 1.0, 10.0, "original");
    let (wi, wo) = config_b();
    let f = f0(&*b, wi, wo, specular());
    let g = f0(&*b, wo, wi, specular());
    assert_rel(f / g, wo.z / wi.z, 1e-12, "ratio cos θo / cos θi");
}

#[test]
fn fast_matches_reference() {
    let mut rng = SplitMix::new(0x5eed_0001);
    let mut report = Vec::new();
    for variant in VARIANTS {
        let mut worst = Worst::default();
        let mut worst_n = 0.0;
        for trial in 0..60 {
            let n = match trial {
                0 => 0.0,
                1 => 1e6,
                _ => rng.log_uniform(1e-3, 1e6),
            };
            let (kd, ks) = (rng.uniform(), rng.uniform().max(1e-3));
            let b = phong(kd, ks, n, variant);
            let width = (2.0 / (n + 1.0)).sqrt();
            let pairs = lobe_pairs(&mut rng, 2000, width);
            for comps in [specular(), all()] {
                let w = fast_vs_reference(&*b, &pairs, comps);
                if w.err > worst.err {
                    worst = w;
                    worst_n = n;
                }
            }
        }
        report.push(format!(
            "phong {variant}: worst fast/reference rel. error {:.3e} at n = {worst_n:.4e} \
             (wi {:?}, wo {:?}, reference {:e}, fast {:e})",
            worst.err, worst.wi, worst.wo, worst.reference, worst.fast
        ));
        assert!(worst.err <= 1e-4, "{}", report.last().unwrap());
    }
    for line in report {
        println!("{line}");
    }
}
