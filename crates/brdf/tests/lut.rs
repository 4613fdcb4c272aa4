//! Lookup tables (`docs/formats.md` §3): the DFG reference table, Kulla–Conty energy
//! compensation, the weak white furnace (Heitz 2014), honest error estimates, and the request
//! path end to end.

use brdf::lut::{
    albedo_average, dfg_point, weak_white_furnace, Dtype, LutKind, LutRequest, Mapping,
    DEFAULT_RULE,
};
use brdf::microfacet::beckmann::Beckmann;
use brdf::microfacet::ggx::Ggx;
use brdf::microfacet::shadowing::smith_correlated;
use brdf::microfacet::{Distribution, HalfVector, SmithLambda};
use brdf::quadrature::{GaussLegendre, Lobe, Rule};
use brdf::{Brdf, Component, Components, ParamInput};
use glam::DVec3;
use std::sync::atomic::AtomicBool;

/// `cook_torrance` with F = 1 and height-correlated Smith G, from the pieces (the model file
/// is tested against the same numbers through the request path once it is registered).
struct SmithF1<D: Distribution + SmithLambda>(D);

impl<D: Distribution + SmithLambda> Brdf for SmithF1<D> {
    fn eval(&self, wi: DVec3, wo: DVec3, components: Components) -> [f64; 3] {
        if !components.has(Component::Specular) {
            return [0.0; 3];
        }
        let hv = HalfVector::new(wi, wo);
        [self.0.d(hv.tan2_theta_h) * smith_correlated(&self.0, wi, wo) / (4.0 * wi.z * wo.z); 3]
    }
    fn reciprocal(&self) -> bool {
        true
    }
    fn integration_lobe(&self, _c: Component, _ch: usize) -> Lobe<'_> {
        Lobe::Microfacet(&self.0)
    }
}

/// `docs/formats.md` §3 reference values (Filament convention: ggx, smith, α = p²), tolerance 2e-4:
/// (p, μ, B, A + B, A).
const REFERENCE: [(f64, f64, f64, f64, f64); 12] = [
    (0.25, 0.1, 0.3916, 0.8968, 0.5051),
    (0.25, 0.5, 0.0326, 0.9883, 0.9557),
    (0.25, 1.0, 0.0000, 0.9957, 0.9957),
    (0.50, 0.1, 0.1397, 0.8916, 0.7519),
    (0.50, 0.5, 0.0223, 0.8573, 0.8349),
    (0.50, 1.0, 0.0000, 0.9158, 0.9158),
    (0.75, 0.1, 0.0526, 0.8484, 0.7958),
    (0.75, 0.5, 0.0085, 0.6632, 0.6547),
    (0.75, 1.0, 0.0000, 0.6269, 0.6268),
    (1.00, 0.1, 0.0239, 0.7602, 0.7363),
    (1.00, 0.5, 0.0030, 0.4507, 0.4477),
    (1.00, 1.0, 0.0000, 0.3069, 0.3068),
];

#[test]
fn dfg_reference_table() {
    let mut worst: f64 = 0.0;
    for (p, mu, b, y, a) in REFERENCE {
        let brdf = SmithF1(Ggx::new(p * p));
        let pt = dfg_point(&brdf, None, mu, 0, DEFAULT_RULE);
        for (got, want, what) in [
            (pt.bias, b, "B"),
            (pt.scale + pt.bias, y, "A+B"),
            (pt.scale, a, "A"),
        ] {
            worst = worst.max((got - want).abs());
            assert!(
                (got - want).abs() < 2e-4,
                "p = {p}, μ = {mu}: {what} = {got} vs {want}"
            );
        }
    }
    println!(
        "DFG reference table: worst deviation {worst:.2e} at the default rule {DEFAULT_RULE:?}"
    );
}

#[test]
fn smooth_limit() {
    // α → 0: E → 1 and B → (1 − μ)⁵.
    let brdf = SmithF1(Ggx::new(1e-4));
    for mu in [0.05, 0.3, 0.7, 1.0] {
        let pt = dfg_point(&brdf, None, mu, 0, DEFAULT_RULE);
        let bias = (1.0f64 - mu).powi(5);
        assert!(
            (pt.scale + pt.bias - 1.0).abs() < 1e-4,
            "μ = {mu}: E = {}",
            pt.scale + pt.bias
        );
        assert!(
            (pt.bias - bias).abs() < 1e-4,
            "μ = {mu}: B = {} vs {bias}",
            pt.bias
        );
    }
}

/// Kulla & Conty 2017: f_ms(μo, μi) = (1 − E(μo))(1 − E(μi))/(π(1 − E_avg)) has albedo
/// 1 − E(μo), so E + E_ms = 1 in a white furnace with F = 1.
#[test]
fn kulla_conty_compensation_closes_the_furnace() {
    for r in [0.3, 0.7, 1.0] {
        let brdf = SmithF1(Ggx::new(r));
        let n = 32;
        let gl = GaussLegendre::get(n);
        let nodes: Vec<(f64, f64)> = gl.on(0.0, 1.0).collect();
        let e: Vec<f64> = nodes
            .iter()
            .map(|(mu, _)| {
                let p = dfg_point(&brdf, None, *mu, 0, DEFAULT_RULE);
                p.scale + p.bias
            })
            .collect();
        let e_avg: f64 = nodes
            .iter()
            .zip(&e)
            .map(|((mu, w), e)| 2.0 * w * mu * e)
            .sum();
        let from_lib = albedo_average(&brdf, 0, DEFAULT_RULE, n).value[0];
        assert!((e_avg - from_lib).abs() < 1e-12, "{e_avg} vs {from_lib}");
        for (k, (_mu_o, _)) in nodes.iter().enumerate() {
            // ∫ f_ms cos θi dωi = 2π ∫ f_ms μi dμi, on the same μ nodes.
            let e_ms: f64 = nodes
                .iter()
                .zip(&e)
                .map(|((mu_i, w), e_i)| {
                    let f_ms = (1.0 - e[k]) * (1.0 - e_i) / (std::f64::consts::PI * (1.0 - e_avg));
                    2.0 * std::f64::consts::PI * w * f_ms * mu_i
                })
                .sum();
            assert!(
                (e[k] + e_ms - 1.0).abs() < 1e-12,
                "r = {r}: E + E_ms = {}",
                e[k] + e_ms
            );
        }
    }
}

/// The furnace value of one distribution as a function of the view direction.
type FurnaceFn = Box<dyn Fn(DVec3) -> f64>;

/// Heitz 2014: ∫ D(h) G1(wo) / (4|cos θo|) dωi = 1 over the whole sphere of wi, for every
/// normalised distribution, at every roughness and view angle of the default 128 × 128 DFG
/// table (texel centres, roughness direct on [0, 1] and perceptual) and at the 32 × 32
/// albedo table's, to 1e-4.
#[test]
fn weak_white_furnace_holds_for_every_table_texel() {
    let rule = Rule::new(48, 24);
    let mut worst: f64 = 0.0;
    let mut worst_at = (0.0, 0.0, "");
    let sizes = [128usize, 32];
    for n in sizes {
        for j in 0..n {
            let r = (j as f64 + 0.5) / n as f64;
            for p in [r, r * r] {
                let p = p.max(1e-4);
                let ds: [(&str, FurnaceFn); 2] = [
                    ("beckmann", {
                        let d = Beckmann::new(p);
                        Box::new(move |wo| weak_white_furnace(&d, &d, wo, rule).value[0])
                    }),
                    ("ggx", {
                        let d = Ggx::new(p);
                        Box::new(move |wo| weak_white_furnace(&d, &d, wo, rule).value[0])
                    }),
                ];
                for i in 0..n {
                    let mu = (i as f64 + 0.5) / n as f64;
                    let wo = brdf::lut::view(mu);
                    for (name, f) in &ds {
                        let v = f(wo);
                        let dev = (v - 1.0).abs();
                        if dev > worst {
                            worst = dev;
                            worst_at = (p, mu, name);
                        }
                    }
                }
            }
        }
    }
    println!("weak white furnace: worst |value − 1| = {worst:.2e} at {worst_at:?}");
    assert!(worst < 1e-4, "{worst} at {worst_at:?}");
}

/// The error estimate (rule against half the nodes) bounds the error against a rule four times
/// finer in each dimension, for rules of at least 32 × 16 nodes (at 16 × 8 it is a rough guide
/// only: 4 of 414 values exceeded it, by up to 2.8×).
#[test]
fn error_estimates_are_honest() {
    let mut ratios = Vec::new();
    let mut violations = Vec::new();
    for (name, make) in [
        (
            "ggx",
            Box::new(|r: f64| Box::new(SmithF1(Ggx::new(r))) as Box<dyn Brdf>)
                as Box<dyn Fn(f64) -> Box<dyn Brdf>>,
        ),
        (
            "beckmann",
            Box::new(|r: f64| Box::new(SmithF1(Beckmann::new(r))) as Box<dyn Brdf>),
        ),
    ] {
        for r in [1e-3, 0.02, 0.1, 0.3, 0.6, 1.0] {
            let b = make(r);
            for mu in [1e-3, 0.02, 0.1, 0.3, 0.6, 0.9, 1.0] {
                for rule in [Rule::new(32, 16), DEFAULT_RULE, Rule::new(128, 64)] {
                    let fine = Rule::new(rule.radial * 4, rule.azimuthal * 4);
                    let p = dfg_point(b.as_ref(), None, mu, 0, rule);
                    let q = dfg_point(b.as_ref(), None, mu, 0, fine);
                    for (est, got, truth) in [
                        (p.scale_error, p.scale, q.scale),
                        (p.bias_error, p.bias, q.bias),
                    ] {
                        let err = (got - truth).abs();
                        if err > 1e-14 {
                            ratios.push(est / err);
                        }
                        // 1e-9: below the f32 resolution of the stored values.
                        if err > est + 1e-9 {
                            violations.push(format!(
                                "{name} r={r} μ={mu} {rule:?}: error {err:.2e} > estimate {est:.2e}"
                            ));
                        }
                    }
                }
            }
        }
    }
    ratios.sort_by(|a, b| a.total_cmp(b));
    println!(
        "estimate/error over {} values: min {:.2}, median {:.2}, max {:.2e}",
        ratios.len(),
        ratios.first().copied().unwrap_or(f64::NAN),
        ratios.get(ratios.len() / 2).copied().unwrap_or(f64::NAN),
        ratios.last().copied().unwrap_or(f64::NAN)
    );
    assert!(violations.is_empty(), "\n{}", violations.join("\n"));
}

fn request(json_like: LutRequest) -> brdf::lut::LutTable {
    let job = json_like.validate().unwrap_or_else(|e| panic!("{e:?}"));
    job.run(&AtomicBool::new(false)).expect("runs")
}

fn base(kind: LutKind, model: &str) -> LutRequest {
    LutRequest {
        kind,
        model: model.to_string(),
        params: Default::default(),
        size: Some(vec![8, 6]),
        layout: Default::default(),
        diffuse: false,
        texel: Default::default(),
        roughness: Default::default(),
        channel: None,
        dtype: Dtype::F32,
        accuracy: None,
        mu_nodes: None,
        rows: None,
    }
}

#[test]
fn guo_retro_tables_through_the_request() {
    let mut req = base(LutKind::Dfg, "guo_retro");
    req.diffuse = true;
    // One fixed rule for every table below, so that they are sums of the same integrals (a
    // tolerance lets each texel pick its rule for the channels it stores).
    req.accuracy = nodes(Rule::new(32, 16));
    let t = request(req.clone());
    assert_eq!(t.shape, vec![6, 8, 3]);
    assert_eq!(t.channels, vec!["scale", "bias", "diffuse"]);
    assert_eq!(t.values.len(), 6 * 8 * 3);
    assert!(t.values.iter().all(|v| v.is_finite() && *v >= 0.0));
    // Deterministic.
    assert_eq!(request(req.clone()).values, t.values);
    // Roughness rows clamped into alpha's range [1e-3, 1].
    let rows = t
        .axes
        .last()
        .and_then(|a| a.values.clone())
        .expect("row values");
    assert!(rows.iter().all(|p| (1e-3..=1.0).contains(p)), "{rows:?}");
    // The albedo table is A + B of the DFG table.
    let mut alb = base(LutKind::Albedo, "guo_retro");
    alb.size = Some(vec![8, 6]);
    alb.accuracy = req.accuracy.clone();
    let e = request(alb);
    for k in 0..48 {
        let sum = t.values[3 * k] + t.values[3 * k + 1];
        assert!(
            (e.values[k] - sum).abs() < 1e-6,
            "{k}: {} vs {sum}",
            e.values[k]
        );
    }
    // filament_multiscatter: [B, A + B].
    let mut fm = req.clone();
    fm.layout = brdf::lut::Layout::FilamentMultiscatter;
    let f = request(fm);
    for k in 0..48 {
        assert_eq!(f.values[3 * k], t.values[3 * k + 1]);
        assert!((f.values[3 * k + 1] - (t.values[3 * k] + t.values[3 * k + 1])).abs() < 1e-6);
    }
    // E_avg, 1-D.
    let mut avg = base(LutKind::AlbedoAverage, "guo_retro");
    avg.size = Some(vec![6]);
    let a = request(avg);
    assert_eq!(a.shape, vec![6]);
    assert!(
        a.values.iter().all(|v| *v > 0.0 && *v <= 1.0 + 1e-4),
        "{:?}",
        a.values
    );
}

#[test]
fn requests_are_validated_with_pointers() {
    let mut req = base(LutKind::Dfg, "lambert");
    req.size = Some(vec![0, 2000]);
    req.channel = Some("x".into());
    let errs = req.validate().err().expect("refused");
    let pointers: Vec<&str> = errs.iter().map(|e| e.pointer.as_str()).collect();
    for p in ["/model", "/size/0", "/size/1", "/channel"] {
        assert!(pointers.contains(&p), "{pointers:?}");
    }
    let mut req = base(LutKind::Dfg, "guo_retro");
    req.params.insert("alpha".into(), ParamInput::Number(5.0));
    req.roughness.mapping = Some(Mapping::Log);
    req.roughness.range = Some([0.0, 1.0]);
    let errs = req.validate().err().expect("refused");
    let pointers: Vec<&str> = errs.iter().map(|e| e.pointer.as_str()).collect();
    assert!(pointers.contains(&"/params/alpha"), "{pointers:?}");
    let mut req = base(LutKind::Dfg, "nope");
    req.size = None;
    let errs = req.validate().err().expect("refused");
    assert_eq!(errs[0].pointer, "/model");
}

/// The reference table through the request path and the `cook_torrance` model: `node` texels
/// with W = 11 hit μ = 0.1, 0.5, 1 and H = 5 rows with `perceptual` hit p = 0.25 … 1.
#[test]
fn cook_torrance_reference_through_the_request() {
    let mut req = base(LutKind::Dfg, "cook_torrance");
    req.size = Some(vec![11, 5]);
    req.texel = brdf::lut::Texel::Node;
    req.roughness.mapping = Some(Mapping::Perceptual);
    req.params
        .insert("distribution".into(), ParamInput::Name("ggx".into()));
    req.params
        .insert("geometry".into(), ParamInput::Name("smith".into()));
    let t = request(req);
    for (p, mu, b, _y, a) in REFERENCE {
        let j = (p * 4.0_f64).round() as usize;
        let i = (mu * 10.0_f64).round() as usize;
        let at = (j * 11 + i) * 2;
        let (got_a, got_b) = (t.values[at] as f64, t.values[at + 1] as f64);
        assert!(
            (got_a - a).abs() < 2e-4 && (got_b - b).abs() < 2e-4,
            "p = {p}, μ = {mu}: ({got_a}, {got_b}) vs ({a}, {b})"
        );
    }
    println!("cook_torrance DFG: estimated max error {:.2e}", t.max_error);
}

/// The unit-Fresnel specular terms the LUT builds for `low_microfacet` and `guo_retro` are the
/// models' own specular terms divided by their Fresnel factor.
#[test]
fn unit_fresnel_terms_match_the_models() {
    use brdf::microfacet::fresnel::Dielectric;
    let spec = Components::of(&[Component::Specular]);
    for (model, eta) in [("low_microfacet", 1.40044), ("guo_retro", 1.56)] {
        let mut errors = Vec::new();
        let r = brdf::request::resolve_model(model, &Default::default(), None, &mut errors)
            .expect("registered");
        let unit = brdf::lut::unit_fresnel_specular(&r, &r.params).expect("LUT model");
        let fresnel = Dielectric::from_eta(eta);
        for k in 0..200 {
            let a = brdf::geometry::from_angles(0.007 * k as f64 % 1.5, 0.37 * k as f64);
            let b = brdf::geometry::from_angles(0.013 * k as f64 % 1.5, 1.9 + 0.11 * k as f64);
            let m = brdf::eval_pair(r.brdf.as_ref(), a, b, spec);
            let u = brdf::eval_pair(unit.as_ref(), a, b, spec);
            let c = HalfVector::new(a, b).cos_theta_d;
            for ch in 0..3 {
                let want = u[ch] * fresnel.eval(c);
                assert!(
                    (m[ch] - want).abs() <= 1e-12 * m[ch].abs().max(1e-300),
                    "{model}: {} vs {want}",
                    m[ch]
                );
            }
        }
    }
}

/// Every LUT model and kind runs through the request at a small size: finite, ≥ 0.
#[test]
fn every_lut_model_and_kind_runs() {
    for model in brdf::lut::lut_models() {
        for kind in [LutKind::Dfg, LutKind::Albedo, LutKind::AlbedoAverage] {
            let mut req = base(kind, model);
            req.size = Some(if kind == LutKind::AlbedoAverage {
                vec![4]
            } else {
                vec![5, 4]
            });
            req.mu_nodes = (kind == LutKind::AlbedoAverage).then_some(8);
            req.diffuse = kind == LutKind::Dfg;
            req.accuracy = Some(brdf::albedo::AccuracyInput {
                nodes: Some(32),
                azimuthal_nodes: None,
                tolerance: None,
            });
            let t = request(req);
            assert!(
                t.values.iter().all(|v| v.is_finite() && *v >= 0.0),
                "{model} {kind:?}: {:?}",
                t.values
            );
            assert!(t.check_dtype().is_ok());
        }
    }
}

/// Smith Λ of the SGD from its exact G1 (`docs/models/bagher_sgd.md`): Λ = M(μ)/μ, μ = cot θ.
struct SgdLambda(brdf::microfacet::sgd_smith::SgdSmith);

impl SmithLambda for SgdLambda {
    fn lambda(&self, tan2: f64) -> f64 {
        if tan2 <= 0.0 {
            return 0.0;
        }
        let g1 = self.0.g1_mu(1.0 / tan2.sqrt());
        1.0 / g1 - 1.0
    }
}

/// The weak white furnace for the SGD, at every roughness and view angle of a 32 × 32 table
/// (α direct on [0, 1], texel centres) for tail exponents p = 0, 0.78, 1.5, 1.99.
#[test]
fn weak_white_furnace_sgd() {
    use brdf::microfacet::sgd::Sgd;
    use brdf::microfacet::sgd_smith::SgdSmith;
    let rule = Rule::new(48, 24);
    let mut worst: f64 = 0.0;
    let mut at = (0.0, 0.0, 0.0);
    for p in [0.0, 0.781093, 1.5, 1.99] {
        for j in 0..32 {
            let alpha = ((j as f64 + 0.5) / 32.0).max(1e-6);
            let d = Sgd::new(alpha, p);
            let lambda = SgdLambda(SgdSmith::new(&d));
            for i in 0..32 {
                let mu = (i as f64 + 0.5) / 32.0;
                let v = weak_white_furnace(&d, &lambda, brdf::lut::view(mu), rule).value[0];
                if (v - 1.0).abs() > worst {
                    worst = (v - 1.0).abs();
                    at = (p, alpha, mu);
                }
            }
        }
    }
    println!("SGD weak white furnace: worst |value − 1| = {worst:.2e} at (p, α, μ) = {at:?}");
    assert!(worst < 1e-4, "{worst} at {at:?}");
}

/// The rule ladder of `fixed` nodes: the honesty and tightness test's rules, coarse to fine.
const HONESTY_RULES: [Rule; 4] = [
    Rule::new(8, 4),
    Rule::new(16, 8),
    Rule::new(32, 16),
    Rule::new(64, 32),
];

fn nodes(rule: Rule) -> Option<brdf::albedo::AccuracyInput> {
    Some(brdf::albedo::AccuracyInput {
        nodes: Some(rule.radial as u64),
        azimuthal_nodes: Some(rule.azimuthal as u64),
        tolerance: None,
    })
}

/// A DFG table of `size` (with the diffuse channel where the model has one) of every LUT
/// model at its defaults, and the Filament GGX variant.
fn honesty_cases(size: [u64; 2]) -> Vec<(String, LutRequest)> {
    let mut cases = Vec::new();
    for model in brdf::lut::lut_models() {
        let mut req = base(LutKind::Dfg, model);
        req.size = Some(size.to_vec());
        req.diffuse = true;
        cases.push((model.to_string(), req));
    }
    let mut ggx = base(LutKind::Dfg, "cook_torrance");
    ggx.size = Some(size.to_vec());
    ggx.roughness.mapping = Some(Mapping::Perceptual);
    ggx.params
        .insert("distribution".into(), ParamInput::Name("ggx".into()));
    ggx.params
        .insert("geometry".into(), ParamInput::Name("smith".into()));
    cases.push(("cook_torrance ggx smith perceptual".into(), ggx));
    let mut alb = base(LutKind::Albedo, "bagher_sgd");
    alb.size = Some(size.to_vec());
    alb.params
        .insert("shadowing".into(), ParamInput::Name("smith".into()));
    cases.push(("bagher_sgd smith albedo".into(), alb));
    cases
}

/// Every row of every case at every accuracy: whether the row's estimate is at least its true
/// error (against a rule four times finer in each dimension than the row's largest) and
/// within 10× of it wherever that exceeds 1e-9, and (default tolerance, `None`) whether it
/// kept to its work budget; prints the spread of estimate/true and panics with the rows that
/// fail. Values compared in f64 before storage rounding.
fn assert_row_estimates_honest(
    cases: &[(String, LutRequest)],
    accuracies: &[(Option<Rule>, Dtype)],
) {
    let cancel = AtomicBool::new(false);
    let mut violations = Vec::new();
    let mut ratios = Vec::new();
    for (name, req) in cases {
        for &(rule, dtype) in accuracies {
            let mut at = req.clone();
            at.accuracy = rule.and_then(nodes);
            at.dtype = dtype;
            let job = at.validate().expect("valid");
            for j in 0..job.height {
                let (v, info) = job.row(j, &cancel).expect("runs");
                // A default tolerance's row spends at most its budget per texel (the checked
                // texels' ladders, their second pass and the unchecked texels together).
                let budget = job.width as u64 * brdf::lut::texel::DEFAULT_TEXEL_BUDGET;
                if rule.is_none() && info.evaluations > budget {
                    violations.push(format!(
                        "{name} {dtype:?} row {j}: {} evaluations, budget {budget}",
                        info.evaluations
                    ));
                }
                let finer = Rule::new(info.rule.radial * 4, info.rule.azimuthal * 4);
                let t = job.row_with_rule(j, finer, &cancel).expect("runs");
                let err = v
                    .iter()
                    .zip(&t)
                    .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
                let est = info.max_error;
                let label = format!("{name} {dtype:?} {:?} row {j}", rule.unwrap_or(info.rule));
                if err > 1e-9 {
                    ratios.push((est / err, label.clone()));
                }
                if est < err || (err > 1e-9 && est > 10.0 * err) {
                    violations.push(format!(
                        "{label} (p = {:.4}): estimate {est:.3e}, true {err:.3e}",
                        info.param_value
                    ));
                }
            }
        }
    }
    ratios.sort_by(|a, b| a.0.total_cmp(&b.0));
    if let (Some(lo), Some(hi)) = (ratios.first(), ratios.last()) {
        println!(
            "estimate/true over {} rows: min {:.2} ({}), median {:.2}, max {:.2} ({})",
            ratios.len(),
            lo.0,
            lo.1,
            ratios[ratios.len() / 2].0,
            hi.0,
            hi.1
        );
    }
    assert!(violations.is_empty(), "\n{}", violations.join("\n"));
}

/// [`HONESTY_RULES`] as fixed `nodes` of f32 tables.
fn fixed_honesty_rules() -> Vec<(Option<Rule>, Dtype)> {
    HONESTY_RULES
        .iter()
        .map(|&r| (Some(r), Dtype::F32))
        .collect()
}

/// Issue 13: the per-row error estimate is never below the true error (against a rule four
/// times finer in each dimension) and within 10× of it wherever the true error exceeds 1e-9,
/// on every LUT model, at rules from coarse (8 × 4) to fine (64 × 32), on small tables (every
/// texel checked).
#[test]
fn row_error_estimates_are_honest_and_tight() {
    assert_row_estimates_honest(&honesty_cases([8, 4]), &fixed_honesty_rules());
}

/// The same on full-width rows (128 texels), where only some texels check their rules and the
/// others take the row's widest or, for a smooth microfacet lobe, that of their nearest
/// checked texels (`lut::texel::CHECKS_PER_ROW`): at fixed rules on two rows, and at the
/// default tolerances of f32 (1e-5, f64 evaluation) and f16 (2.4e-4, the `fast` evaluation)
/// on eight (where texels pick different rules; at a texel's two neighbours' rules instead
/// of the widest, with checks 1/32 apart in μ only, `cook_torrance` GGX rows near roughness
/// 0.7 were 13× over their estimates near μ = 1).
#[test]
fn row_error_estimates_hold_where_texels_share_checks() {
    assert_row_estimates_honest(&honesty_cases([128, 2]), &fixed_honesty_rules());
    let defaults = [(None, Dtype::F32), (None, Dtype::F16)];
    assert_row_estimates_honest(&honesty_cases([128, 8]), &defaults);
}

/// Tiles (issue 13): bands of rows, concatenated, are the whole table's values byte for byte,
/// for a tolerance (rules picked per row) and for fixed nodes, and every band reports its own
/// rows' metadata.
#[test]
fn row_bands_concatenate_to_the_whole_table() {
    for (model, kind, accuracy) in [
        ("cook_torrance", LutKind::Dfg, None),
        ("low_microfacet", LutKind::Albedo, nodes(Rule::new(16, 8))),
        ("guo_retro", LutKind::AlbedoAverage, None),
    ] {
        let mut req = base(kind, model);
        req.size = Some(if kind == LutKind::AlbedoAverage {
            vec![7]
        } else {
            vec![6, 7]
        });
        req.dtype = Dtype::F16;
        req.accuracy = accuracy;
        let whole = request(req.clone());
        let mut joined = Vec::new();
        let mut infos = Vec::new();
        for (start, stop) in [(0, 2), (2, 3), (3, 7)] {
            let mut band = req.clone();
            band.rows = Some(brdf::lut::RowRange { start, stop });
            let t = request(band);
            assert_eq!(t.rows, [start as usize, stop as usize]);
            assert_eq!(t.shape[0], (stop - start) as usize, "{model}");
            joined.extend_from_slice(&t.values);
            infos.extend(t.row_info);
        }
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<u32>>();
        assert_eq!(bits(&joined), bits(&whole.values), "{model} {kind:?}");
        assert_eq!(infos, whole.row_info, "{model} {kind:?}");
    }
    // A band outside the table, or empty, is refused with a pointer.
    let mut req = base(LutKind::Dfg, "cook_torrance");
    req.rows = Some(brdf::lut::RowRange { start: 0, stop: 7 });
    let errs = req.validate().err().expect("refused");
    assert_eq!(errs[0].pointer, "/rows/stop");
    req.rows = Some(brdf::lut::RowRange { start: 3, stop: 3 });
    let errs = req.validate().err().expect("refused");
    assert_eq!(errs[0].pointer, "/rows/start");
}

/// Issue 13: a default request (no `accuracy`) gets the tolerance of its dtype (f16: 2.4e-4,
/// f32: 1e-5) and values that agree with the fine-rule table within it, for every LUT model
/// (fine rule 256 × 128, or four times the row's largest rule in each dimension where that is
/// more), except some `low_microfacet` and V-cavity rows at f32 within the default's work
/// budget, which report that they did not converge (and whose estimates must still hold);
/// every row
/// reports its rule and estimate, and the estimate meets the tolerance.
#[test]
fn default_tables_agree_with_the_fine_rule_within_their_tolerance() {
    let cancel = AtomicBool::new(false);
    for model in brdf::lut::lut_models() {
        for (dtype, tolerance) in [(Dtype::F16, 2.4e-4), (Dtype::F32, 1e-5)] {
            let mut req = base(LutKind::Dfg, model);
            req.size = Some(vec![6, 4]);
            req.diffuse = true;
            req.dtype = dtype;
            req.accuracy = None;
            let job = req.validate().expect("valid");
            let t = job.run(&cancel).expect("runs");
            assert_eq!(t.tolerance, Some(tolerance));
            assert!(t.tolerance_scaled);
            assert_eq!(t.row_info.len(), 4);
            let mut worst: f64 = 0.0;
            for info in &t.row_info {
                // The fine rule: 256 × 128, or four times the row's rule in a dimension where
                // it used more (`low_microfacet`'s broadest lobes, b ≈ 40, need 512 × 256).
                let fine_rule = Rule::new(
                    (info.rule.radial * 4).max(256),
                    (info.rule.azimuthal * 4).max(128),
                );
                let fine = job
                    .row_with_rule(info.row, fine_rule, &cancel)
                    .expect("runs");
                let got = &t.values[info.row * 18..(info.row + 1) * 18];
                // The default tolerance scales with values above 1 (as the dtype's step does),
                // per texel and lobe: [A, B] in units of max(1, |A|, |B|), E_d of max(1, |E_d|).
                let mut row_worst: f64 = 0.0;
                let mut row_worst_absolute: f64 = 0.0;
                let mut row_scale: f64 = 1.0;
                for (a, b) in got.chunks(3).zip(fine.chunks(3)) {
                    let spec_scale = b[0].abs().max(b[1].abs()).max(1.0);
                    for c in 0..3 {
                        let d = (a[c] as f64 - b[c]).abs();
                        let scale = if c < 2 {
                            spec_scale
                        } else {
                            b[2].abs().max(1.0)
                        };
                        row_worst = row_worst.max(d / scale);
                        row_worst_absolute = row_worst_absolute.max(d);
                        row_scale = row_scale.max(scale);
                    }
                }
                println!(
                    "  row {} (p = {:.4e}): rule {:?}, estimate {:.2e}, deviation {row_worst:.2e}",
                    info.row, info.param_value, info.rule, info.max_error
                );
                if info.converged {
                    assert!(info.max_error <= tolerance * row_scale, "{model}: {info:?}");
                    worst = worst.max(row_worst);
                } else {
                    // Known limit: at the f32 tolerance the V-cavity models, `low_microfacet`
                    // and `cook_torrance` (with its diffuse lobe sharing the budget), may need
                    // more than the default's work budget (`lut::texel::DEFAULT_TEXEL_BUDGET`)
                    // on some rows, and say so; their estimate must still hold. At f16 both
                    // converge since their kinks are cut (`docs/formats.md` §4).
                    assert!(
                        dtype == Dtype::F32
                            && (model == "low_microfacet" || model == "cook_torrance"),
                        "{model} {dtype:?}: {info:?}"
                    );
                    assert!(!t.converged);
                    assert!(
                        row_worst_absolute <= info.max_error + 1e-7,
                        "{model}: {info:?}"
                    );
                }
            }
            // f32 storage adds its rounding (below 6e-8 for these values).
            println!("{model} {dtype:?}: worst deviation from the fine rule {worst:.2e}");
            assert!(worst <= tolerance + 1e-7, "{model} {dtype:?}: {worst:.3e}");
        }
    }
}

/// `low_microfacet`'s roughness axis is `b` on a log scale by default (`docs/formats.md`): row 0
/// of 128 rows at b = 10·(1e6)^(1/256), not at b ≈ 39,000 as the linear axis put it.
#[test]
fn low_microfacet_b_axis_is_log_by_default() {
    let mut req = base(LutKind::Dfg, "low_microfacet");
    req.size = Some(vec![1, 128]);
    let job = req.validate().expect("valid");
    assert_eq!(job.mapping, Mapping::Log);
    assert_eq!(job.param, "b");
    // Independent: 10 · (1e7/10)^(0.5/128).
    let want = 10.0 * 1e6f64.powf(0.5 / 128.0);
    assert!((job.row_parameter(0) - want).abs() < 1e-9 * want);
    assert!((job.row_parameter(127) - 10.0 * 1e6f64.powf(127.5 / 128.0)).abs() < 1e-3);
    // An explicit mapping still wins.
    req.roughness.mapping = Some(Mapping::Direct);
    let job = req.validate().expect("valid");
    assert!((job.row_parameter(0) - (10.0 + (1e7 - 10.0) * 0.5 / 128.0)).abs() < 1e-6);
}

/// Cancellation stops a large table promptly: a flag raised while rows are being computed
/// ends the run with `Cancelled` within a fraction of a second (polled once per ring).
#[test]
fn cancelled_tables_stop_promptly() {
    use std::sync::atomic::Ordering;
    use std::time::{Duration, Instant};
    let mut req = base(LutKind::Dfg, "bagher_sgd");
    req.size = Some(vec![2, 2]);
    req.params
        .insert("shadowing".into(), ParamInput::Name("smith".into()));
    // One texel per row at 4096 x 2048 nodes: tens of seconds of work per texel.
    req.accuracy = nodes(Rule::new(4096, 2048));
    let job = req.validate().expect("valid");
    let cancel = AtomicBool::new(false);
    let stopped = std::thread::scope(|s| {
        let h = s.spawn(|| {
            let r = job.run(&cancel);
            (r.map(|_| ()), Instant::now())
        });
        std::thread::sleep(Duration::from_millis(300));
        let raised = Instant::now();
        cancel.store(true, Ordering::Relaxed);
        let (result, ended) = h.join().expect("no panic");
        (result, ended.duration_since(raised))
    });
    assert_eq!(stopped.0, Err(brdf::lut::LutError::Cancelled));
    println!("stopped {:?} after the flag", stopped.1);
    // Generous for a loaded test machine (measured alone: about 120 ms, most of it placing the
    // 4096 rings of this rule before the first poll); between polls there is one ring (at most
    // 2048 evaluations, about a millisecond here).
    assert!(stopped.1 < Duration::from_millis(1000), "{:?}", stopped.1);
}

/// `max_cost()` counts every texel at its rule and its two check rules (twice the radial,
/// twice the azimuthal nodes), each at its bound of rings (`quadrature::max_rings`) times its
/// azimuthal nodes, and weights the count by the model's cost per evaluation: 1 for
/// `cook_torrance` at its defaults (the unit), 7.8 for `bagher_sgd` with exact Smith G1
/// (`examples/eval_cost.rs`).
#[test]
fn max_cost_weights_evaluations_by_the_model() {
    let mut ct = base(LutKind::Dfg, "cook_torrance");
    ct.size = Some(vec![4, 3]);
    ct.accuracy = nodes(Rule::new(16, 8));
    // The ring bound max(n + 15 + 15·⌊n/3⌋, n + 33, 66): 106 rings for n = 16, 197 for
    // n = 32; 12 texels × (106·8 + 197·8 + 106·16) evaluations.
    let count = 12.0 * (106.0 * 8.0 + 197.0 * 8.0 + 106.0 * 16.0);
    assert_eq!(ct.validate().expect("valid").max_cost(), count);
    let mut sgd = ct.clone();
    sgd.model = "bagher_sgd".into();
    sgd.params
        .insert("shadowing".into(), ParamInput::Name("smith".into()));
    let cost = sgd.validate().expect("valid").max_cost();
    assert!((cost - 7.8 * count).abs() < 1e-9 * cost, "{cost}");
    // A band costs its rows only.
    let mut band = ct.clone();
    band.rows = Some(brdf::lut::RowRange { start: 1, stop: 2 });
    assert_eq!(band.validate().expect("valid").max_cost(), count / 3.0);
    // The diffuse channel is a second lobe per texel.
    let mut with_diffuse = ct.clone();
    with_diffuse.diffuse = true;
    assert_eq!(
        with_diffuse.validate().expect("valid").max_cost(),
        2.0 * count
    );
}

/// The work bound of a default table stays under the server's default limit (6e9
/// evaluations), so default requests are admitted.
#[test]
fn default_requests_fit_the_default_work_limit() {
    for model in brdf::lut::lut_models() {
        let mut req = base(LutKind::Dfg, model);
        req.size = None;
        req.diffuse = true;
        assert!(
            req.max_work() <= 6_000_000_000,
            "{model}: {}",
            req.max_work()
        );
    }
}

/// A row under a tolerance it cannot meet within its budget spends at most that budget per
/// texel, the unchecked texels (which take the row's widest rule, `lut::texel::CHECKS_PER_ROW`)
/// included. V-cavity `cook_torrance` at 1e-8 with 6,000 evaluations per texel: every checked
/// texel fails its first pass, so the second pass runs. Measured: 242,000 of 768,000; with the
/// second pass handed the whole remainder per texel instead of a share, 3.3 million (the test
/// fails). Counting the unchecked texels as nothing instead of 0.6 of a share spends 617,000,
/// still within: the ladder's step bounds are loose, so this does not test that constant.
#[test]
fn a_row_keeps_to_its_budget_with_unchecked_texels() {
    use brdf::lut::texel::{row_lobes, Integrand, LobeEval, Plan};
    let cancel = AtomicBool::new(false);
    let mut errors = Vec::new();
    let r = brdf::request::resolve_model("cook_torrance", &Default::default(), None, &mut errors)
        .expect("registered");
    let mut params = r.params.clone();
    params.set("roughness", brdf::ParamValue::Scalar(0.535));
    let unit = brdf::lut::unit_fresnel_specular(&r, &params).expect("LUT model");
    let eval = LobeEval::new(
        unit.as_ref(),
        Component::Specular,
        0,
        Integrand::SplitFresnel,
        false,
    );
    let stored = |ab: [f64; 2]| ab;
    let wos: Vec<DVec3> = (0..128)
        .map(|i| brdf::lut::view((i as f64 + 0.5) / 128.0))
        .collect();
    let budget = 6_000;
    let plan = Plan {
        start: Rule::new(16, 8),
        tolerance: Some(1e-8),
        budget,
        scaled: false,
    };
    let row = row_lobes(&[(&eval, &stored)], &wos, plan, &cancel).expect("runs");
    let spent: u64 = row[0].iter().map(|t| t.evaluations).sum();
    let failed = row[0].iter().filter(|t| !t.converged).count();
    println!(
        "spent {spent} of {} ({failed} texels not converged)",
        128 * budget
    );
    assert!(
        failed > 0,
        "the tolerance must be out of reach for this test to mean anything"
    );
    assert!(spent <= 128 * budget, "{spent} > {}", 128 * budget);
}

/// V-cavity texels picked by a tolerance, grazing views included (issue 13: the kinks of its
/// min() are cut on every ring of h): converged, and within their estimate of an independent
/// reference, a midpoint rule over the light direction in (s, φi) with cos θi = s² (dense next
/// to the horizon, where a grazing view's lobe lies), which knows nothing of half vectors,
/// kinks or panels. Its own error is taken as the change from half its nodes (the midpoint
/// rule's error falls as h², so that change is about three times its error).
#[test]
fn v_cavity_texels_meet_their_tolerance_against_a_direct_rule() {
    use brdf::lut::texel::{texel_lobe, Integrand, LobeEval, Plan};
    let cancel = AtomicBool::new(false);
    let spec = Components::of(&[Component::Specular]);
    let mut errors = Vec::new();
    let r = brdf::request::resolve_model("cook_torrance", &Default::default(), None, &mut errors)
        .expect("registered");
    let direct = |unit: &dyn Brdf, wo: DVec3, n: usize| -> [f64; 2] {
        let mut sum = [0.0f64; 2];
        for i in 0..n {
            let s = (i as f64 + 0.5) / n as f64;
            let cos_i = s * s;
            let sin_i = (1.0 - cos_i * cos_i).sqrt();
            for k in 0..n {
                // φi on [0, π], doubled (wo in the x–z plane).
                let phi = std::f64::consts::PI * (k as f64 + 0.5) / n as f64;
                let wi = DVec3::new(sin_i * phi.cos(), sin_i * phi.sin(), cos_i);
                let f = brdf::eval_pair(unit, wi, wo, spec)[0];
                let c = (0.5 * (wi + wo).length()).min(1.0);
                let fc = (1.0 - c).powi(5);
                // cos θi dω = cos θi · d(cos θi) dφ = s² · 2s ds dφ.
                let w = cos_i * 2.0 * s * 2.0 * std::f64::consts::PI / (n * n) as f64;
                sum[0] += f * (1.0 - fc) * w;
                sum[1] += f * fc * w;
            }
        }
        sum
    };
    for roughness in [0.3, 0.535, 0.9] {
        let mut params = r.params.clone();
        params.set("roughness", brdf::ParamValue::Scalar(roughness));
        let unit = brdf::lut::unit_fresnel_specular(&r, &params).expect("LUT model");
        for mu in [0.0039, 0.0117, 0.2, 0.7] {
            let wo = brdf::lut::view(mu);
            let eval = LobeEval::new(
                unit.as_ref(),
                Component::Specular,
                0,
                Integrand::SplitFresnel,
                false,
            );
            let plan = Plan {
                start: Rule::new(16, 8),
                tolerance: Some(1e-5),
                budget: 360_000,
                scaled: false,
            };
            let t = texel_lobe(&eval, wo, plan, &|ab| ab, &cancel).expect("runs");
            let (coarse, want) = (
                direct(unit.as_ref(), wo, 1200),
                direct(unit.as_ref(), wo, 2400),
            );
            let reference_error = (0..2).fold(0.0f64, |m, c| m.max((want[c] - coarse[c]).abs()));
            let err = (0..2).fold(0.0f64, |m, c| m.max((t.value[c] - want[c]).abs()));
            println!(
                "r {roughness} μ {mu}: {:?} error {err:.2e}, estimate {:.2e}, reference ±{reference_error:.1e}",
                t.rule, t.error
            );
            assert!(
                t.converged,
                "r {roughness} μ {mu}: not converged ({:?})",
                t.rule
            );
            assert!(t.error <= 1e-5);
            assert!(
                err <= t.error + reference_error,
                "r {roughness} μ {mu}: {:?} error {err:.2e} against estimate {:.2e} (reference ±{reference_error:.1e})",
                t.rule,
                t.error
            );
        }
    }
}
