//! Directional albedo E(wo) = ∫ f(wi, wo) cos θi dωi per channel, with an error estimate
//! (`/v1/albedo`; `docs/formats.md` §4).
//!
//! Each requested component is integrated alone, with the rule its [`Lobe`] asks for, and the
//! results are summed (values and error estimates). Channels whose lobes coincide share one
//! integration. Everything is a fixed Gauss–Legendre product rule, so results are
//! deterministic.

use crate::directions::{Axis, FieldError};
use crate::dtype::Dtype;
use crate::evaluate::eval_pair;
use crate::geometry::from_angles;
use crate::model::{Brdf, Components};
use crate::params::{ParamInput, ParamValue};
use crate::quadrature::{integrate_cancellable, Estimate, Lobe, Rule};
use crate::request::{present, resolve_model, Resolved};
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Which direction is integrated. For reciprocal models both give the same numbers.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
pub enum Over {
    /// E(wo) = ∫ f(wi, wo) cos θi dωi, wo fixed (the albedo of `/v1/albedo`).
    #[default]
    #[serde(rename = "wi")]
    Incident,
    /// ∫ f(wi, wo) cos θo dωo, wi fixed: the energy a light direction sends out.
    #[serde(rename = "wo")]
    Outgoing,
}

/// How accurate an albedo must be.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Accuracy {
    /// This rule, whatever its error.
    Nodes(Rule),
    /// Double the rule from [`Accuracy::START`] until every channel's estimate is at most
    /// `tolerance` (absolute), up to [`Accuracy::MAX_RADIAL`] radial nodes.
    Tolerance(f64),
}

impl Accuracy {
    /// The default rule of `/v1/albedo`.
    pub const DEFAULT_RULE: Rule = Rule::new(256, 128);
    pub const START: Rule = Rule::new(32, 16);
    pub const MAX_RADIAL: usize = 2048;

    /// The most integrand evaluations one albedo value (one component) can cost.
    pub fn max_evaluations(&self) -> u64 {
        match self {
            Accuracy::Nodes(rule) => rule.evaluations(),
            Accuracy::Tolerance(_) => {
                let mut rule = Self::START;
                let mut total = rule.evaluations();
                while rule.radial < Self::MAX_RADIAL {
                    rule = rule.doubled();
                    total += rule.evaluations();
                }
                total
            }
        }
    }
}

impl Default for Accuracy {
    fn default() -> Self {
        Accuracy::Nodes(Self::DEFAULT_RULE)
    }
}

/// One albedo value per channel, its error estimate, and the rule that produced it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Albedo {
    pub estimate: Estimate,
    pub rule: Rule,
    /// False when a tolerance was asked for and the largest rule did not meet it.
    pub converged: bool,
}

/// The integral with one rule: each component alone, with its own lobe, summed.
pub fn albedo_with_rule(
    brdf: &dyn Brdf,
    fixed: DVec3,
    components: Components,
    over: Over,
    symmetric: bool,
    rule: Rule,
) -> Estimate {
    let never = AtomicBool::new(false);
    albedo_with_rule_cancellable(brdf, fixed, components, over, symmetric, rule, &never)
        .unwrap_or_default()
}

/// [`albedo_with_rule`], None once `cancel` is raised (polled once per ring of the rule).
pub fn albedo_with_rule_cancellable(
    brdf: &dyn Brdf,
    fixed: DVec3,
    components: Components,
    over: Over,
    symmetric: bool,
    rule: Rule,
    cancel: &AtomicBool,
) -> Option<Estimate> {
    let mut total = Estimate::default();
    if fixed.z <= 0.0 {
        return Some(total);
    }
    for component in components.list() {
        let only = Components::of(&[component]);
        let lobes: [Lobe<'_>; 3] = [0, 1, 2].map(|ch| brdf.integration_lobe(component, ch));
        let mut done = [false; 3];
        for ch in 0..3 {
            if done[ch] {
                continue;
            }
            let group: Vec<usize> = (ch..3)
                .filter(|&k| !done[k] && lobes[k].same_as(&lobes[ch]))
                .collect();
            let g = |v: DVec3| -> [f64; 3] {
                match over {
                    Over::Incident => eval_pair(brdf, v, fixed, only),
                    Over::Outgoing => eval_pair(brdf, fixed, v, only),
                }
            };
            let e = integrate_cancellable(&lobes[ch], fixed, symmetric, rule, &g, cancel)?;
            for &k in &group {
                total.value[k] += e.value[k];
                total.error[k] += e.error[k];
                done[k] = true;
            }
        }
    }
    Some(total)
}

/// The albedo at one fixed direction with the requested accuracy.
pub fn albedo(
    brdf: &dyn Brdf,
    fixed: DVec3,
    components: Components,
    over: Over,
    symmetric: bool,
    accuracy: Accuracy,
) -> Albedo {
    let never = AtomicBool::new(false);
    albedo_cancellable(brdf, fixed, components, over, symmetric, accuracy, &never)
        .expect("never cancelled")
}

/// [`albedo`], None once `cancel` is raised (polled once per ring of every rule, so at most
/// `rule.azimuthal` evaluations apart).
pub fn albedo_cancellable(
    brdf: &dyn Brdf,
    fixed: DVec3,
    components: Components,
    over: Over,
    symmetric: bool,
    accuracy: Accuracy,
    cancel: &AtomicBool,
) -> Option<Albedo> {
    let with = |rule: Rule| {
        albedo_with_rule_cancellable(brdf, fixed, components, over, symmetric, rule, cancel)
    };
    match accuracy {
        Accuracy::Nodes(rule) => Some(Albedo {
            estimate: with(rule)?,
            rule,
            converged: true,
        }),
        Accuracy::Tolerance(tol) => {
            let mut rule = Accuracy::START;
            loop {
                let estimate = with(rule)?;
                let ok = estimate.max_error() <= tol;
                if ok || rule.radial >= Accuracy::MAX_RADIAL {
                    return Some(Albedo {
                        estimate,
                        rule,
                        converged: ok,
                    });
                }
                rule = rule.doubled();
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The request of `/v1/albedo`: parsed by the server, validated and run here.

/// `accuracy` of a request: `{"nodes": n}` (radial nodes; azimuthal default n/2) or
/// `{"tolerance": t}` (absolute, per channel).
#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AccuracyInput {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nodes: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub azimuthal_nodes: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<f64>,
}

/// The largest node count a request may ask for in one dimension.
pub const MAX_NODES: u64 = 8192;

impl AccuracyInput {
    /// Validates against `pointer` (e.g. "/accuracy"). `default_rule` is used when absent.
    pub fn resolve(
        input: Option<&AccuracyInput>,
        default_rule: Rule,
        pointer: &str,
        errors: &mut Vec<FieldError>,
    ) -> Accuracy {
        let Some(a) = input else {
            return Accuracy::Nodes(default_rule);
        };
        let check_nodes = |n: u64, name: &str, errors: &mut Vec<FieldError>| -> usize {
            if !(2..=MAX_NODES).contains(&n) {
                errors.push(FieldError::new(
                    format!("{pointer}/{name}"),
                    format!("must be an integer in [2, {MAX_NODES}]"),
                ));
                2
            } else {
                n as usize
            }
        };
        match (a.nodes, a.tolerance) {
            (Some(_), Some(_)) => {
                errors.push(FieldError::new(
                    pointer.to_string(),
                    "give either `nodes` or `tolerance`, not both",
                ));
                Accuracy::Nodes(default_rule)
            }
            (None, Some(t)) => {
                if a.azimuthal_nodes.is_some() {
                    errors.push(FieldError::new(
                        format!("{pointer}/azimuthal_nodes"),
                        "only with `nodes`",
                    ));
                }
                if !(t.is_finite() && t > 0.0) {
                    errors.push(FieldError::new(
                        format!("{pointer}/tolerance"),
                        "must be a finite number > 0",
                    ));
                }
                Accuracy::Tolerance(t)
            }
            (n, None) => {
                let radial = match n {
                    Some(n) => check_nodes(n, "nodes", errors),
                    None => default_rule.radial,
                };
                let azimuthal = match a.azimuthal_nodes {
                    Some(m) => check_nodes(m, "azimuthal_nodes", errors),
                    None if n.is_some() => (radial / 2).max(2),
                    None => default_rule.azimuthal,
                };
                Accuracy::Nodes(Rule::new(radial, azimuthal))
            }
        }
    }
}

/// The body of `POST /v1/albedo`.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AlbedoRequest {
    pub model: String,
    #[serde(default)]
    pub params: BTreeMap<String, ParamInput>,
    /// Default: all the model's components.
    #[serde(
        default,
        deserialize_with = "present",
        skip_serializing_if = "Option::is_none"
    )]
    pub components: Option<Vec<String>>,
    /// Polar angles of the fixed direction (radians).
    pub theta_o: Axis,
    /// Azimuths of the fixed direction (radians); default [0].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phi_o: Option<Axis>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accuracy: Option<AccuracyInput>,
    /// `"wi"` (default: E(wo) = ∫ f cos θi dωi) or `"wo"` (∫ f cos θo dωo at wi = the axis
    /// direction; the energy test of non-reciprocal models).
    #[serde(default)]
    pub integrate_over: Over,
    /// Storage type of binary answers (`f32` default, `f16`); JSON always carries f64.
    #[serde(default)]
    pub dtype: Dtype,
}

/// A validated `/v1/albedo` request, ready to run.
pub struct AlbedoJob {
    pub resolved: Resolved,
    pub theta_o: Vec<f64>,
    pub phi_o: Vec<f64>,
    /// Whether the request gave `phi_o` (the output then has a φ axis).
    pub has_phi: bool,
    pub accuracy: Accuracy,
    pub over: Over,
}

/// The answer of `/v1/albedo`.
#[derive(Clone, Debug, Serialize)]
pub struct AlbedoTable {
    pub model: &'static str,
    pub params: BTreeMap<&'static str, ParamValue>,
    pub components: Vec<&'static str>,
    pub integrate_over: Over,
    pub theta_o: Vec<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub phi_o: Option<Vec<f64>>,
    /// [n_theta, 3] or [n_theta, n_phi, 3].
    pub shape: Vec<usize>,
    pub channels: [&'static str; 3],
    /// E per point and channel, flat, row-major in `shape`.
    pub values: Vec<f64>,
    /// The error estimate of each value (same layout).
    pub errors: Vec<f64>,
    pub max_error: f64,
    /// Radial and azimuthal nodes used per point (the largest, under a tolerance).
    pub rule: Rule,
    pub converged: bool,
    pub precision: &'static str,
    pub integration: &'static str,
    pub error_estimate: &'static str,
}

pub const INTEGRATION_TEXT: &str =
    "Gauss-Legendre product rule per component, nodes placed by the component's lobe \
     (microfacet: inverse CDF of D cos(theta_h) over the half vector; peaked lobes: graded \
     panels about the lobe axis; diffuse: cos^2(theta)); azimuth restricted to the arc above \
     the horizon";
pub const ERROR_ESTIMATE_TEXT: &str =
    "absolute difference to the same rule with half the nodes in each dimension, summed over \
     components";

impl AlbedoRequest {
    /// Validates everything; all errors are reported, each with its JSON pointer.
    pub fn validate(&self) -> Result<AlbedoJob, Vec<FieldError>> {
        let mut errors = Vec::new();
        let resolved = resolve_model(
            &self.model,
            &self.params,
            self.components.as_deref(),
            &mut errors,
        );
        self.theta_o.validate("/theta_o", &mut errors);
        if let Some(phi) = &self.phi_o {
            phi.validate("/phi_o", &mut errors);
        }
        let accuracy = AccuracyInput::resolve(
            self.accuracy.as_ref(),
            Accuracy::DEFAULT_RULE,
            "/accuracy",
            &mut errors,
        );
        self.dtype.check_f32_table("/dtype", &mut errors);
        let (Some(resolved), true) = (resolved, errors.is_empty()) else {
            return Err(errors);
        };
        let axis_values = |a: &Axis| (0..a.len() as usize).map(|i| a.at(i)).collect::<Vec<_>>();
        Ok(AlbedoJob {
            resolved,
            theta_o: axis_values(&self.theta_o),
            phi_o: self.phi_o.as_ref().map(axis_values).unwrap_or(vec![0.0]),
            has_phi: self.phi_o.is_some(),
            accuracy,
            over: self.integrate_over,
        })
    }

    /// An upper bound of the integrand evaluations, for the server's work limit (before
    /// validation; counts the axes as given).
    pub fn max_work(&self) -> u64 {
        let points = self
            .theta_o
            .len()
            .max(1)
            .saturating_mul(self.phi_o.as_ref().map_or(1, |a| a.len().max(1)));
        let comps = self.components.as_ref().map_or(3, |c| c.len().max(1)) as u64;
        let mut errs = Vec::new();
        let acc = AccuracyInput::resolve(
            self.accuracy.as_ref(),
            Accuracy::DEFAULT_RULE,
            "",
            &mut errs,
        );
        points
            .saturating_mul(comps)
            .saturating_mul(acc.max_evaluations())
    }
}

impl AlbedoJob {
    /// An upper bound of the work in reference-evaluation units (one unit = one reference
    /// evaluation of `cook_torrance` at its defaults): [`AlbedoRequest::max_work`]'s count
    /// for the validated axes and components, weighted by the model's
    /// [`Model::evaluation_cost`] at these parameters.
    pub fn max_cost(&self) -> f64 {
        let r = &self.resolved;
        let points = self.points() as f64;
        let comps = r.components.list().len() as f64;
        points * comps * self.accuracy.max_evaluations() as f64 * r.model.evaluation_cost(&r.params)
    }

    /// Runs every point (in parallel); `cancel` is polled once per ring of every point's rule.
    pub fn run(&self, cancel: &AtomicBool) -> Result<AlbedoTable, crate::EvalError> {
        self.run_with_progress(cancel, &AtomicUsize::new(0))
    }

    /// Points of the answer (the unit of [`AlbedoJob::run_with_progress`]'s counter).
    pub fn points(&self) -> usize {
        self.theta_o.len() * self.phi_o.len()
    }

    /// [`AlbedoJob::run`], adding 1 to `points_done` as each point finishes.
    pub fn run_with_progress(
        &self,
        cancel: &AtomicBool,
        points_done: &AtomicUsize,
    ) -> Result<AlbedoTable, crate::EvalError> {
        let r = &self.resolved;
        let info = r.model.info();
        let points: Vec<(f64, f64)> = self
            .theta_o
            .iter()
            .flat_map(|t| self.phi_o.iter().map(move |p| (*t, *p)))
            .collect();
        let results: Vec<Option<Albedo>> = points
            .par_iter()
            .map(|&(theta, phi)| {
                if cancel.load(Ordering::Relaxed) {
                    return None;
                }
                let fixed = from_angles(theta, phi);
                let symmetric = info.isotropic && fixed.y == 0.0;
                let a = albedo_cancellable(
                    r.brdf.as_ref(),
                    fixed,
                    r.components,
                    self.over,
                    symmetric,
                    self.accuracy,
                    cancel,
                )?;
                points_done.fetch_add(1, Ordering::Relaxed);
                Some(a)
            })
            .collect();
        let mut values = Vec::with_capacity(points.len() * 3);
        let mut errors = Vec::with_capacity(points.len() * 3);
        let mut rule = Rule::new(0, 0);
        let mut converged = true;
        for res in results {
            let a = res.ok_or(crate::EvalError::Cancelled)?;
            values.extend_from_slice(&a.estimate.value);
            errors.extend_from_slice(&a.estimate.error);
            if a.rule.radial > rule.radial {
                rule = a.rule;
            }
            converged &= a.converged;
        }
        let mut shape = vec![self.theta_o.len()];
        if self.has_phi {
            shape.push(self.phi_o.len());
        }
        shape.push(3);
        Ok(AlbedoTable {
            model: info.name,
            params: r.params.iter().map(|(k, v)| (k, v.clone())).collect(),
            components: r.components.list().iter().map(|c| c.name()).collect(),
            integrate_over: self.over,
            theta_o: self.theta_o.clone(),
            phi_o: self.has_phi.then(|| self.phi_o.clone()),
            shape,
            channels: ["r", "g", "b"],
            max_error: errors.iter().fold(0.0, |m: f64, e| m.max(*e)),
            values,
            errors,
            rule,
            converged,
            precision: "reference",
            integration: INTEGRATION_TEXT,
            error_estimate: ERROR_ESTIMATE_TEXT,
        })
    }
}
