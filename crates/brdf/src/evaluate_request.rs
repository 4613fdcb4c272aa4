//! The body of `POST /v1/evaluate` and its validation into a job the batch driver runs
//! ([`crate::evaluate_into`]). Resolution goes through [`crate::request`], as for every
//! endpoint.

use crate::directions::{Directions, DirectionsInput, FieldError};
use crate::dtype::Dtype;
use crate::evaluate::{EvalOptions, Precision};
use crate::model::{Brdf, Components};
use crate::params::{ParamInput, Params};
use crate::request::{present, resolve_model, resolve_precision};
use serde::Deserialize;
use std::collections::BTreeMap;

/// The request body.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvaluateRequest {
    pub model: String,
    #[serde(default)]
    pub params: BTreeMap<String, ParamInput>,
    pub directions: DirectionsInput,
    #[serde(default, deserialize_with = "present")]
    pub components: Option<Vec<String>>,
    #[serde(default)]
    pub cosine_weighted: bool,
    #[serde(default, deserialize_with = "present")]
    pub precision: Option<String>,
    /// Kept as text so that a bad spelling is reported with the request's other mistakes.
    #[serde(default, deserialize_with = "present")]
    pub dtype: Option<String>,
}

/// A validated request, ready to evaluate.
pub struct EvaluateJob {
    pub model: &'static str,
    pub brdf: Box<dyn Brdf>,
    pub params: Params,
    pub directions: Directions,
    /// Which kind of direction set was asked for (`pairs`, `merl`, ...).
    pub kind: &'static str,
    pub components: Components,
    pub options: EvalOptions,
    /// `None`: not asked for (the encoder picks: JSON f64, binary f32).
    pub dtype: Option<Dtype>,
}

impl EvaluateJob {
    /// What the job costs at most, in units of one reference evaluation of `cook_torrance` at
    /// its defaults: its pairs weighted by the model's measured cost per evaluation at these
    /// parameters ([`crate::Model::evaluation_cost`], the reference path; `fast` costs less
    /// for every model).
    pub fn max_cost(&self) -> f64 {
        let per_pair =
            crate::models::find(self.model).map_or(1.0, |m| m.evaluation_cost(&self.params));
        self.directions.len() as f64 * per_pair
    }
}

impl EvaluateRequest {
    /// Direction pairs the request asks for (before validation; for the work limit).
    pub fn pairs(&self) -> u64 {
        self.directions.count()
    }

    /// Validates everything; all errors are reported, each with its JSON pointer.
    pub fn validate(self) -> Result<EvaluateJob, Vec<FieldError>> {
        let mut errors = Vec::new();
        let kind = self.directions.kind();
        let directions = match self.directions.validate_in_request() {
            Ok(d) => Some(d),
            Err(es) => {
                errors.extend(es);
                None
            }
        };
        let resolved = resolve_model(
            &self.model,
            &self.params,
            self.components.as_deref(),
            &mut errors,
        );
        let precision = resolve_precision(self.precision.as_deref(), &mut errors);
        let dtype = self.dtype.as_deref().and_then(|s| {
            let d = Dtype::parse(s);
            if d.is_none() {
                errors.push(FieldError::new("/dtype", Dtype::unknown(s)));
            }
            d
        });
        if let Some(r) = &resolved {
            if precision == Precision::Fast && r.brdf.fast().is_none() {
                errors.push(FieldError::new(
                    "/precision",
                    format!(
                        "precision \"fast\" is not available for model {}; use \"reference\"",
                        r.model.info().name
                    ),
                ));
            }
        }
        match (resolved, directions) {
            (Some(r), Some(directions)) if errors.is_empty() => Ok(EvaluateJob {
                model: r.model.info().name,
                brdf: r.brdf,
                params: r.params,
                directions,
                kind,
                components: r.components,
                options: EvalOptions {
                    components: r.components,
                    cosine_weighted: self.cosine_weighted,
                    precision,
                },
                dtype,
            }),
            _ => Err(errors),
        }
    }
}
