//! Fits models to a MERL material and prints the `POST /v1/fit` answer as JSON; the engine of
//! the fitting benchmarks in `bench/` (`fit_survey.sh`, `fit_vs_scipy.sh`).
//!
//! ```text
//! cargo run --release -p brdf --example fit -- (--merl FILE | --published MATERIAL --source MODEL)
//!     [--models all|a,b,...] [--exclude-source] [--samples N|all] [--seed N] [--export DIR]
//! ```
//!
//! `--published` builds a pseudo-measurement in the MERL layout from a published fit in
//! `crates/brdf/data/` (`--source bagher_sgd`, `low_smooth` or `low_microfacet`), evaluated
//! at every bin's sample direction (`docs/formats.md` §1). `--export DIR` also writes, as `.npy`,
//! the optimiser's subsample and every valid measurement (directions as the models receive
//! them, values, weights, cos θi) and the starting points of the first model, for a peer
//! fitter on the same bins, weights and starts.

use brdf::fit::metric::{rel_floor, ErrorSums};
use brdf::fit::{FitRequest, ParamsOut};
use brdf::geometry::merl;
use brdf::measured::{read_merl, MeasuredData, MeasuredMaterial, Measurement};
use brdf::{Directions, EvalOptions, ParamInput, ParamValue, Precision};
use std::collections::BTreeMap;
use std::io::Write;
use std::sync::atomic::{AtomicBool, AtomicUsize};

const SGD: &str = include_str!("../data/bagher2012_merl_sgd_fits.csv");
const LOW: &str = include_str!("../data/low2012_merl_fits.csv");

fn fail(msg: &str) -> ! {
    eprintln!("fit: {msg}");
    std::process::exit(2)
}

/// The published parameters of a material as `/v1/evaluate` parameters.
fn published(material: &str, source: &str) -> BTreeMap<String, ParamInput> {
    let mut out = BTreeMap::new();
    match source {
        "bagher_sgd" => {
            let header: Vec<&str> = SGD.lines().next().unwrap_or("").split(',').collect();
            let rows: Vec<Vec<&str>> = SGD
                .lines()
                .skip(1)
                .map(|l| l.split(',').collect::<Vec<_>>())
                .filter(|r| r[0] == material)
                .collect();
            if rows.len() != 3 {
                fail(&format!("no SGD fit of `{material}`"));
            }
            for name in [
                "rho_d", "rho_s", "alpha", "p", "f0", "f1", "lambda", "c", "k", "theta0",
            ] {
                let col = header
                    .iter()
                    .position(|h| *h == name)
                    .unwrap_or_else(|| fail(name));
                let v: Vec<f64> = rows
                    .iter()
                    .map(|r| r[col].parse().unwrap_or_else(|_| fail("bad number")))
                    .collect();
                out.insert(name.to_string(), ParamInput::Array(v));
            }
        }
        "low_smooth" | "low_microfacet" => {
            let header: Vec<&str> = LOW.lines().next().unwrap_or("").split(',').collect();
            let row: Vec<&str> = LOW
                .lines()
                .skip(1)
                .map(|l| l.split(',').collect::<Vec<_>>())
                .find(|r| r[0] == material && r[1] == source)
                .unwrap_or_else(|| fail(&format!("no {source} fit of `{material}`")));
            let num = |name: &str| -> f64 {
                let col = header
                    .iter()
                    .position(|h| *h == name)
                    .unwrap_or_else(|| fail(name));
                row[col].parse().unwrap_or_else(|_| fail("bad number"))
            };
            for name in ["rho_d", "a"] {
                let v = ["r", "g", "b"].map(|c| num(&format!("{name}_{c}")));
                out.insert(name.to_string(), ParamInput::Array(v.to_vec()));
            }
            for name in ["b", "c", "eta"] {
                out.insert(name.to_string(), ParamInput::Number(num(name)));
            }
        }
        other => fail(&format!("unknown source `{other}`")),
    }
    out
}

/// A pseudo-measurement: the model at every bin's sample direction; bins whose sample lies
/// below the horizon are unmeasured.
fn pseudo_measurement(model: &str, params: &BTreeMap<String, ParamInput>) -> MeasuredMaterial {
    let m = brdf::models::find(model).unwrap_or_else(|| fail("model"));
    let brdf = brdf::prepare(m, params.iter().map(|(k, v)| (k.as_str(), v)))
        .unwrap_or_else(|e| fail(&format!("{e:?}")));
    let opts = EvalOptions {
        components: m.info().all_components(),
        cosine_weighted: false,
        precision: Precision::Reference,
    };
    let flat = brdf::evaluate(brdf.as_ref(), &Directions::Merl, &opts)
        .unwrap_or_else(|e| fail(&e.to_string()));
    let measured: Vec<bool> = (0..merl::LEN)
        .map(|i| merl::bin_directions(i).is_some())
        .collect();
    let values = (0..merl::LEN)
        .map(|i| [flat[3 * i], flat[3 * i + 1], flat[3 * i + 2]])
        .collect();
    MeasuredMaterial { values, measured }
}

/// A little-endian f64 `.npy` (format 1.0) of the given shape.
fn write_npy(path: &std::path::Path, shape: &[usize], data: &[f64]) {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape_text = if shape.len() == 1 {
        format!("({},)", dims[0])
    } else {
        format!("({})", dims.join(", "))
    };
    let mut header = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': {shape_text}, }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut f = std::fs::File::create(path).unwrap_or_else(|e| fail(&e.to_string()));
    let mut bytes = Vec::with_capacity(10 + header.len() + 8 * data.len());
    bytes.extend_from_slice(b"\x93NUMPY\x01\x00");
    bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    bytes.extend_from_slice(header.as_bytes());
    for v in data {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    f.write_all(&bytes).unwrap_or_else(|e| fail(&e.to_string()));
}

fn export(dir: &std::path::Path, name: &str, ms: &[&Measurement]) {
    let n = ms.len();
    let flat3 = |f: &dyn Fn(&Measurement) -> [f64; 3]| -> Vec<f64> {
        ms.iter().flat_map(|m| f(m)).collect()
    };
    write_npy(
        &dir.join(format!("{name}_wi.npy")),
        &[n, 3],
        &flat3(&|m| m.wi.to_array()),
    );
    write_npy(
        &dir.join(format!("{name}_wo.npy")),
        &[n, 3],
        &flat3(&|m| m.wo.to_array()),
    );
    write_npy(
        &dir.join(format!("{name}_f.npy")),
        &[n, 3],
        &flat3(&|m| m.value),
    );
    let w: Vec<f64> = ms.iter().map(|m| m.weight).collect();
    let c: Vec<f64> = ms.iter().map(|m| m.cos_i).collect();
    write_npy(&dir.join(format!("{name}_w.npy")), &[n], &w);
    write_npy(&dir.join(format!("{name}_cos.npy")), &[n], &c);
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let get = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let has = |flag: &str| args.iter().any(|a| a == flag);
    let (material, source) = match (get("--merl"), get("--published")) {
        (Some(path), None) => {
            let bytes = std::fs::read(&path).unwrap_or_else(|e| fail(&format!("{path}: {e}")));
            (
                read_merl(&bytes).unwrap_or_else(|e| fail(&e.to_string())),
                None,
            )
        }
        (None, Some(name)) => {
            let source = get("--source").unwrap_or_else(|| fail("--published needs --source"));
            (
                pseudo_measurement(&source, &published(&name, &source)),
                Some(source),
            )
        }
        _ => fail("give --merl FILE or --published MATERIAL --source MODEL"),
    };
    let models = get("--models").unwrap_or_else(|| "all".into());
    let mut names: Vec<String> = if models == "all" {
        brdf::fit::FIT_SPECS
            .iter()
            .map(|s| s.model.to_string())
            .collect()
    } else {
        models.split(',').map(String::from).collect()
    };
    if has("--exclude-source") {
        names.retain(|n| Some(n) != source.as_ref());
    }
    let samples = get("--samples").map_or_else(
        || brdf::fit::DEFAULT_SAMPLES.to_string(),
        |s| {
            if s == "all" {
                "\"all\"".into()
            } else {
                s
            }
        },
    );
    let seed = get("--seed").unwrap_or_else(|| "0".into());
    let list: Vec<String> = names.iter().map(|n| format!("\"{n}\"")).collect();
    let body = format!(
        r#"{{"data": {{"format": "merl"}}, "models": [{}], "samples": {samples}, "seed": {seed}}}"#,
        list.join(", ")
    );
    let req: FitRequest = serde_json::from_str(&body).unwrap_or_else(|e| fail(&e.to_string()));
    let data = MeasuredData::from_merl(&material, None).unwrap_or_else(|e| fail(&format!("{e:?}")));
    let job = req
        .validate(data)
        .unwrap_or_else(|e| fail(&format!("{e:?}")));
    if let Some(dir) = get("--export") {
        let dir = std::path::PathBuf::from(dir);
        std::fs::create_dir_all(&dir).unwrap_or_else(|e| fail(&e.to_string()));
        let sub: Vec<&Measurement> = job
            .subsample()
            .iter()
            .map(|&i| &job.data.valid[i])
            .collect();
        export(&dir, "sample", &sub);
        let all: Vec<&Measurement> = job.data.valid.iter().collect();
        export(&dir, "all", &all);
        let starts: Vec<ParamsOut> = job.starting_points(0);
        let text = serde_json::to_string(&starts).unwrap_or_else(|e| fail(&e.to_string()));
        std::fs::write(dir.join("starts.json"), text).unwrap_or_else(|e| fail(&e.to_string()));
        // The E2 of the first start on the subsample: the peer checks its model against it.
        let model = job.models[0].setup.model;
        let inputs: Vec<(&str, ParamInput)> = starts[0]
            .0
            .iter()
            .map(|(k, v)| {
                let v = match v {
                    ParamValue::Scalar(x) => ParamInput::Number(*x),
                    ParamValue::Rgb(x) => ParamInput::Array(x.to_vec()),
                    ParamValue::Enum(n) => ParamInput::Name(n.to_string()),
                };
                (*k, v)
            })
            .collect();
        let b = brdf::prepare(model, inputs.iter().map(|(k, v)| (*k, v)))
            .unwrap_or_else(|e| fail(&format!("{e:?}")));
        let floor = rel_floor(&job.data.valid);
        let mut sums = ErrorSums::default();
        for m in &sub {
            sums.add(m, b.eval(m.wi, m.wo, model.info().all_components()), floor);
        }
        let check = format!(r#"{{"e2_sample_start0": {}}}"#, sums.errors().e2);
        std::fs::write(dir.join("check.json"), check).unwrap_or_else(|e| fail(&e.to_string()));
    }
    let progress = AtomicUsize::new(0);
    let answer = job
        .run(&AtomicBool::new(false), &progress)
        .unwrap_or_else(|e| fail(&e.to_string()));
    eprintln!(
        "work: estimated {}, at most {} evaluations; did {}",
        job.estimated_work(),
        job.max_work(),
        progress.into_inner()
    );
    println!(
        "{}",
        serde_json::to_string(&answer).unwrap_or_else(|e| fail(&e.to_string()))
    );
}
