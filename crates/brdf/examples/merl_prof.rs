//! One model's `fast` MERL-layout table (1,458,000 pairs, f32, no cosine weighting) computed
//! `ROUNDS` times on `THREADS` threads (default one), for a profiler or an instruction counter to watch
//! (`perf record`, `valgrind --tool=cachegrind`): the loop does nothing else. `case` is the
//! case of issue 12 (cook_torrance ggx / smith_separable / F = 1); any other name is that
//! model at its defaults. Prints the mean wall time per table.
//!
//! With `fresh` as a fourth argument the model is prepared again for every table, as the
//! server does per request (so what a model builds per request is in the time).
//!
//! `PAUSE_MS=200` sleeps that long before each table, as a server idles between requests;
//! the median, fastest and slowest table are printed as well (`bench/README.md`, "One unit
//! of code": on this machine a second thread joins a table late after a pause).
//!
//! Run: `cargo run --release -p brdf --example merl_prof -- [case|MODEL] [ROUNDS] [THREADS] [fresh]`.

use brdf::directions::Directions;
use brdf::geometry::merl;
use brdf::params::ParamValue;
use brdf::{evaluate_into, EvalOptions, Precision};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let name = args.first().map_or("case", String::as_str);
    let rounds: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(100);
    let threads: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let fresh = args.get(3).is_some_and(|s| s == "fresh");
    let model_name = if name == "case" {
        "cook_torrance"
    } else {
        name
    };
    let Some(model) = brdf::models::find(model_name) else {
        eprintln!("no model named {model_name}");
        std::process::exit(2);
    };
    let mut params = brdf::Params::defaults(model.info().parameters);
    if name == "case" {
        params.set("distribution", ParamValue::Enum("ggx"));
        params.set("geometry", ParamValue::Enum("smith_separable"));
        params.set("roughness", ParamValue::Scalar(0.3));
        params.set("f0", ParamValue::Scalar(1.0));
        params.set("kd", ParamValue::Scalar(0.0));
        params.set("ks", ParamValue::Scalar(1.0));
    }
    let prepare = || {
        model
            .prepare(&params)
            .expect("catalogue defaults are accepted")
    };
    let mut brdf = prepare();
    let options = EvalOptions {
        components: model.info().all_components(),
        cosine_weighted: false,
        precision: Precision::Fast,
    };
    let mut out = vec![0.0f32; 3 * merl::LEN];
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .expect("a thread pool");
    let cancel = AtomicBool::new(false);
    let pause_ms: u64 = std::env::var("PAUSE_MS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let mut tables_ms = Vec::with_capacity(rounds);
    pool.install(|| {
        for _ in 0..rounds {
            std::thread::sleep(std::time::Duration::from_millis(pause_ms));
            let table_start = Instant::now();
            if fresh {
                brdf = prepare();
            }
            evaluate_into(
                brdf.as_ref(),
                &Directions::Merl,
                &options,
                &mut out,
                &cancel,
            )
            .expect("the table evaluates");
            tables_ms.push(1e3 * table_start.elapsed().as_secs_f64());
        }
    });
    let per_table_ms = tables_ms.iter().sum::<f64>() / rounds.max(1) as f64;
    println!("{name}: {per_table_ms:.2} ms per table");
    tables_ms.sort_by(f64::total_cmp);
    if let (Some(fastest), Some(slowest)) = (tables_ms.first(), tables_ms.last()) {
        println!(
            "median {:.2} ms, fastest {fastest:.2}, slowest {slowest:.2}",
            tables_ms[tables_ms.len() / 2]
        );
    }
}
