//! The batch driver every caller uses: the horizon rule, the cosine floor, component
//! selection, cosine weighting and the split of large tables across threads.
//!
//! Output goes straight into a caller-provided slice of the final element type (f64, f32 or
//! f16), channels last, so a response buffer is written once and never copied (nor zeroed
//! first: [`evaluate_uninit`]). Per chunk, the pairs above the horizon are packed as the
//! direction set hands them out, only they reach the model, and one store pass weights,
//! converts, checks finiteness and writes zeros below the horizon. A `fast` MERL table goes
//! by runs of φd bins instead ([`eval_merl_chunk`], compiled for the widest instruction set):
//! to a kernel that takes runs ([`FastBrdf::takes_runs`]), each run's valid bins as arrays of
//! each direction's z and x² + y², without packing, with the θh and θd they share; to any
//! other, packed as vectors per run.

use crate::directions::Directions;
use crate::geometry::merl::{Run, Runs, INVALID_Z, N_PHI_D};
use crate::geometry::COS_MIN;
use crate::model::{Brdf, Components, FastBrdf};
use crate::simd::{self, Isa};
use glam::DVec3;
use rayon::prelude::*;
use std::cell::RefCell;
use std::mem::MaybeUninit;
use std::ops::Range;
use std::sync::atomic::{AtomicBool, Ordering};

/// `reference` (f64 throughout) or `fast` (f32 arithmetic).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Precision {
    #[default]
    Reference,
    Fast,
}

impl Precision {
    pub fn name(self) -> &'static str {
        match self {
            Precision::Reference => "reference",
            Precision::Fast => "fast",
        }
    }
}

#[derive(Clone, Copy, Debug)]
pub struct EvalOptions {
    pub components: Components,
    pub cosine_weighted: bool,
    pub precision: Precision,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum EvalError {
    /// The caller's cancel flag was raised (deadline, client gone); the work stopped.
    Cancelled,
    /// `precision: "fast"` asked of a model without a fast path.
    FastUnsupported,
    /// The output slice does not have 3 elements per pair asked for.
    OutputSize { expected: usize, got: usize },
    /// A range of pairs that the direction set does not hold.
    Range {
        start: usize,
        end: usize,
        len: usize,
    },
}

impl std::fmt::Display for EvalError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EvalError::Cancelled => write!(f, "evaluation cancelled"),
            EvalError::FastUnsupported => {
                write!(f, "precision \"fast\" is not available for this model")
            }
            EvalError::OutputSize { expected, got } => {
                write!(f, "output has {got} elements, expected {expected}")
            }
            EvalError::Range { start, end, len } => {
                write!(f, "pairs {start}..{end} are not within the set's {len}")
            }
        }
    }
}

impl std::error::Error for EvalError {}

/// An output element type.
pub trait Element: Copy + Send + Sync + Default {
    fn from_f64(x: f64) -> Self;
    fn from_f32(x: f32) -> Self;
    /// Finite after the conversion (an f32 value above 65504 is an infinite f16).
    fn is_finite(self) -> bool;
}

impl Element for f64 {
    fn from_f64(x: f64) -> Self {
        x
    }
    fn from_f32(x: f32) -> Self {
        x as f64
    }
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
}

impl Element for f32 {
    fn from_f64(x: f64) -> Self {
        x as f32
    }
    fn from_f32(x: f32) -> Self {
        x
    }
    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
}

impl Element for half::f16 {
    fn from_f64(x: f64) -> Self {
        half::f16::from_f64(x)
    }
    fn from_f32(x: f32) -> Self {
        half::f16::from_f32(x)
    }
    fn is_finite(self) -> bool {
        half::f16::is_finite(self)
    }
}

/// Pairs per work unit: large enough to amortise scheduling, small enough that a chunk's
/// direction buffers stay in L1/L2 and that cancellation is prompt.
pub const CHUNK: usize = 2048;

/// Per-thread buffers of one chunk, reused so that a table costs no allocation per chunk.
#[derive(Default)]
struct Scratch {
    wi: Vec<DVec3>,
    wo: Vec<DVec3>,
    /// Of the pairs kept (above the horizon), packed to the front.
    weight: Vec<f64>,
    /// Where each kept pair lies in the chunk.
    slot: Vec<u32>,
    vals64: Vec<[f64; 3]>,
    vals32: Vec<[f32; 3]>,
}

impl Scratch {
    fn resize(&mut self, len: usize) {
        if self.wi.len() < len {
            self.wi.resize(len, DVec3::Z);
            self.wo.resize(len, DVec3::Z);
            self.weight.resize(len, 0.0);
            self.slot.resize(len, 0);
            self.vals64.resize(len, [0.0; 3]);
            self.vals32.resize(len, [0.0; 3]);
        }
    }
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::default();
}

/// Applies the horizon rule and the cosine floor. `None` below or at the horizon.
#[inline]
pub fn above_horizon(wi: DVec3, wo: DVec3) -> Option<(DVec3, DVec3)> {
    if wi.z > 0.0 && wo.z > 0.0 {
        Some((
            DVec3::new(wi.x, wi.y, wi.z.max(COS_MIN)),
            DVec3::new(wo.x, wo.y, wo.z.max(COS_MIN)),
        ))
    } else {
        None
    }
}

/// One value with every rule of the driver applied (horizon, floor, components; no cosine
/// weighting). Tests and quadrature use it.
pub fn eval_pair(brdf: &dyn Brdf, wi: DVec3, wo: DVec3, components: Components) -> [f64; 3] {
    match above_horizon(wi, wo) {
        Some((a, b)) => brdf.eval(a, b, components),
        None => [0.0; 3],
    }
}

/// What the driver found while writing a table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Written {
    /// Every value is finite in the output type (checked as it was stored, while in cache).
    pub all_finite: bool,
}

/// Evaluates a whole direction set into `out` (length `3 · directions.len()`, channels last).
/// Large tables are split across rayon's pool; `cancel` is polled between chunks.
pub fn evaluate_into<E: Element>(
    brdf: &dyn Brdf,
    directions: &Directions,
    options: &EvalOptions,
    out: &mut [E],
    cancel: &AtomicBool,
) -> Result<(), EvalError> {
    // SAFETY: `MaybeUninit<E>` has the layout of `E`, and the driver only ever writes
    // initialised values through this view, so `out` stays initialised.
    let out = unsafe { &mut *(out as *mut [E] as *mut [MaybeUninit<E>]) };
    evaluate_uninit(brdf, directions, options, out, cancel).map(|_| ())
}

/// [`evaluate_into`] into memory that need not be initialised (a response buffer's spare
/// capacity: no zeroing pass over a table that is about to be overwritten). On `Ok`, every
/// element of `out` has been written; on `Err`, any may not have been.
pub fn evaluate_uninit<E: Element>(
    brdf: &dyn Brdf,
    directions: &Directions,
    options: &EvalOptions,
    out: &mut [MaybeUninit<E>],
    cancel: &AtomicBool,
) -> Result<Written, EvalError> {
    evaluate_range_uninit(brdf, directions, options, 0..directions.len(), out, cancel)
}

/// [`evaluate_uninit`] of the pairs `pairs` of the set only (flat row-major indices), into
/// `out` of `3 · pairs.len()` elements: a large table produced piece by piece (a streamed
/// answer). The work units start at `pairs.start` and step by [`CHUNK`], so when every
/// range starts at a multiple of [`CHUNK`] each unit is the one the whole evaluation makes
/// (same pairs, same packing, same SIMD lanes) and the pieces concatenated equal the whole
/// table bit for bit, in either precision.
pub fn evaluate_range_uninit<E: Element>(
    brdf: &dyn Brdf,
    directions: &Directions,
    options: &EvalOptions,
    pairs: Range<usize>,
    out: &mut [MaybeUninit<E>],
    cancel: &AtomicBool,
) -> Result<Written, EvalError> {
    let len = directions.len();
    if pairs.start > pairs.end || pairs.end > len {
        return Err(EvalError::Range {
            start: pairs.start,
            end: pairs.end,
            len,
        });
    }
    let n = pairs.len();
    if out.len() != 3 * n {
        return Err(EvalError::OutputSize {
            expected: 3 * n,
            got: out.len(),
        });
    }
    let fast = match options.precision {
        Precision::Reference => None,
        Precision::Fast => Some(brdf.fast().ok_or(EvalError::FastUnsupported)?),
    };
    // The MERL layout's runs go to the fast kernel as they are made (as runs where it takes
    // them, else as vectors packed per run).
    let merl_runs = matches!(directions, Directions::Merl) && fast.is_some();
    let run = |(c, chunk): (usize, &mut [MaybeUninit<E>])| -> Result<bool, EvalError> {
        if cancel.load(Ordering::Relaxed) {
            return Err(EvalError::Cancelled);
        }
        let start = pairs.start + c * CHUNK;
        if let (Some(f), true) = (fast, merl_runs) {
            return Ok(eval_merl_chunk(f, options, start, chunk));
        }
        Ok(SCRATCH.with_borrow_mut(|scratch| {
            eval_chunk(brdf, fast, directions, options, start, chunk, scratch)
        }))
    };
    let all_finite = if n <= CHUNK {
        run((0, out))?
    } else {
        if let Some(f) = fast {
            f.warm_up();
        }
        out.par_chunks_mut(3 * CHUNK)
            .enumerate()
            .map(run)
            .try_reduce(|| true, |a, b| Ok(a & b))?
    };
    Ok(Written { all_finite })
}

/// One chunk: its directions, the pairs above the horizon packed to the front (the model
/// never sees a pair whose value would be discarded), the model, and one store pass that
/// weights, converts, checks finiteness and writes zeros below the horizon.
fn eval_chunk<E: Element>(
    brdf: &dyn Brdf,
    fast: Option<&dyn FastBrdf>,
    directions: &Directions,
    options: &EvalOptions,
    start: usize,
    chunk: &mut [MaybeUninit<E>],
    scratch: &mut Scratch,
) -> bool {
    let len = chunk.len() / 3;
    scratch.resize(len);
    let Scratch {
        wi,
        wo,
        weight,
        slot,
        vals64,
        vals32,
    } = scratch;
    // Slices bound once, so the loop keeps their pointers in registers.
    let (wi, wo) = (&mut wi[..len], &mut wo[..len]);
    let (weight, slot) = (&mut weight[..len], &mut slot[..len]);
    let mut kept = 0;
    directions.visit(start, len, |k, a, b| {
        if let Some((fa, fb)) = above_horizon(a, b) {
            // True cos θi for cosine weighting, before the floor.
            weight[kept] = if options.cosine_weighted { a.z } else { 1.0 };
            wi[kept] = fa;
            wo[kept] = fb;
            slot[kept] = k as u32;
            kept += 1;
        }
    });
    let (wi, wo, weight, slot) = (&wi[..kept], &wo[..kept], &weight[..kept], &slot[..kept]);
    match fast {
        None => {
            let vals = &mut vals64[..kept];
            brdf.eval_batch(wi, wo, options.components, vals);
            store(chunk, slot, |j| vals[j].map(|v| E::from_f64(v * weight[j])))
        }
        Some(f) => {
            let vals = &mut vals32[..kept];
            f.eval_batch_f32(wi, wo, options.components, vals);
            store(chunk, slot, |j| {
                let w = weight[j] as f32;
                vals[j].map(|v| E::from_f32(v * w))
            })
        }
    }
}

/// [`eval_chunk`] of MERL-layout bins through a fast kernel, one run of φd bins at a time: a
/// kernel that takes runs ([`FastBrdf::takes_runs`]) gets each as the direction set computes
/// it, floored, with no vectors packed, and computes what depends on θh and θd once per run;
/// any other gets the run's pairs packed as vectors. Invalid bins are evaluated with the
/// others (their rows are never used) and written as zeros. A run where the cosine floor moves
/// a valid bin's direction (so its pairs no longer share the run's half vector exactly) goes
/// to the vector kernel in any case.
fn eval_merl_chunk<E: Element>(
    fast: &dyn FastBrdf,
    options: &EvalOptions,
    start: usize,
    chunk: &mut [MaybeUninit<E>],
) -> bool {
    // The directions and the store compiled for the widest instruction set too (the same
    // operations, so the same bits; the kernel dispatches on its own).
    // Borrowed outside the dispatch, so that the body stays inlined in it.
    MERL_ARRAYS.with_borrow_mut(|arrays| {
        simd::dispatch(
            Isa::best(),
            #[inline(always)]
            || merl_chunk_body(fast, options, start, chunk, arrays),
        )
    })
}

/// The working arrays of [`merl_chunk_body`], kept per thread (zeroing 22 KiB for every chunk
/// of 2,048 pairs was a tenth of the driver's time). Each is written before it is read.
struct MerlArrays {
    run: Run,
    /// The floored z of a run's wi and wo, where a direction needs the floor.
    z_i: [f64; N_PHI_D],
    z_o: [f64; N_PHI_D],
    /// A run's pairs as vectors, for a kernel that takes no runs.
    wi: [DVec3; N_PHI_D],
    wo: [DVec3; N_PHI_D],
    /// The kernel's rows.
    vals: [[f32; 3]; N_PHI_D],
}

thread_local! {
    static MERL_ARRAYS: RefCell<MerlArrays> = RefCell::new(MerlArrays {
        run: Run::default(),
        z_i: [0.0; N_PHI_D],
        z_o: [0.0; N_PHI_D],
        wi: [DVec3::ZERO; N_PHI_D],
        wo: [DVec3::ZERO; N_PHI_D],
        vals: [[0.0; 3]; N_PHI_D],
    });
}

#[inline(always)]
fn merl_chunk_body<E: Element>(
    fast: &dyn FastBrdf,
    options: &EvalOptions,
    start: usize,
    chunk: &mut [MaybeUninit<E>],
    arrays: &mut MerlArrays,
) -> bool {
    let len = chunk.len() / 3;
    let MerlArrays {
        run,
        z_i,
        z_o,
        wi,
        wo,
        vals,
    } = arrays;
    let takes_runs = fast.takes_runs();
    let mut finite = true;
    let mut runs = Runs::new(run, start, len, takes_runs && fast.run_reads_sin2());
    while let Some((k, run)) = runs.next_run() {
        let n = run.len();
        // A run with no direction below the floor (most of them) is valid throughout and
        // needs no floor: the fill counted that. Otherwise its valid bins are one interval
        // (wi_z grows with φd and wo_z falls): the bins after those with wi_z too low and
        // before those with wo_z too low, taken as such only when every bin in it is valid
        // and no other is (the counts agree); then only those bins reach the kernel. Counts
        // rather than searches: integer sums vectorise.
        let (wi_z, wo_z) = (&run.wi_z[..n], &run.wo_z[..n]);
        let (interval, lo, hi, below, floored) = if run.below == 0 {
            (true, 0, n, 0, false)
        } else {
            let valid_in = |lo: usize, hi: usize| {
                let mut count = 0usize;
                for (&a, &b) in wi_z[lo..hi].iter().zip(&wo_z[lo..hi]) {
                    count += usize::from((a >= INVALID_Z) & (b >= INVALID_Z));
                }
                count
            };
            let (mut low_i, mut low_o) = (0usize, 0usize);
            for (&a, &b) in wi_z.iter().zip(wo_z) {
                low_i += usize::from(a < INVALID_Z);
                low_o += usize::from(b < INVALID_Z);
            }
            let (lo, hi) = (low_i, n.saturating_sub(low_o).max(low_i));
            let valid = valid_in(0, n);
            let interval = hi - lo == valid && valid_in(lo, hi) == valid;
            let (lo, hi) = if interval { (lo, hi) } else { (0, n) };
            // The directions below the floor, in the bins that reach the kernel, and whether a
            // valid bin is among them.
            let (mut below, mut floored) = (0usize, false);
            for j in lo..hi {
                let low = (wi_z[j] < COS_MIN) | (wo_z[j] < COS_MIN);
                below += usize::from(low);
                floored |= low & run.valid(j);
            }
            (interval, lo, hi, below, floored)
        };
        let m = hi - lo;
        // The floor, where a direction needs it (the arrays as made otherwise).
        let (wi_z, wo_z) = (&wi_z[lo..hi], &wo_z[lo..hi]);
        let (wi_z, wo_z) = if below == 0 {
            (wi_z, wo_z)
        } else {
            for j in 0..m {
                z_i[j] = wi_z[j].max(COS_MIN);
                z_o[j] = wo_z[j].max(COS_MIN);
            }
            (&z_i[..m], &z_o[..m])
        };
        let pairs = run.pairs(lo, hi, wi_z, wo_z);
        let vals = &mut vals[..m];
        if floored || !takes_runs {
            let (wi, wo) = (&mut wi[..m], &mut wo[..m]);
            for (j, (a, b)) in wi.iter_mut().zip(wo.iter_mut()).enumerate() {
                (*a, *b) = pairs.pair(j);
            }
            fast.eval_batch_f32(wi, wo, options.components, vals);
        } else {
            fast.eval_run_f32(pairs, options.components, vals);
        }
        // Weighted by the true cos θi (before the floor), and zero for an invalid bin (whose
        // row may hold anything); then converted element by element.
        let rows = &mut chunk[3 * k..3 * (k + n)];
        if interval {
            if options.cosine_weighted {
                for (row, &z) in vals.iter_mut().zip(&run.wi_z[lo..hi]) {
                    *row = row.map(|v| v * z as f32);
                }
            }
            let (head, rest) = rows.split_at_mut(3 * lo);
            let (kept, tail) = rest.split_at_mut(3 * m);
            let zero = MaybeUninit::new(E::from_f64(0.0));
            head.fill(zero);
            tail.fill(zero);
            finite &= store_flat(kept, vals.as_flattened());
        } else {
            for (j, row) in vals.iter_mut().enumerate() {
                let w = if options.cosine_weighted {
                    run.wi_z[j] as f32
                } else {
                    1.0
                };
                let valid = run.valid(j);
                *row = row.map(|v| if valid { v * w } else { 0.0 });
            }
            finite &= store_flat(rows, vals.as_flattened());
        }
    }
    finite
}

/// Writes `vals` converted into `out` (the same length), element by element so that the loop
/// vectorises; whether every value is finite after the conversion.
#[inline(always)]
fn store_flat<E: Element>(out: &mut [MaybeUninit<E>], vals: &[f32]) -> bool {
    let mut bad = 0u32;
    for (o, &v) in out.iter_mut().zip(vals) {
        let e = E::from_f32(v);
        bad |= u32::from(!e.is_finite());
        o.write(e);
    }
    bad == 0
}

/// Writes every pixel of `chunk`: `value(j)` at `slot[j]` (increasing), zeros elsewhere.
/// Returns whether every value written is finite.
#[inline(always)]
fn store<E: Element>(
    chunk: &mut [MaybeUninit<E>],
    slot: &[u32],
    value: impl Fn(usize) -> [E; 3],
) -> bool {
    let mut finite = true;
    let mut put = |px: &mut [MaybeUninit<E>], v: [E; 3]| {
        finite &= v[0].is_finite() & v[1].is_finite() & v[2].is_finite();
        for (o, v) in px.iter_mut().zip(v) {
            o.write(v);
        }
    };
    let pixels = chunk.chunks_exact_mut(3);
    if slot.len() == pixels.len() {
        // Every pair above the horizon: no look-up of slots.
        for (j, px) in pixels.enumerate() {
            put(px, value(j));
        }
    } else {
        let zero = [E::from_f64(0.0); 3];
        let mut next = 0;
        for (k, px) in pixels.enumerate() {
            if slot.get(next).is_some_and(|&s| s as usize == k) {
                put(px, value(next));
                next += 1;
            } else {
                put(px, zero);
            }
        }
    }
    finite
}

/// Convenience: a freshly allocated f64 table.
pub fn evaluate(
    brdf: &dyn Brdf,
    directions: &Directions,
    options: &EvalOptions,
) -> Result<Vec<f64>, EvalError> {
    let mut out = vec![0.0; 3 * directions.len()];
    evaluate_into(brdf, directions, options, &mut out, &AtomicBool::new(false))?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::directions::AnglePairsInput;
    use crate::model::Component;
    use crate::params::{ParamValue, Params};

    /// Pairs above, at and below the horizon, grazing and at the cosine floor, in a set longer
    /// than a chunk (so that chunks are split across threads and the packing of kept pairs
    /// crosses chunk boundaries).
    fn mixed_pairs() -> Directions {
        let n = 2 * CHUNK + 77;
        let theta = |k: usize, m: usize| -> f64 {
            // k % 7 == 3: exactly at the horizon; k % 11 == 5: below it.
            match (k % 7, k % 11) {
                (3, _) => std::f64::consts::FRAC_PI_2,
                (_, 5) => 1.9,
                _ => (k * m % 157) as f64 / 100.0,
            }
        };
        Directions::AnglePairs(AnglePairsInput {
            theta_i: (0..n).map(|k| theta(k, 13)).collect(),
            phi_i: (0..n).map(|k| (k % 29) as f64 * 0.2).collect(),
            theta_o: (0..n).map(|k| theta(k / 2, 17)).collect(),
            phi_o: (0..n).map(|k| (k % 31) as f64 * 0.21).collect(),
        })
    }

    /// The driver's table equals, bit for bit, the pair-by-pair rule it implements
    /// ([`eval_pair`] times the true cos θi), for every model, with zeros below the horizon.
    #[test]
    fn the_table_is_the_pair_rule_bit_for_bit() {
        let dirs = mixed_pairs();
        for model in crate::models::MODELS {
            let params = Params::defaults(model.info().parameters);
            let brdf = model.prepare(&params).unwrap();
            let all = model.info().all_components();
            for cosine_weighted in [false, true] {
                let options = EvalOptions {
                    components: all,
                    cosine_weighted,
                    precision: Precision::Reference,
                };
                let table = evaluate(brdf.as_ref(), &dirs, &options).unwrap();
                for k in 0..dirs.len() {
                    let (wi, wo) = dirs.pair(k);
                    let w = if cosine_weighted { wi.z } else { 1.0 };
                    let want = match above_horizon(wi, wo) {
                        Some(_) => eval_pair(brdf.as_ref(), wi, wo, all).map(|v| v * w),
                        None => [0.0; 3],
                    };
                    let got = [table[3 * k], table[3 * k + 1], table[3 * k + 2]];
                    assert_eq!(
                        got.map(f64::to_bits),
                        want.map(f64::to_bits),
                        "{} pair {k} cosine_weighted {cosine_weighted}",
                        model.info().name
                    );
                }
            }
        }
    }

    /// The fast path through the driver equals the model's fast kernel on each kept pair
    /// alone (packing puts every value in its own slot), and is 0 below the horizon.
    #[test]
    fn fast_tables_equal_the_kernel_pair_by_pair() {
        let dirs = mixed_pairs();
        for model in crate::models::MODELS {
            let params = Params::defaults(model.info().parameters);
            let brdf = model.prepare(&params).unwrap();
            let Some(fast) = brdf.fast() else { continue };
            let all = model.info().all_components();
            let options = EvalOptions {
                components: all,
                cosine_weighted: true,
                precision: Precision::Fast,
            };
            let mut table = vec![0.0f32; 3 * dirs.len()];
            evaluate_into(
                brdf.as_ref(),
                &dirs,
                &options,
                &mut table,
                &AtomicBool::new(false),
            )
            .unwrap();
            for k in 0..dirs.len() {
                let (wi, wo) = dirs.pair(k);
                let want = match above_horizon(wi, wo) {
                    Some((a, b)) => {
                        let mut v = [[0.0f32; 3]];
                        fast.eval_batch_f32(&[a], &[b], all, &mut v);
                        v[0].map(|x| x * wi.z as f32)
                    }
                    None => [0.0; 3],
                };
                let got = [table[3 * k], table[3 * k + 1], table[3 * k + 2]];
                // A kernel's SIMD lanes and its scalar tail may round differently, so a
                // pair evaluated alone is compared within f32 rounding, not bit for bit; a
                // value in the wrong slot would be far off.
                let close = got
                    .iter()
                    .zip(&want)
                    .all(|(g, w)| (g - w).abs() <= 1e-6 * w.abs() + f32::MIN_POSITIVE);
                assert!(
                    close,
                    "{} pair {k}: {got:?} against {want:?}",
                    model.info().name
                );
            }
        }
    }

    /// A model seen through its vector kernel only (`takes_runs` false), so that the MERL
    /// driver packs each run's pairs as vectors for it: the driver's other branch.
    struct VectorsOnly<'a>(&'a dyn Brdf);

    impl FastBrdf for VectorsOnly<'_> {
        fn eval_batch_f32(
            &self,
            wi: &[DVec3],
            wo: &[DVec3],
            components: Components,
            out: &mut [[f32; 3]],
        ) {
            self.0
                .fast()
                .expect("a fast path")
                .eval_batch_f32(wi, wo, components, out)
        }
    }

    impl Brdf for VectorsOnly<'_> {
        fn eval(&self, wi: DVec3, wo: DVec3, components: Components) -> [f64; 3] {
            self.0.eval(wi, wo, components)
        }
        fn reciprocal(&self) -> bool {
            self.0.reciprocal()
        }
        fn fast(&self) -> Option<&dyn FastBrdf> {
            Some(self)
        }
    }

    /// MERL-layout tables through a kernel that takes runs agree with the same tables through
    /// its vectors (each run's pairs packed, the driver's other branch; both are held to 1e-5
    /// of the reference in `tests/fast_accuracy.rs`) to 2e-6 relative wherever either exceeds
    /// 1e-30, and every invalid bin is zero in both: at the first bins, and at the last ones
    /// (θh near 90°, where runs hold invalid bins), with and without cosine weighting, for
    /// every model whose kernel takes runs (at its defaults), each cook_torrance combination
    /// and guo_retro's lobe widths with component sets whose stages differ.
    #[test]
    fn merl_runs_agree_with_packed_vectors() {
        let mut cases = Vec::new();
        for model in crate::models::MODELS {
            let brdf = model
                .prepare(&Params::defaults(model.info().parameters))
                .unwrap();
            if brdf.fast().is_some_and(|f| f.takes_runs()) {
                let all = model.info().all_components();
                cases.push((model.info().name.to_string(), brdf, all));
            }
        }
        // guo_retro's two lobe widths, and component sets whose stages differ.
        let guo = crate::models::find("guo_retro").unwrap();
        for width in ["derived", "as_ported"] {
            let mut params = Params::defaults(guo.info().parameters);
            params.set("lobe_width", ParamValue::Enum(width));
            params.set("alpha", ParamValue::Scalar(0.05));
            for set in [
                &[Component::Specular, Component::Retro, Component::Diffuse][..],
                &[Component::Retro],
                &[Component::Specular, Component::Diffuse],
            ] {
                let comps = set.iter().fold(Components::NONE, |c, &k| c.with(k));
                let brdf = guo.prepare(&params).unwrap();
                cases.push((format!("guo_retro {width} {set:?}"), brdf, comps));
            }
        }
        let model = crate::models::find("cook_torrance").unwrap();
        for dist in ["beckmann", "ggx"] {
            for geom in ["v_cavity", "smith", "smith_separable"] {
                for (fres, f0) in [("dielectric", [0.04, 0.5, 1.0]), ("schlick", [1.0; 3])] {
                    let mut params = Params::defaults(model.info().parameters);
                    params.set("distribution", ParamValue::Enum(dist));
                    params.set("geometry", ParamValue::Enum(geom));
                    params.set("fresnel", ParamValue::Enum(fres));
                    params.set("f0", ParamValue::Rgb(f0));
                    params.set("roughness", ParamValue::Scalar(0.2));
                    let brdf = model.prepare(&params).unwrap();
                    assert!(brdf.fast().unwrap().takes_runs());
                    let all = model.info().all_components();
                    cases.push((format!("cook_torrance {dist} {geom} {fres}"), brdf, all));
                }
            }
        }
        assert!(cases.iter().any(|(label, ..)| label == "lambert"));
        let n = crate::geometry::merl::LEN;
        let ranges = [0..2 * CHUNK + 100, n - 3 * CHUNK - 7..n];
        let mut checked = 0;
        for (label, brdf, components) in &cases {
            let vectors = VectorsOnly(brdf.as_ref());
            for cosine_weighted in [false, true] {
                let options = EvalOptions {
                    components: *components,
                    cosine_weighted,
                    precision: Precision::Fast,
                };
                for range in ranges.clone() {
                    let table = |b: &dyn Brdf| {
                        let mut out = vec![MaybeUninit::<f32>::uninit(); 3 * range.len()];
                        let w = evaluate_range_uninit(
                            b,
                            &Directions::Merl,
                            &options,
                            range.clone(),
                            &mut out,
                            &AtomicBool::new(false),
                        )
                        .unwrap();
                        assert!(w.all_finite);
                        // SAFETY: on Ok every element was written.
                        out.iter()
                            .map(|v| unsafe { v.assume_init() })
                            .collect::<Vec<_>>()
                    };
                    let (runs, packed) = (table(brdf.as_ref()), table(&vectors));
                    for (k, (r, p)) in runs.iter().zip(&packed).enumerate() {
                        let at =
                            format!("{label} weighted {cosine_weighted}: element {k} of {range:?}");
                        let bin = range.start + k / 3;
                        if crate::geometry::merl::bin_directions(bin).is_none() {
                            assert_eq!((r.to_bits(), p.to_bits()), (0, 0), "{at}");
                        } else if r.abs().max(p.abs()) > 1e-30 {
                            let rel = f64::from((r - p).abs() / p.abs().max(r.abs()));
                            assert!(rel <= 2e-6, "{at}: {r:e} against {p:e}");
                        }
                    }
                    checked += packed.iter().filter(|v| **v > 0.0).count();
                }
            }
        }
        // Most of the compared values are nonzero (the test compares values, not zeros).
        assert!(checked > cases.len() * 4 * 3 * CHUNK, "{checked}");
    }

    /// Ranges starting at multiples of [`CHUNK`] (of one chunk, of two, and the uneven rest)
    /// concatenated equal the whole table bit for bit, for every model in both precisions;
    /// a range outside the set is refused.
    #[test]
    fn ranges_concatenated_are_the_whole_table() {
        let dirs = mixed_pairs();
        let n = dirs.len();
        let cut_sets = [vec![0, CHUNK, 2 * CHUNK, n], vec![0, 2 * CHUNK, n]];
        let cancel = AtomicBool::new(false);
        for model in crate::models::MODELS {
            let params = Params::defaults(model.info().parameters);
            let brdf = model.prepare(&params).unwrap();
            for precision in [Precision::Reference, Precision::Fast] {
                if precision == Precision::Fast && brdf.fast().is_none() {
                    continue;
                }
                let options = EvalOptions {
                    components: model.info().all_components(),
                    cosine_weighted: true,
                    precision,
                };
                let mut whole = vec![0.0f32; 3 * n];
                evaluate_into(brdf.as_ref(), &dirs, &options, &mut whole, &cancel).unwrap();
                for cuts in &cut_sets {
                    let mut pieces = Vec::new();
                    for w in cuts.windows(2) {
                        let mut out = vec![MaybeUninit::<f32>::uninit(); 3 * (w[1] - w[0])];
                        let written = evaluate_range_uninit(
                            brdf.as_ref(),
                            &dirs,
                            &options,
                            w[0]..w[1],
                            &mut out,
                            &cancel,
                        )
                        .unwrap();
                        assert!(written.all_finite);
                        // SAFETY: on `Ok` every element was written.
                        pieces.extend(out.into_iter().map(|v| unsafe { v.assume_init() }));
                    }
                    assert_eq!(
                        pieces.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                        whole.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                        "{} {precision:?} {cuts:?}",
                        model.info().name
                    );
                }
            }
        }
        let brdf = crate::models::MODELS[0]
            .prepare(&Params::defaults(
                crate::models::MODELS[0].info().parameters,
            ))
            .unwrap();
        let options = EvalOptions {
            components: crate::models::MODELS[0].info().all_components(),
            cosine_weighted: false,
            precision: Precision::Reference,
        };
        let mut out = vec![MaybeUninit::<f64>::uninit(); 6];
        assert_eq!(
            evaluate_range_uninit(
                brdf.as_ref(),
                &dirs,
                &options,
                n - 1..n + 1,
                &mut out,
                &cancel
            ),
            Err(EvalError::Range {
                start: n - 1,
                end: n + 1,
                len: n
            })
        );
    }

    #[test]
    fn a_non_finite_value_is_reported() {
        // f16 overflows above 65504: a sharp lobe at the mirror direction goes past it.
        let model = crate::models::find("cook_torrance").unwrap();
        let mut params = Params::defaults(model.info().parameters);
        params.set("roughness", crate::params::ParamValue::Scalar(1e-4));
        let brdf = model.prepare(&params).unwrap();
        let dirs = Directions::Pairs {
            wi: vec![DVec3::Z],
            wo: vec![DVec3::Z],
        };
        let options = EvalOptions {
            components: model.info().all_components(),
            cosine_weighted: false,
            precision: Precision::Reference,
        };
        let mut out = vec![MaybeUninit::<half::f16>::uninit(); 3];
        let written = evaluate_uninit(
            brdf.as_ref(),
            &dirs,
            &options,
            &mut out,
            &AtomicBool::new(false),
        )
        .unwrap();
        assert!(!written.all_finite);
        // The same pair in f32 is finite, and said to be.
        let mut out = vec![MaybeUninit::<f32>::uninit(); 3];
        let written = evaluate_uninit(
            brdf.as_ref(),
            &dirs,
            &options,
            &mut out,
            &AtomicBool::new(false),
        )
        .unwrap();
        assert!(written.all_finite);
    }
}
