//! A validated fit ([`FitJob`]): its work estimates and the run that gives the
//! [`FitAnswer`]: the subsample, each model's multi-start and final Levenberg–Marquardt run,
//! the check for parameters the data cannot determine, the final errors on every valid
//! measurement, then the costs, the Pareto front and the recommendation.

use super::answer::{CostNs, DataSummary, FitAnswer, FitResult, Held, ParamsOut, Recommendation};
use super::cost;
use super::fitter::{self, Run, Sample};
use super::metric::{log_values, rel_floor, ErrorSums, Errors, Metric};
use super::request::FitError;
use super::sample::stratified;
use super::setup::{Setup, Slot};
use crate::evaluate::Precision;
use crate::measured::{MeasuredData, Measurement};
use crate::model::Model;
use crate::params::{ParamValue, Params};
use nalgebra::DMatrix;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::time::Instant;

/// Residual-evaluation budget of each start, and of the final run from the best start, in
/// units of (number of variables + 1) (the optimiser's `patience`).
pub const START_PATIENCE: usize = 4;

/// Sample passes per finite-difference group (plus one) of a typical fit, for
/// [`FitJob::estimated_work`].
pub const TYPICAL_PASSES_PER_GROUP: u64 = 25;

/// The multi-start runs on every `COARSE_STRIDE`-th measurement of the subsample (when that
/// leaves at least `COARSE_MIN`); only the best start continues on the whole subsample. The
/// optimiser's cost per iteration grows with the number of residuals, and the starts only
/// need to tell the basins apart.
pub const COARSE_STRIDE: usize = 4;
pub const COARSE_MIN: usize = 1000;
pub const FINAL_PATIENCE: usize = 20;

/// One model's validated fit.
pub struct ModelJob {
    pub setup: Setup,
    /// Parameters held or tied by the fitter, with the reason.
    pub held: Vec<Held>,
    /// Values of the width parameter the multi-start tries.
    pub width_starts: Vec<f64>,
}

/// A validated fit, ready to run.
pub struct FitJob {
    pub data: MeasuredData,
    pub models: Vec<ModelJob>,
    pub metric: Metric,
    pub samples: usize,
    pub seed: u64,
    pub tolerance: Option<f64>,
    pub precision: Precision,
}

/// Upper bound on the sample size's multiple of model evaluations of one model's fit.
fn evaluations_per_sample(job: &ModelJob) -> u64 {
    let n = job.setup.slots.len() as u64;
    let groups = job.setup.groups.len() as u64;
    let starts = job.width_starts.len().max(1) as u64;
    // Each residual evaluation may be followed by one Jacobian (groups evaluations, twice in
    // f32 where differences are central). Runs: the starts (on the coarse sample, a quarter,
    // counted whole), the final run and up to three refits after holding parameters; each
    // run re-evaluates its end point once. Amplitude solves: two evaluations per start; the
    // checks for undetermined parameters: n + 1 each, up to four.
    let per_fev = 1 + 2 * groups;
    let fev =
        starts * (START_PATIENCE as u64 * (n + 1) + 2) + 4 * (FINAL_PATIENCE as u64 * (n + 1) + 2);
    fev * per_fev + 2 * starts + 4 * (n + 1)
}

impl FitJob {
    /// An upper bound of the model evaluations the run will do (the optimiser's budgets are
    /// hard limits), for a work limit and a progress bar (`progress` counts the same units).
    pub fn max_work(&self) -> u64 {
        let used = self.samples as u64;
        let valid = self.data.valid.len() as u64;
        self.models
            .iter()
            .map(|m| evaluations_per_sample(m).saturating_mul(used) + valid)
            .fold(0u64, u64::saturating_add)
    }

    /// A typical amount of work (model evaluations, the units of `progress`): about 25 sample
    /// passes per finite-difference group plus one, per model, and the final errors on every
    /// valid measurement. Measured on the MERL pseudo-measurements of `bench/fit_survey.py`,
    /// the work done is within a factor 2 of it; [`FitJob::max_work`] is the hard bound
    /// (about 40 times more). Meant for a work limit and a progress bar's length.
    pub fn estimated_work(&self) -> u64 {
        let used = self.samples as u64;
        let valid = self.data.valid.len() as u64;
        self.models
            .iter()
            .map(|m| TYPICAL_PASSES_PER_GROUP * (m.setup.groups.len() as u64 + 1) * used + valid)
            .fold(0u64, u64::saturating_add)
    }

    /// Fits every model, then measures their costs; `cancel` is polled between chunks of
    /// at most [`fitter::CHUNK`] evaluations; `progress` counts model evaluations.
    pub fn run(&self, cancel: &AtomicBool, progress: &AtomicUsize) -> Result<FitAnswer, FitError> {
        let floor = rel_floor(&self.data.valid);
        let sample = self.sample(floor);
        let coarse = self.coarse(floor);
        let log_f: Vec<[f64; 3]> = self.data.valid.par_iter().map(log_values).collect();
        let mut fits = Vec::new();
        for job in &self.models {
            let shared = Shared {
                sample: &sample,
                coarse: coarse.as_ref(),
                log_f: &log_f,
                floor,
            };
            fits.push(self.fit_one(job, &shared, cancel, progress)?);
        }
        // Costs after all fits, one model at a time, on pairs spread over the request's data.
        let stride = (self.data.valid.len() / cost::COST_PAIRS).max(1);
        let pairs: Vec<&Measurement> = self.data.valid.iter().step_by(stride).collect();
        let wi: Vec<_> = pairs.iter().map(|m| m.wi).collect();
        let wo: Vec<_> = pairs.iter().map(|m| m.wo).collect();
        for (fit, job) in fits.iter_mut().zip(&self.models) {
            if cancel.load(Ordering::Relaxed) {
                return Err(FitError::Cancelled);
            }
            let brdf = job
                .setup
                .model
                .prepare(&fit.prepared)
                .map_err(|_| FitError::Cancelled)?;
            let (reference, fast) = cost::measure(
                brdf.as_ref(),
                &wi,
                &wo,
                job.setup.model.info().all_components(),
            );
            fit.result.cost_ns = CostNs { fast, reference };
        }
        let mut results: Vec<FitResult> = fits.into_iter().map(|f| f.result).collect();
        let metric = self.metric;
        results.sort_by(|a, b| a.errors.get(metric).total_cmp(&b.errors.get(metric)));
        let points: Vec<(f64, f64)> = results
            .iter()
            .map(|r| (r.errors.get(metric), r.cost_ns.for_trade()))
            .collect();
        let pareto = cost::pareto(&points)
            .into_iter()
            .map(|i| results[i].model)
            .collect();
        let (recommendation, recommendation_note) = match self.tolerance {
            None => (None, Some("no tolerance was given".to_string())),
            Some(t) => match cost::recommend(&points, t) {
                Some(i) => (
                    Some(Recommendation {
                        model: results[i].model,
                        params: results[i].params.clone(),
                        error: points[i].0,
                        cost_ns: points[i].1,
                        reason: format!(
                            "the cheapest model with {} <= {t} (costs within {:.0} % tie; the smaller error wins)",
                            metric.name(),
                            cost::COST_TIE * 100.0
                        ),
                    }),
                    None,
                ),
                None => (
                    None,
                    Some(format!(
                        "no fit has {} <= {t}; the best is {} with {}",
                        metric.name(),
                        results.first().map_or("none", |r| r.model),
                        results.first().map_or(f64::NAN, |r| r.errors.get(metric))
                    )),
                ),
            },
        };
        Ok(FitAnswer {
            metric,
            data: DataSummary {
                measurements: self.data.measurements,
                valid: self.data.valid.len(),
                used: sample.len(),
            },
            fits: results,
            pareto,
            recommendation,
            recommendation_note,
        })
    }

    /// The optimiser's subsample, and the indices (into `data.valid`) it holds.
    pub fn subsample(&self) -> Vec<usize> {
        stratified(self.data.valid.len(), self.samples, self.seed)
    }

    fn sample(&self, floor: f64) -> Sample {
        let subset: Vec<Measurement> = self
            .subsample()
            .iter()
            .map(|&i| self.data.valid[i])
            .collect();
        Sample::of(&subset, self.metric, floor)
    }

    /// The multi-start's sample: every [`COARSE_STRIDE`]-th measurement of the subsample
    /// (still stratified), or the whole subsample when it is small.
    fn coarse(&self, floor: f64) -> Option<Sample> {
        let picked = self.subsample();
        if picked.len() < COARSE_MIN * COARSE_STRIDE {
            return None;
        }
        let subset: Vec<Measurement> = picked
            .iter()
            .step_by(COARSE_STRIDE)
            .map(|&i| self.data.valid[i])
            .collect();
        Some(Sample::of(&subset, self.metric, floor))
    }

    /// The starting points of model `k`'s multi-start (width value set, linear amplitudes
    /// solved), as the optimiser begins from them; for comparisons with other fitters.
    pub fn starting_points(&self, k: usize) -> Vec<ParamsOut> {
        let job = &self.models[k];
        let sample = self.sample(rel_floor(&self.data.valid));
        let (cancel, progress) = (AtomicBool::new(false), AtomicUsize::new(0));
        let run = Run {
            cancel: &cancel,
            progress: &progress,
            evaluations: AtomicU64::new(0),
            precision: Precision::Reference,
        };
        let spec = job.setup.spec;
        let widths: Vec<Option<f64>> = if job.width_starts.is_empty() {
            vec![None]
        } else {
            job.width_starts.iter().map(|w| Some(*w)).collect()
        };
        widths
            .iter()
            .filter_map(|w| {
                let mut p = job.setup.base.clone();
                if let Some(w) = w {
                    set_width(&mut p, spec.width, spec.isotropic_ties, *w);
                }
                fitter::solve_amplitudes(&job.setup, &sample, &mut p, &run)?;
                // As the optimiser sees it: through its variables (moved inside the ranges).
                Some(ParamsOut::of(&job.setup.params(&job.setup.u_of(&p))))
            })
            .collect()
    }

    fn fit_one(
        &self,
        job: &ModelJob,
        shared: &Shared<'_>,
        cancel: &AtomicBool,
        progress: &AtomicUsize,
    ) -> Result<Fitted, FitError> {
        let Shared {
            sample,
            coarse,
            log_f,
            floor,
        } = *shared;
        let started = Instant::now();
        let model = job.setup.model;
        let precision = match self.precision {
            Precision::Fast
                if model
                    .prepare(&job.setup.base)
                    .ok()
                    .and_then(|b| b.fast().map(|_| ()))
                    .is_some() =>
            {
                Precision::Fast
            }
            _ => Precision::Reference,
        };
        let run = Run {
            cancel,
            progress,
            evaluations: AtomicU64::new(0),
            precision,
        };
        let mut setup = job.setup.clone();
        let mut held = job.held.clone();
        let spec = setup.spec;
        let starts: Vec<Option<f64>> = if job.width_starts.is_empty() {
            vec![None]
        } else {
            job.width_starts.iter().map(|w| Some(*w)).collect()
        };
        let mut best: Option<fitter::Outcome> = None;
        // Several starts run short on the coarse sample; the best one continues on the whole
        // subsample (the optimiser never accepts a worse step, so it only improves).
        let multi = starts.len() > 1;
        let start_sample = if multi {
            coarse.unwrap_or(sample)
        } else {
            sample
        };
        let mut iterations = 0;
        for w in &starts {
            let mut p = setup.base.clone();
            if let Some(w) = w {
                set_width(&mut p, spec.width, spec.isotropic_ties, *w);
            }
            fitter::solve_amplitudes(&setup, start_sample, &mut p, &run)
                .ok_or(FitError::Cancelled)?;
            let u0 = setup.u_of(&p);
            let patience = if multi {
                START_PATIENCE
            } else {
                FINAL_PATIENCE
            };
            let out = fitter::minimise(&setup, start_sample, &run, u0, patience);
            if out.cancelled {
                return Err(FitError::Cancelled);
            }
            iterations += out.iterations;
            if best.as_ref().is_none_or(|b| out.objective < b.objective) {
                best = Some(out);
            }
        }
        let mut best = best.ok_or(FitError::Cancelled)?;
        if multi {
            let out = fitter::minimise(&setup, sample, &run, best.u.clone(), FINAL_PATIENCE);
            if out.cancelled {
                return Err(FitError::Cancelled);
            }
            iterations += out.iterations;
            best = out;
        }
        // Parameters the data cannot determine: held at their fitted value, then refitted.
        for _ in 0..3 {
            let undetermined =
                undetermined_slots(&setup, sample, &best.u, &run).ok_or(FitError::Cancelled)?;
            if undetermined.is_empty() {
                break;
            }
            let params = setup.params(&best.u);
            // Hold whole parameters (all channels) so that `held` means what it says.
            let names: Vec<&'static str> =
                undetermined.iter().map(|&i| setup.slots[i].name).collect();
            for name in &names {
                if !held.iter().any(|h| h.param == *name) {
                    held.push(Held {
                        param: name,
                        reason: "the data cannot determine it (the fit does not change when \
                                 it does, alone or with others); held at its value after the fit"
                            .into(),
                    });
                }
            }
            let keep: Vec<usize> = (0..setup.slots.len())
                .filter(|&i| !names.contains(&setup.slots[i].name))
                .collect();
            let u: Vec<f64> = keep.iter().map(|&i| best.u[i]).collect();
            setup = reduced(&setup, params, &keep);
            let out = fitter::minimise(&setup, sample, &run, u, FINAL_PATIENCE);
            if out.cancelled {
                return Err(FitError::Cancelled);
            }
            iterations += out.iterations;
            best = out;
        }
        let fitted = setup.params(&best.u);
        let errors = final_errors(model, &fitted, &self.data.valid, log_f, floor, &run)
            .ok_or(FitError::Cancelled)?;
        let evaluations = run.evaluations.load(Ordering::Relaxed);
        let mut names: Vec<&'static str> = Vec::new();
        for s in &setup.slots {
            if !names.contains(&s.name) {
                names.push(s.name);
            }
        }
        Ok(Fitted {
            result: FitResult {
                model: model.info().name,
                params: ParamsOut::of(&fitted),
                errors,
                cost_ns: CostNs {
                    fast: None,
                    reference: f64::NAN,
                },
                iterations,
                evaluations,
                time_ms: started.elapsed().as_secs_f64() * 1e3,
                converged: best.converged,
                fitted: names,
                held,
                precision: precision.name(),
            },
            prepared: fitted,
        })
    }
}

/// What every model's fit of one request shares.
#[derive(Clone, Copy)]
struct Shared<'a> {
    sample: &'a Sample,
    coarse: Option<&'a Sample>,
    /// ln(1 + f cos θi) of every valid measurement.
    log_f: &'a [[f64; 3]],
    floor: f64,
}

struct Fitted {
    result: FitResult,
    prepared: Params,
}

/// Sets the width parameter (and its isotropic partners) to a start value.
fn set_width(p: &mut Params, width: &'static str, ties: &[(&'static str, &'static str)], w: f64) {
    let names = std::iter::once(width).chain(
        ties.iter()
            .filter(|(_, leader)| *leader == width)
            .map(|(f, _)| *f),
    );
    for name in names {
        match p.get(name) {
            Some(ParamValue::Rgb(_)) => p.set(name, ParamValue::Rgb([w; 3])),
            _ => p.set(name, ParamValue::Scalar(w)),
        }
    }
}

/// A setup with only the variables `keep`, the others frozen into the base at `params`.
fn reduced(setup: &Setup, params: Params, keep: &[usize]) -> Setup {
    let slots: Vec<Slot> = keep.iter().map(|&i| setup.slots[i]).collect();
    let mut groups = Vec::new();
    for g in &setup.groups {
        let ng: Vec<usize> = g
            .iter()
            .filter_map(|s| keep.iter().position(|k| k == s))
            .collect();
        if !ng.is_empty() {
            groups.push(ng);
        }
    }
    Setup {
        model: setup.model,
        spec: setup.spec,
        base: params,
        slots,
        groups,
        ties: setup.ties.clone(),
    }
}

/// Variables whose effect on the residuals is null, or a combination of the others' (the
/// column-scaled Jacobian in parameter space, by singular values): for each singular value
/// below 1e-7 of the largest, the variable with the largest share of its singular vector.
fn undetermined_slots(
    setup: &Setup,
    sample: &Sample,
    u: &[f64],
    run: &Run<'_>,
) -> Option<Vec<usize>> {
    let n = setup.slots.len();
    if n == 0 {
        return Some(Vec::new());
    }
    let r0 = fitter::residuals(setup, sample, u, run)?;
    let m = r0.len();
    let x: Vec<f64> = setup.slots.iter().zip(u).map(|(s, &v)| s.x_of(v)).collect();
    let mut jac = DMatrix::<f64>::zeros(m, n);
    for (i, slot) in setup.slots.iter().enumerate() {
        // A step in the parameter itself, towards the inside of its range.
        let h = match slot.map {
            super::spec::Map::Linear => 1e-6 * (slot.hi - slot.lo),
            super::spec::Map::Log => 1e-6 * x[i],
        };
        let h = if x[i] + h <= slot.hi { h } else { -h };
        let mut ui = u.to_vec();
        ui[i] = slot.u_of(x[i] + h);
        let actual = slot.x_of(ui[i]) - x[i];
        if actual == 0.0 {
            continue;
        }
        let r = fitter::residuals(setup, sample, &ui, run)?;
        let scale = match slot.map {
            super::spec::Map::Linear => slot.hi - slot.lo,
            super::spec::Map::Log => x[i],
        };
        for k in 0..m {
            jac[(k, i)] = (r[k] - r0[k]) / actual * scale;
        }
    }
    let norms: Vec<f64> = (0..n).map(|i| jac.column(i).norm()).collect();
    let max = norms.iter().copied().fold(0.0, f64::max);
    if max == 0.0 {
        return Some((0..n).collect());
    }
    let mut out: Vec<usize> = (0..n).filter(|&i| norms[i] <= 1e-9 * max).collect();
    for (i, &norm) in norms.iter().enumerate() {
        if norm > 0.0 {
            let mut c = jac.column_mut(i);
            c /= norm;
        }
    }
    let svd = jac.svd(false, true);
    let vt = svd.v_t?;
    let smax = svd.singular_values.iter().copied().fold(0.0, f64::max);
    for (k, s) in svd.singular_values.iter().enumerate() {
        if *s < 1e-7 * smax {
            let row = vt.row(k);
            let worst = (0..n)
                .filter(|i| !out.contains(i))
                .max_by(|&a, &b| row[a].abs().total_cmp(&row[b].abs()));
            if let Some(w) = worst {
                out.push(w);
            }
        }
    }
    out.sort_unstable();
    Some(out)
}

/// All three errors of a parameter set on every valid measurement (reference precision);
/// `log_f` holds each measurement's [`log_values`].
pub fn final_errors(
    model: &'static dyn Model,
    params: &Params,
    data: &[Measurement],
    log_f: &[[f64; 3]],
    floor: f64,
    run: &Run<'_>,
) -> Option<Errors> {
    let brdf = model.prepare(params).ok()?;
    let comps = model.info().all_components();
    // A fixed unit (not one sized by the thread count): the partial sums, and so the errors
    // to the last bit, do not depend on the machine.
    let unit = fitter::CHUNK;
    let sums: Vec<ErrorSums> = data
        .par_chunks(unit)
        .zip(log_f.par_chunks(unit))
        .map(|(chunk, logs)| {
            if run.cancel.load(Ordering::Relaxed) {
                return None;
            }
            let wi: Vec<_> = chunk.iter().map(|m| m.wi).collect();
            let wo: Vec<_> = chunk.iter().map(|m| m.wo).collect();
            let mut vals = vec![[0.0; 3]; chunk.len()];
            brdf.eval_batch(&wi, &wo, comps, &mut vals);
            run.progress.fetch_add(chunk.len(), Ordering::Relaxed);
            let mut s = ErrorSums::default();
            for ((m, v), lf) in chunk.iter().zip(&vals).zip(logs) {
                s.add_with_log(m, *lf, *v, floor);
            }
            Some(s)
        })
        .collect::<Option<Vec<_>>>()?;
    let mut total = ErrorSums::default();
    for s in &sums {
        total.merge(s);
    }
    Some(total.errors())
}
