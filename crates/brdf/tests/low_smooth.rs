//! Tests of `low_smooth` (spec: `docs/models/low_smooth.md`).

mod common;

use brdf::evaluate::above_horizon;
use brdf::microfacet::fresnel::Dielectric;
use brdf::models::low_smooth::{disk_integral, specular_albedo_approximation};
use brdf::{eval_pair, models, prepare, Brdf, Component, Components, ParamInput};
use common::*;
use glam::DVec3;
use proptest::prelude::*;

const OPTIONS: [&str; 2] = ["projected", "half"];

fn rgb(x: [f64; 3]) -> ParamInput {
    ParamInput::Array(x.to_vec())
}

fn make(params: &[(&str, ParamInput)]) -> Box<dyn Brdf> {
    let model = models::find("low_smooth").expect("registered");
    prepare(model, params.iter().map(|(k, v)| (*k, v))).expect("valid parameters")
}

fn with_option(option: &str) -> Box<dyn Brdf> {
    make(&[("theta_d", name(option))])
}

fn make_fit(fit: &Fit, option: &str) -> Box<dyn Brdf> {
    make(&fit.params("theta_d", option))
}

type Row = ((f64, f64), (f64, f64), [f64; 3]);
/// A row with one value per option.
type Row2 = ((f64, f64), (f64, f64), [f64; 3], [f64; 3]);

// reference: docs/models/low_smooth.md, computed there with mpmath (30 to 40 digits).
const GRAY_BOTH: [Row; 5] = [
    (
        (0.0, 0.0),
        (0.0, 0.0),
        [4.24119987944, 4.15358979753, 4.13450257104],
    ),
    (
        (30.0, 0.0),
        (30.0, 180.0),
        [4.50524564195, 4.41213162527, 4.39200876298],
    ),
    (
        (45.0, 0.0),
        (45.0, 90.0),
        [0.0324908451394, 0.0326097226725, 0.0300298232921],
    ),
    (
        (60.0, 0.0),
        (60.0, 180.0),
        [15.1553454934, 14.8402341444, 14.7783396414],
    ),
    (
        (80.0, 0.0),
        (80.0, 180.0),
        [111.51286999, 109.189222225, 108.749395876],
    ),
];

// reference: docs/models/low_smooth.md (mpmath); (wi, wo, projected, half).
const GRAY_DIFFER: [Row2; 3] = [
    (
        (30.0, 0.0),
        (32.0, 180.0),
        [0.345788997289, 0.339377292485, 0.335568580412],
        [0.345805646013, 0.339393594172, 0.3355848168],
    ),
    (
        (30.0, 0.0),
        (40.0, 180.0),
        [0.0497185222079, 0.0494782952816, 0.0468308257987],
        [0.0497604333332, 0.0495193327851, 0.0468716989191],
    ),
    (
        (0.0, 0.0),
        (70.0, 0.0),
        [0.0325347992761, 0.0326527606018, 0.0300726888252],
        [0.032570459006, 0.0326876770179, 0.0301074653774],
    ),
];

const ALUM_BRONZE: Fit = Fit {
    rho_d: [0.0096, 0.0113, 0.0085],
    a: [164.16745, 120.72614, 86.66543],
    b: 16711.814477,
    c: 0.663506,
    eta: 1.56082,
};

// reference: docs/models/low_smooth.md (mpmath), projected.
const ALUM_BRONZE_ROWS: [Row; 5] = [
    (
        (0.0, 0.0),
        (0.0, 0.0),
        [7.87670263755, 5.79375197478, 4.15927254799],
    ),
    (
        (30.0, 0.0),
        (30.0, 180.0),
        [8.14559559958, 5.991491596, 4.30122349002],
    ),
    (
        (30.0, 0.0),
        (40.0, 180.0),
        [0.178128781543, 0.132342815166, 0.0951282025836],
    ),
    (
        (45.0, 0.0),
        (45.0, 90.0),
        [0.0159009831287, 0.0130430641904, 0.00948673158839],
    ),
    (
        (80.0, 0.0),
        (80.0, 180.0),
        [65.1577611539, 47.9173342671, 34.3984433896],
    ),
];

const GOLD_PAINT2: Fit = Fit {
    rho_d: [0.0, 0.0, 0.0],
    a: [494.74074, 428.73809, 353.28066],
    b: 933657.850195,
    c: 0.577413,
    eta: 2.37616,
};

// reference: docs/models/low_smooth.md (mpmath), projected.
const GOLD_PAINT2_ROWS: [Row; 5] = [
    (
        (0.0, 0.0),
        (0.0, 0.0),
        [82.1995603473, 71.2334353183, 58.6964294293],
    ),
    (
        (30.0, 0.0),
        (30.0, 180.0),
        [82.959525521, 71.8920146321, 59.2390995117],
    ),
    (
        (30.0, 0.0),
        (32.0, 180.0),
        [1.7057427502, 1.47818206512, 1.21802365534],
    ),
    (
        (30.0, 0.0),
        (40.0, 180.0),
        [0.282756288271, 0.245034178848, 0.201908434182],
    ),
    (
        (45.0, 0.0),
        (45.0, 90.0),
        [0.0296211537117, 0.0256694382313, 0.0211516454724],
    ),
];

#[test]
fn gray_plastic_reference_values() {
    for option in OPTIONS {
        let brdf = with_option(option);
        for (wi, wo, want) in GRAY_BOTH {
            let got = eval_pair(brdf.as_ref(), deg(wi.0, wi.1), deg(wo.0, wo.1), all());
            assert_rel3(
                got,
                want,
                1e-10,
                &format!("gray-plastic {option} {wi:?} {wo:?}"),
            );
        }
        for (wi, wo, projected, half) in GRAY_DIFFER {
            let want = if option == "half" { half } else { projected };
            let got = eval_pair(brdf.as_ref(), deg(wi.0, wi.1), deg(wo.0, wo.1), all());
            assert_rel3(
                got,
                want,
                1e-10,
                &format!("gray-plastic {option} {wi:?} {wo:?}"),
            );
        }
    }
    // The default option is `projected`.
    let default = make(&[]);
    let (wi, wo, projected, _) = GRAY_DIFFER[1];
    let got = eval_pair(default.as_ref(), deg(wi.0, wi.1), deg(wo.0, wo.1), all());
    assert_rel3(got, projected, 1e-10, "default theta_d");
}

#[test]
fn other_fits_reference_values() {
    for (fit, rows, what) in [
        (&ALUM_BRONZE, &ALUM_BRONZE_ROWS, "alum-bronze"),
        (&GOLD_PAINT2, &GOLD_PAINT2_ROWS, "gold-metallic-paint2"),
    ] {
        let brdf = make_fit(fit, "projected");
        for (wi, wo, want) in rows {
            let got = eval_pair(brdf.as_ref(), deg(wi.0, wi.1), deg(wo.0, wo.1), all());
            assert_rel3(got, *want, 1e-10, &format!("{what} {wi:?} {wo:?}"));
        }
    }
}

#[test]
fn fresnel_reference_values() {
    // reference: docs/models/low_smooth.md (mpmath), printed to 10 digits.
    for (eta, c, want) in [
        (1.24294, 1.0, 0.01173174844),
        (1.5, 1.0, 0.04),
        (1.5, 0.5, 0.0891867128),
        (2.37616, 1.0, 0.1661467385),
        (9.05481, 1.0, 0.6417455478),
        (99.99941, 1.0, 0.9607879313),
    ] {
        let got = Dielectric::from_eta(eta).eval(c);
        assert!(
            ((got - want) / want).abs() < 5e-10,
            "F({eta}, {c}) = {got}, want {want}"
        );
    }
    assert_eq!(Dielectric::from_eta(1.0).eval(0.0), 0.0);
    assert_eq!(Dielectric::from_eta(1.0).eval(1.0), 0.0);
    // η > 1 and c → 0: F → 1.
    assert!((Dielectric::from_eta(1.5).eval(0.0) - 1.0).abs() < 1e-15);
}

#[test]
fn fresnel_eta_to_one_does_not_cancel() {
    // With η = 1 + ε, F = ½ ε²/(4c⁴)·(1 + (2c² − 1)²)·(1 + O(ε)) (closed-form expansion of
    // the Cook form). At ε = 1e-10 a form with a bare g − c would keep only ~6 digits.
    for c in [1.0, 0.7, 0.3, 0.05] {
        let eps = 1e-10;
        let got = Dielectric::from_eta(1.0 + eps).eval(c);
        let b = 2.0 * c * c - 1.0;
        // (η² − 1) is rounded: use the exact ε represented by 1 + eps.
        let e = (1.0 + eps) - 1.0;
        let want = 0.5 * e * e / (4.0 * c.powi(4)) * (1.0 + b * b);
        assert!(
            ((got - want) / want).abs() < 2e-9 + 20.0 * e / (c * c),
            "c = {c}: got {got:e}, want {want:e}"
        );
    }
}

#[test]
fn published_fits_finite_on_dense_grid_and_spot_checks() {
    let csv = include_str!("../data/low2012_merl_fits.csv");
    let mut header = None;
    let mut rows = 0;
    let thetas: Vec<f64> = (0..=18)
        .map(|k| 5.0 * k as f64)
        .map(|t| if t >= 90.0 { 89.9999 } else { t })
        .collect();
    for line in csv.lines() {
        let cols: Vec<&str> = line.split(',').collect();
        if header.is_none() {
            header = Some(cols.iter().map(|s| s.to_string()).collect::<Vec<_>>());
            continue;
        }
        if cols[1] != "low_smooth" {
            continue;
        }
        let v: Vec<f64> = cols[2..]
            .iter()
            .map(|s| s.parse().expect("number"))
            .collect();
        let fit = Fit {
            rho_d: [v[0], v[1], v[2]],
            a: [v[3], v[4], v[5]],
            b: v[6],
            c: v[7],
            eta: v[8],
        };
        rows += 1;
        for option in OPTIONS {
            let brdf = make_fit(&fit, option);
            for &ti in &thetas {
                for &to in &thetas {
                    for k in 0..=12 {
                        let phi = 15.0 * k as f64;
                        let f = eval_pair(brdf.as_ref(), deg(ti, 0.0), deg(to, phi), all());
                        assert!(finite_nonneg(f), "{} {option}: {f:?}", cols[0]);
                    }
                }
            }
        }
        // Spot checks: the spec's fit parameters and values are this file's rows.
        let spot = match cols[0] {
            "gray-plastic" => Some(GRAY_BOTH.as_slice()),
            "alum-bronze" => Some(ALUM_BRONZE_ROWS.as_slice()),
            "gold-metallic-paint2" => Some(GOLD_PAINT2_ROWS.as_slice()),
            _ => None,
        };
        if let Some(spot) = spot {
            let brdf = make_fit(&fit, "projected");
            for (wi, wo, want) in spot {
                let got = eval_pair(brdf.as_ref(), deg(wi.0, wi.1), deg(wo.0, wo.1), all());
                assert_rel3(got, *want, 1e-10, cols[0]);
            }
        }
    }
    assert_eq!(rows, 100, "the file holds 100 low_smooth fits");
}

#[test]
fn mirror_direction_identity() {
    // f = ρd/π + A·F(η, cos θi) at wo = R(wi), for both options.
    let rho = [0.1008, 0.1012, 0.0931];
    let a = [358.77979, 351.30116, 349.89396];
    let fresnel = Dielectric::from_eta(1.24294);
    for option in OPTIONS {
        let brdf = with_option(option);
        for theta in [0.0, 10.0, 35.0, 60.0, 85.0, 89.0] {
            for phi in [0.0, 40.0, 123.0] {
                let wi = deg(theta, phi);
                let wo = DVec3::new(-wi.x, -wi.y, wi.z);
                let got = eval_pair(brdf.as_ref(), wi, wo, all());
                let fr = fresnel.eval(wi.z);
                let want = [0, 1, 2].map(|c| rho[c] / std::f64::consts::PI + a[c] * fr);
                assert_rel3(got, want, 1e-12, &format!("mirror {option} {theta} {phi}"));
            }
        }
    }
}

#[test]
fn half_maximum_identity() {
    // B‖Dp‖² = 1 gives S = A·2^(−C) (times F).
    for option in OPTIONS {
        for (b, c) in [
            (17117.907944, 0.954992),
            (10.0, 1.7),
            (1e7, 0.3),
            (4.0, 2.0),
        ] {
            let brdf = make(&[
                ("rho_d", num(0.0)),
                ("a", num(1.0)),
                ("b", num(b)),
                ("c", num(c)),
                ("eta", num(1.5)),
                ("theta_d", name(option)),
            ]);
            let s = 1.0 / b.sqrt(); // ‖Dp‖ = sin θo with wi at the normal
            let wi = DVec3::Z;
            let wo = DVec3::new(s, 0.0, (1.0 - s * s).sqrt());
            let cf = if option == "half" {
                (0.5 * (1.0 + wo.z)).sqrt()
            } else {
                (1.0 - 0.25 * s * s).sqrt()
            };
            let want = 2f64.powf(-c) * Dielectric::from_eta(1.5).eval(cf);
            let got = eval_pair(brdf.as_ref(), wi, wo, specular());
            assert_rel3(got, [want; 3], 1e-12, &format!("half max {option} B={b}"));
        }
    }
}

#[test]
fn options_agree_when_theta_i_equals_theta_o() {
    let p = with_option("projected");
    let h = with_option("half");
    for (t, dphi) in [(20.0, 37.0), (50.0, 90.0), (70.0, 150.0), (85.0, 10.0)] {
        let wi = deg(t, 0.0);
        let wo = deg(t, dphi);
        let a = eval_pair(p.as_ref(), wi, wo, all());
        let b = eval_pair(h.as_ref(), wi, wo, all());
        assert_rel3(a, b, 1e-12, "θi = θo");
    }
}

#[test]
fn gray_plastic_specular_albedo_at_normal_incidence() {
    // docs/models/low_smooth.md: the true specular albedo of gray-plastic at 0° is 2.64e-5·A.
    // With wo = n, ‖Dp‖ = sin θi, so E/A = 2π ∫₀¹ S(s)·F(c)·s ds (s = sin θi). Substitute
    // v = ln(1 + B s²) (the lobe's own variable) and use composite Gauss–Legendre.
    let b: f64 = 17117.907944;
    let a = [358.77979, 351.30116, 349.89396];
    // The spec's value is for the gray-plastic defaults, i.e. `projected`.
    {
        let option = "projected";
        let brdf = make(&[("rho_d", num(0.0)), ("theta_d", name(option))]);
        let (nodes, weights) = gauss_legendre(16);
        let vmax = b.ln_1p();
        let panels = 200;
        let mut sum = [0.0; 3];
        for p in 0..panels {
            let (v0, v1) = (
                vmax * p as f64 / panels as f64,
                vmax * (p + 1) as f64 / panels as f64,
            );
            for (x, w) in nodes.iter().zip(&weights) {
                let v = 0.5 * (v0 + v1) + 0.5 * (v1 - v0) * x;
                let s2 = v.exp_m1() / b;
                let s = s2.sqrt().min(1.0);
                // s ds = (1 + B s²)/(2B) dv
                let jac = (1.0 + b * s2) / (2.0 * b);
                let wi = DVec3::new(s, 0.0, (1.0 - s * s).max(0.0).sqrt());
                let f = eval_pair(brdf.as_ref(), wi, DVec3::Z, specular());
                for ch in 0..3 {
                    sum[ch] += 0.5 * (v1 - v0) * w * f[ch] * jac * 2.0 * std::f64::consts::PI;
                }
            }
        }
        for ch in 0..3 {
            let per_a = sum[ch] / a[ch];
            assert!(
                (per_a - 2.64e-5).abs() < 0.006e-5,
                "{option}: E/A = {per_a:e}"
            );
        }
    }
}

#[test]
fn extremes_and_horizon() {
    let params_extremes: Vec<Vec<(&str, ParamInput)>> = vec![
        vec![],
        vec![("rho_d", num(0.0)), ("a", num(0.0))],
        vec![("rho_d", num(1.0)), ("a", num(1e6))],
        vec![("b", num(1e-4))],
        vec![("b", num(1e8))],
        vec![("b", num(1e7))],
        vec![("c", num(1e-3))],
        vec![("c", num(10.0))],
        vec![("eta", num(1.0))],
        vec![("eta", num(100.0))],
        vec![
            ("a", num(1e6)),
            ("b", num(1e8)),
            ("c", num(1e-3)),
            ("eta", num(100.0)),
        ],
        vec![
            ("a", num(1e6)),
            ("b", num(1e-4)),
            ("c", num(10.0)),
            ("eta", num(1.0)),
        ],
    ];
    let grazing = 89.9999;
    for option in OPTIONS {
        for extra in &params_extremes {
            let mut p: Vec<(&str, ParamInput)> = vec![("theta_d", name(option))];
            p.extend(extra.iter().cloned());
            let brdf = make(&p);
            let cases = [
                (deg(grazing, 0.0), deg(30.0, 180.0)),
                (deg(grazing, 0.0), deg(grazing, 180.0)),
                (deg(grazing, 0.0), deg(grazing, 0.0)),
                (deg(grazing, 0.0), deg(grazing, 179.999)),
                (deg(40.0, 10.0), deg(40.0, 10.0)),
                (deg(40.0, 10.0), deg(40.0, 190.0)),
                (DVec3::new(1.0, 0.0, 0.0), DVec3::new(-1.0, 0.0, 1e-7)),
                (DVec3::new(1.0, 0.0, 1e-9), DVec3::new(-1.0, 0.0, 1e-9)),
                (DVec3::new(1.0, 0.0, 1e-9), DVec3::new(1.0, 0.0, 1e-9)),
                (DVec3::Z, DVec3::Z),
            ];
            for (wi, wo) in cases {
                let f = eval_pair(brdf.as_ref(), wi, wo, all());
                assert!(
                    finite_nonneg(f),
                    "{option} {extra:?}: f({wi}, {wo}) = {f:?}"
                );
                let r = eval_pair(brdf.as_ref(), wo, wi, all());
                assert!(finite_nonneg(r));
            }
            // Exactly at and below the horizon: 0.
            for wi in [
                DVec3::new(1.0, 0.0, 0.0),
                deg(90.0001, 0.0),
                deg(120.0, 30.0),
            ] {
                assert_eq!(eval_pair(brdf.as_ref(), wi, DVec3::Z, all()), [0.0; 3]);
                assert_eq!(eval_pair(brdf.as_ref(), DVec3::Z, wi, all()), [0.0; 3]);
            }
        }
    }
}

#[test]
fn continuity_at_the_cosine_floor_and_cosine_weighting() {
    for option in OPTIONS {
        let brdf = with_option(option);
        // The floor changes only z (1.7e-6 → 1e-6): f has no 1/cos, so values barely move.
        for (wo, phi) in [(30.0, 180.0), (89.9999, 180.0), (60.0, 90.0), (0.0, 0.0)] {
            let a = eval_pair(brdf.as_ref(), deg(89.9999, 0.0), deg(wo, phi), all());
            let b = eval_pair(brdf.as_ref(), deg(89.99999, 0.0), deg(wo, phi), all());
            for ch in 0..3 {
                assert!(
                    ((a[ch] - b[ch]) / a[ch]).abs() < 1e-4,
                    "{option}: {a:?} vs {b:?}"
                );
            }
        }
        // f·cos θi → 0 as θi → 90° with wo fixed.
        let wo = deg(45.0, 180.0);
        let peak = (0..=90)
            .map(|t| {
                let t = t as f64;
                eval_pair(brdf.as_ref(), deg(t, 0.0), wo, all())[0] * t.to_radians().cos()
            })
            .fold(0.0, f64::max);
        let v = eval_pair(brdf.as_ref(), deg(89.9999, 0.0), wo, all())[0]
            * 89.9999f64.to_radians().cos();
        assert!(v < 1e-5 * peak, "{option}: {v} vs peak {peak}");
    }
}

fn direction() -> impl Strategy<Value = DVec3> {
    prop_oneof![
        (-1.0f64..1.0, 0.0..std::f64::consts::TAU),
        (-8.0f64..-0.5, 0.0..std::f64::consts::TAU).prop_map(|(e, p)| (10f64.powf(e), p)),
    ]
    .prop_map(|(z, phi)| {
        let s = (1.0 - z * z).max(0.0).sqrt();
        DVec3::new(s * phi.cos(), s * phi.sin(), z)
    })
}

fn log_uniform(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    (lo.ln()..=hi.ln()).prop_map(f64::exp)
}

fn random_params() -> impl Strategy<Value = Vec<(&'static str, ParamInput)>> {
    (
        (0.0f64..=1.0, 0.0f64..=1.0, 0.0f64..=1.0),
        (
            log_uniform(1e-3, 1e6),
            log_uniform(1e-3, 1e6),
            log_uniform(1e-3, 1e6),
        ),
        log_uniform(1e-4, 1e8),
        log_uniform(1e-3, 10.0),
        prop_oneof![Just(1.0), Just(1.0 + 1e-12), log_uniform(1.0, 100.0)],
        0usize..2,
    )
        .prop_map(|(rho, a, b, c, eta, opt)| {
            vec![
                ("rho_d", rgb([rho.0, rho.1, rho.2])),
                ("a", rgb([a.0, a.1, a.2])),
                ("b", num(b)),
                ("c", num(c)),
                ("eta", num(eta)),
                ("theta_d", name(OPTIONS[opt])),
            ]
        })
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 768,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn finite_nonnegative_and_reciprocal(params in random_params(), wi in direction(), wo in direction()) {
        let brdf = make(&params);
        prop_assert!(brdf.reciprocal());
        for comps in [all(), specular(), Components::of(&[Component::Diffuse])] {
            let f = eval_pair(brdf.as_ref(), wi, wo, comps);
            let r = eval_pair(brdf.as_ref(), wo, wi, comps);
            prop_assert!(finite_nonneg(f), "f = {:?}", f);
            if wi.z <= 0.0 || wo.z <= 0.0 {
                prop_assert_eq!(f, [0.0; 3]);
            }
            for ch in 0..3 {
                let scale = f[ch].abs().max(r[ch].abs());
                prop_assert!((f[ch] - r[ch]).abs() <= 1e-12 * scale, "{:?} vs {:?}", f, r);
            }
        }
    }
}

#[test]
fn fast_path_matches_reference() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::{Config, TestRunner};
    let mut runner = TestRunner::new(Config {
        failure_persistence: None,
        ..Config::default()
    });
    let mut worst = [(0.0f64, String::new()), (0.0f64, String::new())];
    let n_sets = 300;
    let per_set = 400;
    for _ in 0..n_sets {
        let params = random_params()
            .new_tree(&mut runner)
            .expect("tree")
            .current();
        let variant = match &params[5].1 {
            ParamInput::Name(n) => usize::from(n != OPTIONS[0]),
            _ => unreachable!(),
        };
        let brdf = make(&params);
        let fast = brdf.fast().expect("fast path");
        let b = match params[2].1 {
            ParamInput::Number(b) => b,
            _ => unreachable!(),
        };
        let mut wis = Vec::new();
        let mut wos = Vec::new();
        for k in 0..per_set {
            let wi = direction().new_tree(&mut runner).expect("tree").current();
            let mut wo = direction().new_tree(&mut runner).expect("tree").current();
            if k % 2 == 0 {
                // Near the mirror direction, within a few lobe widths 1/√B.
                let r = DVec3::new(-wi.x, -wi.y, wi.z.abs());
                let d = direction().new_tree(&mut runner).expect("tree").current();
                let width = 3.0 / b.sqrt() * (k % 7) as f64 / 7.0;
                wo = (r + d * width).normalize();
            }
            if let Some((a, o)) = above_horizon(wi, wo) {
                wis.push(a);
                wos.push(o);
            }
        }
        for comps in [all(), specular()] {
            let mut out = vec![[0.0f32; 3]; wis.len()];
            fast.eval_batch_f32(&wis, &wos, comps, &mut out);
            for k in 0..wis.len() {
                let want = brdf.eval(wis[k], wos[k], comps);
                for ch in 0..3 {
                    let got = out[k][ch] as f64;
                    assert!(got.is_finite() && got >= 0.0);
                    if want[ch] > 1e-30 {
                        let err = (got - want[ch]).abs() / want[ch];
                        if err > worst[variant].0 {
                            worst[variant] = (
                                err,
                                format!(
                                    "{params:?} wi={} wo={} ref={:e} fast={got:e}",
                                    wis[k], wos[k], want[ch]
                                ),
                            );
                        }
                    }
                }
            }
        }
    }
    for (v, (err, at)) in worst.iter().enumerate() {
        println!(
            "low_smooth ({}) fast path worst relative error: {err:.3e} at {at}",
            OPTIONS[v]
        );
        assert!(*err <= 1e-4, "worst {err:e}: {at}");
    }
}

#[test]
fn albedo_approximation_closed_form() {
    // docs/models/low_smooth.md: for gray-plastic the formula gives 2.63e-5·A.
    let (b, c, eta) = (17117.907944, 0.954992, 1.24294);
    let v = specular_albedo_approximation(1.0, b, c, eta);
    assert!((v - 2.63e-5).abs() < 0.005e-5, "{v:e}");
    // C = 1: 2πA R₀ ln(1 + B)/(2B); continuous through it (exprel).
    for b in [1e-4, 10.0, 1e4, 1e8] {
        let r0 = (0.5f64 / 2.5).powi(2);
        let want = 2.0 * std::f64::consts::PI * r0 * f64::ln_1p(b) / (2.0 * b);
        let at_one = specular_albedo_approximation(1.0, b, 1.0, 1.5);
        assert!(((at_one - want) / want).abs() < 1e-14);
        for dc in [1e-13, 1e-8] {
            for c in [1.0 - dc, 1.0 + dc] {
                let v = specular_albedo_approximation(1.0, b, c, 1.5);
                let direct = 2.0 * std::f64::consts::PI * r0 * (1.0 - (1.0 + b).powf(1.0 - c))
                    / (2.0 * b * (c - 1.0));
                assert!(
                    ((v - want) / want).abs() < 30.0 * dc,
                    "B={b} C={c}: {v:e} vs {want:e}"
                );
                // The direct form agrees where it still has digits.
                if dc > 1e-10 && b > 1.0 {
                    assert!(((v - direct) / v).abs() < 1e-6);
                }
            }
        }
    }
}

#[test]
fn sampling_disk_integral() {
    // Independent check: polar coordinates centred on the peak −x_o; the radial integral
    // ∫₀^ρmax ρ dρ/(1 + Bρ²) = ln(1 + Bρmax²)/(2B) is exact, and the remaining periodic
    // integral over ψ converges geometrically with the trapezoid rule.
    for b in [1e-4, 0.5, 10.0, 1e3, 1e5] {
        for r_o in [0.0, 0.3, 0.7, 0.95] {
            let n = 4000;
            let mut sum = 0.0;
            for k in 0..n {
                let psi = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
                // p = −x_o = (−r_o, 0); boundary |p + ρu| = 1.
                let pu = -r_o * psi.cos();
                let rho_max = -pu + (pu * pu + 1.0 - r_o * r_o).sqrt();
                sum += (b * rho_max * rho_max).ln_1p() / (2.0 * b);
            }
            let numeric = sum * 2.0 * std::f64::consts::PI / n as f64;
            let got = disk_integral(b, r_o);
            assert!(
                ((got - numeric) / numeric).abs() < 1e-11,
                "B={b} r_o={r_o}: {got:e} vs {numeric:e}"
            );
        }
    }
    // r_o = 0: πL/B with L = ln(1 + B).
    let b: f64 = 1234.5;
    assert!((disk_integral(b, 0.0) - std::f64::consts::PI * b.ln_1p() / b).abs() < 1e-15);
}

#[test]
fn fast_path_at_extremes() {
    let mut worst = 0.0f64;
    for option in OPTIONS {
        for extra in [
            vec![
                ("a", num(1e6)),
                ("b", num(1e8)),
                ("c", num(10.0)),
                ("eta", num(100.0)),
            ],
            vec![
                ("a", num(1e6)),
                ("b", num(1e7)),
                ("c", num(1e-3)),
                ("eta", num(1.0 + 1e-9)),
            ],
            vec![("b", num(1e-4)), ("c", num(1.0))],
            vec![("eta", num(1.0))],
        ] {
            let mut p: Vec<(&str, ParamInput)> = vec![("theta_d", name(option))];
            p.extend(extra);
            let brdf = make(&p);
            let fast = brdf.fast().expect("fast path");
            let mut wis = Vec::new();
            let mut wos = Vec::new();
            for (wi, wo) in [
                (deg(89.9999, 0.0), deg(89.9999, 180.0)),
                (deg(89.9999, 0.0), deg(89.9999, 0.0)),
                (DVec3::new(1.0, 0.0, 1e-9), DVec3::new(-1.0, 0.0, 1e-9)),
                (DVec3::new(1.0, 0.0, 1e-9), DVec3::new(-1.0, 2.8e-8, 1e-9)),
                (deg(30.0, 0.0), deg(30.0003, 180.0)),
                (deg(0.0, 0.0), deg(0.02, 0.0)),
                (DVec3::Z, DVec3::Z),
            ] {
                if let Some((a, o)) = above_horizon(wi, wo) {
                    wis.push(a);
                    wos.push(o);
                }
            }
            let mut out = vec![[0.0f32; 3]; wis.len()];
            fast.eval_batch_f32(&wis, &wos, all(), &mut out);
            for k in 0..wis.len() {
                let want = brdf.eval(wis[k], wos[k], all());
                for ch in 0..3 {
                    let got = out[k][ch] as f64;
                    assert!(got.is_finite() && got >= 0.0);
                    if want[ch] > 1e-30 {
                        let err = (got - want[ch]).abs() / want[ch];
                        assert!(err <= 1e-4, "{option} {p:?} {k}: {got:e} vs {:e}", want[ch]);
                        worst = worst.max(err);
                    }
                }
            }
        }
    }
    println!("low_smooth fast path worst relative error at extremes: {worst:.3e}");
}

#[test]
fn eta_one_gives_only_the_diffuse_term() {
    let rho = [0.1008, 0.1012, 0.0931];
    for option in OPTIONS {
        let exact = make(&[("eta", num(1.0)), ("theta_d", name(option))]);
        let near = make(&[("eta", num(1.0 + 1e-12)), ("theta_d", name(option))]);
        for (wi, wo) in [
            (deg(0.0, 0.0), deg(0.0, 0.0)),
            (deg(30.0, 0.0), deg(40.0, 180.0)),
            (DVec3::new(1.0, 0.0, 1e-9), DVec3::new(-1.0, 0.0, 1e-9)),
        ] {
            let f = eval_pair(exact.as_ref(), wi, wo, all());
            assert_rel3(f, rho.map(|r| r / std::f64::consts::PI), 1e-15, "η = 1");
            let g = eval_pair(near.as_ref(), wi, wo, specular());
            assert!(finite_nonneg(g));
            // F ≈ ε²/4 ≈ 2.5e-25 away from c → 0 (A ≈ 360, S ≤ 1).
            if wi.z > 1e-3 {
                assert!(g[0] < 1e-21, "{g:?}");
            }
        }
    }
}
