//! The trade between error and cost: each fit's measured evaluation cost, the error/cost
//! Pareto front and the recommendation (`docs/api.md`, `POST /v1/fit`). Costs within
//! [`COST_TIE`] of each other tie, and the smaller error wins the tie.

use crate::model::{Brdf, Components};
use glam::DVec3;
use std::time::{Duration, Instant};

/// Relative cost difference under which two costs count as equal.
pub const COST_TIE: f64 = 0.10;

/// How long each cost measurement runs at least (a pass over the pairs is repeated).
pub const COST_TIME: Duration = Duration::from_millis(25);
/// At most this many pairs per pass, taken evenly from the request's directions.
pub const COST_PAIRS: usize = 16384;

/// Nanoseconds per evaluation of `brdf` on the pairs, single-threaded, reference and fast
/// (`None` without a fast path). The best of three timed repetitions.
pub fn measure(
    brdf: &dyn Brdf,
    wi: &[DVec3],
    wo: &[DVec3],
    comps: Components,
) -> (f64, Option<f64>) {
    let n = wi.len().max(1);
    let mut out64 = vec![[0.0f64; 3]; wi.len()];
    let mut out32 = vec![[0.0f32; 3]; wi.len()];
    let time = |f: &mut dyn FnMut()| {
        f(); // warm-up
        let mut best = f64::INFINITY;
        for _ in 0..3 {
            let t = Instant::now();
            let mut passes = 0u64;
            while t.elapsed() < COST_TIME / 3 || passes == 0 {
                f();
                passes += 1;
            }
            best = best.min(t.elapsed().as_nanos() as f64 / (passes as f64 * n as f64));
        }
        best
    };
    let reference = time(&mut || brdf.eval_batch(wi, wo, comps, &mut out64));
    let fast = brdf
        .fast()
        .map(|f| time(&mut || f.eval_batch_f32(wi, wo, comps, &mut out32)));
    std::hint::black_box((&out64, &out32));
    (reference, fast)
}

/// Whether cost `a` beats cost `b` outright (more than the tie apart).
fn cheaper(a: f64, b: f64) -> bool {
    a < b * (1.0 - COST_TIE)
}

/// Whether (error, cost) `a` is at least as good as `b` in both and better in one, with costs
/// within the tie counted as equal.
fn dominates(a: (f64, f64), b: (f64, f64)) -> bool {
    let cost_le = !cheaper(b.1, a.1);
    let cost_lt = cheaper(a.1, b.1);
    let err_le = a.0 <= b.0;
    let err_lt = a.0 < b.0;
    err_le && cost_le && (err_lt || cost_lt)
}

/// Indices of the fits no other fit dominates, cheapest first. `points` are (error, cost).
pub fn pareto(points: &[(f64, f64)]) -> Vec<usize> {
    let mut front: Vec<usize> = (0..points.len())
        .filter(|&i| !(0..points.len()).any(|j| j != i && dominates(points[j], points[i])))
        .collect();
    front.sort_by(|&a, &b| points[a].1.total_cmp(&points[b].1).then(a.cmp(&b)));
    front
}

/// The cheapest fit with error ≤ `tolerance` (costs within the tie: the smaller error), or
/// `None`.
pub fn recommend(points: &[(f64, f64)], tolerance: f64) -> Option<usize> {
    let ok: Vec<usize> = (0..points.len())
        .filter(|&i| points[i].0 <= tolerance)
        .collect();
    let cheapest = ok
        .iter()
        .copied()
        .min_by(|&a, &b| points[a].1.total_cmp(&points[b].1))?;
    // Every acceptable fit that ties with the cheapest competes on error.
    ok.into_iter()
        .filter(|&i| !cheaper(points[cheapest].1, points[i].1))
        .min_by(|&a, &b| points[a].0.total_cmp(&points[b].0))
}
