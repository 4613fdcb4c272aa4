//! Criterion benchmarks of evaluation (issue 4): ns per evaluation for every registered model
//! × every enum combination × both precisions,
//!
//! - `one_core`: the `Brdf` batch methods called directly on one thread, on a fixed batch of
//!   65,536 random direction pairs (horizon rule and cosine floor already applied), passed
//!   in the batch driver's chunks of `brdf::evaluate::CHUNK` pairs;
//! - `components`: the same with each component alone (defaults; `fast` where the model has
//!   it), since asking for one component should cost less than all;
//! - `merl_all_cores`: `brdf::evaluate_into` on the MERL layout (1,458,000 pairs) into f32,
//!   rayon's default pool;
//! - `merl_one_thread`: the same inside a 1-thread pool (defaults), for the scaling ratio.
//!
//! MERL tables estimated (from every 64th bin) to take more than 5 s are skipped with a
//! message unless `BENCH_SLOW=1`.
//!
//! Run: `cargo bench -p brdf --bench eval` (filter e.g. `-- cook_torrance`). Throughput is
//! reported in pairs per second: one element is one (wi, wo) pair, all three channels.

#[path = "support/mod.rs"]
mod support;

use brdf::directions::Directions;
use brdf::geometry::merl;
use brdf::model::{Brdf, Components};
use brdf::{evaluate_into, EvalOptions, Precision};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use glam::DVec3;
use std::hint::black_box;
use std::sync::atomic::AtomicBool;
use std::time::Duration;
use support::{all_variants, timing_pairs, Variant};

const SEED: u64 = 0x5EED_0004;
const BATCH: usize = 65_536;
/// A MERL table slower than this (one run) is skipped unless `BENCH_SLOW` is set.
const SLOW_SECS: f64 = 5.0;
/// The slow-table estimate evaluates every this-many-th MERL bin.
const SAMPLE_STRIDE: usize = 64;

/// The batch in the driver's chunks (`brdf::evaluate::CHUNK` pairs), as the service calls the
/// models: a chunk's directions and results stay in cache.
fn chunks<'a, T>(
    wi: &'a [DVec3],
    wo: &'a [DVec3],
    out: &'a mut [T],
) -> impl Iterator<Item = ((&'a [DVec3], &'a [DVec3]), &'a mut [T])> {
    let n = brdf::evaluate::CHUNK;
    wi.chunks(n).zip(wo.chunks(n)).zip(out.chunks_mut(n))
}

fn bench_batch(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    id: BenchmarkId,
    brdf: &dyn Brdf,
    precision: Precision,
    components: Components,
    wi: &[DVec3],
    wo: &[DVec3],
) {
    match precision {
        Precision::Reference => {
            let mut out = vec![[0.0f64; 3]; wi.len()];
            g.bench_function(id, |b| {
                b.iter(|| {
                    for ((wi, wo), out) in chunks(wi, wo, &mut out) {
                        brdf.eval_batch(black_box(wi), black_box(wo), components, out);
                    }
                    black_box(&out);
                })
            });
        }
        Precision::Fast => {
            let Some(fast) = brdf.fast() else { return };
            let mut out = vec![[0.0f32; 3]; wi.len()];
            g.bench_function(id, |b| {
                b.iter(|| {
                    for ((wi, wo), out) in chunks(wi, wo, &mut out) {
                        fast.eval_batch_f32(black_box(wi), black_box(wo), components, out);
                    }
                    black_box(&out);
                })
            });
        }
    }
}

fn prepared(variant: &Variant) -> Option<Box<dyn Brdf>> {
    variant.prepare(&variant.defaults())
}

fn id_of(variant: &Variant) -> String {
    format!("{}/{}", variant.name(), variant.label())
}

fn one_core(c: &mut Criterion) {
    let (wi, wo) = timing_pairs(SEED, BATCH);
    let mut g = c.benchmark_group("one_core");
    g.throughput(Throughput::Elements(BATCH as u64));
    for variant in all_variants() {
        let Some(brdf) = prepared(&variant) else {
            continue;
        };
        let comps = variant.model.info().all_components();
        for precision in [Precision::Reference, Precision::Fast] {
            let id = BenchmarkId::new(id_of(&variant), precision.name());
            bench_batch(&mut g, id, brdf.as_ref(), precision, comps, &wi, &wo);
        }
    }
    g.finish();
}

fn components(c: &mut Criterion) {
    let (wi, wo) = timing_pairs(SEED, BATCH);
    let mut g = c.benchmark_group("components");
    g.throughput(Throughput::Elements(BATCH as u64));
    for variant in all_variants().into_iter().filter(|v| v.is_default()) {
        let Some(brdf) = prepared(&variant) else {
            continue;
        };
        let info = variant.model.info();
        if info.components.len() < 2 {
            continue;
        }
        let precision = if brdf.fast().is_some() {
            Precision::Fast
        } else {
            Precision::Reference
        };
        let mut sets: Vec<(String, Components)> = info
            .components
            .iter()
            .map(|c| (c.name().to_string(), Components::of(&[*c])))
            .collect();
        sets.push((String::from("all"), info.all_components()));
        for (label, comps) in sets {
            let id = BenchmarkId::new(format!("{}/{}", variant.name(), precision.name()), label);
            bench_batch(&mut g, id, brdf.as_ref(), precision, comps, &wi, &wo);
        }
    }
    g.finish();
}

fn merl_run(brdf: &dyn Brdf, opts: &EvalOptions, out: &mut [f32]) {
    let cancel = AtomicBool::new(false);
    let _ = evaluate_into(brdf, &Directions::Merl, opts, out, &cancel);
}

fn merl(c: &mut Criterion, group: &str, one_thread: bool) {
    let pool = if one_thread {
        match rayon::ThreadPoolBuilder::new().num_threads(1).build() {
            Ok(p) => Some(p),
            Err(_) => return,
        }
    } else {
        None
    };
    let mut out = vec![0.0f32; 3 * merl::LEN];
    let (swi, swo): (Vec<DVec3>, Vec<DVec3>) = (0..merl::LEN)
        .step_by(SAMPLE_STRIDE)
        .map(|i| Directions::Merl.pair(i))
        .unzip();
    let sample = Directions::Pairs { wi: swi, wo: swo };
    let mut g = c.benchmark_group(group);
    g.throughput(Throughput::Elements(merl::LEN as u64));
    g.sample_size(10);
    g.warm_up_time(Duration::from_millis(300));
    g.measurement_time(Duration::from_secs(1));
    for variant in all_variants() {
        if one_thread && !variant.is_default() {
            continue;
        }
        let Some(brdf) = prepared(&variant) else {
            continue;
        };
        for precision in [Precision::Reference, Precision::Fast] {
            if precision == Precision::Fast && brdf.fast().is_none() {
                continue;
            }
            let opts = EvalOptions {
                components: variant.model.info().all_components(),
                cosine_weighted: false,
                precision,
            };
            // Estimate first from every 64th bin: a variant whose table takes seconds (an
            // exact form integrated per value) would hold criterion for minutes; it is
            // reported and skipped unless BENCH_SLOW is set.
            let mut sample_out = vec![0.0f32; 3 * sample.len()];
            let start = std::time::Instant::now();
            let _ = evaluate_into(
                brdf.as_ref(),
                &sample,
                &opts,
                &mut sample_out,
                &AtomicBool::new(false),
            );
            let once = start.elapsed().as_secs_f64() * SAMPLE_STRIDE as f64;
            if once > SLOW_SECS && std::env::var_os("BENCH_SLOW").is_none() {
                eprintln!(
                    "{group}/{}/{}: skipped, one MERL table would take about {once:.1} s \
                     (from every {SAMPLE_STRIDE}th bin; set BENCH_SLOW=1 to measure it)",
                    id_of(&variant),
                    precision.name()
                );
                continue;
            }
            let id = BenchmarkId::new(id_of(&variant), precision.name());
            g.bench_function(id, |b| {
                b.iter(|| match &pool {
                    Some(p) => p.install(|| merl_run(brdf.as_ref(), &opts, &mut out)),
                    None => merl_run(brdf.as_ref(), &opts, &mut out),
                })
            });
        }
    }
    g.finish();
}

fn merl_all_cores(c: &mut Criterion) {
    merl(c, "merl_all_cores", false);
}

fn merl_one_thread(c: &mut Criterion) {
    merl(c, "merl_one_thread", true);
}

fn config() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(1))
        .sample_size(20)
}

criterion_group! {
    name = benches;
    config = config();
    targets = one_core, components, merl_all_cores, merl_one_thread
}
criterion_main!(benches);
