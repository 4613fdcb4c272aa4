//! Fitting models to measured data (`docs/api.md`, `POST /v1/fit`): metrics ([`metric`]), what each
//! model frees ([`spec`], [`setup`]), the optimiser ([`fitter`]), the subsample ([`sample`]),
//! costs and the trade ([`cost`]), the request ([`request`]), the run ([`job`]) and the answer
//! ([`answer`]).

pub mod answer;
pub mod cost;
pub mod fitter;
pub mod job;
pub mod metric;
pub mod request;
pub mod sample;
pub mod setup;
pub mod spec;

pub use answer::{CostNs, FitAnswer, FitResult, Held, ParamsOut, Recommendation};
pub use job::{FitJob, ModelJob};
pub use metric::{Errors, Metric};
pub use request::{DataFormat, FitError, FitRequest, ModelsInput, Upload, DEFAULT_SAMPLES};
pub use spec::{fit_spec, FIT_SPECS};
