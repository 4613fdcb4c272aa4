//! Tests of `low_microfacet` and its ABC distribution piece (spec:
//! `docs/models/low_microfacet.md`).

mod common;

use brdf::evaluate::above_horizon;
use brdf::microfacet::abc::Abc;
use brdf::microfacet::fresnel::Dielectric;
use brdf::microfacet::Distribution;
use brdf::{eval_pair, models, prepare, Brdf, Component, Components, ParamInput};
use common::*;
use glam::DVec3;
use proptest::prelude::*;
use std::f64::consts::PI;

const OPTIONS: [&str; 2] = ["pi", "one"];

fn rgb(x: [f64; 3]) -> ParamInput {
    ParamInput::Array(x.to_vec())
}

fn make(params: &[(&str, ParamInput)]) -> Box<dyn Brdf> {
    let model = models::find("low_microfacet").expect("registered");
    prepare(model, params.iter().map(|(k, v)| (*k, v))).expect("valid parameters")
}

fn with_option(option: &str) -> Box<dyn Brdf> {
    make(&[("normalization", name(option))])
}

fn make_fit(fit: &Fit, option: &str) -> Box<dyn Brdf> {
    make(&fit.params("normalization", option))
}

type Row = ((f64, f64), (f64, f64), [f64; 3]);
/// A row with one value per option.
type Row2 = ((f64, f64), (f64, f64), [f64; 3], [f64; 3]);

// reference: docs/models/low_microfacet.md, computed there with mpmath (30 to 40 digits);
// (wi, wo, normalization = pi, normalization = one).
const GRAY: [Row2; 8] = [
    (
        (0.0, 0.0),
        (0.0, 0.0),
        [1.8824516265, 1.84103476068, 1.82831687379],
        [5.84586352718, 5.71540776073, 5.68097503065],
    ),
    (
        (30.0, 0.0),
        (30.0, 180.0),
        [2.61232293486, 2.55450935315, 2.53779262854],
        [8.1388218676, 7.95685429896, 7.90985884967],
    ),
    (
        (30.0, 0.0),
        (32.0, 180.0),
        [0.44645960877, 0.437302612421, 0.432452275587],
        [1.33456155368, 1.30545315616, 1.29573706352],
    ),
    (
        (30.0, 0.0),
        (40.0, 180.0),
        [0.0528208025056, 0.0525069865861, 0.0498133281822],
        [0.0979087717493, 0.0965820449052, 0.0936413573741],
    ),
    (
        (45.0, 0.0),
        (45.0, 90.0),
        [0.0322778582539, 0.0324255439945, 0.0298444368027],
        [0.0333712090053, 0.0334943323861, 0.0309072349161],
    ),
    (
        (60.0, 0.0),
        (60.0, 180.0),
        [19.1992452253, 18.7688028676, 18.6612092859],
        [60.248175081, 58.895559687, 58.5630661712],
    ),
    (
        (80.0, 0.0),
        (80.0, 180.0),
        [810.058384743, 791.861121752, 787.420548748],
        [2544.80543781, 2487.63670924, 2473.6917594],
    ),
    (
        (0.0, 0.0),
        (70.0, 0.0),
        [0.0323087513613, 0.0324557430817, 0.0298744666319],
        [0.0334682625646, 0.0335892056164, 0.0310015764068],
    ),
];

const ALUM_BRONZE: Fit = Fit {
    rho_d: [0.0245, 0.0223, 0.0162],
    a: [51.71455, 37.93269, 27.37309],
    b: 10482.133785,
    c: 0.816737,
    eta: 2.23652,
};

// reference: docs/models/low_microfacet.md (mpmath), normalization = pi.
const ALUM_BRONZE_ROWS: [Row; 5] = [
    (
        (0.0, 0.0),
        (0.0, 0.0),
        [2.41054854597, 1.7695185412, 1.27695905742],
    ),
    (
        (30.0, 0.0),
        (30.0, 180.0),
        [3.24826038842, 2.38398127227, 1.72036930961],
    ),
    (
        (30.0, 0.0),
        (40.0, 180.0),
        [0.186587326738, 0.138240080859, 0.0997914979839],
    ),
    (
        (45.0, 0.0),
        (45.0, 90.0),
        [0.0178974636049, 0.0145058458251, 0.0105020657909],
    ),
    (
        (80.0, 0.0),
        (80.0, 180.0),
        [235.804017664, 172.963933113, 124.814733931],
    ),
];

const GOLD_PAINT2: Fit = Fit {
    rho_d: [0.0, 0.0, 0.0],
    a: [204.65357, 176.7269, 145.12351],
    b: 1705396.839804,
    c: 0.621691,
    eta: 8.59991,
};

// reference: docs/models/low_microfacet.md (mpmath), normalization = pi (a B > 1e6 case).
const GOLD_PAINT2_ROWS: [Row; 5] = [
    (
        (0.0, 0.0),
        (0.0, 0.0),
        [40.8274285829, 35.2561887312, 28.9514604619],
    ),
    (
        (30.0, 0.0),
        (30.0, 180.0),
        [54.2928324615, 46.8841270305, 38.5000193969],
    ),
    (
        (30.0, 0.0),
        (32.0, 180.0),
        [1.74400561493, 1.50602164384, 1.23670560107],
    ),
    (
        (30.0, 0.0),
        (40.0, 180.0),
        [0.261155035069, 0.225518273476, 0.185189710316],
    ),
    (
        (45.0, 0.0),
        (45.0, 90.0),
        [0.0312139618814, 0.0269545589653, 0.0221343791327],
    ),
];

#[test]
fn gray_plastic_reference_values() {
    for option in OPTIONS {
        let brdf = with_option(option);
        for (wi, wo, pi, one) in GRAY {
            let want = if option == "one" { one } else { pi };
            let got = eval_pair(brdf.as_ref(), deg(wi.0, wi.1), deg(wo.0, wo.1), all());
            assert_rel3(
                got,
                want,
                1e-10,
                &format!("gray-plastic {option} {wi:?} {wo:?}"),
            );
        }
    }
    let default = make(&[]);
    let (wi, wo, pi, _) = GRAY[3];
    let got = eval_pair(default.as_ref(), deg(wi.0, wi.1), deg(wo.0, wo.1), all());
    assert_rel3(got, pi, 1e-10, "default normalization is pi");
}

#[test]
fn other_fits_reference_values() {
    for (fit, rows, what) in [
        (&ALUM_BRONZE, &ALUM_BRONZE_ROWS, "alum-bronze"),
        (&GOLD_PAINT2, &GOLD_PAINT2_ROWS, "gold-metallic-paint2"),
    ] {
        let brdf = make_fit(fit, "pi");
        for (wi, wo, want) in rows {
            let got = eval_pair(brdf.as_ref(), deg(wi.0, wi.1), deg(wo.0, wo.1), all());
            assert_rel3(got, *want, 1e-10, &format!("{what} {wi:?} {wo:?}"));
        }
    }
}

#[test]
fn projected_area_closed_form_reference_values() {
    // reference: docs/models/low_microfacet.md (closed form, agrees there with adaptive quadrature
    // to 12 digits).
    for (b, c, want) in [
        (10.0, 1.0, 1.02898770736),
        (10.0, 2.0, 0.477654327256),
        (1e4, 0.95, 0.00640238160098),
        (1e7, 1.3, 2.07062915472e-6),
        (33710.691139, 1.023289, 0.00157562528996),
    ] {
        let got = Abc::new(b, c).projected_area();
        assert!(
            ((got - want) / want).abs() < 1e-10,
            "(B, C) = ({b}, {c}): {got:e} vs {want:e}"
        );
    }
}

#[test]
fn projected_area_at_c_one_and_two_exactly() {
    // C = 1: 2π/B²[(1 + B) ln(1 + B) − B]; C = 2: 2π/B²[(1 + B)B/(1 + B) − ln(1 + B)].
    for b in [1e-4, 0.01, 0.3, 1.0, 10.0, 1e3, 1e6, 1e8] {
        let l = f64::ln_1p(b);
        let c1 = 2.0 * PI / (b * b) * ((1.0 + b) * l - b);
        let c2 = 2.0 * PI / (b * b) * (b - l);
        // The direct forms cancel for small B; compare where they are still accurate.
        let tol = if b < 0.5 {
            1e-16 / (b * b) * 8.0
        } else {
            1e-12
        };
        for (c, want) in [(1.0, c1), (2.0, c2)] {
            let got = Abc::new(b, c).projected_area();
            assert!(
                ((got - want) / want).abs() < tol,
                "B={b}, C={c}: {got:e} vs {want:e}"
            );
        }
        // Continuity through the removable singularities (exprel).
        for c0 in [1.0, 2.0] {
            let mid = Abc::new(b, c0).projected_area();
            for dc in [1e-14, 1e-9, 1e-6] {
                for c in [c0 - dc, c0 + dc] {
                    let v = Abc::new(b, c).projected_area();
                    let rel = ((v - mid) / mid).abs();
                    assert!(
                        rel < 20.0 * dc * l.max(1.0) + 1e-14,
                        "B={b}, C={c}: {rel:e}"
                    );
                }
            }
        }
    }
}

/// 2π ∫₀ˣ (1 − s)(1 + Bs)^(−C) ds by composite Gauss–Legendre in q = ln(1 + Bs), the variable
/// of the solid-angle inverse CDF: ds = e^q dq/B and the integrand becomes (1 − s)e^((1−C)q)/B.
fn numeric_projected_integral(b: f64, c: f64, x: f64) -> f64 {
    let (nodes, weights) = gauss_legendre(20);
    let qmax = (b * x).ln_1p();
    let panels = 400;
    let mut sum = 0.0;
    for p in 0..panels {
        let q0 = qmax * p as f64 / panels as f64;
        let q1 = qmax * (p + 1) as f64 / panels as f64;
        for (t, w) in nodes.iter().zip(&weights) {
            let q = 0.5 * (q0 + q1) + 0.5 * (q1 - q0) * t;
            let s = q.exp_m1() / b;
            sum += 0.5 * (q1 - q0) * w * (1.0 - s) * ((1.0 - c) * q).exp() / b;
        }
    }
    2.0 * PI * sum
}

#[test]
fn projected_area_against_numeric_integral() {
    for b in [1e-4, 0.1, 0.24, 0.26, 3.0, 10.0, 1e4, 1e7, 1e8] {
        for c in [1e-3, 0.3, 0.999999, 1.0, 1.5, 2.0, 2.000001, 3.7, 10.0] {
            let got = Abc::new(b, c).projected_area();
            let want = numeric_projected_integral(b, c, 1.0);
            assert!(
                ((got - want) / want).abs() < 1e-11,
                "B={b}, C={c}: closed {got:e} vs numeric {want:e}"
            );
        }
    }
}

#[test]
fn sample_tan2_is_the_inverse_cdf_of_d_cos() {
    for b in [1e-4, 0.2, 10.0, 33710.691139, 1e7, 1e8] {
        for c in [1e-3, 0.7, 1.0, 1.023289, 2.0, 10.0] {
            let abc = Abc::new(b, c);
            let total = abc.projected_area();
            let mut last = 0.0;
            for k in 1..20 {
                let u = k as f64 / 20.0;
                let t = abc.sample_tan2(u);
                assert!(t.is_finite() && t >= last, "B={b} C={c} u={u}: tan² {t}");
                last = t;
                let s = (1.0 + t).sqrt();
                let x = t / (s * (1.0 + s)); // 1 − cos θh
                let cdf = numeric_projected_integral(b, c, x) / total;
                assert!(
                    (cdf - u).abs() < 1e-10,
                    "B={b} C={c}: CDF({x:e}) = {cdf} vs u = {u}"
                );
                // d(tan²) and the 1 − cos form agree.
                let d1 = abc.d(t);
                let d2 = abc.d_of_one_minus_cos(x);
                assert!((d1 - d2).abs() <= 1e-13 * d2, "{d1} vs {d2}");
            }
            assert_eq!(abc.sample_tan2(0.0), 0.0);
            // The ends: relative accuracy in u and in 1 − u.
            for u in [1e-12, 1e-6, 0.999, 0.999999] {
                let t = abc.sample_tan2(u);
                let s = (1.0 + t).sqrt();
                let x = t / (s * (1.0 + s));
                let cdf = numeric_projected_integral(b, c, x) / total;
                let tol = 1e-9 * u.min(1.0 - u) + 1e-14;
                assert!(
                    (cdf - u).abs() < tol,
                    "B={b} C={c}: CDF({x:e}) = {cdf:e} vs u = {u:e}"
                );
            }
        }
    }
}

#[test]
fn solid_angle_sampling_closed_form() {
    // CDF of the density ∝ D (no cosine): ((1 + Bx)^(1−C) − 1)/((1 + B)^(1−C) − 1), or
    // ln(1 + Bx)/ln(1 + B) at C = 1.
    for b in [1e-3, 10.0, 1e4, 1e8] {
        for c in [0.2, 1.0, 1.5, 4.0] {
            let abc = Abc::new(b, c);
            for k in 1..10 {
                let u = k as f64 / 10.0;
                let x = abc.sample_solid_angle(u);
                let cdf = if c == 1.0 {
                    (b * x).ln_1p() / b.ln_1p()
                } else {
                    ((1.0 + b * x).powf(1.0 - c) - 1.0) / ((1.0 + b).powf(1.0 - c) - 1.0)
                };
                assert!((cdf - u).abs() < 1e-10, "B={b} C={c}: {cdf} vs {u}");
            }
            // ∫ D dω = 2π ((1 + B)^(1−C) − 1)/((1 − C)B).
            let want = if c == 1.0 {
                2.0 * PI * b.ln_1p() / b
            } else {
                2.0 * PI * ((1.0 + b).powf(1.0 - c) - 1.0) / ((1.0 - c) * b)
            };
            let got = abc.solid_angle_integral();
            assert!(((got - want) / want).abs() < 1e-10, "{got} vs {want}");
        }
    }
}

#[test]
fn published_fits_finite_on_dense_grid_and_spot_checks() {
    let csv = include_str!("../data/low2012_merl_fits.csv");
    let mut first = true;
    let mut rows = 0;
    let thetas: Vec<f64> = (0..=18)
        .map(|k| 5.0 * k as f64)
        .map(|t| if t >= 90.0 { 89.9999 } else { t })
        .collect();
    for line in csv.lines() {
        if first {
            first = false;
            continue;
        }
        let cols: Vec<&str> = line.split(',').collect();
        if cols[1] != "low_microfacet" {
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
        let spot: Option<Vec<Row>> = match cols[0] {
            "gray-plastic" => Some(GRAY.iter().map(|r| (r.0, r.1, r.2)).collect()),
            "alum-bronze" => Some(ALUM_BRONZE_ROWS.to_vec()),
            "gold-metallic-paint2" => Some(GOLD_PAINT2_ROWS.to_vec()),
            _ => None,
        };
        if let Some(spot) = spot {
            let brdf = make_fit(&fit, "pi");
            for (wi, wo, want) in spot {
                let got = eval_pair(brdf.as_ref(), deg(wi.0, wi.1), deg(wo.0, wo.1), all());
                assert_rel3(got, want, 1e-10, cols[0]);
            }
        }
    }
    assert_eq!(rows, 100, "the file holds 100 low_microfacet fits");
}

#[test]
fn smooth_and_microfacet_fits_agree_off_peak() {
    // docs/models/low_microfacet.md: gray-plastic at (30°, 0°)/(40°, 180°): smooth 0.0497,
    // microfacet 0.0528 with k = π and 0.0979 with k = 1.
    let smooth = prepare(models::find("low_smooth").expect("registered"), []).expect("defaults");
    let (wi, wo) = (deg(30.0, 0.0), deg(40.0, 180.0));
    let s = eval_pair(smooth.as_ref(), wi, wo, all())[0];
    let p = eval_pair(with_option("pi").as_ref(), wi, wo, all())[0];
    let o = eval_pair(with_option("one").as_ref(), wi, wo, all())[0];
    assert!((s - 0.0497).abs() < 5e-5 && (p - 0.0528).abs() < 5e-5 && (o - 0.0979).abs() < 5e-5);
}

#[test]
fn eta_one_and_near_one() {
    let rho = [0.0998, 0.1003, 0.0922];
    let exact = make(&[("eta", num(1.0))]);
    let near = make(&[("eta", num(1.0 + 1e-12))]);
    for (wi, wo) in [
        (deg(0.0, 0.0), deg(0.0, 0.0)),
        (deg(30.0, 0.0), deg(40.0, 180.0)),
        (deg(89.9999, 0.0), deg(89.9999, 180.0)),
    ] {
        let f = eval_pair(exact.as_ref(), wi, wo, all());
        assert_rel3(
            f,
            rho.map(|r| r / PI),
            1e-15,
            "η = 1 gives only the diffuse term",
        );
        assert_eq!(eval_pair(exact.as_ref(), wi, wo, specular()), [0.0; 3]);
        let g = eval_pair(near.as_ref(), wi, wo, specular());
        assert!(finite_nonneg(g));
        // F ≈ ε²/4 unless c ≲ √(η² − 1) ≈ 1.4e-6 (the grazing mirror pair, where F → 1 and
        // 1/cos² ≈ 1e12 legitimately dominate).
        if wi.z > 1e-3 {
            assert!(g[0] < 1e-18, "η = 1 + 1e-12: {g:?}");
        }
    }
    // Fast path at η = 1: exactly the diffuse term.
    let fast = exact.fast().expect("fast path");
    let mut out = [[0.0f32; 3]; 1];
    fast.eval_batch_f32(
        &[DVec3::new(1.0, 0.0, 1e-6)],
        &[DVec3::new(-1.0, 0.0, 1e-6)],
        specular(),
        &mut out,
    );
    assert_eq!(out[0], [0.0; 3]);
}

#[test]
fn normalization_one_is_pi_times_pi() {
    let p = with_option("pi");
    let o = with_option("one");
    let rho = [0.0998, 0.1003, 0.0922];
    for (ti, to, phi) in [
        (0.0, 0.0, 0.0),
        (30.0, 32.0, 180.0),
        (10.0, 70.0, 45.0),
        (89.9999, 89.9999, 180.0),
        (60.0, 5.0, 90.0),
    ] {
        let (wi, wo) = (deg(ti, 0.0), deg(to, phi));
        let fp = eval_pair(p.as_ref(), wi, wo, all());
        let fo = eval_pair(o.as_ref(), wi, wo, all());
        let want = [0, 1, 2].map(|c| PI * (fp[c] - rho[c] / PI) + rho[c] / PI);
        assert_rel3(fo, want, 1e-12, "one = π(pi − ρd/π) + ρd/π");
    }
}

#[test]
fn mirror_configuration_identity() {
    // At wo = R(wi), h = n: D = 1, G = 1, c = cos θi, so f = ρd/π + A F(cos θi)/(k cos²θi).
    let rho = [0.0998, 0.1003, 0.0922];
    let a = [208.92433, 204.2308, 203.08614];
    let fr = Dielectric::from_eta(1.40044);
    for (option, k) in [("pi", PI), ("one", 1.0)] {
        let brdf = with_option(option);
        for theta in [0.0, 20.0, 45.0, 70.0, 85.0] {
            let wi = deg(theta, 33.0);
            let wo = DVec3::new(-wi.x, -wi.y, wi.z);
            let got = eval_pair(brdf.as_ref(), wi, wo, all());
            let want = [0, 1, 2].map(|c| rho[c] / PI + a[c] * fr.eval(wi.z) / (k * wi.z * wi.z));
            assert_rel3(got, want, 1e-12, &format!("mirror {option} {theta}"));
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
        vec![("c", num(1.0))],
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
        vec![
            ("a", num(1e6)),
            ("b", num(1e8)),
            ("c", num(10.0)),
            ("eta", num(100.0)),
        ],
    ];
    let grazing = 89.9999;
    for option in OPTIONS {
        for extra in &params_extremes {
            let mut p: Vec<(&str, ParamInput)> = vec![("normalization", name(option))];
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
                (DVec3::new(1.0, 0.0, 1e-9), DVec3::new(-1.0, 1e-7, 1e-9)),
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
        // Grazing mirror: f ∝ 1/cos²θ, bounded by the floor: the step from 89.9999° to the floor
        // is at most the growth of 1/cos² over that interval.
        let a = eval_pair(
            brdf.as_ref(),
            deg(89.9999, 0.0),
            deg(89.9999, 180.0),
            specular(),
        )[0];
        let b = eval_pair(
            brdf.as_ref(),
            deg(89.99999, 0.0),
            deg(89.99999, 180.0),
            specular(),
        )[0];
        let growth = (89.9999f64.to_radians().cos() / 1e-6).powi(2);
        assert!(
            b >= a && b <= a * growth * 1.01,
            "{option}: {a:e} → {b:e} (growth {growth})"
        );
        // Off the mirror, f·cos θi → 0 as θi → 90° with wo fixed.
        let wo = deg(45.0, 180.0);
        let peak = (0..=90)
            .map(|t| {
                let t = t as f64;
                eval_pair(brdf.as_ref(), deg(t, 0.0), wo, all())[0] * t.to_radians().cos()
            })
            .fold(0.0, f64::max);
        for t in [89.9999, 89.99999] {
            let v = eval_pair(brdf.as_ref(), deg(t, 0.0), wo, all())[0] * f64::to_radians(t).cos();
            assert!(
                v.is_finite() && v < 1e-5 * peak,
                "{option}: {v} vs peak {peak}"
            );
        }
        // wo fixed, wi → grazing: f stays finite and continuous (G cancels 1/cos θi).
        let f1 = eval_pair(brdf.as_ref(), deg(89.9999, 0.0), wo, all())[0];
        let f2 = eval_pair(brdf.as_ref(), deg(89.99999, 0.0), wo, all())[0];
        assert!(((f1 - f2) / f1).abs() < 1e-4, "{option}: {f1} vs {f2}");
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
        prop_oneof![Just(1.0), Just(2.0), log_uniform(1e-3, 10.0)],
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
                ("normalization", name(OPTIONS[opt])),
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

    #[test]
    fn abc_closed_forms_finite(b in log_uniform(1e-4, 1e8), c in prop_oneof![Just(1.0), Just(2.0), log_uniform(1e-3, 10.0)], u in 0.0f64..1.0) {
        let abc = Abc::new(b, c);
        let area = abc.projected_area();
        prop_assert!(area.is_finite() && area > 0.0 && area <= PI * (1.0 + 1e-12));
        let sa = abc.solid_angle_integral();
        prop_assert!(sa.is_finite() && sa >= area && sa <= 2.0 * PI * (1.0 + 1e-12));
        let t = abc.sample_tan2(u);
        prop_assert!(t >= 0.0 && !t.is_nan());
        let x = abc.sample_solid_angle(u);
        prop_assert!((0.0..=1.0).contains(&x));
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
    for _ in 0..300 {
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
        for k in 0..400 {
            let wi = direction().new_tree(&mut runner).expect("tree").current();
            let mut wo = direction().new_tree(&mut runner).expect("tree").current();
            if k % 2 == 0 {
                // Near the mirror direction: h within a few lobe widths (1 − cos θh ≈ 1/B).
                let r = DVec3::new(-wi.x, -wi.y, wi.z.abs());
                let d = direction().new_tree(&mut runner).expect("tree").current();
                let width = 3.0 * (2.0 / b).sqrt() * (k % 7) as f64 / 7.0;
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
                    assert!(got.is_finite() && got >= 0.0, "{got} at {params:?}");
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
            "low_microfacet ({}) fast path worst relative error: {err:.3e} at {at}",
            OPTIONS[v]
        );
        assert!(*err <= 1e-4, "worst {err:e}: {at}");
    }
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
            let mut p: Vec<(&str, ParamInput)> = vec![("normalization", name(option))];
            p.extend(extra);
            let brdf = make(&p);
            let fast = brdf.fast().expect("fast path");
            let mut wis = Vec::new();
            let mut wos = Vec::new();
            for (wi, wo) in [
                (deg(89.9999, 0.0), deg(89.9999, 180.0)),
                (deg(89.9999, 0.0), deg(89.9999, 0.0)),
                (DVec3::new(1.0, 0.0, 1e-9), DVec3::new(-1.0, 0.0, 1e-9)),
                // Both at the floor, azimuths 180° − 0.028·1e-6 apart: 1 − cos θh ≈ 1e-4, so
                // D ≈ 1e-40 (below f32) while G/(cos θi cos θo) ≈ 4e12.
                (DVec3::new(1.0, 0.0, 1e-9), DVec3::new(-1.0, 2.8e-8, 1e-9)),
                (DVec3::new(1.0, 0.0, 1e-9), DVec3::new(-1.0, 1e-7, 1e-9)),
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
    println!("low_microfacet fast path worst relative error at extremes: {worst:.3e}");
}

#[test]
fn half_maximum_identity_including_b_1e7() {
    // wi = wo with 1 − cos θh = 1/B: D = 2^(−C), G = 1 (cos θd = 1, 2cos²θ ≥ 1), so
    // f_spec = A·2^(−C)·F(η, 1)/(k cos²θ).
    for (option, k) in [("pi", PI), ("one", 1.0)] {
        for (b, c) in [
            (1e7, 1.0),
            (1e7, 2.67),
            (33710.691139, 1.023289),
            (11.2, 0.0235),
        ] {
            let brdf = make(&[
                ("rho_d", num(0.0)),
                ("a", num(1.0)),
                ("b", num(b)),
                ("c", num(c)),
                ("eta", num(1.5)),
                ("normalization", name(option)),
            ]);
            let x = 1.0 / b;
            let w = DVec3::new((x * (2.0 - x)).sqrt(), 0.0, 1.0 - x);
            let want = 2f64.powf(-c) * 0.04 / (k * w.z * w.z);
            let got = eval_pair(brdf.as_ref(), w, w, specular());
            assert_rel3(got, [want; 3], 1e-9, &format!("{option} B={b} C={c}"));
        }
    }
}
