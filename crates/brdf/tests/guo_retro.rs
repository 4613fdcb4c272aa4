//! Tests for `guo_retro` (reference: docs/models/guo_retro.md; its point values were
//! computed there with mpmath at 30 digits from the spec's formulas, E from the normative
//! table). Closed forms and the geometric recomputation of the E table below are written from
//! the spec's definitions, independently of the code under test.

use brdf::geometry::from_angles;
use brdf::microfacet::beckmann::Beckmann;
use brdf::microfacet::corner_cube;
use brdf::microfacet::refraction::Interface;
use brdf::microfacet::Distribution;
use brdf::models::guo_retro::{retro_alpha_o, GuoRetro};
use brdf::{eval_pair, Brdf, Component, Components, Model, ParamInput};
use glam::DVec3;
use proptest::prelude::*;
use std::f64::consts::PI;

fn make(kd: [f64; 3], alpha: f64, eta: f64, ks: f64, lobe: &str) -> Box<dyn Brdf> {
    let input = [
        ("kd", ParamInput::Array(kd.to_vec())),
        ("alpha", ParamInput::Number(alpha)),
        ("eta", ParamInput::Number(eta)),
        ("ks", ParamInput::Number(ks)),
        ("lobe_width", ParamInput::Name(lobe.to_string())),
    ];
    brdf::prepare(&GuoRetro, input.iter().map(|(k, v)| (*k, v))).expect("valid parameters")
}

fn defaults(lobe: &str) -> Box<dyn Brdf> {
    make([0.5; 3], 0.1, 1.56, 1.0, lobe)
}

fn deg(theta: f64, phi: f64) -> DVec3 {
    from_angles(theta.to_radians(), phi.to_radians())
}

fn only(c: Component) -> Components {
    Components::of(&[c])
}

fn all() -> Components {
    Components::of(&Component::ALL)
}

/// Relative tolerance 1e-9, widened to the rounding of the printed value when it has fewer
/// digits than that.
fn check(got: f64, want: &str, what: &str) {
    let w: f64 = want.parse().unwrap();
    let mantissa = want.split(['e', 'E']).next().unwrap();
    let digits = mantissa
        .chars()
        .filter(|c| c.is_ascii_digit())
        .collect::<String>()
        .trim_start_matches('0')
        .len()
        .max(1);
    let printed = 0.5 * 10f64.powi(1 - digits as i32) * 1.0001;
    let tol = 1e-9f64.max(printed);
    let rel = ((got - w) / w).abs();
    assert!(
        rel <= tol,
        "{what}: got {got:e}, want {want} (rel {rel:e} > {tol:e})"
    );
}

// ---------------------------------------------------------------------------------------------
// Reference values (docs/models/guo_retro.md, "Reference values").

type Row = (
    (f64, f64),
    (f64, f64),
    f64,
    &'static str,
    &'static str,
    [&'static str; 4],
);

/// wi, wo, θt (deg), E, α_o, [specular, retro, diffuse, total]; "0" marks "0 in f64" and
/// "tiny" a value below 1e-300.
const DERIVED: &[Row] = &[
    (
        (0.0, 0.0),
        (0.0, 0.0),
        0.0,
        "0.6666666667",
        "0.07919595949",
        [
            "0.380790635327",
            "30.6734154372",
            "0.0288596563096",
            "31.0830657288",
        ],
    ),
    (
        (30.0, 0.0),
        (30.0, 0.0),
        18.693941,
        "0.5140132099",
        "0.09295457659",
        [
            "3.01314297119e-15",
            "19.7545588586",
            "0.0419317193066",
            "19.7964905779",
        ],
    ),
    (
        (30.0, 0.0),
        (31.0, 0.0),
        18.693941,
        "0.5140132099",
        "0.09295457659",
        [
            "7.9417783229e-16",
            "19.2737369724",
            "0.0419204099197",
            "19.3156573823",
        ],
    ),
    (
        (30.0, 0.0),
        (30.0, 180.0),
        18.693941,
        "0.5140132099",
        "0.09295457659",
        [
            "0.525085082804",
            "5.16117610086e-149",
            "0.0419317193066",
            "0.567016802111",
        ],
    ),
    (
        (60.0, 0.0),
        (62.0, 5.0),
        33.720667,
        "0.1607611585",
        "0.1595072253",
        [
            "2.45747115822e-140",
            "2.6386979391",
            "0.0642781676848",
            "2.70297610678",
        ],
    ),
    (
        (66.0, 0.0),
        (66.0, 0.0),
        35.845817,
        "0.1013665522",
        "0.1902132392",
        [
            "6.872e-218",
            "1.62485185173",
            "0.0635988731308",
            "1.68845072486",
        ],
    ),
    (
        (70.0, 0.0),
        (70.0, 0.0),
        37.039615,
        "0.07960431806",
        "0.2184107285",
        ["tiny", "1.04007668098", "0.0588648298647", "1.09894151085"],
    ),
    (
        (45.0, 90.0),
        (20.0, 270.0),
        26.953908,
        "0.3390508817",
        "0.1149392186",
        [
            "0.00485422747218",
            "1.60241295984e-149",
            "0.0565546067727",
            "0.0614088342448",
        ],
    ),
    (
        (80.0, 0.0),
        (80.0, 0.0),
        39.145141,
        "0.05218213525",
        "0.3516633602",
        ["0", "0.280998066834", "0.0329378681273", "0.313935934961"],
    ),
];

/// `lobe_width = as_ported`: wi, wo, α_o, retro, total.
type PortedRow = (
    (f64, f64),
    (f64, f64),
    &'static str,
    &'static str,
    &'static str,
);

const AS_PORTED: &[PortedRow] = &[
    (
        (0.0, 0.0),
        (0.0, 0.0),
        "0.362038672",
        "1.46777085588",
        "1.87742114752",
    ),
    (
        (30.0, 0.0),
        (30.0, 0.0),
        "0.3484510658",
        "1.4058056852",
        "1.4477374045",
    ),
    (
        (30.0, 0.0),
        (31.0, 0.0),
        "0.3484510658",
        "1.41725497869",
        "1.45917538861",
    ),
    (
        (60.0, 0.0),
        (62.0, 5.0),
        "0.3216675034",
        "0.80022041294",
        "0.864498580625",
    ),
    (
        (80.0, 0.0),
        (80.0, 0.0),
        "0.3672985568",
        "0.257584147182",
        "0.290522015309",
    ),
];

#[test]
fn reference_values_derived() {
    let b = defaults("derived");
    let iface = Interface::new(1.56);
    let comps = [
        only(Component::Specular),
        only(Component::Retro),
        only(Component::Diffuse),
        all(),
    ];
    for &((ti, pi), (to, po), theta_t, era, alpha_o, values) in DERIVED {
        let (wi, wo) = (deg(ti, pi), deg(to, po));
        let what = format!("wi ({ti}, {pi}) wo ({to}, {po})");
        let sin2_i = wi.x * wi.x + wi.y * wi.y;
        let tt = iface.theta_t(sin2_i).to_degrees();
        assert!((tt - theta_t).abs() < 1e-6, "{what}: θt {tt}");
        check(
            corner_cube::era(iface.theta_t(sin2_i)),
            era,
            &format!("{what}: E"),
        );
        check(
            retro_alpha_o(0.1, 1.56, false, wi),
            alpha_o,
            &format!("{what}: α_o"),
        );
        for (c, want) in comps.iter().zip(values) {
            let got = eval_pair(b.as_ref(), wi, wo, *c);
            for (ch, &v) in got.iter().enumerate() {
                let label = format!("{what} {:?} ch {ch}", c.list());
                match want {
                    "0" => assert_eq!(v, 0.0, "{label}"),
                    "tiny" => assert!((0.0..1e-300).contains(&v), "{label}: {v}"),
                    w => check(v, w, &label),
                }
            }
        }
    }
}

#[test]
fn reference_values_as_ported() {
    let b = defaults("as_ported");
    let d = defaults("derived");
    for &((ti, pi), (to, po), alpha_o, retro, total) in AS_PORTED {
        let (wi, wo) = (deg(ti, pi), deg(to, po));
        let what = format!("as_ported wi ({ti}, {pi}) wo ({to}, {po})");
        check(
            retro_alpha_o(0.1, 1.56, true, wi),
            alpha_o,
            &format!("{what}: α_o"),
        );
        let r = eval_pair(b.as_ref(), wi, wo, only(Component::Retro));
        let t = eval_pair(b.as_ref(), wi, wo, all());
        for ch in 0..3 {
            check(r[ch], retro, &format!("{what} retro"));
            check(t[ch], total, &format!("{what} total"));
        }
        // Specular and diffuse do not depend on the lobe width.
        for c in [Component::Specular, Component::Diffuse] {
            assert_eq!(
                eval_pair(b.as_ref(), wi, wo, only(c)),
                eval_pair(d.as_ref(), wi, wo, only(c))
            );
        }
    }
}

#[test]
fn catalogue_matches_spec() {
    let info = GuoRetro.info();
    assert_eq!(info.name, "guo_retro");
    assert!(!info.reciprocal);
    assert!(info.isotropic);
    let names: Vec<&str> = info.parameters.iter().map(|p| p.name).collect();
    assert_eq!(names, ["kd", "alpha", "eta", "ks", "lobe_width"]);
    let range = |n: &str| {
        let p = info.parameters.iter().find(|p| p.name == n).unwrap();
        (p.min, p.max)
    };
    assert_eq!(range("kd"), (Some(0.0), Some(1.0)));
    assert_eq!(range("alpha"), (Some(1e-3), Some(1.0)));
    assert_eq!(range("eta"), (Some(1.1), Some(3.0)));
    assert_eq!(range("ks"), (Some(0.0), Some(1.0)));
    let lobe = info
        .parameters
        .iter()
        .find(|p| p.name == "lobe_width")
        .unwrap();
    assert_eq!(lobe.values.unwrap(), ["derived", "as_ported"]);
    assert!(!defaults("derived").reciprocal());
    assert!(!defaults("as_ported").reciprocal());
    assert!(brdf::models::find("guo_retro").is_some());
}

// ---------------------------------------------------------------------------------------------
// Fresnel averages (docs/models/guo_retro.md, "Identities for tests" and "Diffuse").

#[test]
fn mean_fresnel_and_internal_diffuse_reflectance() {
    check(
        Interface::new(1.5).mean_reflectance(),
        "0.09177795934",
        "F̄(1.5)",
    );
    check(
        Interface::new(1.33).mean_reflectance(),
        "0.0659308493",
        "F̄(1.33)",
    );
    check(
        Interface::new(2.0).mean_reflectance(),
        "0.1605966371",
        "F̄(2)",
    );
    check(
        Interface::new(1.56).internal_diffuse_reflectance(),
        "0.6303870956",
        "F_d(1.56)",
    );
}

#[test]
fn transmittance_is_one_minus_reflectance() {
    for eta in [1.1, 1.33, 1.56, 2.0, 3.0] {
        let iface = Interface::new(eta);
        // Normal incidence: T = 4η/(1 + η)².
        let t1 = 4.0 * eta / ((1.0 + eta) * (1.0 + eta));
        assert!((iface.transmittance(1.0) - t1).abs() < 1e-15);
        for k in 0..=1000 {
            let c = k as f64 / 1000.0;
            let sum = iface.transmittance(c) + iface.reflectance(c);
            assert!((sum - 1.0).abs() < 1e-14, "η {eta} c {c}: F + T = {sum}");
        }
        assert_eq!(iface.transmittance(0.0), 0.0);
    }
}

// ---------------------------------------------------------------------------------------------
// The corner-cube table (docs/models/guo_retro.md, "E(θt)").

/// E at 1° steps from the spec, to 8 decimals.
const ERA_DEGREES: [f64; 56] = [
    0.66666667, 0.66626043, 0.66504072, 0.66300457, 0.66014699, 0.65646098, 0.65193747, 0.64656527,
    0.64033103, 0.63321916, 0.62521173, 0.61628839, 0.60642628, 0.59559984, 0.58378073, 0.57093764,
    0.55703611, 0.54203833, 0.52590292, 0.50858466, 0.49005775, 0.47052938, 0.45017523, 0.42907679,
    0.40728193, 0.38481916, 0.36170397, 0.33794225, 0.31353240, 0.28846665, 0.26273197, 0.23631060,
    0.20918051, 0.18131556, 0.15268565, 0.12325673, 0.09815569, 0.08022984, 0.06576662, 0.05375449,
    0.04365789, 0.03513259, 0.02793398, 0.02187692, 0.01681447, 0.01262570, 0.00920783, 0.00647086,
    0.00433367, 0.00272098, 0.00156088, 0.00078264, 0.00031467, 0.00008246, 0.00000646, 0.0,
];

#[test]
fn era_at_whole_degrees() {
    assert_eq!(corner_cube::table().len(), 551);
    for (d, want) in ERA_DEGREES.iter().enumerate() {
        let got = corner_cube::era_deg(d as f64);
        assert!((got - want).abs() <= 5.0e-9, "E({d}°) = {got}, spec {want}");
    }
    // E(0) = 2/3 exactly (the hexagon A ∩ −A).
    assert!((corner_cube::era(0.0) - 2.0 / 3.0).abs() < 1e-12);
    // Zero from the first table entry past arctan √2 = 54.7356°, and beyond the table.
    let table = corner_cube::table();
    assert!(table[547] > 0.0);
    for (k, e) in table.iter().enumerate().skip(548) {
        assert_eq!(*e, 0.0, "E_{k}");
    }
    for d in [54.8, 54.9, 55.0, 55.0001, 60.0, 65.4, 89.0] {
        assert_eq!(corner_cube::era_deg(d), 0.0, "E({d}°)");
    }
    // Linear between nodes.
    let mid = corner_cube::era_deg(19.45);
    assert!((mid - 0.5 * (table[194] + table[195])).abs() < 1e-15);
}

/// Area of a polygon (shoelace, counter-clockwise positive).
fn area(p: &[[f64; 2]]) -> f64 {
    let n = p.len();
    (0..n)
        .map(|i| {
            let (a, b) = (p[i], p[(i + 1) % n]);
            a[0] * b[1] - a[1] * b[0]
        })
        .sum::<f64>()
        * 0.5
}

/// Sutherland–Hodgman: `subject` clipped by the convex, counter-clockwise `clip`.
fn clip(subject: &[[f64; 2]], clip: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut out = subject.to_vec();
    for i in 0..clip.len() {
        let (a, b) = (clip[i], clip[(i + 1) % clip.len()]);
        let side = |p: [f64; 2]| (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]);
        let input = std::mem::take(&mut out);
        for j in 0..input.len() {
            let (p, q) = (input[j], input[(j + 1) % input.len()]);
            let (sp, sq) = (side(p), side(q));
            if sp >= 0.0 {
                out.push(p);
            }
            if (sp >= 0.0) != (sq >= 0.0) {
                let t = sp / (sp - sq);
                out.push([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]);
            }
        }
        if out.is_empty() {
            break;
        }
    }
    out
}

/// The exact orientation average of the retroreflecting fraction of the aperture, by the
/// spec's recipe: A is the equilateral triangle of side √2 (centroid at the origin), the
/// reflected aperture is −A shifted by s = 2h tan θt along u(φ), h = 1/√3; 3600 midpoint
/// azimuths over one period 2π/3.
fn era_geometric(theta_t_deg: f64, azimuths: usize) -> f64 {
    let r = (2.0f64 / 3.0).sqrt(); // circumradius of a triangle of side √2
    let tri: Vec<[f64; 2]> = (0..3)
        .map(|j| {
            let a = PI / 2.0 + 2.0 * PI * j as f64 / 3.0;
            [r * a.cos(), r * a.sin()]
        })
        .collect();
    let full = area(&tri);
    let s = 2.0 / 3f64.sqrt() * theta_t_deg.to_radians().tan();
    let period = 2.0 * PI / 3.0;
    let mut sum = 0.0;
    for m in 0..azimuths {
        let phi = (m as f64 + 0.5) * period / azimuths as f64;
        // −A is A rotated by 180°: still counter-clockwise.
        let moved: Vec<[f64; 2]> = tri
            .iter()
            .map(|p| [-p[0] + s * phi.cos(), -p[1] + s * phi.sin()])
            .collect();
        let inter = clip(&tri, &moved);
        if inter.len() >= 3 {
            sum += area(&inter) / full;
        }
    }
    sum / azimuths as f64
}

#[test]
fn era_table_recomputed_by_clipping() {
    let table = corner_cube::table();
    let mut worst = 0.0f64;
    for (k, e) in table.iter().enumerate() {
        let g = era_geometric(k as f64 * 0.1, 3600);
        worst = worst.max((g - e).abs());
        assert!((g - e).abs() < 1e-9, "E_{k}: table {e}, clipping {g}");
    }
    println!("ERA table vs clipping: max abs difference {worst:e}");
    // The hexagon at normal incidence, and nothing from arctan √2 on.
    assert!((era_geometric(0.0, 36) - 2.0 / 3.0).abs() < 1e-14);
    let limit = 2f64.sqrt().atan().to_degrees();
    assert_eq!(era_geometric(limit + 1e-9, 3600), 0.0);
    assert_eq!(era_geometric(60.0, 360), 0.0);
    assert!(era_geometric(limit - 0.05, 3600) > 0.0);
}

#[test]
fn era_interpolation_error_is_small() {
    // docs/models/guo_retro.md: linear interpolation deviates from the exact mean by at most
    // 3.6e-5.
    let mut worst = (0.0f64, 0.0);
    for k in 0..550 {
        let d = (k as f64 + 0.5) * 0.1;
        let err = (corner_cube::era_deg(d) - era_geometric(d, 3600)).abs();
        if err > worst.0 {
            worst = (err, d);
        }
    }
    println!("ERA interpolation: worst {:e} at {}°", worst.0, worst.1);
    assert!(worst.0 <= 3.7e-5, "{worst:?}");
    assert!(
        (worst.1 - 35.26).abs() < 0.5,
        "worst near the 35.26° kink: {worst:?}"
    );
}

// ---------------------------------------------------------------------------------------------
// Closed forms.

/// Normal incidence and normal viewing (wi = wo = n), from the formulas with E(0) = 2/3,
/// G1 = 1, θh = θ′ = 0: specular = F(1)/(4πα²), retro = (2/3)T(1)²/(π α_o²) with
/// α_o² = 2α²(η − 1)² (derived) or 2α²(1 + η)² (as_ported), T(1) = 4η/(1 + η)².
#[test]
fn normal_incidence_closed_forms() {
    let n = DVec3::Z;
    for eta in [1.1f64, 1.56, 3.0] {
        for alpha in [1e-3, 0.1, 1.0] {
            let f1: f64 = ((eta - 1.0) / (eta + 1.0)) * ((eta - 1.0) / (eta + 1.0));
            let t1 = 4.0 * eta / ((1.0 + eta) * (1.0 + eta));
            for (lobe, ao2) in [
                ("derived", 2.0 * alpha * alpha * (eta - 1.0) * (eta - 1.0)),
                ("as_ported", 2.0 * alpha * alpha * (1.0 + eta) * (1.0 + eta)),
            ] {
                let b = make([0.5; 3], alpha, eta, 1.0, lobe);
                let spec = eval_pair(b.as_ref(), n, n, only(Component::Specular))[0];
                let want = f1 / (4.0 * PI * alpha * alpha);
                assert!(((spec - want) / want).abs() < 1e-12, "{eta} {alpha} {lobe}");
                let retro = eval_pair(b.as_ref(), n, n, only(Component::Retro))[0];
                let want = 2.0 / 3.0 * t1 * t1 / (PI * ao2);
                assert!(
                    ((retro - want) / want).abs() < 1e-12,
                    "{eta} {alpha} {lobe}"
                );
                let ao = retro_alpha_o(alpha, eta, lobe == "as_ported", n);
                assert!((ao * ao / ao2 - 1.0).abs() < 1e-13);
            }
        }
    }
    // The spec's ratios α_o/α at normal incidence, η = 1.56: √2(η − 1) ≈ 0.79 and 3.62.
    assert!((retro_alpha_o(0.1, 1.56, false, n) / 0.1 - 0.79196).abs() < 1e-5);
    assert!((retro_alpha_o(0.1, 1.56, true, n) / 0.1 - 3.62039).abs() < 1e-5);
    // Calibration: E(0)(1 − F(1))² ≈ 0.604 at η = 1.56.
    let t1 = 4.0 * 1.56 / (2.56f64 * 2.56);
    assert!((2.0 / 3.0 * t1 * t1 - 0.604).abs() < 5e-4);
}

/// Diffuse energy: ∫ f_d cos θo dωo = (1 − F(ci))(1 − E(θt)) kd (1 − F_d)/(1 − kd F_d), with
/// F_d(1.56) = 0.6303870956 from the spec. f_d depends on wo only through cos θo, so the
/// integral is 2π ∫₀¹ f_d(μ) μ dμ (composite Simpson, 4000 intervals).
#[test]
fn diffuse_energy_identity() {
    let f_d = 0.6303870956;
    let iface = Interface::new(1.56);
    for kd in [1.0, 0.5, 0.2] {
        let b = make([kd; 3], 0.1, 1.56, 1.0, "derived");
        for theta_i in [0.0, 30.0, 60.0, 80.0] {
            let wi = deg(theta_i, 0.0);
            let n = 4000;
            let h = 1.0 / n as f64;
            let mut sum = 0.0;
            for j in 0..=n {
                let mu = j as f64 * h;
                let wo = DVec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
                let w = if j == 0 || j == n {
                    1.0
                } else if j % 2 == 1 {
                    4.0
                } else {
                    2.0
                };
                let v = if mu > 0.0 {
                    eval_pair(b.as_ref(), wi, wo, only(Component::Diffuse))[0]
                } else {
                    0.0
                };
                sum += w * v * mu;
            }
            let integral = 2.0 * PI * sum * h / 3.0;
            let sin2 = wi.x * wi.x + wi.y * wi.y;
            let era = corner_cube::era(iface.theta_t(sin2));
            let want =
                (1.0 - iface.reflectance(wi.z)) * (1.0 - era) * kd * (1.0 - f_d) / (1.0 - kd * f_d);
            assert!(
                ((integral - want) / want).abs() < 1e-9,
                "kd {kd} θi {theta_i}: {integral} vs {want}"
            );
            if kd == 1.0 && theta_i == 0.0 {
                assert!((integral - 0.3174).abs() < 5e-5, "{integral}");
            }
        }
    }
}

/// ∫ D_o(ω)(ω·wi) dω = 1: D_o is the Beckmann distribution of width α_o about wi, so this is the
/// Beckmann normalisation at the α_o of the spec's tables (2π ∫ D cos θ sin θ dθ, Simpson).
#[test]
fn retro_lobe_is_normalised() {
    for alpha_o in [
        0.07919595949,
        0.1595072253,
        0.3516633602,
        0.362038672,
        0.3672985568,
    ] {
        let d = Beckmann::new(alpha_o);
        let n = 20000;
        let h = 0.5 * PI / n as f64;
        let mut sum = 0.0;
        for j in 0..=n {
            let t = j as f64 * h;
            let w = if j == 0 || j == n {
                1.0
            } else if j % 2 == 1 {
                4.0
            } else {
                2.0
            };
            let v = if j == n {
                0.0
            } else {
                d.d(t.tan().powi(2)) * t.cos() * t.sin()
            };
            sum += w * v;
        }
        let integral = 2.0 * PI * sum * h / 3.0;
        assert!((integral - 1.0).abs() < 1e-9, "α_o {alpha_o}: {integral}");
    }
}

// ---------------------------------------------------------------------------------------------
// Properties and extremes.

fn assert_ok(v: [f64; 3], what: &str) {
    for x in v {
        assert!(x.is_finite() && x >= 0.0, "{what}: {v:?}");
    }
}

const LOBES: [&str; 2] = ["derived", "as_ported"];

fn component_sets() -> [Components; 4] {
    [
        only(Component::Specular),
        only(Component::Retro),
        only(Component::Diffuse),
        all(),
    ]
}

fn unit(theta: f64, phi: f64) -> DVec3 {
    from_angles(theta, phi)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn finite_nonnegative_and_one_sided(
        kd in prop::array::uniform3(0.0f64..=1.0),
        log_alpha in (1e-3f64).ln()..=0.0,
        eta in 1.1f64..=3.0,
        ks in 0.0f64..=1.0,
        as_ported in any::<bool>(),
        dirs in prop::collection::vec((0.0f64..PI, 0.0f64..2.0 * PI, 0.0f64..PI, 0.0f64..2.0 * PI), 16),
    ) {
        let b = make(kd, log_alpha.exp(), eta, ks, LOBES[as_ported as usize]);
        for (ti, pi, to, po) in dirs {
            let (wi, wo) = (unit(ti, pi), unit(to, po));
            let mut sum = [0.0; 3];
            for c in component_sets() {
                let v = eval_pair(b.as_ref(), wi, wo, c);
                assert_ok(v, &format!("{wi} {wo} {:?}", c.list()));
                if wi.z <= 0.0 || wo.z <= 0.0 {
                    prop_assert_eq!(v, [0.0; 3]);
                }
                if c != all() {
                    for ch in 0..3 { sum[ch] += v[ch]; }
                } else {
                    // The components add up to the total.
                    for ch in 0..3 {
                        prop_assert!((v[ch] - sum[ch]).abs() <= 1e-12 * v[ch].abs());
                    }
                }
            }
            // Specular alone is reciprocal.
            let a = eval_pair(b.as_ref(), wi, wo, only(Component::Specular));
            let r = eval_pair(b.as_ref(), wo, wi, only(Component::Specular));
            for ch in 0..3 {
                prop_assert!((a[ch] - r[ch]).abs() <= 1e-12 * a[ch].abs().max(r[ch].abs()),
                    "specular reciprocity {} {}: {:?} {:?}", wi, wo, a, r);
            }
        }
    }

    /// Directions near the retro peak and the mirror direction, where the lobes are sharp.
    #[test]
    fn finite_near_the_peaks(
        log_alpha in (1e-3f64).ln()..=0.0,
        eta in 1.1f64..=3.0,
        as_ported in any::<bool>(),
        theta in 0.0f64..(0.5 * PI),
        phi in 0.0f64..(2.0 * PI),
        dt in -1e-2f64..1e-2,
        dp in -1e-2f64..1e-2,
    ) {
        let b = make([1.0; 3], log_alpha.exp(), eta, 1.0, LOBES[as_ported as usize]);
        let wi = unit(theta, phi);
        for wo in [unit(theta + dt, phi + dp), unit(theta + dt, phi + PI + dp), wi] {
            for c in component_sets() {
                assert_ok(eval_pair(b.as_ref(), wi, wo, c), &format!("{wi} {wo}"));
            }
        }
    }
}

/// Every parameter at its min and max, on a grid of directions including the traps.
#[test]
fn extremes() {
    let grazing = (89.9999f64).to_radians();
    let mut dirs: Vec<DVec3> = vec![
        DVec3::Z,
        unit(grazing, 0.0),
        unit(grazing, PI),
        unit(grazing, 0.5 * PI),
        unit(0.5 * PI, 0.0),
        DVec3::new(1.0, 0.0, 0.0),
        DVec3::new(0.0, -1.0, 1e-9),
        DVec3::new(1.0, 0.0, -1e-9),
        DVec3::new(0.0, 0.0, -1.0),
    ];
    for t in [1.0, 30.0, 54.7356, 60.0, 65.4, 80.0, 89.0, 89.99] {
        for p in [0.0, 90.0, 180.0, 251.0] {
            dirs.push(deg(t, p));
        }
    }
    for kd in [0.0, 1.0] {
        for alpha in [1e-3, 1.0] {
            for eta in [1.1, 3.0] {
                for ks in [0.0, 1.0] {
                    for lobe in LOBES {
                        let b = make([kd; 3], alpha, eta, ks, lobe);
                        for &wi in &dirs {
                            for &wo in &dirs {
                                let mirror = DVec3::new(-wo.x, -wo.y, wo.z);
                                for (a, c) in [(wi, wo), (wo, wo), (mirror, wo)] {
                                    for comps in component_sets() {
                                        let v = eval_pair(b.as_ref(), a, c, comps);
                                        assert_ok(v, &format!("{a} {c} {alpha} {eta} {lobe}"));
                                        if a.z <= 0.0 || c.z <= 0.0 {
                                            assert_eq!(v, [0.0; 3]);
                                        }
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
    }
}

/// Towards the horizon: no jump between 89.9999° and the cosine floor larger than the model's
/// own variation just before, and f·cos θi → 0 as θi → 90° (docs/models/README.md §3, rule 4).
#[test]
fn continuity_at_the_horizon() {
    let angles = [89.999f64, 89.9999, 89.99999];
    for alpha in [1e-3, 0.1, 1.0] {
        for eta in [1.1f64, 1.56, 3.0] {
            for lobe in LOBES {
                let b = make([1.0; 3], alpha, eta, 1.0, lobe);
                for wo in [
                    deg(0.0, 0.0),
                    deg(45.0, 0.0),
                    deg(45.0, 180.0),
                    deg(80.0, 90.0),
                ] {
                    for comps in component_sets() {
                        let f: Vec<f64> = angles
                            .iter()
                            .map(|t| eval_pair(b.as_ref(), deg(*t, 0.0), wo, comps)[0])
                            .collect();
                        let step = (f[1] - f[0]).abs();
                        let jump = (f[2] - f[1]).abs();
                        assert!(
                            jump <= step + 1e-6 * f[1].abs() + 1e-300,
                            "α {alpha} η {eta} {lobe} {wo} {:?}: {f:?}",
                            comps.list()
                        );
                        // The cosine-weighted value at 89.9999° is negligible against the
                        // component's own scale (its largest f·cos θi over θi ≤ 89°).
                        let scale = (0..=89)
                            .map(|t| {
                                let t = t as f64;
                                eval_pair(b.as_ref(), deg(t, 0.0), wo, comps)[0]
                                    * t.to_radians().cos()
                            })
                            .fold(0.0f64, f64::max);
                        let cw = f[1] * (89.9999f64).to_radians().cos();
                        assert!(
                            cw <= 1e-4 * scale,
                            "{cw:e} vs {scale:e} α {alpha} η {eta} {lobe} {wo} {:?}",
                            comps.list()
                        );
                    }
                }
                // The same from the viewer's side, and both grazing in opposite azimuths.
                let wi = deg(89.9999, 0.0);
                for wo in [
                    deg(89.9999, 180.0),
                    deg(90.0 - 1e-7, 180.0),
                    deg(89.9999, 0.0),
                ] {
                    assert_ok(eval_pair(b.as_ref(), wi, wo, all()), "both grazing");
                }
                assert_eq!(eval_pair(b.as_ref(), DVec3::X, DVec3::Z, all()), [0.0; 3]);
                assert_eq!(eval_pair(b.as_ref(), DVec3::Z, DVec3::Y, all()), [0.0; 3]);
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The f32 path.

/// Small deterministic generator (SplitMix64) for the comparison sweep.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn hemisphere(&mut self) -> DVec3 {
        let z = self.next();
        let p = 2.0 * PI * self.next();
        let s = (1.0 - z * z).max(0.0).sqrt();
        DVec3::new(s * p.cos(), s * p.sin(), z)
    }
}

#[test]
fn fast_path_matches_reference() {
    let mut rng = Rng(0x5EED);
    for lobe in LOBES {
        let mut worst = (0.0f64, String::new());
        let mut checked = 0usize;
        for _ in 0..300 {
            let kd = [rng.next(), rng.next(), rng.next()];
            let alpha = (1e-3f64.ln() * rng.next()).exp();
            let eta = 1.1 + 1.9 * rng.next();
            let ks = rng.next();
            let b = make(kd, alpha, eta, ks, lobe);
            let fast = b.fast().expect("guo_retro has a fast path");
            let mut wi = Vec::new();
            let mut wo = Vec::new();
            for j in 0..64 {
                let a = rng.hemisphere();
                let o = match j % 4 {
                    0 => rng.hemisphere(),
                    // Near the retro peak and the mirror direction, within a few lobe widths.
                    1 | 2 => {
                        let centre = if j % 4 == 1 {
                            a
                        } else {
                            DVec3::new(-a.x, -a.y, a.z)
                        };
                        let spread = 3.0 * alpha * rng.next();
                        let d = DVec3::new(rng.next() - 0.5, rng.next() - 0.5, rng.next() - 0.5);
                        (centre + spread * d).normalize()
                    }
                    _ => DVec3::new(a.x, a.y, a.z * 1e-3 * rng.next()).normalize(),
                };
                if let Some((x, y)) = brdf::evaluate::above_horizon(a, o) {
                    wi.push(x);
                    wo.push(y);
                }
            }
            for comps in component_sets() {
                let mut out = vec![[0.0f32; 3]; wi.len()];
                fast.eval_batch_f32(&wi, &wo, comps, &mut out);
                for k in 0..wi.len() {
                    let r = b.eval(wi[k], wo[k], comps);
                    for ch in 0..3 {
                        let f = out[k][ch] as f64;
                        assert!(f.is_finite() && f >= 0.0, "{f}");
                        if r[ch] > 1e-30 {
                            checked += 1;
                            let rel = ((f - r[ch]) / r[ch]).abs();
                            if rel > worst.0 {
                                worst =
                                    (
                                        rel,
                                        format!(
                                        "wi {} wo {} α {alpha} η {eta} {:?}: ref {:e} fast {:e}",
                                        wi[k], wo[k], comps.list(), r[ch], f
                                    ),
                                    );
                            }
                        } else {
                            assert!(f <= 1e-29, "ref {:e} fast {f:e}", r[ch]);
                        }
                    }
                }
            }
        }
        println!(
            "guo_retro fast ({lobe}): worst rel error {:e} over {checked} values; {}",
            worst.0, worst.1
        );
        assert!(worst.0 <= 1e-4, "{lobe}: {}", worst.1);
    }
}

/// The f32 path at every parameter's min and max and at the trap directions (normal, grazing,
/// the floor, wi = wo, mirror pairs).
#[test]
fn fast_path_extremes() {
    let mut dirs: Vec<DVec3> = vec![DVec3::Z, DVec3::X, DVec3::new(0.0, -1.0, 1e-9)];
    for t in [
        1e-4, 1.0, 30.0, 54.7356, 60.0, 65.4, 80.0, 89.0, 89.99, 89.9999,
    ] {
        for p in [0.0, 90.0, 180.0, 251.0] {
            dirs.push(deg(t, p));
        }
    }
    let mut worst = 0.0f64;
    for kd in [0.0, 1.0] {
        for alpha in [1e-3, 1.0] {
            for eta in [1.1, 3.0] {
                for ks in [0.0, 1.0] {
                    for lobe in LOBES {
                        let b = make([kd; 3], alpha, eta, ks, lobe);
                        let fast = b.fast().unwrap();
                        let (mut wi, mut wo) = (Vec::new(), Vec::new());
                        for &a in &dirs {
                            for &c in &dirs {
                                let mirror = DVec3::new(-c.x, -c.y, c.z);
                                for (x, y) in [(a, c), (c, c), (mirror, c)] {
                                    if let Some((x, y)) = brdf::evaluate::above_horizon(x, y) {
                                        wi.push(x);
                                        wo.push(y);
                                    }
                                }
                            }
                        }
                        for comps in component_sets() {
                            let mut out = vec![[0.0f32; 3]; wi.len()];
                            fast.eval_batch_f32(&wi, &wo, comps, &mut out);
                            for k in 0..wi.len() {
                                let r = b.eval(wi[k], wo[k], comps);
                                for (ch, &f) in out[k].iter().enumerate() {
                                    let f = f as f64;
                                    assert!(f.is_finite() && f >= 0.0);
                                    if r[ch] > 1e-30 {
                                        let rel = ((f - r[ch]) / r[ch]).abs();
                                        worst = worst.max(rel);
                                        assert!(
                                            rel <= 1e-4,
                                            "{} {} α {alpha} η {eta} {lobe} {:?}: {:e} vs {f:e}",
                                            wi[k],
                                            wo[k],
                                            comps.list(),
                                            r[ch]
                                        );
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
    }
    println!("guo_retro fast at the extremes: worst rel error {worst:e}");
}
