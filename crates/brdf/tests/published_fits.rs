//! Every published fit in `data/` evaluated on a dense grid: finite and ≥ 0 everywhere
//! (`docs/models/README.md` §5, test 7). The 300 SGD channel fits of Bagher et al. 2012 (as
//! `bagher_sgd`, `shadowing = fitted`, one material = its R, G, B rows) and the 200 Löw et al.
//! 2012 fits (`low_smooth`, `low_microfacet`).

use brdf::geometry::from_angles;
use brdf::{eval_pair, Brdf, Components, ParamInput};
use glam::DVec3;
use std::f64::consts::PI;

const SGD: &str = include_str!("../data/bagher2012_merl_sgd_fits.csv");
const LOW: &str = include_str!("../data/low2012_merl_fits.csv");

/// An isotropic grid θi × θo × φd (θ up to 89.9999°, which the cosine floor meets), plus the
/// mirror and retro configurations at every θ.
fn grid() -> Vec<(DVec3, DVec3)> {
    let mut thetas: Vec<f64> = (0..20).map(|k| k as f64 * 4.5).collect();
    thetas.extend([89.0, 89.9, 89.9999]);
    let thetas: Vec<f64> = thetas.iter().map(|t| t.to_radians()).collect();
    let phis: Vec<f64> = (0..19).map(|k| k as f64 * PI / 18.0).collect();
    let mut pairs = Vec::new();
    for &ti in &thetas {
        let wi = from_angles(ti, 0.0);
        for &to in &thetas {
            for &p in &phis {
                pairs.push((wi, from_angles(to, p)));
            }
        }
        pairs.push((wi, DVec3::new(-wi.x, -wi.y, wi.z)));
        pairs.push((wi, wi));
    }
    pairs
}

fn check(label: &str, brdf: &dyn Brdf, pairs: &[(DVec3, DVec3)], comps: Components) -> f64 {
    let mut max: f64 = 0.0;
    for (wi, wo) in pairs {
        let f = eval_pair(brdf, *wi, *wo, comps);
        for v in f {
            assert!(v.is_finite() && v >= 0.0, "{label}: f({wi}, {wo}) = {f:?}");
            max = max.max(v);
        }
    }
    if let Some(fast) = brdf.fast() {
        let (wi, wo): (Vec<DVec3>, Vec<DVec3>) = pairs
            .iter()
            .filter_map(|(a, b)| brdf::evaluate::above_horizon(*a, *b))
            .unzip();
        let mut out = vec![[0.0f32; 3]; wi.len()];
        fast.eval_batch_f32(&wi, &wo, comps, &mut out);
        for (k, o) in out.iter().enumerate() {
            for v in o {
                assert!(
                    v.is_finite() && *v >= 0.0,
                    "{label} fast: f({}, {}) = {o:?}",
                    wi[k],
                    wo[k]
                );
            }
        }
    }
    max
}

fn prepare(model: &str, params: &[(String, ParamInput)]) -> Box<dyn Brdf> {
    let m = brdf::models::find(model)
        .unwrap_or_else(|| panic!("model `{model}` is not registered in brdf::models::MODELS"));
    brdf::prepare(m, params.iter().map(|(k, v)| (k.as_str(), v)))
        .unwrap_or_else(|e| panic!("{model}: published fit refused: {e:?}"))
}

#[test]
fn bagher_sgd_published_fits_are_finite_and_nonnegative() {
    let mut lines = SGD.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let rows: Vec<Vec<&str>> = lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 300);
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("column {name}"))
    };
    let names = [
        "rho_d", "rho_s", "alpha", "p", "f0", "f1", "lambda", "c", "k", "theta0",
    ];
    let pairs = grid();
    let mut materials = 0;
    for chunk in rows.chunks(3) {
        let material = chunk[0][col("material")];
        assert_eq!(
            chunk.iter().map(|r| r[col("channel")]).collect::<Vec<_>>(),
            ["R", "G", "B"],
            "{material}"
        );
        let mut params: Vec<(String, ParamInput)> = names
            .iter()
            .map(|n| {
                let v: Vec<f64> = chunk
                    .iter()
                    .map(|r| r[col(n)].parse::<f64>().expect("number"))
                    .collect();
                (n.to_string(), ParamInput::Array(v))
            })
            .collect();
        params.push(("shadowing".into(), ParamInput::Name("fitted".into())));
        let b = prepare("bagher_sgd", &params);
        let all = brdf::models::find("bagher_sgd")
            .expect("registered")
            .info()
            .all_components();
        check(&format!("bagher_sgd {material}"), b.as_ref(), &pairs, all);
        materials += 1;
    }
    assert_eq!(materials, 100);
    println!(
        "bagher_sgd: 100 materials × {} pairs, finite and ≥ 0",
        pairs.len()
    );
}

#[test]
fn low_published_fits_are_finite_and_nonnegative() {
    let mut lines = LOW.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("column {name}"))
    };
    let pairs = grid();
    let mut count = 0;
    for line in lines.filter(|l| !l.trim().is_empty()) {
        let r: Vec<&str> = line.split(',').collect();
        let num = |name: &str| r[col(name)].parse::<f64>().expect("number");
        let model = r[col("model")];
        let params = vec![
            (
                "rho_d".to_string(),
                ParamInput::Array(vec![num("rho_d_r"), num("rho_d_g"), num("rho_d_b")]),
            ),
            (
                "a".to_string(),
                ParamInput::Array(vec![num("a_r"), num("a_g"), num("a_b")]),
            ),
            ("b".to_string(), ParamInput::Number(num("b"))),
            ("c".to_string(), ParamInput::Number(num("c"))),
            ("eta".to_string(), ParamInput::Number(num("eta"))),
        ];
        let b = prepare(model, &params);
        let all = brdf::models::find(model)
            .expect("registered")
            .info()
            .all_components();
        check(
            &format!("{model} {}", r[col("material")]),
            b.as_ref(),
            &pairs,
            all,
        );
        count += 1;
    }
    assert_eq!(count, 200);
    println!(
        "low_smooth, low_microfacet: 200 fits × {} pairs, finite and ≥ 0",
        pairs.len()
    );
}
