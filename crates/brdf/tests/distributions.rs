//! Normalisation of the microfacet distributions (∫ D cos θh dωh = 1), their samplers, Lambert's
//! albedo, and the single-scattering albedo tables of `docs/models/cook_torrance.md` (reference:
//! that spec, computed there by double-precision quadrature cross-checked with a coarser rule).

use brdf::albedo::{albedo_with_rule, Over};
use brdf::microfacet::beckmann::Beckmann;
use brdf::microfacet::ggx::Ggx;
use brdf::microfacet::shadowing::{smith_correlated, v_cavity};
use brdf::microfacet::{Distribution, HalfVector, SmithLambda};
use brdf::quadrature::{projected_area, projected_area_direct, Lobe, Rule};
use brdf::{Brdf, Component, Components};
use glam::DVec3;

const ROUGHNESS: [f64; 5] = [1e-4, 0.05, 0.3, 1.0, 2.0];

fn distributions(r: f64) -> Vec<(&'static str, Box<dyn Distribution>)> {
    vec![
        ("beckmann", Box::new(Beckmann::new(r))),
        ("ggx", Box::new(Ggx::new(r))),
    ]
}

#[test]
fn every_distribution_integrates_to_one() {
    for r in ROUGHNESS {
        for (name, d) in distributions(r) {
            // Independent of the sampler: a graded θh grid.
            let e = projected_area_direct(
                d.as_ref(),
                r.min(1.0),
                std::f64::consts::FRAC_PI_2,
                Rule::new(512, 1),
            );
            println!(
                "{name} r = {r}: ∫ D cos = {:.12} (estimate {:.1e})",
                e.value[0], e.error[0]
            );
            assert!(
                (e.value[0] - 1.0).abs() < 1e-6,
                "{name} r = {r}: {}",
                e.value[0]
            );
            assert!(e.error[0] < 1e-6, "{name} r = {r}: estimate {}", e.error[0]);
            // Through the sampler (exact by construction when D and its inverse CDF agree).
            let s = projected_area(d.as_ref(), Rule::new(256, 8));
            assert!(
                (s.value[0] - 1.0).abs() < 1e-9,
                "{name} r = {r}: {}",
                s.value[0]
            );
        }
    }
}

#[test]
fn samplers_invert_the_cdf() {
    for r in ROUGHNESS {
        for (name, d) in distributions(r) {
            for u in [0.1, 0.5, 0.9, 0.999] {
                let theta = d.sample_tan2(u).sqrt().atan();
                let e = projected_area_direct(d.as_ref(), r.min(1.0), theta, Rule::new(512, 1));
                assert!(
                    (e.value[0] - u).abs() < 1e-7,
                    "{name} r = {r} u = {u}: {}",
                    e.value[0]
                );
            }
        }
    }
}

#[test]
fn lambert_albedo_is_its_parameter() {
    let model = brdf::models::find("lambert").expect("lambert");
    for rho in [0.0, 0.25, 1.0] {
        let p = [("albedo".to_string(), brdf::ParamInput::Number(rho))];
        let b = brdf::prepare(model, p.iter().map(|(k, v)| (k.as_str(), v))).unwrap();
        for theta in [0.0, 0.5, 1.2, 1.5] {
            let wo = brdf::geometry::from_angles(theta, 0.0);
            let e = albedo_with_rule(
                b.as_ref(),
                wo,
                Components::of(&[Component::Diffuse]),
                Over::Incident,
                true,
                Rule::new(16, 8),
            );
            for c in 0..3 {
                assert!((e.value[c] - rho).abs() < 1e-14, "{rho} {theta}: {:?}", e);
                assert!(e.error[c] < 1e-14);
            }
        }
    }
}

/// cook_torrance's specular lobe with F = 1 assembled from the lead's pieces, so the albedo
/// tables test the pieces and the quadrature independently of the model file.
struct Pieces<D: Distribution + SmithLambda> {
    d: D,
    smith: bool,
}

impl<D: Distribution + SmithLambda> Brdf for Pieces<D> {
    fn eval(&self, wi: DVec3, wo: DVec3, components: Components) -> [f64; 3] {
        if !components.has(Component::Specular) {
            return [0.0; 3];
        }
        let hv = HalfVector::new(wi, wo);
        let g = if self.smith {
            smith_correlated(&self.d, wi, wo)
        } else {
            v_cavity(wi, wo, &hv)
        };
        [self.d.d(hv.tan2_theta_h) * g / (4.0 * wi.z * wo.z); 3]
    }
    fn reciprocal(&self) -> bool {
        true
    }
    fn integration_lobe(&self, _c: Component, _ch: usize) -> Lobe<'_> {
        Lobe::Microfacet(&self.d)
    }
}

/// `docs/models/cook_torrance.md`, "Albedo tables": rows r, columns μ = 1, 0.75, 0.5, 0.25, 0.1.
const MU: [f64; 5] = [1.0, 0.75, 0.5, 0.25, 0.1];
const R: [f64; 5] = [0.10, 0.25, 0.50, 0.75, 1.00];
const BECKMANN_V_CAVITY: [[f64; 5]; 5] = [
    [1.0000, 1.0000, 0.9991, 0.9672, 0.9342],
    [0.9994, 0.9826, 0.9430, 0.9265, 0.9615],
    [0.8924, 0.8687, 0.8869, 0.9365, 0.9739],
    [0.6503, 0.7396, 0.8489, 0.9293, 0.9722],
    [0.4534, 0.6077, 0.7917, 0.9097, 0.9650],
];
const BECKMANN_SMITH: [[f64; 5]; 5] = [
    [1.0000, 1.0000, 0.9998, 0.9720, 0.9129],
    [1.0000, 0.9907, 0.9466, 0.9052, 0.9351],
    [0.9430, 0.8801, 0.8694, 0.9074, 0.9550],
    [0.6946, 0.7596, 0.8283, 0.9044, 0.9582],
    [0.4616, 0.6241, 0.7666, 0.8848, 0.9528],
];
const GGX_SMITH: [[f64; 5]; 5] = [
    [0.9883, 0.9831, 0.9692, 0.9216, 0.8835],
    [0.9158, 0.8915, 0.8573, 0.8401, 0.8916],
    [0.6878, 0.6821, 0.6983, 0.7652, 0.8601],
    [0.4639, 0.5014, 0.5646, 0.6802, 0.8107],
    [0.3069, 0.3645, 0.4507, 0.5976, 0.7602],
];

fn wo_of(mu: f64) -> DVec3 {
    DVec3::new((1.0 - mu * mu).max(0.0).sqrt(), 0.0, mu)
}

fn check_table(name: &str, table: &[[f64; 5]; 5], make: &dyn Fn(f64) -> Box<dyn Brdf>) {
    let rule = Rule::new(128, 64);
    let spec = Components::of(&[Component::Specular]);
    let mut worst: f64 = 0.0;
    let mut worst_est: f64 = 0.0;
    for (i, r) in R.iter().enumerate() {
        let b = make(*r);
        for (j, mu) in MU.iter().enumerate() {
            let e = albedo_with_rule(b.as_ref(), wo_of(*mu), spec, Over::Incident, true, rule);
            let diff = (e.value[0] - table[i][j]).abs();
            worst = worst.max(diff);
            worst_est = worst_est.max(e.error[0]);
            assert!(
                diff < 1.5e-4,
                "{name} r = {r} μ = {mu}: {} vs {}",
                e.value[0],
                table[i][j]
            );
        }
    }
    println!("{name}: worst |E − table| = {worst:.2e}, worst estimate {worst_est:.2e} at {rule:?}");
}

#[test]
fn cook_torrance_albedo_tables_from_pieces() {
    check_table("beckmann + v_cavity", &BECKMANN_V_CAVITY, &|r| {
        Box::new(Pieces {
            d: Beckmann::new(r),
            smith: false,
        })
    });
    check_table("beckmann + smith", &BECKMANN_SMITH, &|r| {
        Box::new(Pieces {
            d: Beckmann::new(r),
            smith: true,
        })
    });
    check_table("ggx + smith", &GGX_SMITH, &|r| {
        Box::new(Pieces {
            d: Ggx::new(r),
            smith: true,
        })
    });
}

/// E_avg = 2∫₀¹ E(μ) μ dμ with `smith` (`docs/models/cook_torrance.md`).
#[test]
fn cook_torrance_e_avg_from_pieces() {
    let beckmann = [0.9953, 0.9712, 0.8934, 0.7845, 0.6637];
    let ggx = [0.9720, 0.8823, 0.7002, 0.5363, 0.4091];
    let rule = Rule::new(96, 48);
    let spec = Components::of(&[Component::Specular]);
    let gl = brdf::quadrature::GaussLegendre::get(24);
    for (k, r) in [0.1, 0.25, 0.5, 0.75, 1.0].iter().enumerate() {
        let bs: [Box<dyn Brdf>; 2] = [
            Box::new(Pieces {
                d: Beckmann::new(*r),
                smith: true,
            }),
            Box::new(Pieces {
                d: Ggx::new(*r),
                smith: true,
            }),
        ];
        for (b, expect) in bs.iter().zip([beckmann[k], ggx[k]]) {
            let avg: f64 = gl
                .on(0.0, 1.0)
                .map(|(mu, w)| {
                    2.0 * w
                        * mu
                        * albedo_with_rule(b.as_ref(), wo_of(mu), spec, Over::Incident, true, rule)
                            .value[0]
                })
                .sum();
            assert!((avg - expect).abs() < 1.5e-4, "r = {r}: {avg} vs {expect}");
        }
    }
}

/// ∫ D cos θh dω = 1 for the SGD of every published channel fit, with the computed K
/// (`docs/models/bagher_sgd.md`, "Identities for tests"), on the sampler-independent graded θh
/// grid.
#[test]
fn sgd_of_every_published_fit_integrates_to_one() {
    use brdf::microfacet::sgd::Sgd;
    let csv = include_str!("../data/bagher2012_merl_sgd_fits.csv");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).expect("column");
    let (ia, ip) = (col("alpha"), col("p"));
    let mut worst: f64 = 0.0;
    let mut count = 0;
    for line in lines.filter(|l| !l.trim().is_empty()) {
        let r: Vec<&str> = line.split(',').collect();
        let alpha: f64 = r[ia].parse().expect("alpha");
        let p: f64 = r[ip].parse().expect("p");
        let d = Sgd::new(alpha, p);
        // tan θh of the lobe's shoulder is about α (t = α + tan²/α stays near α below it).
        let e = projected_area_direct(
            &d,
            alpha.min(alpha.sqrt()),
            std::f64::consts::FRAC_PI_2,
            Rule::new(768, 1),
        );
        worst = worst.max((e.value[0] - 1.0).abs());
        assert!(
            (e.value[0] - 1.0).abs() < 1e-6,
            "α = {alpha}, p = {p}: {} (estimate {:e})",
            e.value[0],
            e.error[0]
        );
        count += 1;
    }
    assert_eq!(count, 300);
    println!("SGD, 300 fits: worst |∫ D cos − 1| = {worst:.2e}");
}

/// The ABC distribution is not normalised; its projected area has the closed form of
/// `docs/models/low_microfacet.md` (values from there, agreeing with adaptive quadrature to 12
/// digits).
#[test]
fn abc_projected_area_matches_its_closed_form() {
    use brdf::microfacet::abc::Abc;
    let cases = [
        (10.0, 1.0, 1.02898770736),
        (10.0, 2.0, 0.477654327256),
        (1e4, 0.95, 0.00640238160098),
        (1e7, 1.3, 2.07062915472e-6),
        (33710.691139, 1.023289, 0.00157562528996),
    ];
    for (b, c, expect) in cases {
        let d = Abc::new(b, c);
        let width = (2.0 / b).sqrt().min(1.0);
        let e = projected_area_direct(&d, width, std::f64::consts::FRAC_PI_2, Rule::new(768, 1));
        let rel = (e.value[0] - expect).abs() / expect;
        assert!(rel < 1e-9, "B = {b}, C = {c}: {} vs {expect}", e.value[0]);
        let closed = d.projected_area();
        assert!(
            (closed - expect).abs() / expect < 1e-10,
            "closed form {closed} vs {expect}"
        );
        // Through the rings' map (the interpolated inverse CDF weighted by its own
        // derivative, `Distribution::ring_map`): a quadrature of D cos θh, no longer exact by
        // construction, within 1e-6 at 128 radial nodes (5e-8 measured at B = 1e7, C = 1.3).
        let s = projected_area(&d, Rule::new(128, 4));
        assert!(
            (s.value[0] - closed).abs() / closed < 1e-6,
            "B = {b}, C = {c}: {} vs {closed}",
            s.value[0]
        );
        for u in [0.1, 0.5, 0.9] {
            let theta = d.sample_tan2(u).sqrt().atan();
            let part = projected_area_direct(&d, width, theta, Rule::new(768, 1));
            assert!(
                (part.value[0] / closed - u).abs() < 1e-7,
                "B = {b}, C = {c}, u = {u}: {}",
                part.value[0] / closed
            );
        }
    }
}

/// The closed-form CDFs (used for panel edges) invert the samplers.
#[test]
fn closed_form_cdfs_invert_the_samplers() {
    use brdf::microfacet::abc::Abc;
    use brdf::microfacet::sgd::Sgd;
    let ds: Vec<Box<dyn Distribution>> = vec![
        Box::new(Beckmann::new(0.3)),
        Box::new(Ggx::new(0.05)),
        Box::new(Sgd::new(0.127954, 0.781093)),
        Box::new(Sgd::new(3.1e-5, 1.776)),
        Box::new(Abc::new(33710.691139, 1.023289)),
    ];
    for d in &ds {
        for u in [1e-6, 0.01, 0.3, 0.7, 0.999, 1.0 - 1e-9] {
            let t = d.sample_tan2(u);
            let back = d.cdf_tan2(t).expect("closed form");
            assert!((back - u).abs() < 1e-9 * u.max(1e-3), "u = {u}: {back}");
        }
    }
}

/// The same tables through the registered `cook_torrance` model (f0 = 1 makes F ≡ 1 in both
/// Fresnel forms; kd = 0, ks = 1), with the model's own integration lobe.
#[test]
fn cook_torrance_albedo_tables_through_the_model() {
    use brdf::ParamInput;
    let model = brdf::models::find("cook_torrance").expect("cook_torrance is registered");
    for (dist, geom, table) in [
        ("beckmann", "v_cavity", &BECKMANN_V_CAVITY),
        ("beckmann", "smith", &BECKMANN_SMITH),
        ("ggx", "smith", &GGX_SMITH),
    ] {
        check_table(&format!("model {dist} + {geom}"), table, &|r| {
            let p = [
                ("kd", ParamInput::Number(0.0)),
                ("ks", ParamInput::Number(1.0)),
                ("f0", ParamInput::Number(1.0)),
                ("roughness", ParamInput::Number(r)),
                ("distribution", ParamInput::Name(dist.into())),
                ("geometry", ParamInput::Name(geom.into())),
            ];
            brdf::prepare(model, p.iter().map(|(k, v)| (*k, v))).expect("valid")
        });
    }
}

/// The SGD's rings come from its ring map (the interpolated inverse CDF weighted by its own
/// derivative): D cos θh integrates through them to 1 (K normalises D, the model's closed
/// form) within 1e-6 at 128 radial nodes (1.8e-7 measured at α = 0.01, p = 0.78), from the
/// sharpest to the broadest lobes and tails.
#[test]
fn sgd_rings_integrate_d_cos_to_one() {
    use brdf::microfacet::sgd::Sgd;
    for (alpha, p) in [
        (1e-6, 0.0),
        (0.01, 0.78),
        (0.128, 0.78),
        (0.3, 1.5),
        (2.0, 1.99),
        (3.1e-5, 1.776),
    ] {
        let d = Sgd::new(alpha, p);
        let s = projected_area(&d, Rule::new(128, 4));
        assert!(
            (s.value[0] - 1.0).abs() < 1e-6,
            "α {alpha} p {p}: {}",
            s.value[0]
        );
    }
}
