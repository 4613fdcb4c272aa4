//! Tests of `blinn_phong` (`docs/models/blinn_phong.md`): reference values, closed forms,
//! normal-incidence albedo identities (1-D integrals), extremes, reciprocity and the fast path.

mod common;

use brdf::Brdf;
use common::*;
use glam::DVec3;
use proptest::prelude::*;
use std::f64::consts::PI;

const VARIANTS: [&str; 3] = ["normalized", "approximate", "original"];

fn blinn(kd: f64, ks: f64, n: f64, variant: &str) -> Box<dyn Brdf> {
    make(
        "blinn_phong",
        &[
            ("kd", num(kd)),
            ("ks", num(ks)),
            ("exponent", num(n)),
            ("variant", name(variant)),
        ],
    )
}

/// The spec's C(n), written out independently of the model.
fn c_of(variant: &str, n: f64) -> f64 {
    match variant {
        "normalized" => (n + 2.0) * (n + 4.0) / (8.0 * PI * (2f64.powf(-n / 2.0) + n)),
        "approximate" => (n + 8.0) / (8.0 * PI),
        _ => 1.0,
    }
}

fn config_a() -> (DVec3, DVec3) {
    (deg(30.0, 0.0), deg(45.0, 150.0))
}

fn config_b() -> (DVec3, DVec3) {
    (deg(75.0, 0.0), deg(80.0, 200.0))
}

#[test]
fn catalogue_matches_spec() {
    let info = brdf::models::find("blinn_phong").unwrap().info();
    let names: Vec<&str> = info.parameters.iter().map(|p| p.name).collect();
    assert_eq!(names, ["kd", "ks", "exponent", "variant"]);
    assert!(info.reciprocal && info.isotropic);
    assert_eq!(
        info.parameters[3].values.unwrap(),
        ["normalized", "approximate", "original"]
    );
    for v in VARIANTS {
        assert!(blinn(0.5, 0.5, 32.0, v).reciprocal());
    }
}

// reference: docs/models/blinn_phong.md "Reference values", computed there with mpmath (30–40
// digits).
#[test]
fn reference_values() {
    let (a_i, a_o) = config_a();
    let (b_i, b_o) = config_b();
    let tol = 1e-10;
    // cos θh at A through the n = 1 original lobe.
    let cos_h = f0(&*blinn(0.0, 1.0, 1.0, "original"), a_i, a_o, specular());
    assert_rel(cos_h, 0.97330212174, 1e-11 / 0.97, "cos theta_h at A");

    type Case<'a> = (DVec3, DVec3, f64, f64, f64, &'a str, f64, Option<f64>);
    let cases: [Case; 10] = [
        (
            a_i,
            a_o,
            0.0,
            1.0,
            10.0,
            "original",
            0.762915961413899,
            None,
        ),
        (
            a_i,
            a_o,
            0.0,
            1.0,
            10.0,
            "approximate",
            0.546398308902275,
            None,
        ),
        (
            a_i,
            a_o,
            0.0,
            1.0,
            10.0,
            "normalized",
            0.508383057919458,
            None,
        ),
        (
            a_i,
            a_o,
            0.5,
            0.5,
            32.0,
            "normalized",
            0.320100845034,
            Some(0.479255788126),
        ),
        (
            a_i,
            a_o,
            0.5,
            0.5,
            32.0,
            "approximate",
            0.334746141354,
            Some(0.493901084446),
        ),
        (
            a_i,
            a_o,
            0.5,
            0.5,
            32.0,
            "original",
            0.210327203699,
            Some(0.369482146791),
        ),
        (
            b_i,
            b_o,
            0.5,
            0.5,
            32.0,
            "normalized",
            3.54002790714e-4,
            Some(0.159508945883),
        ),
        (
            b_i,
            b_o,
            0.5,
            0.5,
            32.0,
            "approximate",
            3.70199173349e-4,
            Some(0.159525142265),
        ),
        (
            b_i,
            b_o,
            0.5,
            0.5,
            32.0,
            "original",
            2.32603000672e-4,
            Some(0.159387546093),
        ),
        (
            DVec3::Z,
            brdf::geometry::from_angles(2e-3, 0.0),
            0.0,
            1.0,
            1e6,
            "normalized",
            24133.2309451,
            None,
        ),
    ];
    for (wi, wo, kd, ks, n, variant, spec, total) in cases {
        let b = blinn(kd, ks, n, variant);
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
    // h is 1e-3 rad from n there: the lobe is cos(1e-3)^(1e6) = 0.606530609168.
    let lobe = f0(
        &*blinn(0.0, 1.0, 1e6, "original"),
        DVec3::Z,
        brdf::geometry::from_angles(2e-3, 0.0),
        specular(),
    );
    assert_rel(lobe, 0.606530609168, 1e-11 / 0.6, "lobe at n = 1e6");
    // Defaults are normalized, kd = ks = 0.5, n = 32.
    assert_rel(
        f0(&*make("blinn_phong", &[]), a_i, a_o, all()),
        0.479255788126,
        tol,
        "defaults",
    );
}

/// Closed forms: f_s = ks·C(n)·cosⁿθh with θh from the half vector; C(0) = 1/π for
/// `normalized` (Lambertian lobe); kd/π per channel.
#[test]
fn closed_forms() {
    for variant in VARIANTS {
        for n in [0.0, 0.5, 1.0, 8.76, 18.707, 100.0, 2148.0, 3000.0, 1e6] {
            let b = blinn(0.0, 1.0, n, variant);
            for (theta_h, phi_h) in [
                (0.0, 0.0),
                (1e-4, 10.0),
                (1e-3, 45.0),
                (0.3, 100.0),
                (1.2, 250.0),
            ] {
                // wi and wo symmetric about h in the plane of h and n.
                let theta_d: f64 = 0.2;
                let phi = f64::to_radians(phi_h);
                let (ti, to) = (theta_h + theta_d, theta_h - theta_d);
                let wi = brdf::geometry::from_angles(ti, phi);
                let wo = if to >= 0.0 {
                    brdf::geometry::from_angles(to, phi)
                } else {
                    brdf::geometry::from_angles(-to, phi + PI)
                };
                if wi.z <= 0.0 {
                    continue;
                }
                let expected = c_of(variant, n) * (n * ln_cos(theta_h)).exp();
                let got = f0(&*b, wi, wo, specular());
                if expected > 1e-300 {
                    assert_rel(
                        got,
                        expected,
                        1e-9,
                        &format!("{variant} n {n} theta_h {theta_h}"),
                    );
                }
            }
        }
    }
    assert_rel(c_of("normalized", 0.0), 1.0 / PI, 1e-15, "C(0)");
    let b = make(
        "blinn_phong",
        &[("kd", rgb(0.1, 0.2, 0.3)), ("exponent", num(0.0))],
    );
    let (wi, wo) = config_b();
    let d = brdf::eval_pair(&*b, wi, wo, diffuse());
    let s = brdf::eval_pair(&*b, wi, wo, specular());
    for (ch, kd) in [0.1, 0.2, 0.3].into_iter().enumerate() {
        assert_rel(d[ch], kd / PI, 1e-15, "diffuse");
        assert_rel(s[ch], 0.5 / PI, 1e-14, "n = 0 normalized lobe is ks/pi");
    }
}

/// Normal-incidence albedo ∫ f_s cos θi dωi with wo = n, as a 1-D integral over θi (the lobe
/// is isotropic and θh = θi/2): composite Simpson on [0, θmax], θmax where cosⁿ(θ/2) < e^-100.
fn normal_incidence_albedo(b: &dyn Brdf, n: f64) -> f64 {
    let theta_max = if n > 0.0 {
        (2.0 * (200.0 / n).sqrt()).min(PI / 2.0)
    } else {
        PI / 2.0
    };
    let m = 4000;
    let h = theta_max / m as f64;
    let g = |theta: f64| {
        let wi = brdf::geometry::from_angles(theta, 0.0);
        f0(b, wi, DVec3::Z, specular()) * theta.cos() * theta.sin() * 2.0 * PI
    };
    let mut sum = g(0.0) + g(theta_max);
    for j in 1..m {
        sum += g(j as f64 * h) * if j % 2 == 1 { 4.0 } else { 2.0 };
    }
    sum * h / 3.0
}

// reference: docs/models/blinn_phong.md, "Normal-incidence albedo" table (double-precision
// quadrature there, tolerance 1e-4 absolute) and its identities (normalized: 1; original: 1/C(n)).
#[test]
fn normal_incidence_albedo_identities() {
    let table = [
        (1.0, 1.0243),
        (4.0, 1.0625),
        (10.0, 1.0748),
        (50.0, 1.0328),
        (100.0, 1.0181),
        (1000.0, 1.0020),
    ];
    for (n, approx) in table {
        let a = normal_incidence_albedo(&*blinn(0.0, 1.0, n, "approximate"), n);
        assert!((a - approx).abs() < 1e-4, "approximate n = {n}: {a}");
        // (n+2)/(2π) used as a BRDF: the original lobe's albedo times that factor.
        let o = normal_incidence_albedo(&*blinn(0.0, 1.0, n, "original"), n);
        let ndf = o * (n + 2.0) / (2.0 * PI);
        let expect = [1.3657, 2.1250, 2.8661, 3.7037, 3.8462, 3.9841]
            [table.iter().position(|t| t.0 == n).unwrap()];
        assert!((ndf - expect).abs() < 1e-4, "NDF as BRDF n = {n}: {ndf}");
    }
    for n in [0.0, 0.5, 1.0, 10.0, 18.707, 1e3, 1e6] {
        let a = normal_incidence_albedo(&*blinn(0.0, 1.0, n, "normalized"), n);
        assert!((a - 1.0).abs() < 1e-6, "normalized n = {n}: {a}");
        let o = normal_incidence_albedo(&*blinn(0.0, 1.0, n, "original"), n);
        assert_rel(
            o,
            1.0 / c_of("normalized", n),
            1e-6,
            &format!("original n = {n}"),
        );
    }
    let o = normal_incidence_albedo(&*blinn(0.0, 1.0, 0.0, "original"), 0.0);
    assert!((o - PI).abs() < 1e-6, "original n = 0: {o}");
    let o = normal_incidence_albedo(&*blinn(0.0, 1.0, 18.707, "original"), 18.707);
    assert!((o - 1.0).abs() < 1e-4, "original n = 18.707: {o}");
}

#[test]
fn extremes() {
    for variant in VARIANTS {
        for n in [0.0, 1e-3, 1.0, 32.0, 1e6] {
            for (kd, ks) in [(0.0, 0.0), (1.0, 1.0), (0.5, 0.5)] {
                let b = blinn(kd, ks, n, variant);
                let label = format!("{variant} n = {n} kd = {kd} ks = {ks}");
                check_extremes(&*b, &label);
                for (wo, phi) in [
                    (deg(30.0, 180.0), 0.0),
                    (deg(80.0, 180.0), 0.0),
                    (deg(60.0, 90.0), 0.0),
                ] {
                    check_floor_continuity(&*b, &label, wo, phi);
                    check_cosine_weighted_vanishes(&*b, &label, wo, phi);
                }
            }
        }
    }
    // Opposite grazing directions at the floor: H = (0, 0, 2e-6), h = n exactly, lobe 1.
    let b = blinn(0.0, 1.0, 1e6, "normalized");
    let wi = DVec3::new(1.0, 0.0, 0.0);
    let v = b.eval(
        DVec3::new(1.0, 0.0, 1e-6),
        DVec3::new(-1.0, 0.0, 1e-6),
        specular(),
    );
    assert_rel(v[0], c_of("normalized", 1e6), 1e-14, "h = n at the floor");
    assert_eq!(f0(&*b, wi, -wi, specular()), 0.0, "on the horizon");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn finite_nonnegative_reciprocal(
        ti in theta_strategy(), pi in 0.0..2.0 * PI,
        to in theta_strategy(), po in 0.0..2.0 * PI,
        n in exponent_strategy(), kd in 0.0..=1.0f64, ks in 0.0..=1.0f64,
        v in 0usize..3,
    ) {
        let b = blinn(kd, ks, n, VARIANTS[v]);
        let wi = brdf::geometry::from_angles(ti, pi);
        let wo = brdf::geometry::from_angles(to, po);
        check_pair(&*b, wi, wo, true)?;
    }
}

#[test]
fn fast_matches_reference() {
    let mut rng = SplitMix::new(0x5eed_0002);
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
            let b = blinn(kd, ks, n, variant);
            let width = 2.0 * (2.0 / (n + 1.0)).sqrt();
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
            "blinn_phong {variant}: worst fast/reference rel. error {:.3e} at n = {worst_n:.4e} \
             (wi {:?}, wo {:?}, reference {:e}, fast {:e})",
            worst.err, worst.wi, worst.wo, worst.reference, worst.fast
        ));
        assert!(worst.err <= 1e-4, "{}", report.last().unwrap());
    }
    for line in report {
        println!("{line}");
    }
}
