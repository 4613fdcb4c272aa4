//! `brdf`: the evaluation core of `reflectance`.
//!
//! Models (one per file in [`models`], microfacet pieces in [`microfacet`]), direction sets
//! and conversions ([`directions`], [`geometry`]), the batch driver ([`evaluate`]),
//! quadrature and special functions. No async, no HTTP.

pub mod albedo;
pub mod directions;
pub mod dtype;
pub mod evaluate;
pub mod evaluate_request;
pub mod fit;
pub mod geometry;
pub mod lut;
pub mod mapping;
pub mod measured;
pub mod microfacet;
pub mod model;
pub mod models;
pub mod params;
pub mod quadrature;
pub mod request;
pub(crate) mod simd;
pub mod special;

pub use directions::{Directions, DirectionsInput, FieldError};
pub use dtype::Dtype;
pub use evaluate::{
    eval_pair, evaluate, evaluate_into, evaluate_range_uninit, evaluate_uninit, EvalError,
    EvalOptions, Precision, Written,
};
pub use evaluate_request::{EvaluateJob, EvaluateRequest};
pub use model::{Brdf, Component, Components, FastBrdf, Model, ModelInfo};
pub use params::{ParamError, ParamInput, ParamSpec, ParamValue, Params};
pub use quadrature::{Estimate, Lobe, LobeAxis, Rule};

/// Validates raw parameters against a model's catalogue and prepares the evaluator.
pub fn prepare<'a, I>(model: &dyn Model, params: I) -> Result<Box<dyn Brdf>, Vec<ParamError>>
where
    I: IntoIterator<Item = (&'a str, &'a ParamInput)>,
{
    let resolved = Params::resolve(model.info().parameters, params)?;
    model.prepare(&resolved).map_err(|e| vec![e])
}
