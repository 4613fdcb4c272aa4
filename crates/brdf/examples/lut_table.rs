//! One `/v1/lut` request through the core, for `bench/lut_speed.py`: reads the request JSON
//! from the first argument, computes it `rounds` times (second argument, default 1), writes
//! the last table's values (little-endian f32, row-major) to the third argument if given, and
//! prints one JSON line per round: the compute time (validation and rows, no I/O), the
//! table's estimated max error, the largest rule and the shape.
//!
//! With `LUT_TRUTH_RULE=RxA` in the environment it writes instead every row of the request's
//! band at that one rule (no estimate, no check rule), as little-endian f64: the reference
//! values of the benchmark.

use brdf::lut::LutRequest;
use rayon::prelude::*;
use std::io::Write;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let Some(json) = args.get(1) else {
        eprintln!("usage: lut_table REQUEST_JSON [ROUNDS] [OUT.f32]");
        std::process::exit(2);
    };
    let req: LutRequest = match serde_json::from_str(json) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("bad request: {e}");
            std::process::exit(2);
        }
    };
    let rounds: usize = args.get(2).and_then(|r| r.parse().ok()).unwrap_or(1);
    let cancel = AtomicBool::new(false);
    if let Ok(rule) = std::env::var("LUT_TRUTH_RULE") {
        let parsed: Vec<usize> = rule.split('x').filter_map(|n| n.parse().ok()).collect();
        let [radial, azimuthal] = parsed[..] else {
            eprintln!("LUT_TRUTH_RULE must be RxA, e.g. 256x128");
            std::process::exit(2);
        };
        let job = match req.validate() {
            Ok(j) => j,
            Err(e) => {
                eprintln!("invalid request: {e:?}");
                std::process::exit(2);
            }
        };
        let rows: Vec<Vec<f64>> = (job.rows[0]..job.rows[1])
            .into_par_iter()
            .map(|j| {
                job.row_with_rule(j, brdf::Rule::new(radial, azimuthal), &cancel)
                    .unwrap_or_else(|e| {
                        eprintln!("failed: {e}");
                        std::process::exit(1)
                    })
            })
            .collect();
        let mut bytes = Vec::new();
        for v in rows.iter().flatten() {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        if let Some(path) = args.get(3) {
            if let Err(e) = std::fs::write(path, &bytes) {
                eprintln!("cannot write {path}: {e}");
                std::process::exit(1);
            }
        }
        println!(
            "{}",
            serde_json::json!({"truth_rule": rule, "rows": rows.len()})
        );
        return;
    }
    for round in 0..rounds {
        let t0 = Instant::now();
        let job = match req.validate() {
            Ok(j) => j,
            Err(e) => {
                eprintln!("invalid request: {e:?}");
                std::process::exit(2);
            }
        };
        let table = match job.run(&cancel) {
            Ok(t) => t,
            Err(e) => {
                eprintln!("failed: {e}");
                std::process::exit(1);
            }
        };
        let seconds = t0.elapsed().as_secs_f64();
        let rules: Vec<String> = table
            .row_info
            .iter()
            .map(|r| format!("{}x{}", r.rule.radial, r.rule.azimuthal))
            .collect();
        println!(
            "{}",
            serde_json::json!({
                "round": round,
                "seconds": seconds,
                "max_error": table.max_error,
                "converged": table.converged,
                "rule": format!("{}x{}", table.rule.radial, table.rule.azimuthal),
                "row_rules": rules,
                "row_errors": table.row_info.iter().map(|r| r.max_error).collect::<Vec<_>>(),
                "row_params": table.row_info.iter().map(|r| r.param_value).collect::<Vec<_>>(),
                "shape": table.shape,
                "max_cost": job.max_cost(),
                "evaluations": table.row_info.iter().map(|r| r.evaluations).sum::<u64>(),
                "precision": table.precision,
            })
        );
        if round + 1 == rounds {
            if let Some(path) = args.get(3) {
                let mut bytes = Vec::with_capacity(table.values.len() * 4);
                for v in &table.values {
                    bytes.extend_from_slice(&v.to_le_bytes());
                }
                let written = std::fs::File::create(path).and_then(|mut f| f.write_all(&bytes));
                if let Err(e) = written {
                    eprintln!("cannot write {path}: {e}");
                    std::process::exit(1);
                }
            }
        }
    }
}
