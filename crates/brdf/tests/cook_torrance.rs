//! Tests of `cook_torrance` and of the microfacet pieces it is assembled from.
//!
//! Reference values: `docs/models/cook_torrance.md` (from the shared spec), computed there with
//! mpmath at 30–40 digits and agreeing with a double-precision evaluation, unless a test says it
//! checks a closed form.

use brdf::evaluate::above_horizon;
use brdf::geometry::from_angles;
use brdf::microfacet::beckmann::Beckmann;
use brdf::microfacet::beckmann_rational::{self, BeckmannRational};
use brdf::microfacet::fresnel::{schlick, Dielectric};
use brdf::microfacet::ggx::Ggx;
use brdf::microfacet::shadowing::{smith_g1, v_cavity};
use brdf::microfacet::{tan2_theta, Distribution, HalfVector, SmithLambda};
use brdf::{eval_pair, Brdf, Component, Components, ParamInput};
use glam::DVec3;
use proptest::prelude::*;
use std::f64::consts::PI;

const DISTRIBUTIONS: [&str; 2] = ["beckmann", "ggx"];
const GEOMETRIES: [&str; 3] = ["v_cavity", "smith", "smith_separable"];
const FRESNELS: [&str; 2] = ["dielectric", "schlick"];

fn deg(x: f64) -> f64 {
    x.to_radians()
}

fn model() -> &'static dyn brdf::Model {
    brdf::models::find("cook_torrance").expect("cook_torrance is registered")
}

enum P {
    N(f64),
    Rgb([f64; 3]),
    S(&'static str),
}

fn prep(params: &[(&str, P)]) -> Box<dyn Brdf> {
    let inputs: Vec<(String, ParamInput)> = params
        .iter()
        .map(|(k, v)| {
            let v = match v {
                P::N(x) => ParamInput::Number(*x),
                P::Rgb(x) => ParamInput::Array(x.to_vec()),
                P::S(s) => ParamInput::Name(s.to_string()),
            };
            (k.to_string(), v)
        })
        .collect();
    brdf::prepare(model(), inputs.iter().map(|(k, v)| (k.as_str(), v))).expect("valid params")
}

fn variant(dist: &'static str, geom: &'static str, fres: &'static str, r: f64) -> Box<dyn Brdf> {
    prep(&[
        ("distribution", P::S(dist)),
        ("geometry", P::S(geom)),
        ("fresnel", P::S(fres)),
        ("roughness", P::N(r)),
    ])
}

fn spec() -> Components {
    Components::of(&[Component::Specular])
}

fn all() -> Components {
    Components::of(&[Component::Diffuse, Component::Specular])
}

#[track_caller]
fn assert_rel(got: f64, want: f64, tol: f64, what: &str) {
    let err = ((got - want) / want).abs();
    assert!(
        err <= tol,
        "{what}: got {got:.16e}, want {want:.16e}, rel err {err:.3e} > {tol:.1e}"
    );
}

#[track_caller]
fn assert_abs(got: f64, want: f64, tol: f64, what: &str) {
    let err = (got - want).abs();
    assert!(
        err <= tol,
        "{what}: got {got:.16e}, want {want:.16e}, abs err {err:.3e} > {tol:.1e}"
    );
}

/// Config A: wi = (30°, 0°), wo = (45°, 150°), roughness 0.3.
fn config_a() -> (DVec3, DVec3) {
    (
        from_angles(deg(30.0), 0.0),
        from_angles(deg(45.0), deg(150.0)),
    )
}

/// Config B: wi = (75°, 0°), wo = (80°, 200°), roughness 0.5.
fn config_b() -> (DVec3, DVec3) {
    (
        from_angles(deg(75.0), 0.0),
        from_angles(deg(80.0), deg(200.0)),
    )
}

const TOL: f64 = 1e-10;

// ---------------------------------------------------------------------------------------------
// Pieces at configs A and B (reference: docs/models/cook_torrance.md, mpmath).

#[test]
fn half_vector_at_configs() {
    let (wi, wo) = config_a();
    let hv = HalfVector::new(wi, wo);
    assert_abs(hv.h.x, -0.0695252, 5e-8, "h.x A");
    assert_abs(hv.h.y, 0.2187447, 5e-8, "h.y A");
    assert_abs(hv.h.z, 0.9733021, 5e-8, "h.z A");
    assert_rel(hv.h.z, 0.973302121740, 1e-12, "cos θh A");
    assert_rel(hv.cos_theta_d, 0.808141762888, 1e-12, "c A");
    // tan²θh must agree with cos θh: 1/(1 + t) = cos²θh.
    assert_rel(1.0 / (1.0 + hv.tan2_theta_h), hv.h.z * hv.h.z, 1e-14, "t A");
    let (wi, wo) = config_b();
    let hv = HalfVector::new(wi, wo);
    assert_rel(hv.h.z, 0.786799211285, 1e-12, "cos θh B");
    assert_rel(hv.cos_theta_d, 0.274826929518, 1e-12, "c B");
}

#[test]
fn distributions_at_configs() {
    let (wi, wo) = config_a();
    let t = HalfVector::new(wi, wo).tan2_theta_h;
    assert_rel(
        Beckmann::new(0.3).d(t),
        2.12450398165809,
        TOL,
        "D beckmann A",
    );
    assert_rel(Ggx::new(0.3).d(t), 1.50557597151938, TOL, "D ggx A");
    let (wi, wo) = config_b();
    let t = HalfVector::new(wi, wo).tan2_theta_h;
    assert_rel(
        Beckmann::new(0.5).d(t),
        0.283430296670438,
        TOL,
        "D beckmann B",
    );
    assert_rel(Ggx::new(0.5).d(t), 0.277287455543062, TOL, "D ggx B");
}

#[test]
fn v_cavity_at_configs() {
    let (wi, wo) = config_a();
    assert_eq!(
        v_cavity(wi, wo, &HalfVector::new(wi, wo)),
        1.0,
        "G v_cavity A"
    );
    let (wi, wo) = config_b();
    let g = v_cavity(wi, wo, &HalfVector::new(wi, wo));
    assert_rel(g, 0.994271190739031, TOL, "G v_cavity B");
}

#[test]
fn lambdas_at_configs() {
    let (wi, wo) = config_a();
    let b = Beckmann::new(0.3);
    let li = b.lambda(tan2_theta(wi));
    assert!((0.0..1e-17).contains(&li), "Λ beckmann wi A = {li:e}");
    assert_rel(
        b.lambda(tan2_theta(wo)),
        5.05669112536e-8,
        1e-10,
        "Λ beckmann wo A",
    );
    let g = Ggx::new(0.3);
    assert_rel(
        g.lambda(tan2_theta(wi)),
        0.00744457825461097,
        TOL,
        "Λ ggx wi A",
    );
    assert_rel(
        g.lambda(tan2_theta(wo)),
        0.0220153254455275,
        TOL,
        "Λ ggx wo A",
    );

    let (wi, wo) = config_b();
    let b = Beckmann::new(0.5);
    assert_rel(
        b.lambda(tan2_theta(wi)),
        0.170729526542322,
        TOL,
        "Λ beckmann wi B",
    );
    assert_rel(
        b.lambda(tan2_theta(wo)),
        0.397389541775568,
        TOL,
        "Λ beckmann wo B",
    );
    let g = Ggx::new(0.5);
    assert_rel(
        g.lambda(tan2_theta(wi)),
        0.558542725586558,
        TOL,
        "Λ ggx wi B",
    );
    assert_rel(
        g.lambda(tan2_theta(wo)),
        1.00340109164035,
        TOL,
        "Λ ggx wo B",
    );
}

#[test]
fn fresnel_at_configs() {
    // f0 = 0.04 gives η = 1.5 exactly: η² − 1 = 1.25.
    match Dielectric::from_f0(0.04) {
        Dielectric::Index { eta2_minus_1 } => assert_rel(eta2_minus_1, 1.25, 1e-15, "η² − 1"),
        other => panic!("f0 = 0.04 gave {other:?}"),
    }
    let fd = Dielectric::from_f0(0.04);
    let (wi, wo) = config_a();
    let c = HalfVector::new(wi, wo).cos_theta_d;
    assert_rel(fd.eval(c), 0.0435226139821755, TOL, "F dielectric A");
    assert_rel(schlick(0.04, c), 0.0402495591405128, TOL, "F schlick A");
    let (wi, wo) = config_b();
    let c = HalfVector::new(wi, wo).cos_theta_d;
    assert_rel(fd.eval(c), 0.234207429631672, TOL, "F dielectric B");
    assert_rel(schlick(0.04, c), 0.23252164922541, TOL, "F schlick B");
}

/// The Cook form agrees with the s/p form (closed form; the spec quotes 8e-16). The s/p form
/// is written without cancellation using η² cos²θt = η² − 1 + c²:
/// rs = −(η² − 1)/(η cos θt + c)², rp = (η² − 1)((η² + 1)c² − 1)/(η²(η c + cos θt)²).
#[test]
fn fresnel_cook_form_matches_s_p_form() {
    for &f0 in &[1e-12f64, 1e-6, 0.001, 0.04, 0.2, 0.5, 0.9, 0.999] {
        let s = f0.sqrt();
        let eta = (1.0 + s) / (1.0 - s);
        let e2m1 = 4.0 * s / ((1.0 - s) * (1.0 - s));
        let fd = Dielectric::from_f0(f0);
        for k in 0..=100 {
            let c = (k as f64 / 100.0).max(1e-6);
            let cos_t = (e2m1 + c * c).sqrt() / eta;
            let rs = -e2m1 / (eta * cos_t + c).powi(2);
            let rp = e2m1 * ((e2m1 + 2.0) * c * c - 1.0) / (eta * eta * (eta * c + cos_t).powi(2));
            let want = 0.5 * (rs * rs + rp * rp);
            let got = fd.eval(c);
            assert!(
                (got - want).abs() <= 1e-14 * want,
                "f0 {f0} c {c}: {got:e} vs {want:e}"
            );
        }
        assert_rel(fd.eval(1.0), f0, 1e-13, "F(1) = f0");
    }
    assert_eq!(Dielectric::from_f0(0.0).eval(0.0), 0.0);
    assert_eq!(Dielectric::from_f0(0.0).eval(0.7), 0.0);
    assert_eq!(Dielectric::from_f0(1.0).eval(0.0), 1.0);
    assert_eq!(Dielectric::from_f0(1.0).eval(0.7), 1.0);
}

// ---------------------------------------------------------------------------------------------
// Specular values for every combination in the spec (reference: docs/models/cook_torrance.md,
// mpmath).

#[test]
fn specular_reference_values() {
    #[rustfmt::skip]
    let table: [(&str, &str, &str, f64, f64); 8] = [
        ("beckmann", "v_cavity", "dielectric", 0.0377482563336802, 0.367134623070175),
        ("beckmann", "v_cavity", "schlick", 0.0349094536549653, 0.364492058079793),
        ("beckmann", "smith", "dielectric", 0.0377482544248676, 0.235473181385759),
        ("beckmann", "smith", "schlick", 0.0349094518897021, 0.233778290339799),
        ("ggx", "v_cavity", "dielectric", 0.0267511231767086, 0.35917764144763),
        ("ggx", "v_cavity", "schlick", 0.0247393438918, 0.356592349293),
        ("ggx", "smith", "dielectric", 0.0259855901920592, 0.141005105217369),
        ("ggx", "smith", "schlick", 0.0240313817011259, 0.139990177365028),
    ];
    let (wa_i, wa_o) = config_a();
    let (wb_i, wb_o) = config_b();
    for (d, g, f, at_a, at_b) in table {
        let a = variant(d, g, f, 0.3);
        let b = variant(d, g, f, 0.5);
        for ch in 0..3 {
            assert_rel(
                eval_pair(&*a, wa_i, wa_o, spec())[ch],
                at_a,
                TOL,
                &format!("{d} {g} {f} A"),
            );
            assert_rel(
                eval_pair(&*b, wb_i, wb_o, spec())[ch],
                at_b,
                TOL,
                &format!("{d} {g} {f} B"),
            );
            // kd defaults to 0, so the total equals the specular part.
            assert_eq!(
                eval_pair(&*a, wa_i, wa_o, all())[ch],
                eval_pair(&*a, wa_i, wa_o, spec())[ch]
            );
        }
    }
    // The defaults with ks = 4 (the 1982 printing).
    let a = prep(&[("ks", P::N(4.0))]);
    let b = prep(&[("ks", P::N(4.0)), ("roughness", P::N(0.5))]);
    assert_rel(
        eval_pair(&*a, wa_i, wa_o, spec())[0],
        0.150993025334721,
        TOL,
        "ks=4 A",
    );
    assert_rel(
        eval_pair(&*b, wb_i, wb_o, spec())[0],
        1.4685384922807,
        TOL,
        "ks=4 B",
    );
    // Defaults are beckmann, v_cavity, dielectric, roughness 0.3.
    let def = prep(&[]);
    assert_rel(
        eval_pair(&*def, wa_i, wa_o, spec())[1],
        0.0377482563336802,
        TOL,
        "defaults A",
    );
}

/// Separable against height-correlated Smith at config B, beckmann
/// (reference: docs/models/cook_torrance.md "Approximations", mpmath).
#[test]
fn separable_smith_at_config_b() {
    let (wi, wo) = config_b();
    let sep = variant("beckmann", "smith_separable", "dielectric", 0.5);
    let cor = variant("beckmann", "smith", "dielectric", 0.5);
    assert_rel(
        eval_pair(&*sep, wi, wo, spec())[0],
        0.225707726893,
        1e-10,
        "separable",
    );
    assert_rel(
        eval_pair(&*cor, wi, wo, spec())[0],
        0.235473181386,
        1e-10,
        "correlated",
    );
    // Where one Λ is 0 (wi at the normal) the two agree.
    let wi = DVec3::Z;
    let wo = from_angles(deg(60.0), 1.0);
    let a = eval_pair(&*sep, wi, wo, spec())[0];
    let b = eval_pair(&*cor, wi, wo, spec())[0];
    assert_rel(a, b, 1e-15, "separable = correlated when Λ(wi) = 0");
}

/// Roughness at its minimum: h tilted by δ, wo the mirror of wi about h
/// (reference: docs/models/cook_torrance.md, mpmath).
#[test]
fn roughness_minimum_table() {
    let wi = from_angles(deg(30.0), 0.0);
    let rows = [
        (0.0, 440568.7449472, 440568.7442129),
        (1e-4, 162052.4344325, 110126.0467604),
        (3e-4, 54.34659537146, 4403.752129821),
    ];
    let beck = prep(&[("roughness", P::N(1e-4))]);
    let ggx = prep(&[
        ("roughness", P::N(1e-4)),
        ("distribution", P::S("ggx")),
        ("geometry", P::S("smith")),
    ]);
    for (delta, want_beck, want_ggx) in rows {
        let h = DVec3::new(f64::sin(delta), 0.0, f64::cos(delta));
        let wo = 2.0 * wi.dot(h) * h - wi;
        let b = eval_pair(&*beck, wi, wo, spec())[0];
        let g = eval_pair(&*ggx, wi, wo, spec())[0];
        assert_rel(b, want_beck, TOL, &format!("beckmann δ = {delta}"));
        assert_rel(g, want_ggx, TOL, &format!("ggx δ = {delta}"));
    }
}

/// f0 = 0 with `dielectric`: the specular component is exactly 0 (η = 1), in both paths.
#[test]
fn f0_zero_gives_exactly_zero() {
    let mut dirs = Vec::new();
    for i in 0..20 {
        for j in 0..20 {
            let wi = from_angles(deg(i as f64 * 4.7), 0.3 * j as f64);
            let wo = from_angles(deg(j as f64 * 4.7), -0.5 * i as f64);
            dirs.push((wi, wo));
        }
    }
    dirs.push((
        from_angles(deg(90.0 - 1e-4), 0.0),
        from_angles(deg(90.0 - 1e-4), PI),
    ));
    for d in DISTRIBUTIONS {
        for g in GEOMETRIES {
            for r in [1e-4, 0.3, 2.0] {
                let m = prep(&[
                    ("distribution", P::S(d)),
                    ("geometry", P::S(g)),
                    ("roughness", P::N(r)),
                    ("f0", P::N(0.0)),
                    ("ks", P::N(4.0)),
                ]);
                for &(wi, wo) in &dirs {
                    assert_eq!(eval_pair(&*m, wi, wo, spec()), [0.0; 3], "{d} {g} {r}");
                }
                let (wi, wo): (Vec<DVec3>, Vec<DVec3>) = dirs
                    .iter()
                    .filter_map(|&(a, b)| above_horizon(a, b))
                    .unzip();
                let mut out = vec![[1.0f32; 3]; wi.len()];
                m.fast()
                    .expect("fast path")
                    .eval_batch_f32(&wi, &wo, spec(), &mut out);
                assert!(out.iter().all(|v| *v == [0.0; 3]), "fast {d} {g} {r}");
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Fresnel: Schlick against exact (reference: docs/models/cook_torrance.md "Approximations",
// mpmath).

/// Gauss–Legendre nodes and weights on [0, 1] (Newton on P_n; closed-form construction).
fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let mut x = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 0.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=n {
                let k = k as f64;
                let p2 = ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k;
                p0 = p1;
                p1 = p2;
            }
            dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
            let dx = p1 / dp;
            x -= dx;
            if dx.abs() < 1e-16 {
                break;
            }
        }
        let w = 2.0 / ((1.0 - x * x) * dp * dp);
        out.push((0.5 * (1.0 + x), 0.5 * w));
    }
    out
}

#[test]
fn schlick_against_exact_table() {
    let theta_d = [0.0, 30.0, 45.0, 60.0, 70.0, 80.0, 85.0, 89.0, 90.0];
    let exact = [
        0.040000, 0.041523, 0.050240, 0.089187, 0.171043, 0.387704, 0.612800, 0.904185, 1.0,
    ];
    let approx = [
        0.040000, 0.040041, 0.042069, 0.070000, 0.158395, 0.409910, 0.648492, 0.919102, 1.0,
    ];
    let fd = Dielectric::from_eta(1.5);
    for k in 0..theta_d.len() {
        // cos 90° is 6e-17 in f64; use the exact 0.
        let c = if theta_d[k] == 90.0 {
            0.0
        } else {
            deg(theta_d[k]).cos()
        };
        assert_abs(
            fd.eval(c),
            exact[k],
            5e-7,
            &format!("exact F at {}°", theta_d[k]),
        );
        assert_abs(
            schlick(0.04, c),
            approx[k],
            5e-7,
            &format!("Schlick at {}°", theta_d[k]),
        );
    }
    // Cosine-weighted averages 2∫F(μ)μ dμ.
    let nodes = gauss_legendre(64);
    for (eta, want_exact, want_schlick) in [
        (1.33f64, 0.065931, 0.066723),
        (1.5, 0.091778, 0.085714),
        (2.0, 0.160597, 0.153439),
    ] {
        let f0 = ((eta - 1.0) / (eta + 1.0)).powi(2);
        let fd = Dielectric::from_eta(eta);
        let fd2 = Dielectric::from_f0(f0);
        let avg = |f: &dyn Fn(f64) -> f64| nodes.iter().map(|&(x, w)| 2.0 * w * x * f(x)).sum();
        let e: f64 = avg(&|c| fd.eval(c));
        let e2: f64 = avg(&|c| fd2.eval(c));
        let s: f64 = avg(&|c| schlick(f0, c));
        assert_abs(e, want_exact, 5e-7, &format!("F_avg exact η = {eta}"));
        assert_abs(
            e2,
            want_exact,
            5e-7,
            &format!("F_avg exact from f0, η = {eta}"),
        );
        assert_abs(s, want_schlick, 5e-7, &format!("F_avg Schlick η = {eta}"));
        // Closed form for Schlick: (1 + 20 f0)/21.
        assert_rel(
            s,
            (1.0 + 20.0 * f0) / 21.0,
            1e-13,
            "Schlick F_avg closed form",
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Walter's rational Smith G1 (reference: docs/models/cook_torrance.md "Approximations", mpmath).

#[test]
fn walter_rational_g1() {
    let exact_piece = Beckmann::new(1.0);
    let exact_g1 = |a: f64| 1.0 / (1.0 + exact_piece.lambda(1.0 / (a * a)));
    for (a, want_exact, want_rational) in [
        (0.1, 0.2985867, 0.299441),
        (0.2, 0.5085126, 0.509690),
        (0.5, 0.8335826, 0.831252),
        (1.0, 0.9754886, 0.976593),
        (1.6, 0.9981995, 1.0),
    ] {
        assert_abs(exact_g1(a), want_exact, 5e-8, &format!("exact G1({a})"));
        assert_abs(
            beckmann_rational::g1_of_a(a),
            want_rational,
            5e-7,
            &format!("rational G1({a})"),
        );
    }
    // The Λ form is the same fit.
    let rational = BeckmannRational::new(0.7);
    for k in 1..200 {
        let a = k as f64 * 0.01;
        let t2 = 1.0 / (0.7 * 0.7 * a * a);
        let g1 = 1.0 / (1.0 + rational.lambda(t2));
        assert_rel(g1, beckmann_rational::g1_of_a(a), 1e-12, "Λ ↔ G1");
    }
    // Maximum relative error 0.313 % at a ≈ 1.336 (over a < 1.6).
    let (mut worst, mut at) = (0.0, 0.0);
    for k in 1..16000 {
        let a = k as f64 * 1e-4;
        let e = (beckmann_rational::g1_of_a(a) / exact_g1(a) - 1.0).abs();
        if e > worst {
            worst = e;
            at = a;
        }
    }
    assert!((worst - 0.00313).abs() < 5e-6, "max rel error {worst}");
    assert!((at - 1.336).abs() < 5e-4, "max rel error at a = {at}");
    // It exceeds 1 just below the cut and jumps by 0.18 % at the cut.
    assert_abs(
        beckmann_rational::g1_of_a(1.59),
        1.000061,
        5e-7,
        "rational G1(1.59)",
    );
    let below = beckmann_rational::g1_of_a(1.6 - 1e-12);
    let jump = beckmann_rational::g1_of_a(1.6) - exact_g1(1.6);
    assert!(
        (jump - 0.0018).abs() < 5e-5,
        "jump at the cut vs exact {jump}"
    );
    assert!((below - 1.0).abs() < 1e-4, "just below the cut {below}");
    assert_eq!(rational.lambda(0.0), 0.0);
}

// ---------------------------------------------------------------------------------------------
// Visible-area identity for `smith` (closed form: ∫ D G1(v) max(0, v·h) dωh = cos θv).

/// ∫ D(h) max(0, v·h) dωh, integrated in the variable u of D's inverse CDF with the azimuth
/// done in closed form: with A = sin θv tan θh and B = cos θv,
/// (1/2π)∫ max(0, A cos φ + B) dφ = B if A ≤ B, else (A sin φ0 + B φ0)/π, φ0 = acos(−B/A).
fn projected_visible_area<D: Distribution>(dist: &D, theta_v: f64) -> f64 {
    let (sv, cv) = theta_v.sin_cos();
    let azimuth = |u: f64| {
        if sv == 0.0 {
            return cv;
        }
        let a = sv * dist.sample_tan2(u).sqrt();
        if a <= cv {
            cv
        } else {
            let phi0 = (-cv / a).acos();
            (a * phi0.sin() + cv * phi0) / PI
        }
    };
    // The kink at A = B sits at u* (where tan θh = cot θv); split there. Near u = 1, tan θh
    // grows like (1 − u)^(−1/2) for GGX: substitute 1 − u = (1 − u*)s² on the upper part, and
    // u = u* − u* (1 − s)² below, both of which also smooth the kink.
    let cot2 = if sv > 0.0 {
        (cv / sv).powi(2)
    } else {
        f64::INFINITY
    };
    // The CDF of tan²θh is monotone: bisect for u*.
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if dist.sample_tan2(mid) < cot2 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let u_star = lo;
    let nodes = gauss_legendre(200);
    let mut sum = 0.0;
    for &(s, w) in &nodes {
        // Lower part u ∈ [0, u*]: u = u*(1 − (1 − s)²), du = 2u*(1 − s) ds.
        let u = u_star * (1.0 - (1.0 - s) * (1.0 - s));
        sum += w * 2.0 * u_star * (1.0 - s) * azimuth(u);
        // Upper part u ∈ [u*, 1]: 1 − u = (1 − u*)s², du = 2(1 − u*)s ds. Where u rounds to
        // 1 the weight is below 1e-16 and the integrand only grows like sqrt(ln): dropped.
        let u = 1.0 - (1.0 - u_star) * s * s;
        if u < 1.0 {
            sum += w * 2.0 * (1.0 - u_star) * s * azimuth(u);
        }
    }
    sum
}

#[test]
fn visible_area_identity() {
    let mut worst: f64 = 0.0;
    for r in [0.05, 0.3, 1.0, 2.0] {
        let beck = Beckmann::new(r);
        let ggx = Ggx::new(r);
        for theta_deg in [0.0, 10.0, 30.0, 45.0, 60.0, 75.0, 85.0, 89.0] {
            let theta = deg(theta_deg);
            let v = from_angles(theta, 0.3);
            let cv = theta.cos();
            let lhs_b = smith_g1(&beck, v) * projected_visible_area(&beck, theta);
            let lhs_g = smith_g1(&ggx, v) * projected_visible_area(&ggx, theta);
            assert!(
                (lhs_b - cv).abs() < 1e-6,
                "beckmann r {r} θ {theta_deg}: {lhs_b} vs {cv}"
            );
            assert!(
                (lhs_g - cv).abs() < 1e-6,
                "ggx r {r} θ {theta_deg}: {lhs_g} vs {cv}"
            );
            worst = worst.max((lhs_b - cv).abs()).max((lhs_g - cv).abs());
        }
    }
    println!("visible-area identity: worst |∫ D G1 (v·h)+ dωh − cos θv| = {worst:.2e}");
    // Walter's rational fit deviates, by at most about 0.3 %.
    let beck = Beckmann::new(0.5);
    let rational = BeckmannRational::new(0.5);
    let mut worst: f64 = 0.0;
    for theta_deg in [30.0, 45.0, 60.0, 66.0, 70.0, 75.0, 80.0, 85.0] {
        let theta = deg(theta_deg);
        let v = from_angles(theta, 0.0);
        let lhs = smith_g1(&rational, v) * projected_visible_area(&beck, theta);
        worst = worst.max((lhs / theta.cos() - 1.0).abs());
    }
    println!(
        "visible-area identity with Walter's rational G1: worst relative deviation {worst:.3e}"
    );
    assert!(
        worst > 1e-4 && worst < 0.0032,
        "rational fit deviation {worst}"
    );
}

// ---------------------------------------------------------------------------------------------
// Properties over random inputs.

fn dir_strategy() -> impl Strategy<Value = DVec3> {
    // θ over [0, π] so that some directions are below the horizon; extra weight at grazing.
    prop_oneof![
        (0.0..PI, -PI..PI).prop_map(|(t, p)| from_angles(t, p)),
        (0.0..1e-5f64, -PI..PI).prop_map(|(e, p)| from_angles(0.5 * PI - e, p)),
    ]
}

fn roughness_strategy() -> impl Strategy<Value = f64> {
    prop_oneof![
        (-4.0f64..f64::log10(2.0)).prop_map(|e| 10f64.powf(e)),
        Just(1e-4),
        Just(2.0),
    ]
}

fn unit_strategy() -> impl Strategy<Value = f64> {
    prop_oneof![
        0.0..=1.0f64,
        Just(0.0),
        Just(1.0),
        (-12.0f64..0.0).prop_map(|e| 10f64.powf(e))
    ]
}

fn variant_strategy() -> impl Strategy<Value = (usize, usize, usize)> {
    (0..2usize, 0..3usize, 0..2usize)
}

#[allow(clippy::too_many_arguments)]
fn random_model(
    v: (usize, usize, usize),
    r: f64,
    f0: [f64; 3],
    ks: [f64; 3],
    kd: [f64; 3],
) -> Box<dyn Brdf> {
    prep(&[
        ("distribution", P::S(DISTRIBUTIONS[v.0])),
        ("geometry", P::S(GEOMETRIES[v.1])),
        ("fresnel", P::S(FRESNELS[v.2])),
        ("roughness", P::N(r)),
        ("f0", P::Rgb(f0)),
        ("ks", P::Rgb(ks)),
        ("kd", P::Rgb(kd)),
    ])
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(768))]

    #[test]
    fn finite_nonnegative_and_reciprocal(
        v in variant_strategy(),
        r in roughness_strategy(),
        f0 in [unit_strategy(), unit_strategy(), unit_strategy()],
        ks in [0.0..=4.0f64, 0.0..=4.0f64, 0.0..=4.0f64],
        kd in [0.0..=1.0f64, 0.0..=1.0f64, 0.0..=1.0f64],
        wi in dir_strategy(),
        wo in dir_strategy(),
    ) {
        let m = random_model(v, r, f0, ks, kd);
        prop_assert!(m.reciprocal());
        let a = eval_pair(&*m, wi, wo, all());
        let b = eval_pair(&*m, wo, wi, all());
        let s = eval_pair(&*m, wi, wo, spec());
        for ch in 0..3 {
            prop_assert!(a[ch].is_finite() && a[ch] >= 0.0, "{:?}", a);
            prop_assert!(s[ch].is_finite() && s[ch] >= 0.0, "{:?}", s);
            prop_assert!((a[ch] - b[ch]).abs() <= 1e-12 * a[ch].abs(), "{:?} vs {:?}", a, b);
        }
        if wi.z <= 0.0 || wo.z <= 0.0 {
            prop_assert_eq!(a, [0.0; 3]);
        }
    }

    /// Directions sampled from D around wo, so that the lobe itself is exercised.
    #[test]
    fn reciprocal_in_the_lobe(
        v in variant_strategy(),
        r in roughness_strategy(),
        f0 in [unit_strategy(), unit_strategy(), unit_strategy()],
        wo in dir_strategy(),
        u in 0.0..1.0f64,
        phi in -PI..PI,
    ) {
        let m = random_model(v, r, f0, [1.0; 3], [0.0; 3]);
        let wi = lobe_direction(wo, r, u, phi, v.0);
        let a = eval_pair(&*m, wi, wo, spec());
        let b = eval_pair(&*m, wo, wi, spec());
        for ch in 0..3 {
            prop_assert!(a[ch].is_finite() && a[ch] >= 0.0, "{:?}", a);
            prop_assert!((a[ch] - b[ch]).abs() <= 1e-12 * a[ch].abs(), "{:?} vs {:?}", a, b);
        }
    }
}

/// wi = reflection of wo about a normal drawn from D (may fall below the horizon).
fn lobe_direction(wo: DVec3, r: f64, u: f64, phi: f64, dist: usize) -> DVec3 {
    let t2 = if dist == 0 {
        Beckmann::new(r).sample_tan2(u)
    } else {
        Ggx::new(r).sample_tan2(u)
    };
    let cos_h = 1.0 / (1.0 + t2).sqrt();
    let sin_h = (t2 / (1.0 + t2)).sqrt();
    let h = DVec3::new(sin_h * phi.cos(), sin_h * phi.sin(), cos_h);
    2.0 * wo.dot(h) * h - wo
}

// ---------------------------------------------------------------------------------------------
// Extremes.

fn every_variant_at_extremes() -> Vec<(String, Box<dyn Brdf>)> {
    let mut out = Vec::new();
    for d in DISTRIBUTIONS {
        for g in GEOMETRIES {
            for f in FRESNELS {
                for r in [1e-4, 0.3, 2.0] {
                    for (f0, ks, kd) in [(0.0, 0.0, 0.0), (0.04, 1.0, 0.5), (1.0, 4.0, 1.0)] {
                        let m = prep(&[
                            ("distribution", P::S(d)),
                            ("geometry", P::S(g)),
                            ("fresnel", P::S(f)),
                            ("roughness", P::N(r)),
                            ("f0", P::N(f0)),
                            ("ks", P::N(ks)),
                            ("kd", P::N(kd)),
                        ]);
                        out.push((format!("{d} {g} {f} r={r} f0={f0} ks={ks} kd={kd}"), m));
                    }
                }
            }
        }
    }
    out
}

#[test]
fn extremes_are_finite_and_nonnegative() {
    let graze = deg(90.0 - 1e-4);
    let pairs = [
        (from_angles(graze, 0.0), from_angles(deg(40.0), 2.0)),
        (from_angles(deg(40.0), 2.0), from_angles(graze, 0.0)),
        (from_angles(graze, 0.0), from_angles(graze, 0.0)),
        (from_angles(graze, 0.0), from_angles(graze, PI)),
        (from_angles(graze, 0.0), from_angles(graze, PI - 1e-3)),
        (DVec3::new(1.0, 0.0, 1e-9), DVec3::new(-1.0, 0.0, 1e-9)),
        (DVec3::new(1.0, 0.0, 1e-9), DVec3::new(-0.999, 0.0447, 1e-9)),
        (from_angles(deg(30.0), 0.0), from_angles(deg(30.0), 0.0)),
        (from_angles(deg(30.0), 0.0), from_angles(deg(30.0), PI)),
        (DVec3::Z, DVec3::Z),
        (
            from_angles(deg(89.0), 1.0),
            from_angles(deg(89.0), 1.0 + PI),
        ),
    ];
    let below = [
        // Exactly 90° (z = 0; from_angles(π/2) has z = 6e-17 > 0, which the floor lifts).
        (DVec3::new(1.0, 0.0, 0.0), from_angles(deg(30.0), 0.0)),
        (from_angles(deg(30.0), 0.0), DVec3::new(0.0, -1.0, 0.0)),
        (DVec3::new(1.0, 0.0, 0.0), DVec3::new(-1.0, 0.0, 0.0)),
        (from_angles(deg(30.0), 0.0), from_angles(deg(100.0), 0.0)),
        (from_angles(deg(120.0), 0.0), from_angles(deg(100.0), 0.0)),
    ];
    for (name, m) in every_variant_at_extremes() {
        for &(wi, wo) in &pairs {
            let v = eval_pair(&*m, wi, wo, all());
            assert!(
                v.iter().all(|x| x.is_finite() && *x >= 0.0),
                "{name} {wi} {wo}: {v:?}"
            );
            let (a, b) = above_horizon(wi, wo).expect("above the horizon");
            let mut out = [[0.0f32; 3]];
            m.fast()
                .expect("fast")
                .eval_batch_f32(&[a], &[b], all(), &mut out);
            assert!(
                out[0].iter().all(|x| x.is_finite() && *x >= 0.0),
                "fast {name}: {out:?}"
            );
        }
        for &(wi, wo) in &below {
            assert_eq!(eval_pair(&*m, wi, wo, all()), [0.0; 3], "{name} below");
        }
    }
}

/// No jump between 89.9999° and the cosine floor, and f·cos θi → 0 as θi → 90°.
#[test]
fn grazing_continuity_and_cosine_weighted_limit() {
    for d in DISTRIBUTIONS {
        for g in GEOMETRIES {
            for r in [1e-4, 0.1, 0.5, 2.0] {
                let m = prep(&[
                    ("distribution", P::S(d)),
                    ("geometry", P::S(g)),
                    ("roughness", P::N(r)),
                ]);
                let wo = from_angles(deg(45.0), 2.5);
                let at = |cos_i: f64| {
                    let wi = DVec3::new((1.0 - cos_i * cos_i).sqrt(), 0.0, cos_i);
                    eval_pair(&*m, wi, wo, spec())[0]
                };
                // Below the floor nothing changes but x (to 1e-12).
                let f_floor = at(1e-6);
                let f_under = at(1e-9);
                assert!(
                    (f_floor - f_under).abs() <= 1e-9 * f_floor + 1e-300,
                    "{d} {g} {r}: {f_floor:e} vs {f_under:e}"
                );
                // From 89.9999° to the floor the value changes smoothly (ratio of cosines 1.75).
                let f_graze = at(deg(1e-4).sin());
                if f_graze > 0.0 {
                    let ratio = f_floor / f_graze;
                    assert!(
                        ratio > 0.5 && ratio < 2.0,
                        "{d} {g} {r}: jump ratio {ratio}"
                    );
                }
                // Cosine-weighted value goes to 0 linearly in cos θi once cos θi ≪ r (G ~ cos θi
                // cancels the 1/cos θi): a tenth of the cosine gives at most a fifth of the value.
                let weighted = |cos_i: f64| at(cos_i) * cos_i;
                let mut prev = weighted(1e-2);
                for cos_i in [1e-3, 1e-4, 1e-5, 1e-6] {
                    let w = weighted(cos_i);
                    assert!(
                        w <= prev * 1.001,
                        "{d} {g} {r}: f cos θi grows, {w:e} after {prev:e}"
                    );
                    prev = w;
                }
                let (w5, w6) = (weighted(1e-5), weighted(1e-6));
                assert!(w6 <= 0.2 * w5 || w5 == 0.0, "{d} {g} {r}: {w6:e} vs {w5:e}");
            }
        }
    }
}

/// A grazing mirror configuration grows like 1/cos² but the floor bounds it.
#[test]
fn grazing_mirror_is_bounded() {
    let m = prep(&[
        ("roughness", P::N(1e-4)),
        ("ks", P::N(4.0)),
        ("f0", P::N(1.0)),
    ]);
    let wi = DVec3::new(1.0, 0.0, 1e-12);
    let wo = DVec3::new(-1.0, 0.0, 1e-12);
    let v = eval_pair(&*m, wi, wo, spec())[0];
    // D = 1/(π r²), F = 1, G = 1, ks = 4: 4/(π r² · 4 · 1e-12).
    assert_rel(v, 1.0 / (PI * 1e-8 * 1e-12), 1e-12, "floor value");
}

// ---------------------------------------------------------------------------------------------
// The fast path (its f32 special functions are tested in `tests/f32_math.rs`).

fn fast_worst(v: (usize, usize, usize), seed: u64, n: usize) -> (f64, String) {
    // A small deterministic generator (xorshift) keeps this test reproducible and fast.
    let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut worst = (0.0, String::new());
    for _ in 0..24 {
        let r = 10f64.powf(-4.0 + next() * (4.0 + f64::log10(2.0)));
        let f0 = [
            next(),
            next().powi(6),
            if next() < 0.2 { 1.0 } else { next() },
        ];
        let f0 = if next() < 0.3 { [f0[0]; 3] } else { f0 };
        // f0 close to 1 (η² − 1 from 1e4 to 1e16), on both sides of the fast path's switch
        // between its one- and two-division dielectric forms (η² − 1 = 1e12).
        let f0 = if next() < 0.25 {
            [f0[0], 1.0 - 10f64.powf(-2.0 - 14.0 * next()), f0[2]]
        } else {
            f0
        };
        let ks = [4.0 * next(), 4.0 * next(), 4.0 * next()];
        let kd = [next(), next(), next()];
        let m = random_model(v, r, f0, ks, kd);
        let mut wi = Vec::with_capacity(n);
        let mut wo = Vec::with_capacity(n);
        while wi.len() < n {
            // Some directions near grazing (down to 1e-7 rad from the horizon, past the floor).
            let angle = |u: f64, v: f64| {
                if u < 0.15 {
                    0.5 * PI - 10f64.powf(-1.0 - 6.0 * v)
                } else {
                    0.5 * PI * v
                }
            };
            let o = from_angles(angle(next(), next()), 2.0 * PI * next());
            let i = if next() < 0.7 {
                lobe_direction(o, r, next(), 2.0 * PI * next(), v.0)
            } else {
                from_angles(angle(next(), next()), 2.0 * PI * next())
            };
            if let Some((a, b)) = above_horizon(i, o) {
                wi.push(a);
                wo.push(b);
            }
        }
        let mut out = vec![[0.0f32; 3]; n];
        m.fast()
            .expect("fast")
            .eval_batch_f32(&wi, &wo, all(), &mut out);
        for k in 0..n {
            let want = m.eval(wi[k], wo[k], all());
            for ch in 0..3 {
                let got = out[k][ch] as f64;
                assert!(got.is_finite() && got >= 0.0, "fast value {got}");
                if want[ch] > 1e-30 {
                    let e = (got / want[ch] - 1.0).abs();
                    if e > worst.0 {
                        worst = (
                            e,
                            format!(
                                "r={r:.3e} f0={:.3e} wi={} wo={} ref={:.6e} fast={got:.6e}",
                                f0[ch], wi[k], wo[k], want[ch]
                            ),
                        );
                    }
                } else {
                    assert!(
                        got <= 1e-29,
                        "fast {got:e} where reference is {:e}",
                        want[ch]
                    );
                }
            }
        }
    }
    worst
}

#[test]
fn fast_path_matches_reference() {
    let mut overall: f64 = 0.0;
    for (i, d) in DISTRIBUTIONS.iter().enumerate() {
        for (j, g) in GEOMETRIES.iter().enumerate() {
            for (k, f) in FRESNELS.iter().enumerate() {
                let (worst, at) = fast_worst((i, j, k), 1 + (i * 6 + j * 2 + k) as u64, 4000);
                println!("fast vs reference {d} {g} {f}: worst rel err {worst:.3e} at {at}");
                assert!(worst <= 1e-4, "{d} {g} {f}: {worst:e} at {at}");
                overall = overall.max(worst);
            }
        }
    }
    println!("fast vs reference, all variants: worst rel err {overall:.3e}");
}

#[test]
fn fast_path_components() {
    let m = prep(&[
        ("kd", P::Rgb([0.2, 0.4, 0.6])),
        ("f0", P::Rgb([0.02, 0.5, 1.0])),
    ]);
    let (wi, wo) = config_a();
    let fast = m.fast().expect("fast");
    for comps in [
        Components::of(&[Component::Diffuse]),
        spec(),
        all(),
        Components::NONE,
    ] {
        let mut out = [[9.0f32; 3]];
        fast.eval_batch_f32(&[wi], &[wo], comps, &mut out);
        let want = m.eval(wi, wo, comps);
        for ch in 0..3 {
            let got = out[0][ch] as f64;
            assert!(
                (got - want[ch]).abs() <= 1e-5 * want[ch] + 1e-30,
                "{comps:?} {got} {want:?}"
            );
        }
    }
}

/// Through the batch driver (horizon rule, floor, cosine weighting, chunking across threads):
/// `fast` agrees with `reference` and below-horizon pairs are 0 in both.
#[test]
fn driver_fast_matches_reference() {
    use brdf::{evaluate, Directions, EvalOptions, Precision};
    let mut wi = Vec::new();
    let mut wo = Vec::new();
    for k in 0..5000 {
        let x = k as f64;
        wi.push(from_angles((x * 0.7311).rem_euclid(1.75), x * 0.37));
        wo.push(from_angles((x * 0.5173).rem_euclid(1.65), -x * 0.91));
    }
    let dirs = Directions::Pairs { wi, wo };
    for d in DISTRIBUTIONS {
        for g in GEOMETRIES {
            let m = prep(&[
                ("distribution", P::S(d)),
                ("geometry", P::S(g)),
                ("kd", P::Rgb([0.1, 0.2, 0.3])),
                ("f0", P::Rgb([0.04, 0.5, 1.0])),
            ]);
            let opts = |precision| EvalOptions {
                components: all(),
                cosine_weighted: true,
                precision,
            };
            let r = evaluate(&*m, &dirs, &opts(Precision::Reference)).expect("reference");
            let f = evaluate(&*m, &dirs, &opts(Precision::Fast)).expect("fast");
            for (a, b) in r.iter().zip(&f) {
                assert!(b.is_finite() && *b >= 0.0);
                if *a > 1e-30 {
                    assert!((b / a - 1.0).abs() <= 1e-4, "{d} {g}: {b} vs {a}");
                } else {
                    assert!(*b <= 1e-29, "{d} {g}: {b} vs {a}");
                }
            }
        }
    }
}
