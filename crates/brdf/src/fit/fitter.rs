//! One model fitted to a subsample: residuals evaluated in parallel chunks, a forward- (or, in
//! f32, central-) difference Jacobian that perturbs the three channels of a colour parameter in
//! one evaluation, the linear amplitudes solved at each start, a multi-start over the lobe
//! width, and Levenberg–Marquardt (the `levenberg-marquardt` crate, a MINPACK port) on the
//! unbounded variables of [`Setup`].

use super::metric::{Metric, Residuals};
use super::setup::Setup;
use crate::evaluate::Precision;
use crate::measured::Measurement;
use crate::model::{Component, Components};
use crate::params::{ParamValue, Params};
use glam::DVec3;
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Owned};
use rayon::prelude::*;
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};

/// Most pairs per parallel work unit; the cancel flag is polled once per unit, so a cancelled
/// fit stops after at most a few units per thread (well under 100 ms).
pub const CHUNK: usize = 8192;

/// Pairs per work unit for `n` pairs: about four units per thread, so that both cores stay
/// busy on subsamples of a few thousand, and at most [`CHUNK`].
pub fn chunk_len(n: usize) -> usize {
    let units = 4 * rayon::current_num_threads().max(1);
    n.div_ceil(units).clamp(256, CHUNK)
}

/// The measurements the optimiser sees.
pub struct Sample {
    pub wi: Vec<DVec3>,
    pub wo: Vec<DVec3>,
    pub residuals: Residuals,
    /// w·cos²θi: the weights of the linear amplitude solve (E1-like).
    pub lin_weight: Vec<f64>,
    /// The measured values (for the linear solve).
    pub value: Vec<[f64; 3]>,
}

impl Sample {
    /// The sample of some measurements for a metric (`floor`: its relative-error floor).
    pub fn of(data: &[Measurement], metric: Metric, floor: f64) -> Sample {
        Sample {
            wi: data.iter().map(|m| m.wi).collect(),
            wo: data.iter().map(|m| m.wo).collect(),
            residuals: Residuals::new(metric, data, floor),
            lin_weight: data.iter().map(|m| m.weight * m.cos_i * m.cos_i).collect(),
            value: data.iter().map(|m| m.value).collect(),
        }
    }

    pub fn len(&self) -> usize {
        self.wi.len()
    }

    pub fn is_empty(&self) -> bool {
        self.wi.is_empty()
    }
}

/// Shared state of a running fit: cancellation, progress and the evaluation count.
pub struct Run<'a> {
    pub cancel: &'a AtomicBool,
    pub progress: &'a AtomicUsize,
    pub evaluations: AtomicU64,
    pub precision: Precision,
}

impl Run<'_> {
    fn count(&self, n: usize) {
        self.evaluations.fetch_add(n as u64, Ordering::Relaxed);
        self.progress.fetch_add(n, Ordering::Relaxed);
    }
}

/// The residual vector of a parameter set; `None` when cancelled, when the model refuses the
/// parameters, or when a value is not finite.
pub fn residuals(setup: &Setup, sample: &Sample, u: &[f64], run: &Run<'_>) -> Option<DVector<f64>> {
    let params = setup.params(u);
    let brdf = setup.model.prepare(&params).ok()?;
    let comps = setup.model.info().all_components();
    let n = sample.len();
    let mut out = vec![0.0f64; 3 * n];
    let fast = match run.precision {
        Precision::Fast => brdf.fast(),
        Precision::Reference => None,
    };
    let unit = chunk_len(n);
    out.par_chunks_mut(3 * unit)
        .enumerate()
        .try_for_each(|(c, chunk)| {
            if run.cancel.load(Ordering::Relaxed) {
                return None;
            }
            let start = c * unit;
            let len = chunk.len() / 3;
            let (wi, wo) = (
                &sample.wi[start..start + len],
                &sample.wo[start..start + len],
            );
            let mut vals = vec![[0.0f64; 3]; len];
            match fast {
                Some(f) => {
                    let mut v32 = vec![[0.0f32; 3]; len];
                    f.eval_batch_f32(wi, wo, comps, &mut v32);
                    for (a, b) in vals.iter_mut().zip(&v32) {
                        *a = b.map(|x| x as f64);
                    }
                }
                None => brdf.eval_batch(wi, wo, comps, &mut vals),
            }
            run.count(len);
            sample.residuals.fill(start, &vals, chunk);
            Some(())
        })?;
    out.iter()
        .all(|r| r.is_finite())
        .then(|| DVector::from_vec(out))
}

/// The least-squares problem the crate's optimiser drives.
struct Problem<'a> {
    setup: &'a Setup,
    sample: &'a Sample,
    run: &'a Run<'a>,
    u: DVector<f64>,
    r: Option<DVector<f64>>,
    jacobians: Cell<usize>,
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, u: &DVector<f64>) {
        self.u.copy_from(u);
        self.r = residuals(self.setup, self.sample, self.u.as_slice(), self.run);
    }

    fn params(&self) -> DVector<f64> {
        self.u.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        self.r.clone()
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let r0 = self.r.as_ref()?;
        let m = r0.len();
        let n = self.u.len();
        let mut jac = DMatrix::<f64>::zeros(m, n);
        let central = self.run.precision == Precision::Fast;
        for group in &self.setup.groups {
            // Steps in the variables, whose useful range is about [−π/2, π/2]: √ε-sized
            // forward differences in f64, ∛ε-sized central differences in f32.
            let step = |s: usize| {
                let scale = self.u[s].abs().max(1.0);
                if central {
                    2e-3 * scale
                } else {
                    1.5e-8 * scale
                }
            };
            let mut up = self.u.clone();
            for &s in group {
                up[s] += step(s);
            }
            let r_up = residuals(self.setup, self.sample, up.as_slice(), self.run)?;
            let r_down = if central {
                let mut down = self.u.clone();
                for &s in group {
                    down[s] -= step(s);
                }
                Some(residuals(
                    self.setup,
                    self.sample,
                    down.as_slice(),
                    self.run,
                )?)
            } else {
                None
            };
            for &s in group {
                let h = step(s);
                let channel = self.setup.slots[s].channel;
                let mut col = jac.column_mut(s);
                for i in 0..m {
                    if channel.is_some_and(|c| c != i % 3) {
                        continue;
                    }
                    col[i] = match &r_down {
                        Some(rd) => (r_up[i] - rd[i]) / (2.0 * h),
                        None => (r_up[i] - r0[i]) / h,
                    };
                }
            }
        }
        // The crate counts residual evaluations only; the Jacobians are the iterations.
        self.jacobians.set(self.jacobians.get() + 1);
        Some(jac)
    }
}

/// The result of one Levenberg–Marquardt run.
pub struct Outcome {
    pub u: Vec<f64>,
    /// Σ residual² (the metric squared) on the sample.
    pub objective: f64,
    pub iterations: usize,
    pub converged: bool,
    pub cancelled: bool,
}

/// Runs the optimiser from `u0` for at most `patience · (n + 1)` residual evaluations.
pub fn minimise(
    setup: &Setup,
    sample: &Sample,
    run: &Run<'_>,
    u0: Vec<f64>,
    patience: usize,
) -> Outcome {
    let n = u0.len();
    let u_start = u0.clone();
    let mut problem = Problem {
        setup,
        sample,
        run,
        u: DVector::from_vec(u0.clone()),
        r: None,
        jacobians: Cell::new(0),
    };
    // The optimiser reads the residuals at the start before it sets any parameter.
    problem.set_params(&DVector::from_vec(u0));
    if n == 0 {
        let objective = problem
            .r
            .as_ref()
            .map_or(f64::INFINITY, |r| r.norm_squared());
        return Outcome {
            u: Vec::new(),
            objective,
            iterations: 0,
            converged: true,
            cancelled: run.cancel.load(Ordering::Relaxed),
        };
    }
    let lm = LevenbergMarquardt::new()
        .with_ftol(1e-10)
        .with_xtol(1e-10)
        .with_gtol(1e-12)
        .with_patience(patience.max(1));
    let (problem, report) = lm.minimize(problem);
    let cancelled = run.cancel.load(Ordering::Relaxed);
    // The crate stops on a non-finite step; should its parameters ever hold one, the start
    // (finite, inside the ranges) stands, so no fit returns a non-finite parameter.
    let u: Vec<f64> = if problem.u.iter().all(|v| v.is_finite()) {
        problem.u.iter().copied().collect()
    } else {
        u_start
    };
    // The crate may end on a rejected trial point; the objective is recomputed at the
    // parameters it returns so that the comparison between starts is exact.
    let objective = if cancelled {
        f64::INFINITY
    } else {
        residuals(setup, sample, &u, run).map_or(f64::INFINITY, |r| r.norm_squared())
    };
    Outcome {
        u,
        objective,
        iterations: problem.jacobians.get(),
        converged: report.termination.was_successful(),
        cancelled,
    }
}

/// Solves the model's linear amplitudes (diffuse and specular, per channel) for the shape in
/// `params`, by weighted least squares with weights w·cos²θi, clamped to their fitting ranges.
pub fn solve_amplitudes(
    setup: &Setup,
    sample: &Sample,
    params: &mut Params,
    run: &Run<'_>,
) -> Option<()> {
    let spec = setup.spec;
    let amp = |name: Option<&'static str>| {
        name.and_then(|n| spec.params.iter().find(|p| p.name == n))
            .filter(|p| setup.slots.iter().any(|s| s.name == p.name))
    };
    let (diffuse, specular) = (amp(spec.diffuse_amplitude), amp(spec.specular_amplitude));
    if diffuse.is_none() && specular.is_none() {
        return Some(());
    }
    let mut unit = params.clone();
    for p in [diffuse, specular].into_iter().flatten() {
        unit.set(p.name, ParamValue::Rgb([1.0; 3]));
    }
    let brdf = setup.model.prepare(&unit).ok()?;
    let basis = |c: Component| -> Option<Vec<[f64; 3]>> {
        let mut out = vec![[0.0; 3]; sample.len()];
        let comps = Components::of(&[c]);
        let unit = chunk_len(sample.len());
        let chunks: Vec<(usize, Vec<[f64; 3]>)> = (0..sample.len())
            .step_by(unit)
            .collect::<Vec<_>>()
            .par_iter()
            .map(|&start| {
                let end = (start + unit).min(sample.len());
                let mut v = vec![[0.0; 3]; end - start];
                brdf.eval_batch(
                    &sample.wi[start..end],
                    &sample.wo[start..end],
                    comps,
                    &mut v,
                );
                (start, v)
            })
            .collect();
        for (start, v) in chunks {
            out[start..start + v.len()].copy_from_slice(&v);
        }
        run.count(sample.len());
        (!run.cancel.load(Ordering::Relaxed)).then_some(out)
    };
    let d = match diffuse {
        Some(_) => Some(basis(Component::Diffuse)?),
        None => None,
    };
    let s = match specular {
        Some(_) => Some(basis(Component::Specular)?),
        None => None,
    };
    let mut a_out = [0.0; 3];
    let mut b_out = [0.0; 3];
    for c in 0..3 {
        // Normal equations of min Σ w (a D + b S − f)².
        let (mut dd, mut ds, mut ss, mut df, mut sf) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for k in 0..sample.len() {
            let w = sample.lin_weight[k];
            let dv = d.as_ref().map_or(0.0, |d| d[k][c]);
            let sv = s.as_ref().map_or(0.0, |s| s[k][c]);
            let f = sample.value[k][c];
            dd += w * dv * dv;
            ds += w * dv * sv;
            ss += w * sv * sv;
            df += w * dv * f;
            sf += w * sv * f;
        }
        let one = |num: f64, den: f64| if den > 0.0 { (num / den).max(0.0) } else { 0.0 };
        let det = dd * ss - ds * ds;
        let (mut a, mut b) = if det > 1e-12 * dd * ss && det > 0.0 {
            ((df * ss - sf * ds) / det, (sf * dd - df * ds) / det)
        } else {
            (one(df, dd), one(sf, ss))
        };
        if a < 0.0 {
            a = 0.0;
            b = one(sf, ss);
        }
        if b < 0.0 {
            b = 0.0;
            a = one(df, dd);
        }
        a_out[c] = a;
        b_out[c] = b;
    }
    if let Some(p) = diffuse {
        params.set(p.name, ParamValue::Rgb(a_out.map(|a| a.clamp(p.lo, p.hi))));
    }
    if let Some(p) = specular {
        params.set(p.name, ParamValue::Rgb(b_out.map(|b| b.clamp(p.lo, p.hi))));
    }
    Some(())
}
