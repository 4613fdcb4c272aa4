//! Tests of `ashikhmin_shirley` (`docs/models/ashikhmin_shirley.md`): reference values, the
//! closed-form diffuse albedo, the symmetries, extremes, reciprocity with nu ≠ nv, and the fast
//! path.

mod common;

use brdf::Brdf;
use common::*;
use glam::{DQuat, DVec3};
use proptest::prelude::*;
use std::f64::consts::PI;

fn ash(rd: f64, rs: f64, nu: f64, nv: f64) -> Box<dyn Brdf> {
    make(
        "ashikhmin_shirley",
        &[
            ("rd", num(rd)),
            ("rs", num(rs)),
            ("nu", num(nu)),
            ("nv", num(nv)),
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
    let info = brdf::models::find("ashikhmin_shirley").unwrap().info();
    let names: Vec<&str> = info.parameters.iter().map(|p| p.name).collect();
    assert_eq!(names, ["rd", "rs", "nu", "nv"]);
    assert!(info.reciprocal && !info.isotropic);
    for p in &info.parameters[2..] {
        assert_eq!((p.min, p.max), (Some(0.0), Some(1e6)));
    }
    assert!(ash(0.5, 0.05, 10.0, 100.0).reciprocal());
}

// reference: docs/models/ashikhmin_shirley.md "Reference values", computed there with mpmath (30–40
// digits).
#[test]
fn reference_values() {
    let tol = 1e-10;
    let (a_i, a_o) = config_a();
    let (b_i, b_o) = config_b();
    type Case = (DVec3, DVec3, f64, f64, f64, f64, f64);
    let cases: [Case; 5] = [
        (
            a_i,
            a_o,
            10.0,
            100.0,
            0.00795284391022858,
            0.1537186392738,
            0.161671483184,
        ),
        (
            b_i,
            b_o,
            10.0,
            100.0,
            2.35358100095516e-10,
            0.0335845718278413,
            0.0335845720632,
        ),
        (
            a_i,
            a_o,
            100.0,
            100.0,
            0.01927259214388,
            0.1537186392738,
            0.1729912314177,
        ),
        (
            b_i,
            b_o,
            100.0,
            100.0,
            5.242783799508e-10,
            0.03358457182784,
            0.03358457235212,
        ),
        (
            DVec3::Z,
            DVec3::Z,
            100.0,
            1000.0,
            0.6325689496579,
            0.1727417692035,
            0.8053107188614,
        ),
    ];
    for (wi, wo, nu, nv, spec, diff, total) in cases {
        let b = ash(0.5, 0.05, nu, nv);
        let what = format!("nu = {nu} nv = {nv} at {wi:?}");
        assert_rel(
            f0(&*b, wi, wo, specular()),
            spec,
            tol,
            &format!("{what} specular"),
        );
        assert_rel(
            f0(&*b, wi, wo, diffuse()),
            diff,
            tol,
            &format!("{what} diffuse"),
        );
        assert_rel(f0(&*b, wi, wo, all()), total, tol, &format!("{what} total"));
    }
    // The defaults are rd = 0.5, rs = 0.05, nu = nv = 100.
    let b = make("ashikhmin_shirley", &[]);
    assert_rel(f0(&*b, a_i, a_o, all()), 0.1729912314177, tol, "defaults");
    // h = n exactly: f_s = sqrt(101·1001)/(8π)·rs, since F(1) = rs.
    let b = ash(0.5, 0.05, 100.0, 1000.0);
    let expect = (101.0f64 * 1001.0).sqrt() / (8.0 * PI) * 0.05;
    assert_rel(
        f0(&*b, DVec3::Z, DVec3::Z, specular()),
        expect,
        1e-14,
        "h = n",
    );

    // The exponent e, recovered through rs = 1 (F = 1): hzᵉ = f_s·k·max(cos)/prefactor.
    let b = ash(0.0, 1.0, 10.0, 100.0);
    let prefactor = (11.0f64 * 101.0).sqrt() / (8.0 * PI);
    for ((wi, wo), e) in [
        ((a_i, a_o), 91.7423461417477),
        ((b_i, b_o), 98.7167604169518),
    ] {
        let h = (wi + wo).normalize();
        let k = wi.dot(h);
        let lobe = f0(&*b, wi, wo, specular()) * k * wi.z.max(wo.z) / prefactor;
        assert_rel(lobe.ln() / h.z.ln(), e, 1e-9, "exponent e");
    }
}

/// The diffuse part in closed form, per channel, and its albedo
/// ∫ f_d cos θi dωi = rd (1 − rs)(1 − (1 − cos θo/2)⁵). The integrand in μ = cos θi is a
/// polynomial of degree 6, so a 4-point Gauss–Legendre rule is exact.
#[test]
fn diffuse_albedo_closed_form() {
    let nodes = [
        (-0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
        (-0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
        (0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
        (0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
    ];
    let albedo = |b: &dyn Brdf, wo: DVec3| {
        let mut sum = 0.0;
        for (x, w) in nodes {
            let mu: f64 = 0.5 * (x + 1.0);
            let wi = DVec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
            sum += 0.5 * w * f0(b, wi, wo, diffuse()) * mu;
        }
        2.0 * PI * sum
    };
    // reference: docs/models/ashikhmin_shirley.md, "Identities for tests" (rd = 1, rs = 0).
    let b = ash(1.0, 0.0, 10.0, 100.0);
    for (theta, expect) in [
        (0.0, 0.96875),
        (45.0, 0.887108),
        (70.0, 0.608487),
        (89.0, 0.042876),
    ] {
        let a = albedo(&*b, deg(theta, 0.0));
        assert!((a - expect).abs() < 5e-7, "albedo at {theta}: {a}");
    }
    for (rd, rs) in [(1.0, 0.0), (0.5, 0.05), (0.2, 0.8), (1.0, 1.0)] {
        let b = ash(rd, rs, 1.0, 1.0);
        for theta in [0.0, 30.0, 60.0, 85.0, 89.9999] {
            let wo = deg(theta, 70.0);
            let expect = rd * (1.0 - rs) * (1.0 - (1.0 - wo.z / 2.0).powi(5));
            let a = albedo(&*b, wo);
            assert!(
                (a - expect).abs() <= 1e-13,
                "rd {rd} rs {rs} at {theta}: {a} {expect}"
            );
        }
    }
    // Per channel, and accurate at grazing (the factor ≈ (5/2) cos θ there).
    let b = make(
        "ashikhmin_shirley",
        &[("rd", rgb(0.1, 0.5, 1.0)), ("rs", rgb(0.0, 0.5, 0.9))],
    );
    for (wi, wo) in [config_a(), (deg(89.9999, 0.0), deg(89.99, 10.0))] {
        let d = brdf::eval_pair(&*b, wi, wo, diffuse());
        for (ch, (rd, rs)) in [(0.1, 0.0), (0.5, 0.5), (1.0, 0.9)].into_iter().enumerate() {
            let g = |c: f64| {
                // 1 − (1 − c/2)⁵ by the binomial series, independent of the model's form.
                let x = c / 2.0;
                5.0 * x - 10.0 * x * x + 10.0 * x.powi(3) - 5.0 * x.powi(4) + x.powi(5)
            };
            let expect = 28.0 * rd / (23.0 * PI) * (1.0 - rs) * g(wi.z) * g(wo.z);
            assert_rel(d[ch], expect, 1e-12, "diffuse per channel");
        }
    }
}

fn rotate_z(w: DVec3, angle: f64) -> DVec3 {
    DQuat::from_rotation_z(angle) * w
}

/// Swapping nu and nv and rotating both directions by 90° leaves the value unchanged;
/// nu = nv is invariant under any common rotation about n.
#[test]
fn symmetries() {
    let mut rng = SplitMix::new(11);
    for (nu, nv) in [(10.0, 100.0), (0.0, 1e3), (1e6, 1.0)] {
        let b = ash(0.5, 0.05, nu, nv);
        let swapped = ash(0.5, 0.05, nv, nu);
        for _ in 0..300 {
            let wi = rng.hemisphere();
            let delta = 4.0 * (1.0 / (nu.min(nv) + 1.0)).sqrt() * rng.uniform();
            let wo = rng.around(mirror(wi), delta);
            if wo.z <= 0.0 {
                continue;
            }
            let f = f0(&*b, wi, wo, all());
            let g = f0(
                &*swapped,
                rotate_z(wi, PI / 2.0),
                rotate_z(wo, PI / 2.0),
                all(),
            );
            assert!((f - g).abs() <= 1e-9 * f, "swap ({nu}, {nv}): {f} {g}");
        }
    }
    let b = ash(0.5, 0.05, 30.0, 30.0);
    for _ in 0..300 {
        let (wi, wo) = (rng.hemisphere(), rng.hemisphere());
        let psi = 2.0 * PI * rng.uniform();
        let f = f0(&*b, wi, wo, all());
        let g = f0(&*b, rotate_z(wi, psi), rotate_z(wo, psi), all());
        assert!((f - g).abs() <= 1e-11 * f, "rotation: {f} {g}");
    }
}

/// Point closed forms: nu = nv = n gives e = n and prefactor (n + 1)/(8π); along the
/// tangent (φh = 0) e = nu, along the bitangent e = nv.
#[test]
fn lobe_closed_forms() {
    let theta_d: f64 = 0.3;
    for (nu, nv) in [(0.0, 0.0), (7.0, 7.0), (10.0, 1e4), (1e6, 1e6), (1e6, 0.0)] {
        let b = ash(0.0, 1.0, nu, nv);
        for (theta_h, phi_h) in [
            (0.0, 0.0),
            (1e-4, 0.0),
            (1e-3, 90.0),
            (0.2, 0.0),
            (0.5, 90.0),
        ] {
            let phi = f64::to_radians(phi_h);
            let wi = brdf::geometry::from_angles(theta_h + theta_d, phi);
            let wo = if theta_h >= theta_d {
                brdf::geometry::from_angles(theta_h - theta_d, phi)
            } else {
                brdf::geometry::from_angles(theta_d - theta_h, phi + PI)
            };
            let e = if phi_h == 0.0 { nu } else { nv };
            let prefactor = ((nu + 1.0) * (nv + 1.0)).sqrt() / (8.0 * PI);
            let lobe = (e * ln_cos(theta_h)).exp();
            let expect = prefactor * lobe / (theta_d.cos() * wi.z.max(wo.z));
            let got = f0(&*b, wi, wo, specular());
            if expect > 1e-300 {
                assert_rel(
                    got,
                    expect,
                    1e-9,
                    &format!("nu {nu} nv {nv} theta_h {theta_h}"),
                );
            }
        }
    }
}

#[test]
fn extremes() {
    let exps = [0.0, 1.0, 1e6];
    for nu in exps {
        for nv in exps {
            for (rd, rs) in [(0.0, 0.0), (1.0, 1.0), (1.0, 0.0), (0.0, 1.0), (0.5, 0.05)] {
                let b = ash(rd, rs, nu, nv);
                let label = format!("nu {nu} nv {nv} rd {rd} rs {rs}");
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
    // The largest value: nu = nv = 1e6, opposite grazing at the floor (h = n, k = 1e-6).
    let b = ash(0.0, 1.0, 1e6, 1e6);
    let (wi, wo) = (DVec3::new(1.0, 0.0, 1e-6), DVec3::new(-1.0, 0.0, 1e-6));
    let v = b.eval(wi, wo, specular())[0];
    assert!(v.is_finite() && v < 1e17, "largest value {v}");
    assert_rel(
        v,
        (1e6 + 1.0) / (8.0 * PI) / (1e-6 * 1e-6),
        1e-9,
        "largest value",
    );
    let fv = fast_pair(&*b, wi, wo, specular())[0] as f64;
    assert!(((fv - v) / v).abs() < 1e-5, "fast largest value {fv}");
    // wi = wo with rs = 0: F = (1 − k)⁵ = 0 exactly, only the diffuse part remains.
    let b = ash(0.5, 0.0, 10.0, 100.0);
    for theta in [0.0, 45.0, 89.9999] {
        let w = deg(theta, 20.0);
        assert_eq!(f0(&*b, w, w, specular()), 0.0, "wi = wo, rs = 0 at {theta}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(768))]

    #[test]
    fn finite_nonnegative_reciprocal(
        ti in theta_strategy(), pi in 0.0..2.0 * PI,
        to in theta_strategy(), po in 0.0..2.0 * PI,
        nu in exponent_strategy(), nv in exponent_strategy(),
        rd in 0.0..=1.0f64, rs in 0.0..=1.0f64,
        near in proptest::bool::ANY, delta in 0.0..4.0f64,
    ) {
        let b = ash(rd, rs, nu, nv);
        let wi = brdf::geometry::from_angles(ti, pi);
        let wo = if near {
            let width = (1.0 / (nu.min(nv) + 1.0)).sqrt();
            SplitMix::new(po.to_bits()).around(mirror(wi), delta * width)
        } else {
            brdf::geometry::from_angles(to, po)
        };
        check_pair(&*b, wi, wo, true)?;
    }
}

#[test]
fn fast_matches_reference() {
    let mut rng = SplitMix::new(0x5eed_0004);
    let mut worst = Worst::default();
    let mut worst_params = (0.0, 0.0, 0.0);
    for trial in 0..80 {
        let (nu, nv) = match trial {
            0 => (0.0, 0.0),
            1 => (1e6, 1e6),
            2 => (0.0, 1e6),
            _ => (rng.log_uniform(1e-3, 1e6), rng.log_uniform(1e-3, 1e6)),
        };
        // rs = 0 on some trials: F is then (1 − k)⁵ alone, the hardest case for f32.
        let rs = if trial % 4 == 0 { 0.0 } else { rng.uniform() };
        let rd = rng.uniform();
        let b = ash(rd, rs, nu, nv);
        let width = 2.0 * (2.0 / (nu.min(nv) + 1.0)).sqrt();
        let pairs = lobe_pairs(&mut rng, 2000, width);
        for comps in [specular(), diffuse(), all()] {
            let w = fast_vs_reference(&*b, &pairs, comps);
            if w.err > worst.err {
                worst = w;
                worst_params = (nu, nv, rs);
            }
        }
    }
    let line = format!(
        "ashikhmin_shirley: worst fast/reference rel. error {:.3e} at (nu, nv, rs) = \
         {worst_params:?} (wi {:?}, wo {:?}, reference {:e}, fast {:e})",
        worst.err, worst.wi, worst.wo, worst.reference, worst.fast
    );
    println!("{line}");
    assert!(worst.err <= 1e-4, "{line}");
}
