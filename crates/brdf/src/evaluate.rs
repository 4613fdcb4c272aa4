//! The batch driver every caller uses: the horizon rule, the cosine floor, component
//! selection, cosine weighting and the split of large tables across threads.
//!
//! Output goes straight into a caller-provided slice of the final element type (f64, f32 or
//! f16), channels last, so a response buffer is written once and never copied.

use crate::directions::Directions;
use crate::geometry::COS_MIN;
use crate::model::{Brdf, Components};
use glam::DVec3;
use rayon::prelude::*;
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
    /// The output slice does not have `3 · directions.len()` elements.
    OutputSize { expected: usize, got: usize },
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
        }
    }
}

impl std::error::Error for EvalError {}

/// An output element type.
pub trait Element: Copy + Send + Sync + Default {
    fn from_f64(x: f64) -> Self;
    fn from_f32(x: f32) -> Self;
}

impl Element for f64 {
    fn from_f64(x: f64) -> Self {
        x
    }
    fn from_f32(x: f32) -> Self {
        x as f64
    }
}

impl Element for f32 {
    fn from_f64(x: f64) -> Self {
        x as f32
    }
    fn from_f32(x: f32) -> Self {
        x
    }
}

impl Element for half::f16 {
    fn from_f64(x: f64) -> Self {
        half::f16::from_f64(x)
    }
    fn from_f32(x: f32) -> Self {
        half::f16::from_f32(x)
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
    weight: Vec<f64>,
    vals64: Vec<[f64; 3]>,
    vals32: Vec<[f32; 3]>,
}

impl Scratch {
    fn resize(&mut self, len: usize) {
        if self.wi.len() < len {
            self.wi.resize(len, DVec3::Z);
            self.wo.resize(len, DVec3::Z);
            self.weight.resize(len, 0.0);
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

/// Evaluates a whole direction set into `out` (length `3 · directions.len()`, channels last).
/// Large tables are split across rayon's pool; `cancel` is polled between chunks.
pub fn evaluate_into<E: Element>(
    brdf: &dyn Brdf,
    directions: &Directions,
    options: &EvalOptions,
    out: &mut [E],
    cancel: &AtomicBool,
) -> Result<(), EvalError> {
    let n = directions.len();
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
    let run = |(c, chunk): (usize, &mut [E])| -> Result<(), EvalError> {
        if cancel.load(Ordering::Relaxed) {
            return Err(EvalError::Cancelled);
        }
        let start = c * CHUNK;
        let len = chunk.len() / 3;
        SCRATCH.with_borrow_mut(|scratch| {
            scratch.resize(len);
            let Scratch {
                wi,
                wo,
                weight,
                vals64,
                vals32,
            } = scratch;
            let (wi, wo, weight) = (&mut wi[..len], &mut wo[..len], &mut weight[..len]);
            directions.fill(start, wi, wo);
            // True cos θi for cosine weighting, before the floor; 0 marks a pair below the horizon.
            for k in 0..len {
                match above_horizon(wi[k], wo[k]) {
                    Some((a, b)) => {
                        weight[k] = if options.cosine_weighted {
                            wi[k].z
                        } else {
                            1.0
                        };
                        wi[k] = a;
                        wo[k] = b;
                    }
                    None => {
                        // Keep the batch contiguous with a harmless pair; its value is discarded.
                        weight[k] = 0.0;
                        wi[k] = DVec3::Z;
                        wo[k] = DVec3::Z;
                    }
                }
            }
            match fast {
                None => {
                    let vals = &mut vals64[..len];
                    brdf.eval_batch(wi, wo, options.components, vals);
                    for k in 0..len {
                        for ch in 0..3 {
                            chunk[3 * k + ch] = E::from_f64(vals[k][ch] * weight[k]);
                        }
                    }
                }
                Some(f) => {
                    let vals = &mut vals32[..len];
                    f.eval_batch_f32(wi, wo, options.components, vals);
                    for k in 0..len {
                        let w = weight[k] as f32;
                        for ch in 0..3 {
                            chunk[3 * k + ch] = E::from_f32(vals[k][ch] * w);
                        }
                    }
                }
            }
        });
        Ok(())
    };
    if n <= CHUNK {
        run((0, out))
    } else {
        out.par_chunks_mut(3 * CHUNK).enumerate().try_for_each(run)
    }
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
