//! The answer of `POST /v1/fit` (`docs/api.md`).

use super::metric::{Errors, Metric};
use crate::params::{ParamValue, Params};
use serde::ser::SerializeMap;
use serde::{Serialize, Serializer};

#[derive(Clone, Debug, Serialize)]
pub struct FitAnswer {
    pub metric: Metric,
    pub data: DataSummary,
    /// Best first in `metric`.
    pub fits: Vec<FitResult>,
    /// Models no other fit beats in both error and cost, cheapest first.
    pub pareto: Vec<&'static str>,
    pub recommendation: Option<Recommendation>,
    /// Why `recommendation` is null (no tolerance given, or no fit within it); null otherwise.
    pub recommendation_note: Option<String>,
}

#[derive(Clone, Copy, Debug, Serialize)]
pub struct DataSummary {
    pub measurements: usize,
    pub valid: usize,
    pub used: usize,
}

#[derive(Clone, Debug, Serialize)]
pub struct FitResult {
    pub model: &'static str,
    /// Complete, in the form `/v1/evaluate` takes.
    pub params: ParamsOut,
    pub errors: Errors,
    pub cost_ns: CostNs,
    /// Jacobian evaluations over all starts.
    pub iterations: usize,
    /// Model evaluations (direction pairs) while fitting, finite differences included.
    pub evaluations: u64,
    pub time_ms: f64,
    /// The optimiser's own convergence test passed (not its evaluation budget).
    pub converged: bool,
    /// The parameters the optimiser varied.
    pub fitted: Vec<&'static str>,
    /// Parameters the fitter held or tied, and why.
    pub held: Vec<Held>,
    /// The arithmetic while fitting (`fast` falls back to `reference` without a fast path).
    pub precision: &'static str,
}

#[derive(Clone, Debug, Serialize)]
pub struct Held {
    pub param: &'static str,
    pub reason: String,
}

/// Nanoseconds per evaluation on the request's directions, single-threaded.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct CostNs {
    /// `null` when the model has no fast path.
    pub fast: Option<f64>,
    pub reference: f64,
}

impl CostNs {
    /// The cost the Pareto front and the recommendation use: `fast`, or `reference` for a
    /// model without a fast path.
    pub fn for_trade(&self) -> f64 {
        self.fast.unwrap_or(self.reference)
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct Recommendation {
    pub model: &'static str,
    pub params: ParamsOut,
    pub error: f64,
    pub cost_ns: f64,
    pub reason: String,
}

/// A parameter set as a JSON object in catalogue order.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamsOut(pub Vec<(&'static str, ParamValue)>);

impl ParamsOut {
    pub fn of(p: &Params) -> ParamsOut {
        ParamsOut(p.iter().map(|(n, v)| (n, v.clone())).collect())
    }

    pub fn get(&self, name: &str) -> Option<&ParamValue> {
        self.0.iter().find(|(n, _)| *n == name).map(|(_, v)| v)
    }
}

impl Serialize for ParamsOut {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            m.serialize_entry(k, v)?;
        }
        m.end()
    }
}
