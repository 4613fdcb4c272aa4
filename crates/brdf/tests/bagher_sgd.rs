//! Tests of `bagher_sgd` and its pieces (SGD distribution, fitted and exact Smith G1, Bagher's
//! Fresnel, Γ(s, x)). Reference values: docs/models/bagher_sgd.md, computed there with
//! mpmath (25 to 40 digits; exact Smith G1 by adaptive quadrature of M), unless a test says it
//! uses a closed form.

// The spec's mpmath values are kept digit for digit, beyond what an f64 holds.
#![allow(clippy::excessive_precision)]

use brdf::evaluate::above_horizon;
use brdf::geometry::from_angles;
use brdf::microfacet::beckmann::Beckmann;
use brdf::microfacet::fresnel_bagher::BagherFresnel;
use brdf::microfacet::sgd::Sgd;
use brdf::microfacet::sgd_fitted_g1::FittedG1;
use brdf::microfacet::sgd_smith::SgdSmith;
use brdf::microfacet::{Distribution, HalfVector};
use brdf::special::gamma::upper_gamma;
use brdf::{eval_pair, models, Brdf, Component, Components, ParamInput};
use glam::DVec3;
use proptest::prelude::*;
use std::f64::consts::PI;

const FITS: &str = include_str!("../data/bagher2012_merl_sgd_fits.csv");

/// One channel of a published fit.
#[derive(Clone, Debug)]
struct Fit {
    material: String,
    channel: usize,
    rho_d: f64,
    rho_s: f64,
    alpha: f64,
    p: f64,
    f0: f64,
    f1: f64,
    k_published: f64,
    lambda: f64,
    c: f64,
    k: f64,
    theta0: f64,
}

fn fits() -> Vec<Fit> {
    FITS.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let n = |i: usize| f[i].parse::<f64>().expect("number");
            Fit {
                material: f[0].to_string(),
                channel: match f[1] {
                    "R" => 0,
                    "G" => 1,
                    _ => 2,
                },
                rho_d: n(2),
                rho_s: n(3),
                alpha: n(4),
                p: n(5),
                f0: n(6),
                f1: n(7),
                k_published: n(8),
                lambda: n(9),
                c: n(10),
                k: n(11),
                theta0: n(12),
            }
        })
        .collect()
}

/// The three channels of a material, in R, G, B order.
fn material(name: &str) -> [Fit; 3] {
    let all: Vec<Fit> = fits().into_iter().filter(|f| f.material == name).collect();
    assert_eq!(all.len(), 3, "{name}");
    std::array::from_fn(|c| {
        all.iter()
            .find(|f| f.channel == c)
            .expect("channel")
            .clone()
    })
}

fn material_params(name: &str) -> Vec<(&'static str, ParamInput)> {
    let m = material(name);
    let rgb = |g: fn(&Fit) -> f64| ParamInput::Array(m.iter().map(g).collect());
    vec![
        ("rho_d", rgb(|f| f.rho_d)),
        ("rho_s", rgb(|f| f.rho_s)),
        ("alpha", rgb(|f| f.alpha)),
        ("p", rgb(|f| f.p)),
        ("f0", rgb(|f| f.f0)),
        ("f1", rgb(|f| f.f1)),
        ("lambda", rgb(|f| f.lambda)),
        ("c", rgb(|f| f.c)),
        ("k", rgb(|f| f.k)),
        ("theta0", rgb(|f| f.theta0)),
    ]
}

fn prepare(params: &[(&'static str, ParamInput)], shadowing: &str) -> Box<dyn Brdf> {
    let model = models::find("bagher_sgd").expect("registered");
    let sh = ParamInput::Name(shadowing.to_string());
    let mut all: Vec<(&str, &ParamInput)> = params.iter().map(|(n, v)| (*n, v)).collect();
    all.push(("shadowing", &sh));
    brdf::prepare(model, all).expect("valid parameters")
}

fn all_components() -> Components {
    Components::of(&[Component::Diffuse, Component::Specular])
}

fn deg(d: f64) -> f64 {
    d.to_radians()
}

/// The spec's configurations (θi, φi, θo, φo) in degrees.
fn config(n: usize) -> (DVec3, DVec3) {
    let c = [
        (30.0, 0.0, 30.0, 180.0),
        (45.0, 0.0, 60.0, 180.0),
        (20.0, 0.0, 70.0, 90.0),
        (80.0, 0.0, 80.0, 180.0),
        (0.0, 0.0, 0.0, 0.0),
        (60.0, 0.0, 10.0, 45.0),
    ][n - 1];
    (
        from_angles(deg(c.0), deg(c.1)),
        from_angles(deg(c.2), deg(c.3)),
    )
}

#[track_caller]
fn assert_rel(got: f64, want: f64, tol: f64, what: &str) {
    let err = if want == 0.0 {
        got.abs()
    } else {
        ((got - want) / want).abs()
    };
    assert!(
        err <= tol,
        "{what}: got {got:e}, want {want:e}, rel err {err:e} > {tol:e}"
    );
}

// ---------------------------------------------------------------------------------------------
// Γ(s, x)

#[test]
fn upper_gamma_spec_table() {
    // reference: docs/models/bagher_sgd.md, "Γ(s, x)" table, mpmath 40 digits; tolerance 2e-13
    // relative.
    let xs = [1.62017e-5, 0.00758705, 0.1, 0.787023, 1.5, 5.0, 50.0, 500.0];
    let rows: [(f64, [f64; 8]); 8] = [
        (
            1.0,
            [
                0.99998379843124683,
                0.99244165901239847,
                0.90483741803595957,
                0.45519790434141526,
                0.22313016014842983,
                0.0067379469990854671,
                1.9287498479639178e-22,
                7.1245764067412855e-218,
            ],
        ),
        (
            0.5,
            [
                1.7644036273049938,
                1.5986860754836732,
                1.1604624847937442,
                0.37154249936087104,
                0.14758251320409642,
                0.0027746032604128093,
                2.7011675672014733e-23,
                3.183030735002424e-219,
            ],
        ),
        (
            0.442092,
            [
                1.9863372255197124,
                1.7428017667241693,
                1.2105899994283694,
                0.36407729155636026,
                0.14091531051113981,
                0.002504487582785624,
                2.1511918803390593e-23,
                2.2207451986156183e-219,
            ],
        ),
        (
            1e-10,
            [
                10.453194913708216,
                4.3116694498260618,
                1.8229239582208618,
                0.31799303699521968,
                0.10001958241419601,
                0.001148295591477399,
                3.7832640310377639e-24,
                1.4220767831376867e-220,
            ],
        ),
        (
            0.0,
            [
                10.45319491969281,
                4.3116694509229712,
                1.8229239584193907,
                0.31799303698665796,
                0.10001958240663265,
                0.0011482955912753258,
                3.783264029550459e-24,
                1.4220767822536384e-220,
            ],
        ),
        (
            -0.00146,
            [
                10.541046772069483,
                4.3277240730910451,
                1.8258261339122999,
                0.31786811393679331,
                0.099909227075163043,
                0.0011453491316940885,
                3.7616115784553272e-24,
                1.4092280746112708e-220,
            ],
        ),
        (
            -0.5,
            [
                493.34106747207941,
                19.590223710984346,
                3.4017693366916154,
                0.28312569852260318,
                0.069204999317904974,
                0.00047739648667270846,
                5.2993252428288675e-25,
                6.3533925410341614e-222,
            ],
        ),
        (
            -0.77629,
            [
                6736.4660492526894,
                53.217126209587668,
                5.0898289156250752,
                0.26935455311604077,
                0.056899681352521206,
                0.00029446124768211507,
                1.7886658616130012e-25,
                1.1404297535335986e-222,
            ],
        ),
    ];
    let mut worst = 0.0f64;
    for (s, values) in rows {
        for (x, want) in xs.iter().zip(values) {
            let got = upper_gamma(s, *x);
            worst = worst.max(((got - want) / want).abs());
            assert_rel(got, want, 2e-13, &format!("Γ({s}, {x})"));
        }
    }
    println!("Γ(s, x) spec table: worst relative error {worst:e}");
}

#[test]
fn upper_gamma_closed_forms() {
    // Closed forms: Γ(1, x) = e^(−x); Γ(½, x) = √π erfc(√x); recurrence
    // Γ(s + 1, x) = s Γ(s, x) + x^s e^(−x) across the (a)/(b)/(c) branches.
    for x in [1e-6, 1e-3, 0.3, 1.0, 1.5, 1.5000001, 2.0, 30.0, 600.0] {
        assert_rel(upper_gamma(1.0, x), (-x).exp(), 1e-14, "Γ(1, x)");
        let half = PI.sqrt() * libm::erfc(x.sqrt());
        if half > 1e-300 {
            assert_rel(upper_gamma(0.5, x), half, 1e-13, "Γ(½, x)");
        }
        for s in [-0.999, -0.99, -0.75, -0.5000001, -0.2, -1e-9] {
            let lhs = upper_gamma(s + 1.0, x);
            let (a, b) = (s * upper_gamma(s, x), (s * x.ln() - x).exp());
            // The check itself cancels when |s Γ(s, x)| ≫ Γ(s + 1, x): scale the tolerance.
            let cancel = (a.abs() + b) / lhs;
            if lhs > 1e-290 {
                assert_rel(
                    a + b,
                    lhs,
                    1e-13 * cancel.max(1.0),
                    &format!("recurrence s = {s}, x = {x}"),
                );
            }
        }
    }
}

#[test]
fn upper_gamma_continuous_through_zero_and_branches() {
    // Through s = 0 (the A(s), B(s, x) forms) and across x = 1.5 and s = −½.
    for x in [1e-6, 0.01, 0.7, 1.5] {
        let e1 = upper_gamma(0.0, x);
        for ds in [1e-12, 1e-9, 1e-7] {
            let up = upper_gamma(ds, x);
            let down = upper_gamma(-ds, x);
            assert!(
                ((up - e1) / e1).abs() < 50.0 * ds + 1e-14,
                "x = {x} ds = {ds}"
            );
            assert!(
                ((down - e1) / e1).abs() < 50.0 * ds + 1e-14,
                "x = {x} ds = {ds}"
            );
        }
    }
    for s in [-0.99, -0.5, 0.0, 0.3, 1.0] {
        let a = upper_gamma(s, 1.5);
        let b = upper_gamma(s, 1.5 * (1.0 + 1e-15));
        assert!(((a - b) / a).abs() < 1e-13, "s = {s}");
    }
    for x in [1e-3, 0.5, 1.4] {
        let a = upper_gamma(-0.5, x);
        let b = upper_gamma(-0.5 - 1e-15, x);
        assert!(((a - b) / a).abs() < 1e-13, "x = {x}");
    }
}

// ---------------------------------------------------------------------------------------------
// K and the distribution

#[test]
fn k_spec_values() {
    // reference: docs/models/bagher_sgd.md, "K (R, G, B) from each fit's α and p" (mpmath).
    let table: [(&str, [f64; 3]); 6] = [
        ("gray-plastic", [75.6273812486, 68.309776213, 66.5688523176]),
        (
            "gold-metallic-paint",
            [5.90039282605, 5.83556493955, 7.14984835296],
        ),
        ("pink-fabric", [4.7172430624, 5.3941006839, 6.55218195626]),
        ("blue-rubber", [4.41585734442, 3.76794719395, 3.46276179754]),
        ("teflon", [3.91532411829, 3.8283439105, 3.64944188636]),
        ("chrome", [4642.10006435, 4726.65553216, 10421.9111982]),
    ];
    for (name, ks) in table {
        for (fit, want) in material(name).iter().zip(ks) {
            let k = Sgd::new(fit.alpha, fit.p).k();
            assert_rel(k, want, 1e-10, &format!("K {name} ch {}", fit.channel));
        }
    }
    let chrome_steel_g = &material("chrome-steel")[1];
    assert_rel(
        Sgd::new(chrome_steel_g.alpha, chrome_steel_g.p).k(),
        28628.9151628,
        1e-10,
        "K chrome-steel G",
    );
}

#[test]
fn k_matches_published_column() {
    // reference: the published K column of the fits (6 digits): ≤ 5e-6 relative for all 300.
    let all = fits();
    assert_eq!(all.len(), 300);
    let mut worst = (0.0f64, String::new());
    for f in &all {
        let k = Sgd::new(f.alpha, f.p).k();
        let err = ((k - f.k_published) / f.k_published).abs();
        if err > worst.0 {
            worst = (err, format!("{} {}", f.material, f.channel));
        }
        assert!(
            err <= 5e-6,
            "{} {}: K {k} vs {}",
            f.material,
            f.channel,
            f.k_published
        );
    }
    println!("K vs K_published: worst {:e} ({})", worst.0, worst.1);
}

#[test]
fn p_zero_is_beckmann() {
    // reference: docs/models/bagher_sgd.md "Identities": α = 0.05 gives D = 5.310547205075306
    // at θh = 0.1 and 0.247792481260511 at θh = 0.4; and the closed-form Beckmann with m = √α.
    let sgd = Sgd::new(0.05, 0.0);
    assert_rel(
        sgd.d(0.1f64.tan().powi(2)),
        5.310547205075306,
        1e-12,
        "D(0.1)",
    );
    assert_rel(
        sgd.d(0.4f64.tan().powi(2)),
        0.247792481260511,
        1e-12,
        "D(0.4)",
    );
    assert_rel(sgd.k(), 0.05f64.exp() / 0.05, 1e-13, "K = e^α/α");
    for alpha in [1e-6, 1e-4, 0.01, 0.05, 0.3, 1.0, 1.5, 1.7, 2.0] {
        let sgd = Sgd::new(alpha, 0.0);
        let beckmann = Beckmann::new(alpha.sqrt());
        for theta_h in [0.0, 1e-4, 0.001, 0.01, 0.1, 0.3, 0.6, 1.0, 1.3, 1.5] {
            let tan2 = f64::tan(theta_h).powi(2);
            let want = beckmann.d(tan2);
            if want > 1e-300 {
                assert_rel(sgd.d(tan2), want, 1e-12, &format!("α {alpha} θh {theta_h}"));
            }
        }
    }
}

#[test]
fn cdf_and_sampling_teflon() {
    // reference: docs/models/bagher_sgd.md "Sampling" (teflon R).
    let t = &material("teflon")[0];
    let sgd = Sgd::new(t.alpha, t.p);
    let tan2 = |th: f64| th.tan().powi(2);
    assert_rel(sgd.cdf(tan2(0.2)), 0.121523736795413, 1e-11, "CDF(0.2)");
    assert_rel(sgd.cdf(tan2(0.5)), 0.576393562441695, 1e-11, "CDF(0.5)");
    assert_rel(sgd.cdf(tan2(1.0)), 0.994978787640624, 1e-11, "CDF(1.0)");
    let sampled = sgd.sample_tan2(0.5);
    assert_rel(sampled, 0.236354773268857, 1e-11, "tan²θh at ξ = ½");
    assert_rel(
        t.alpha + sampled / t.alpha,
        1.02689081806117,
        1e-11,
        "t at ξ = ½",
    );
    // Round trip over u, on a few fits with s > 0, s ≈ 0 and s < 0, and extreme α.
    for (alpha, p) in [
        (t.alpha, t.p),
        (0.05, 0.0),
        (1e-6, 1.99),
        (2.0, 0.5),
        (3.1e-5, 1.0),
    ] {
        let sgd = Sgd::new(alpha, p);
        for u in [
            1e-12,
            1e-6,
            0.01,
            0.3,
            0.5,
            0.5000001,
            0.7,
            0.99,
            1.0 - 1e-9,
        ] {
            let x = sgd.sample_tan2(u);
            assert!(x.is_finite() && x >= 0.0);
            let back = sgd.cdf(x);
            // Relative to the smaller of u and 1 − u: the sampler solves in the lower part for
            // u ≤ ½ and in logs of the tail above.
            let tol = if u <= 0.5 {
                1e-10 * u
            } else {
                1e-10 * (1.0 - u) + 2.3e-16
            };
            assert!((back - u).abs() <= tol, "α {alpha} p {p} u {u}: cdf {back}");
        }
        assert_eq!(sgd.sample_tan2(0.0), 0.0);
    }
}

#[test]
fn extreme_alpha_and_p() {
    for alpha in [1e-6, 1e-5, 0.1, 1.5, 2.0] {
        for p in [0.0, 0.5, 0.999, 0.9995, 1.0, 1.0005, 1.001, 1.5, 1.99] {
            let sgd = Sgd::new(alpha, p);
            let k = sgd.k();
            assert!(k.is_finite() && k > 0.0, "α {alpha} p {p}: K {k}");
            for tan2 in [0.0, 1e-12, 1e-6, 1e-3, 1.0, 1e3, 1e12] {
                let d = sgd.d(tan2);
                assert!(
                    d.is_finite() && d >= 0.0,
                    "α {alpha} p {p} tan² {tan2}: {d}"
                );
            }
        }
        // K is smooth through p = 1 (s = 0, where Γ(0, α) = E1(α)).
        let k = |p: f64| Sgd::new(alpha, p).k();
        let (below, at, above) = (k(1.0 - 1e-4), k(1.0), k(1.0 + 1e-4));
        assert!(((below + above) / 2.0 / at - 1.0).abs() < 1e-6, "α {alpha}");
        assert!((below / at - 1.0).abs() < 1e-2, "α {alpha}");
    }
    // α → 0: K ≈ α^(−1)/Γ(1 − p) for p < 1 (closed form limit), ∝ α^(p−2) for p > 1.
    let k = Sgd::new(1e-6, 0.5).k();
    assert_rel(k, 1e6 / PI.sqrt(), 2e-3, "K(α → 0, p = ½)");
    let ratio = Sgd::new(1e-6, 1.5).k() / Sgd::new(2e-6, 1.5).k();
    assert_rel(ratio, 2f64.powf(0.5), 2e-3, "K ∝ α^(p−2)");
}

// ---------------------------------------------------------------------------------------------
// Model values

fn defaults() -> Vec<(&'static str, ParamInput)> {
    Vec::new()
}

fn gold() -> [Fit; 3] {
    material("gold-metallic-paint")
}

/// cfg, then D, F, G1(θi), G1(θo), f per channel (NaN: "≈ 1 (1 − 1e-11)").
type DefaultsRow = (usize, [f64; 3], [f64; 3], [f64; 3], [f64; 3], [f64; 3]);

#[test]
fn defaults_fitted_pieces_and_values() {
    // reference: docs/models/bagher_sgd.md, "Defaults (gold-metallic-paint), shadowing = fitted".
    let d_cfg1 = [8.2344635471, 8.39695177611, 8.79961744856];
    let table: [DefaultsRow; 6] = [
        (
            1,
            d_cfg1,
            [0.866068566851, 0.86606856685, 0.289726062556],
            [0.999999997211, 0.999999997667, 0.999999998919],
            [0.999999997211, 0.999999997667, 0.999999998919],
            [0.524077161455, 0.375750196499, 0.126011992306],
        ),
        (
            2,
            [4.23444108772, 4.26914967914, 4.30791816325],
            [0.617928029838, 0.617928029837, 0.212795472548],
            [0.999998013803, 0.999998211179, 0.999998872173],
            [0.999658877823, 0.999678189174, 0.999750867307],
            [0.409016597477, 0.289779516706, 0.0963453700822],
        ),
        (
            3,
            [0.0106401051038, 0.0102294438431, 0.00650053623993],
            [0.813062335572, 0.813062335571, 0.272119774429],
            [f64::NAN; 3],
            [0.993778563393, 0.9939971687, 0.994840590405],
            [0.00714413194576, 0.00415782095452, 0.00126773742872],
        ),
        (
            4,
            d_cfg1,
            [0.558971189149, 0.558971189149, 0.443407805967],
            [0.916108746691, 0.91756936627, 0.922798251201],
            [0.916108746691, 0.91756936627, 0.922798251201],
            [6.98977471973, 5.03882714427, 4.05121331268],
        ),
        (
            5,
            d_cfg1,
            [1.0, 1.0, 0.334497000001],
            [1.0; 3],
            [1.0; 3],
            [0.454603517767, 0.32581775856, 0.109256347327],
        ),
        (
            6,
            [0.0374658605176, 0.0362177095846, 0.0272281951844],
            [0.894088620786, 0.894088620785, 0.299078835737],
            [0.999658877823, 0.999678189174, 0.999750867307],
            [1.0; 3],
            [0.00939328395294, 0.00569550991715, 0.00167420084762],
        ),
    ];
    let gold = gold();
    let brdf = prepare(&defaults(), "fitted");
    for (cfg, d, f, g_i, g_o, value) in table {
        let (wi, wo) = config(cfg);
        let hv = HalfVector::new(wi, wo);
        let got = eval_pair(brdf.as_ref(), wi, wo, all_components());
        for c in 0..3 {
            let fit = &gold[c];
            let what = |q: &str| format!("cfg {cfg} ch {c} {q}");
            assert_rel(
                Sgd::new(fit.alpha, fit.p).d(hv.tan2_theta_h),
                d[c],
                1e-9,
                &what("D"),
            );
            assert_rel(
                BagherFresnel::new(fit.f0, fit.f1).eval(hv.cos_theta_d),
                f[c],
                1e-9,
                &what("F"),
            );
            let g1 = FittedG1::new(fit.lambda, fit.c, fit.k, fit.theta0);
            let gi = g1.g1(FittedG1::theta_of(wi));
            if g_i[c].is_nan() {
                assert!((gi - 1.0).abs() < 1e-10, "{}", what("G1(θi) ≈ 1"));
            } else {
                assert_rel(gi, g_i[c], 1e-9, &what("G1(θi)"));
            }
            assert_rel(g1.g1(FittedG1::theta_of(wo)), g_o[c], 1e-9, &what("G1(θo)"));
            assert_rel(got[c], value[c], 1e-9, &what("f"));
        }
    }
}

#[test]
fn defaults_smith_values() {
    // reference: docs/models/bagher_sgd.md, "Defaults with shadowing = smith".
    let table: [(usize, [f64; 3]); 5] = [
        (1, [0.524077164346, 0.375750198237, 0.126011992576]),
        (2, [0.409018679764, 0.289779019357, 0.0963487126898]),
        (3, [0.00714316948682, 0.00415714195999, 0.00126765313108]),
        (4, [6.98520981836, 5.03516990427, 4.04716780271]),
        (6, [0.0093932966249, 0.00569550159214, 0.00167422152386]),
    ];
    let brdf = prepare(&defaults(), "smith");
    for (cfg, want) in table {
        let (wi, wo) = config(cfg);
        let got = eval_pair(brdf.as_ref(), wi, wo, all_components());
        for c in 0..3 {
            assert_rel(got[c], want[c], 1e-9, &format!("smith cfg {cfg} ch {c}"));
        }
    }
    let g80 = [0.9158093068, 0.917236104847, 0.922337265171];
    for (fit, want) in gold().iter().zip(g80) {
        let smith = SgdSmith::new(&Sgd::new(fit.alpha, fit.p));
        assert_rel(smith.g1(from_angles(deg(80.0), 0.0)), want, 1e-9, "G1(80°)");
    }
}

#[test]
fn gray_plastic_values() {
    // reference: docs/models/bagher_sgd.md, "gray-plastic, fitted".
    let brdf = prepare(&material_params("gray-plastic"), "fitted");
    let table: [(usize, [f64; 3]); 4] = [
        (1, [1.92885710811, 1.6965685596, 1.54545745067]),
        (2, [0.0603279186063, 0.0685590111593, 0.0745503937045]),
        (4, [775.242074354, 683.648630029, 638.332567117]),
        (5, [1.29259683321, 1.12859848414, 0.930807330746]),
    ];
    for (cfg, want) in table {
        let (wi, wo) = config(cfg);
        let got = eval_pair(brdf.as_ref(), wi, wo, all_components());
        for c in 0..3 {
            assert_rel(
                got[c],
                want[c],
                1e-9,
                &format!("gray-plastic cfg {cfg} ch {c}"),
            );
        }
    }
    let r = &material("gray-plastic")[0];
    let (wi, wo) = config(1);
    let d = Sgd::new(r.alpha, r.p).d(HalfVector::new(wi, wo).tan2_theta_h);
    assert_rel(d, 363.880211483, 1e-9, "gray-plastic D_R cfg 1");
}

#[test]
fn exact_smith_against_fitted_table() {
    // reference: docs/models/bagher_sgd.md, "Exact Smith G1 against the fitted form" (R channel).
    let table: [(&str, [(f64, f64); 4]); 4] = [
        (
            "gold-metallic-paint",
            [
                (0.9996622946, 0.9996588778),
                (0.9158093068, 0.9161087467),
                (0.7144115702, 0.7127892903),
                (0.2231853731, 0.2257587677),
            ],
        ),
        (
            "gray-plastic",
            [
                (1.0, 1.0),
                (0.999955646, 0.9999550975),
                (0.9919746827, 0.9928499322),
                (0.6548734366, 0.6531882695),
            ],
        ),
        (
            "teflon",
            [
                (0.9663777467, 0.9665767033),
                (0.6446473236, 0.6442520249),
                (0.4015874011, 0.4018281442),
                (0.09737942354, 0.09782704943),
            ],
        ),
        (
            "pink-fabric",
            [
                (0.967705471, 0.9678797388),
                (0.649518386, 0.6491416771),
                (0.4056760496, 0.4058908063),
                (0.09861321576, 0.0990436413),
            ],
        ),
    ];
    for (name, row) in table {
        let r = &material(name)[0];
        let smith = SgdSmith::new(&Sgd::new(r.alpha, r.p));
        let fitted = FittedG1::new(r.lambda, r.c, r.k, r.theta0);
        for (theta_deg, (exact, fit)) in [60.0, 80.0, 85.0, 89.0].into_iter().zip(row) {
            let w = from_angles(deg(theta_deg), 0.3);
            // The printed values have 10 digits: compare to their last digit.
            let tol = 1e-9 + 6e-11 / exact;
            assert_rel(
                smith.g1(w),
                exact,
                tol,
                &format!("{name} exact G1({theta_deg}°)"),
            );
            assert_rel(
                fitted.g1(FittedG1::theta_of(w)),
                fit,
                tol,
                &format!("{name} fitted G1({theta_deg}°)"),
            );
        }
    }
}

#[test]
fn extreme_channels() {
    // reference: docs/models/bagher_sgd.md, "Extreme channels (fitted, computed K)".
    let cases: [(&str, usize, [f64; 3]); 4] = [
        (
            "blue-rubber",
            1,
            [0.0388688317777, 0.0682416423187, 4.28677160166],
        ),
        (
            "pink-fabric",
            0,
            [0.100509935785, 0.117654075059, 0.724180418636],
        ),
        (
            "chrome-steel",
            1,
            [472.513192303, 0.0076654750171, 22060.3468845],
        ),
        (
            "white-paint",
            0,
            [0.497708021559, 0.834367637555, 406.13836473],
        ),
    ];
    for (name, ch, want) in cases {
        let brdf = prepare(&material_params(name), "fitted");
        for (cfg, v) in [1, 2, 4].into_iter().zip(want) {
            let (wi, wo) = config(cfg);
            let got = eval_pair(brdf.as_ref(), wi, wo, all_components())[ch];
            assert_rel(got, v, 1e-9, &format!("{name} ch {ch} cfg {cfg}"));
        }
    }
    // blue-fabric B: F(1) < 0 is clamped, so only ρd/π remains at cfg 5.
    let brdf = prepare(&material_params("blue-fabric"), "fitted");
    let (wi, wo) = config(5);
    let got = eval_pair(brdf.as_ref(), wi, wo, all_components())[2];
    assert_rel(got, 0.0212210834921, 1e-9, "blue-fabric B cfg 5");
    let b = &material("blue-fabric")[2];
    assert_rel(
        b.f0 - b.f1,
        -0.073013,
        1e-4,
        "blue-fabric B F(1) before the clamp",
    );
}

#[test]
fn fitted_against_exact_over_all_fits() {
    // reference: docs/models/bagher_sgd.md "Approximations": max |ΔG1| over the 300 channels per
    // angle. Loose tolerance: 20 % above the stated maxima.
    let spec = [
        (30.0, 6.3e-5),
        (45.0, 3.9e-4),
        (60.0, 4.3e-4),
        (70.0, 1.1e-3),
        (80.0, 2.4e-3),
        (85.0, 2.8e-3),
        (88.0, 4.0e-3),
        (89.0, 4.2e-3),
        (89.5, 6.5e-3),
    ];
    let all = fits();
    let models: Vec<(SgdSmith, FittedG1)> = all
        .iter()
        .map(|f| {
            (
                SgdSmith::new(&Sgd::new(f.alpha, f.p)),
                FittedG1::new(f.lambda, f.c, f.k, f.theta0),
            )
        })
        .collect();
    for (theta_deg, max_spec) in spec {
        let w = from_angles(deg(theta_deg), 0.0);
        let theta = FittedG1::theta_of(w);
        let (mut worst, mut at) = (0.0f64, 0);
        for (i, (smith, fitted)) in models.iter().enumerate() {
            let delta = (smith.g1(w) - fitted.g1(theta)).abs();
            if delta > worst {
                worst = delta;
                at = i;
            }
        }
        println!(
            "θ = {theta_deg}°: max |ΔG1| = {worst:.3e} ({} {}), spec {max_spec:e}",
            all[at].material, all[at].channel
        );
        assert!(
            worst <= 1.2 * max_spec,
            "θ = {theta_deg}°: {worst:e} > {max_spec:e}"
        );
        assert!(
            worst >= 0.5 * max_spec,
            "θ = {theta_deg}°: {worst:e} ≪ {max_spec:e}"
        );
    }
    // The worst case at 89.5°: color-changing-paint1 B, exact 0.29986, fitted 0.30639.
    let b = &material("color-changing-paint1")[2];
    let w = from_angles(deg(89.5), 0.0);
    let exact = SgdSmith::new(&Sgd::new(b.alpha, b.p)).g1(w);
    let fitted = FittedG1::new(b.lambda, b.c, b.k, b.theta0).g1(FittedG1::theta_of(w));
    assert_rel(
        exact,
        0.29986,
        2e-5,
        "color-changing-paint1 B exact G1(89.5°)",
    );
    assert_rel(
        fitted,
        0.30639,
        2e-5,
        "color-changing-paint1 B fitted G1(89.5°)",
    );
}

// ---------------------------------------------------------------------------------------------
// Random parameters and directions

/// A small deterministic generator (xorshift64*), so that the fast-path sweep is repeatable.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn uniform(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next()
    }
    fn log_uniform(&mut self, a: f64, b: f64) -> f64 {
        (a.ln() + (b.ln() - a.ln()) * self.next()).exp()
    }
    fn direction_above(&mut self) -> DVec3 {
        // cos θ uniform, with some mass close to the horizon.
        let z = if self.next() < 0.1 {
            self.log_uniform(1e-7, 0.05)
        } else {
            self.next()
        };
        let r = (1.0 - z * z).max(0.0).sqrt();
        let phi = self.uniform(0.0, 2.0 * PI);
        DVec3::new(r * phi.cos(), r * phi.sin(), z)
    }
}

fn rgb(v: [f64; 3]) -> ParamInput {
    ParamInput::Array(v.to_vec())
}

/// Random parameters across the whole documented range (log-uniform for the wide ones).
fn random_params(rng: &mut Rng) -> Vec<(&'static str, ParamInput)> {
    let mut ch = |f: &mut dyn FnMut(&mut Rng) -> f64| {
        let a = f(rng);
        let b = f(rng);
        let c = f(rng);
        rgb([a, b, c])
    };
    vec![
        ("rho_d", ch(&mut |r| r.next())),
        (
            "rho_s",
            ch(&mut |r| {
                if r.next() < 0.05 {
                    0.0
                } else {
                    r.log_uniform(1e-4, 10.0)
                }
            }),
        ),
        ("alpha", ch(&mut |r| r.log_uniform(1e-6, 2.0))),
        ("p", ch(&mut |r| r.uniform(0.0, 1.99))),
        (
            "f0",
            ch(&mut |r| {
                if r.next() < 0.3 {
                    r.log_uniform(1e-15, 1e-3)
                } else {
                    r.uniform(0.0, 10.0)
                }
            }),
        ),
        ("f1", ch(&mut |r| r.uniform(-1.0, 10.0))),
        (
            "lambda",
            ch(&mut |r| {
                if r.next() < 0.05 {
                    0.0
                } else {
                    r.log_uniform(1e-3, 1e8)
                }
            }),
        ),
        (
            "c",
            ch(&mut |r| {
                if r.next() < 0.05 {
                    0.0
                } else {
                    r.log_uniform(1e-12, 1e300)
                }
            }),
        ),
        ("k", ch(&mut |r| r.log_uniform(1e-3, 1e4))),
        ("theta0", ch(&mut |r| r.uniform(-PI / 2.0, PI / 2.0))),
    ]
}

/// A published fit (one random material) as parameters.
fn random_fit(rng: &mut Rng, all: &[Fit]) -> Vec<(&'static str, ParamInput)> {
    let i = (rng.next() * all.len() as f64) as usize % all.len();
    material_params(&all[i].material)
}

/// Worst relative error of the fast path against the reference over random pairs.
fn fast_sweep(brdf: &dyn Brdf, rng: &mut Rng, n: usize, worst: &mut (f64, String)) {
    let mut wi = Vec::with_capacity(n);
    let mut wo = Vec::with_capacity(n);
    for _ in 0..n {
        let a = rng.direction_above();
        let b = if rng.next() < 0.2 {
            // Near the mirror direction, where sharp lobes peak.
            let m = DVec3::new(-a.x, -a.y, a.z);
            let jitter = DVec3::new(rng.uniform(-1e-3, 1e-3), rng.uniform(-1e-3, 1e-3), 0.0);
            let v = (m + jitter).normalize();
            if v.z > 0.0 {
                v
            } else {
                m
            }
        } else {
            rng.direction_above()
        };
        let (a, b) = above_horizon(a, b).expect("above");
        wi.push(a);
        wo.push(b);
    }
    let comps = all_components();
    let mut out = vec![[0.0f32; 3]; n];
    brdf.fast()
        .expect("fast path")
        .eval_batch_f32(&wi, &wo, comps, &mut out);
    for j in 0..n {
        let reference = brdf.eval(wi[j], wo[j], comps);
        for c in 0..3 {
            let (r, f) = (reference[c], out[j][c] as f64);
            assert!(
                f.is_finite() && f >= 0.0,
                "fast value {f} at {:?} {:?}",
                wi[j],
                wo[j]
            );
            if r > 1e-30 {
                let err = ((f - r) / r).abs();
                if err > worst.0 {
                    worst.0 = err;
                    worst.1 = format!("ref {r:e} fast {f:e} wi {:?} wo {:?} ch {c}", wi[j], wo[j]);
                }
            }
        }
    }
}

#[test]
fn fast_path_against_reference() {
    let all = fits();
    for shadowing in ["fitted", "smith"] {
        let mut rng = Rng(0x5eed_0001);
        let (mut worst_fits, mut worst_random) = ((0.0, String::new()), (0.0, String::new()));
        for _ in 0..80 {
            let brdf = prepare(&random_fit(&mut rng, &all), shadowing);
            fast_sweep(brdf.as_ref(), &mut rng, 400, &mut worst_fits);
        }
        for _ in 0..80 {
            let brdf = prepare(&random_params(&mut rng), shadowing);
            fast_sweep(brdf.as_ref(), &mut rng, 400, &mut worst_random);
        }
        println!(
            "fast {shadowing}: published fits worst {:e} ({})",
            worst_fits.0, worst_fits.1
        );
        println!(
            "fast {shadowing}: random params worst {:e} ({})",
            worst_random.0, worst_random.1
        );
        assert!(
            worst_fits.0 <= 1e-4 && worst_random.0 <= 1e-4,
            "fast {shadowing}"
        );
    }
}

fn shadowing_strategy() -> impl Strategy<Value = &'static str> {
    prop_oneof![Just("fitted"), Just("smith")]
}

fn dir_strategy() -> impl Strategy<Value = DVec3> {
    // θ up to 100°: about a tenth of the directions lie below the horizon.
    (0.0f64..100.0, 0.0f64..360.0).prop_map(|(t, p)| from_angles(deg(t), deg(p)))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn finite_non_negative_and_reciprocal(
        seed in any::<u64>(),
        shadowing in shadowing_strategy(),
        wi in dir_strategy(),
        wo in dir_strategy(),
    ) {
        let mut rng = Rng(seed | 1);
        let brdf = prepare(&random_params(&mut rng), shadowing);
        prop_assert!(brdf.reciprocal());
        let comps = all_components();
        let a = eval_pair(brdf.as_ref(), wi, wo, comps);
        let b = eval_pair(brdf.as_ref(), wo, wi, comps);
        for c in 0..3 {
            prop_assert!(a[c].is_finite() && a[c] >= 0.0, "{a:?}");
            let scale = a[c].abs().max(b[c].abs());
            prop_assert!((a[c] - b[c]).abs() <= 1e-12 * scale, "{a:?} vs {b:?}");
            if wi.z <= 0.0 || wo.z <= 0.0 {
                prop_assert_eq!(a[c], 0.0);
            }
        }
    }
}

/// Parameter sets at every min and max, plus the fits' extremes.
fn extreme_parameter_sets() -> Vec<Vec<(&'static str, ParamInput)>> {
    let one = |name: &'static str, v: f64| vec![(name, ParamInput::Number(v))];
    let mut sets = vec![Vec::new()];
    for (name, lo, hi) in [
        ("rho_d", 0.0, 1.0),
        ("rho_s", 0.0, 10.0),
        ("alpha", 1e-6, 2.0),
        ("p", 0.0, 1.99),
        ("f0", 0.0, 10.0),
        ("f1", -1.0, 10.0),
        ("lambda", 0.0, 1e8),
        ("c", 0.0, 1e300),
        ("k", 0.001, 1e4),
        ("theta0", -PI / 2.0, PI / 2.0),
    ] {
        sets.push(one(name, lo));
        sets.push(one(name, hi));
    }
    // Worst corners: sharpest peak with the heaviest tail, huge c with a tiny k and λ.
    sets.push(vec![
        ("alpha", ParamInput::Number(1e-6)),
        ("p", ParamInput::Number(1.99)),
        ("rho_s", ParamInput::Number(10.0)),
        ("f0", ParamInput::Number(10.0)),
        ("f1", ParamInput::Number(-1.0)),
    ]);
    sets.push(vec![
        ("c", ParamInput::Number(1e300)),
        ("k", ParamInput::Number(1e4)),
        ("lambda", ParamInput::Number(1e8)),
        ("theta0", ParamInput::Number(-PI / 2.0)),
    ]);
    sets.push(vec![
        ("c", ParamInput::Number(1e300)),
        ("k", ParamInput::Number(0.001)),
        ("theta0", ParamInput::Number(1.5)),
    ]);
    sets.push(vec![
        ("alpha", ParamInput::Number(2.0)),
        ("p", ParamInput::Number(1.99)),
    ]);
    sets.push(vec![
        ("alpha", ParamInput::Number(1e-6)),
        ("p", ParamInput::Number(0.0)),
    ]);
    sets.push(vec![("p", ParamInput::Number(1.0))]);
    sets.push(vec![("p", ParamInput::Number(1.0 + 5e-4))]);
    sets.push(vec![("p", ParamInput::Number(1.0 - 5e-4))]);
    sets
}

#[test]
fn extremes_finite_and_horizon() {
    let comps = all_components();
    let grazing = deg(89.9999);
    for params in extreme_parameter_sets() {
        for shadowing in ["fitted", "smith"] {
            let brdf = prepare(&params, shadowing);
            let mut pairs = vec![
                (from_angles(grazing, 0.0), from_angles(deg(30.0), 2.0)),
                (from_angles(grazing, 0.0), from_angles(grazing, PI)),
                (from_angles(grazing, 0.0), from_angles(grazing, 0.0)),
                (from_angles(deg(90.0), 0.0), from_angles(deg(30.0), 0.0)),
                (from_angles(deg(40.0), 1.0), from_angles(deg(40.0), 1.0)),
                (
                    from_angles(deg(40.0), 1.0),
                    from_angles(deg(40.0), 1.0 + PI),
                ),
                (from_angles(0.0, 0.0), from_angles(0.0, 0.0)),
                (DVec3::new(1.0, 0.0, 0.0), DVec3::new(-1.0, 0.0, 0.0)),
                (DVec3::new(1.0, 0.0, 1e-9), DVec3::new(-1.0, 1e-9, 1e-9)),
            ];
            for t in [0.0, 20.0, 60.0, 85.0, 89.0] {
                let wi = from_angles(deg(t), 0.3);
                pairs.push((wi, DVec3::new(-wi.x, -wi.y, wi.z)));
            }
            for (wi, wo) in pairs {
                let f = eval_pair(brdf.as_ref(), wi, wo, comps);
                for v in f {
                    assert!(
                        v.is_finite() && v >= 0.0,
                        "{params:?} {shadowing}: {f:?} at {wi:?} {wo:?}"
                    );
                }
                let mut out = [[0.0f32; 3]];
                if let Some((a, b)) = above_horizon(wi, wo) {
                    brdf.fast()
                        .expect("fast")
                        .eval_batch_f32(&[a], &[b], comps, &mut out);
                    for v in out[0] {
                        assert!(
                            v.is_finite() && v >= 0.0,
                            "fast {params:?} {shadowing}: {:?}",
                            out[0]
                        );
                    }
                }
            }
            // Exactly at and below the horizon: 0.
            let wo = from_angles(deg(30.0), 1.0);
            let at = eval_pair(brdf.as_ref(), DVec3::new(1.0, 0.0, 0.0), wo, comps);
            let below = eval_pair(brdf.as_ref(), from_angles(deg(95.0), 0.0), wo, comps);
            assert_eq!(at, [0.0; 3]);
            assert_eq!(below, [0.0; 3]);
        }
    }
}

#[test]
fn grazing_continuity_and_cosine_weighted_limit() {
    // With the exact Smith G1 ~ μ, f·cos θi → 0 as θi → 90° with wo fixed; so does the fitted
    // default (its G1 reaches 0 before 90°). The fitted G1 of a fit whose G1(90°) > 0 does not
    // vanish at the horizon (a property of the fitted formula, reported, not tested here).
    let comps = all_components();
    let wo = from_angles(deg(40.0), 2.5);
    for shadowing in ["fitted", "smith"] {
        for params in [
            defaults(),
            material_params("gray-plastic"),
            material_params("teflon"),
        ] {
            if shadowing == "fitted" && !params.is_empty() {
                continue;
            }
            let brdf = prepare(&params, shadowing);
            let spec_only = Components::of(&[Component::Specular]);
            let weighted = |t: f64| {
                let wi = from_angles(deg(t), 0.0);
                let f = eval_pair(brdf.as_ref(), wi, wo, spec_only);
                f.map(|v| v * wi.z)
            };
            let near = weighted(89.9999);
            let mid = weighted(80.0);
            for c in 0..3 {
                assert!(
                    near[c] <= 1e-3 * mid[c].max(1e-300) + 1e-300,
                    "{shadowing} {c}: {near:?} vs {mid:?}"
                );
            }
            // 89.9999° against the floor (θ where cos θ = 1e-6 after the floor): no jump.
            let a = eval_pair(brdf.as_ref(), from_angles(deg(89.9999), 0.0), wo, comps);
            let floor = eval_pair(brdf.as_ref(), DVec3::new(1.0, 0.0, 1e-9), wo, comps);
            let b = eval_pair(brdf.as_ref(), from_angles(deg(89.99), 0.0), wo, comps);
            for c in 0..3 {
                let variation = (a[c] - b[c]).abs() + 1e-12 * a[c];
                assert!(
                    (a[c] - floor[c]).abs() <= variation,
                    "{shadowing} {c}: {a:?} {floor:?} {b:?}"
                );
            }
        }
    }
}

#[test]
fn smith_cache_matches_uncached() {
    // The per-request cache must return what the quadrature gives.
    let brdf = prepare(&material_params("teflon"), "smith");
    let t = material("teflon");
    let wo = from_angles(deg(70.0), 1.0);
    for _ in 0..2 {
        for theta in [10.0, 50.0, 80.0, 89.0] {
            let wi = from_angles(deg(theta), 0.0);
            let f = eval_pair(
                brdf.as_ref(),
                wi,
                wo,
                Components::of(&[Component::Specular]),
            );
            let hv = HalfVector::new(wi, wo);
            for c in 0..3 {
                let sgd = Sgd::new(t[c].alpha, t[c].p);
                let smith = SgdSmith::new(&sgd);
                let want = t[c].rho_s
                    * BagherFresnel::new(t[c].f0, t[c].f1).eval(hv.cos_theta_d)
                    * sgd.d(hv.tan2_theta_h)
                    * smith.g1(wi)
                    * smith.g1(wo)
                    / (PI * wi.z * wo.z);
                assert_rel(f[c], want, 1e-14, "cached smith");
            }
        }
    }
}

#[test]
fn d_is_normalised_for_all_fits() {
    // reference: docs/models/bagher_sgd.md "Identities": ∫ D cos θh dω = π ∫₀^∞ D(u)/(1 + u)² du =
    // 1 to 1e-6 with the computed K (u = tan²θh). Graded 24-point Gauss–Legendre in w = u/α, where
    // t = α + w; the pieces double from α/64 so the t^(−p) corner at small α is resolved.
    // The library's 24-point rule, checked first on ∫₀¹ x^k (exact up to k = 47).
    let gl = |a: f64, b: f64, f: &dyn Fn(f64) -> f64| {
        brdf::microfacet::gauss_legendre::integrate(a, b, f)
    };
    for k in 0..40 {
        let exact = 1.0 / (k as f64 + 1.0);
        let got = gl(0.0, 1.0, &|x: f64| x.powi(k));
        assert!((got - exact).abs() < 1e-14, "GL x^{k}");
    }
    let mut worst = 0.0f64;
    let mut params: Vec<(f64, f64)> = fits().iter().map(|f| (f.alpha, f.p)).collect();
    params.extend([
        (1e-6, 0.0),
        (1e-6, 1.99),
        (2.0, 0.0),
        (2.0, 1.99),
        (0.3, 1.0),
    ]);
    for (alpha, p) in params {
        let sgd = Sgd::new(alpha, p);
        let f = |w: f64| {
            let u = alpha * w;
            PI * alpha * sgd.d(u) / ((1.0 + u) * (1.0 + u))
        };
        let mut total = 0.0;
        let mut a = 0.0;
        let mut b = alpha / 64.0;
        while a < 900.0 {
            total += gl(a, b, &f);
            a = b;
            b = (2.0 * b).min(a + 8.0);
        }
        worst = worst.max((total - 1.0).abs());
        assert!(
            (total - 1.0).abs() < 1e-6,
            "α {alpha} p {p}: ∫ D cos θh dω = {total}"
        );
    }
    println!("normalisation: worst |∫ D cos θh dω − 1| = {worst:e}");
}

// ---------------------------------------------------------------------------------------------
// Tabulated exact Smith G1 (reference precision, batch path)

/// θ of a random test direction: uniform, near the normal, or near 89.9999°.
fn random_theta(rng: &mut Rng) -> f64 {
    match (rng.next() * 4.0) as usize {
        0 => rng.log_uniform(1e-8, 0.1),
        1 => deg(89.9999) - rng.log_uniform(1e-9, 0.05),
        _ => rng.uniform(0.0, deg(89.9999)),
    }
}

#[test]
fn smith_table_matches_direct_quadrature() {
    // The per-request G1 table against the direct quadrature it replaces in batches, over
    // (α, p) across the documented range, the extremes of each, and θ up to 89.9999°.
    use brdf::microfacet::sgd_smith::G1Table;
    let mut rng = Rng(0x5eed_6d1d_0b5e_55ed);
    let mut cases: Vec<(f64, f64)> = Vec::new();
    for alpha in [1e-6, 3e-5, 0.01, 0.127954, 1.0, 2.0] {
        for p in [0.0, 0.5, 1.0, 1.00146, 1.77629, 1.99] {
            cases.push((alpha, p));
        }
    }
    for _ in 0..24 {
        cases.push((rng.log_uniform(1e-6, 2.0), rng.uniform(0.0, 1.99)));
    }
    // Every published channel too (with fewer directions each, below).
    let published: Vec<(f64, f64)> = fits().iter().map(|f| (f.alpha, f.p)).collect();
    let n_grid = cases.len();
    cases.extend(published);
    let mut worst = (0.0f64, String::new());
    let mut direct_panels = 0;
    for (n_case, (alpha, p)) in cases.into_iter().enumerate() {
        let smith = SgdSmith::new(&Sgd::new(alpha, p));
        let table = G1Table::new(smith);
        let n_theta = if n_case < n_grid { 400 } else { 40 };
        let mut thetas: Vec<f64> = (0..n_theta).map(|_| random_theta(&mut rng)).collect();
        thetas.extend([0.0, 1e-12, deg(45.0), deg(89.0), deg(89.9999)]);
        for theta in thetas {
            let w = from_angles(theta, 0.7);
            let want = smith.g1(w);
            let got = table.g1(w);
            let rel = (got - want).abs() / want;
            if rel > worst.0 || rel.is_nan() {
                worst = (
                    rel,
                    format!("α {alpha:e} p {p} θ {theta:e}: {got} vs {want}"),
                );
            }
        }
        table.build_all();
        direct_panels += table.direct_panels();
    }
    println!(
        "tabulated Smith G1: worst relative error {:e} at {}",
        worst.0, worst.1
    );
    println!("panels falling back to the direct quadrature: {direct_panels}");
    // The contract is 1e-11; the table measures ~2e-14, so hold it to 1e-13 (its own check).
    assert!(worst.0 <= 1e-13, "{}", worst.1);
}

#[test]
fn smith_batch_matches_single_values() {
    // eval_batch (tabulated G1) against eval (direct quadrature), including grazing pairs,
    // the normal and a pair at the horizon floor; components one at a time and together.
    let mut rng = Rng(0x0dd_ba7c4);
    for material in [
        "gold-metallic-paint",
        "chrome-steel",
        "teflon",
        "pink-fabric",
    ] {
        let brdf = prepare(&material_params(material), "smith");
        let mut wi = vec![DVec3::Z, from_angles(deg(89.9999), 0.0)];
        let mut wo = vec![from_angles(deg(89.9999), PI), DVec3::Z];
        for _ in 0..300 {
            if let Some((a, b)) = above_horizon(rng.direction_above(), rng.direction_above()) {
                wi.push(a);
                wo.push(b);
            }
        }
        for comps in [all_components(), Components::of(&[Component::Specular])] {
            let mut out = vec![[0.0; 3]; wi.len()];
            brdf.eval_batch(&wi, &wo, comps, &mut out);
            for k in 0..wi.len() {
                let want = brdf.eval(wi[k], wo[k], comps);
                for c in 0..3 {
                    let tol = 1e-11 * want[c] + 1e-300;
                    assert!(
                        (out[k][c] - want[c]).abs() <= tol,
                        "{material} pair {k} ch {c}: {} vs {}",
                        out[k][c],
                        want[c]
                    );
                }
            }
        }
    }
}
