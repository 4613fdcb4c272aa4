//! `POST /v1/fit` (`docs/api.md`): the request and its validation into a [`FitJob`] (every error
//! at once, with JSON pointers). The run is in [`super::job`].

use super::answer::Held;
use super::job::{FitJob, ModelJob};
use super::metric::Metric;
use super::setup::Setup;
use super::spec::{fit_spec, FreeParam, FIT_SPECS};
use crate::directions::{DirectionsInput, FieldError};
use crate::evaluate::Precision;
use crate::measured::{MeasuredData, MeasuredMaterial};
use crate::params::{ParamInput, ParamKind, Params};
use serde::Deserialize;
use std::collections::BTreeMap;

/// How many valid measurements the optimiser sees when `samples` is not given. Sized so that
/// one model's fit of a full MERL material takes about a second on the service's shared 2-core
/// machine: 0.1–1.2 s for every model but `bagher_sgd` (about 4 s; its reference evaluation
/// costs about 0.6 µs), median over the survey's 21 pseudo-measurements
/// (`bench/results/fit_survey.md`).
pub const DEFAULT_SAMPLES: usize = 10_000;

/// The request body (`docs/api.md`, `POST /v1/fit`).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitRequest {
    pub data: DataSpec,
    #[serde(default)]
    pub models: ModelsInput,
    #[serde(default)]
    pub metric: Metric,
    #[serde(default)]
    pub samples: Option<SamplesInput>,
    #[serde(default)]
    pub seed: u64,
    #[serde(default)]
    pub tolerance: Option<f64>,
    #[serde(default)]
    pub precision: PrecisionInput,
}

/// `data`: `{"format": "merl"}`, `{"format": "npy", "directions": ...}` or
/// `{"directions": ..., "values": [[r, g, b], ...]}`, with optional `weights`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataSpec {
    #[serde(default)]
    pub format: Option<DataFormat>,
    #[serde(default)]
    pub directions: Option<DirectionsInput>,
    #[serde(default)]
    pub values: Option<Vec<Vec<f64>>>,
    #[serde(default)]
    pub weights: Option<Vec<f64>>,
}

/// Where the measurement values come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DataFormat {
    /// The `data` part is a MERL `.binary`.
    Merl,
    /// The `data` part is an `.npy` of shape [n, 3] or the directions' shape + [3].
    Npy,
}

/// The uploaded `data` part, parsed by the transport.
pub enum Upload {
    Merl(MeasuredMaterial),
    /// An `.npy` array: its shape and its values, flat in C order.
    Array {
        shape: Vec<usize>,
        values: Vec<f64>,
    },
}

/// `models`: `"all"` or a list of names and objects.
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub enum ModelsInput {
    Keyword(String),
    List(Vec<ModelEntry>),
}

impl Default for ModelsInput {
    fn default() -> Self {
        ModelsInput::Keyword("all".into())
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub enum ModelEntry {
    Name(String),
    Spec(ModelSpec),
}

/// `{"model", "fixed": {...}, "start": {...}, "free": [...]}`. `free` (an addition to
/// `docs/api.md`) names parameters the fitter would otherwise hold: a tied follower such as
/// `alpha_y` on isotropic data, or `bagher_sgd`'s fitted-G1 shape.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSpec {
    pub model: String,
    #[serde(default)]
    pub fixed: BTreeMap<String, ParamInput>,
    #[serde(default)]
    pub start: BTreeMap<String, ParamInput>,
    #[serde(default)]
    pub free: Vec<String>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub enum SamplesInput {
    Count(u64),
    Keyword(String),
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PrecisionInput {
    #[default]
    Reference,
    Fast,
}

/// Why a run stopped without an answer.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum FitError {
    Cancelled,
}

impl std::fmt::Display for FitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "fit cancelled")
    }
}

impl std::error::Error for FitError {}

impl FitRequest {
    /// Whether the request expects a `data` part, and of which kind.
    pub fn expects_part(&self) -> Option<DataFormat> {
        self.data.format
    }

    /// The measurements: from the uploaded part (`format` merl or npy) or inline.
    pub fn measured_data(&self, upload: Option<Upload>) -> Result<MeasuredData, Vec<FieldError>> {
        let d = &self.data;
        let dirs = |errors: &mut Vec<FieldError>| match &d.directions {
            Some(input) => match input.clone().validate() {
                Ok(x) => Some(x),
                Err(es) => {
                    errors.extend(es.into_iter().map(|e| {
                        FieldError::new(format!("/data/directions{}", e.pointer), e.detail)
                    }));
                    None
                }
            },
            None => {
                errors.push(FieldError::new("/data/directions", "is required"));
                None
            }
        };
        let weights = d.weights.as_deref();
        let mut errors = Vec::new();
        match (d.format, upload) {
            (Some(DataFormat::Merl), Some(Upload::Merl(material))) => {
                if d.directions.is_some() || d.values.is_some() {
                    errors.push(FieldError::new(
                        "/data",
                        "format merl takes its directions and values from the data part",
                    ));
                    return Err(errors);
                }
                MeasuredData::from_merl(&material, weights)
            }
            (Some(DataFormat::Npy), Some(Upload::Array { shape, values })) => {
                if d.values.is_some() {
                    errors.push(FieldError::new(
                        "/data/values",
                        "format npy takes its values from the data part",
                    ));
                }
                let dirs = dirs(&mut errors);
                match dirs {
                    Some(dirs) if errors.is_empty() => {
                        MeasuredData::explicit(&dirs, &values, &shape, weights)
                    }
                    _ => Err(errors),
                }
            }
            (Some(f), _) => Err(vec![FieldError::new(
                "/data/format",
                format!(
                    "format {} needs a multipart `data` part holding {}",
                    if f == DataFormat::Merl { "merl" } else { "npy" },
                    if f == DataFormat::Merl {
                        "a MERL .binary file"
                    } else {
                        "an .npy array"
                    }
                ),
            )]),
            (None, Some(_)) => Err(vec![FieldError::new(
                "/data/format",
                "a data part was sent: set format to merl or npy",
            )]),
            (None, None) => {
                let dirs = dirs(&mut errors);
                let Some(values) = &d.values else {
                    errors.push(FieldError::new(
                        "/data/values",
                        "is required for inline data ([[r, g, b], ...], one per direction pair)",
                    ));
                    return Err(errors);
                };
                match dirs {
                    Some(dirs) if errors.is_empty() => {
                        MeasuredData::from_rows(&dirs, values, weights)
                    }
                    _ => Err(errors),
                }
            }
        }
    }

    /// Validates the request against its data; every error at once.
    pub fn validate(&self, data: MeasuredData) -> Result<FitJob, Vec<FieldError>> {
        let mut errors = Vec::new();
        // (pointer of the entry, pointer of its model name, entry)
        let entries: Vec<(String, String, ModelSpec)> = match &self.models {
            ModelsInput::Keyword(k) if k == "all" => FIT_SPECS
                .iter()
                .map(|s| {
                    (
                        String::from("/models"),
                        String::from("/models"),
                        ModelSpec {
                            model: s.model.into(),
                            fixed: BTreeMap::new(),
                            start: BTreeMap::new(),
                            free: Vec::new(),
                        },
                    )
                })
                .collect(),
            ModelsInput::Keyword(k) => {
                errors.push(FieldError::new(
                    "/models",
                    format!("`{k}` is neither \"all\" nor a list of models"),
                ));
                Vec::new()
            }
            ModelsInput::List(list) => {
                if list.is_empty() {
                    errors.push(FieldError::new("/models", "must name at least one model"));
                }
                list.iter()
                    .enumerate()
                    .map(|(i, e)| match e {
                        ModelEntry::Name(n) => (
                            format!("/models/{i}"),
                            format!("/models/{i}"),
                            ModelSpec {
                                model: n.clone(),
                                fixed: BTreeMap::new(),
                                start: BTreeMap::new(),
                                free: Vec::new(),
                            },
                        ),
                        ModelEntry::Spec(s) => (
                            format!("/models/{i}"),
                            format!("/models/{i}/model"),
                            s.clone(),
                        ),
                    })
                    .collect()
            }
        };
        let mut models = Vec::new();
        let mut seen: Vec<String> = Vec::new();
        for (ptr, name_ptr, spec) in &entries {
            if seen.contains(&spec.model) {
                errors.push(FieldError::new(
                    name_ptr.clone(),
                    format!("model `{}` is listed twice", spec.model),
                ));
                continue;
            }
            seen.push(spec.model.clone());
            match model_job(spec, ptr, name_ptr, data.isotropic) {
                Ok(job) => models.push(job),
                Err(es) => errors.extend(es),
            }
        }
        let samples = match &self.samples {
            None => DEFAULT_SAMPLES,
            Some(SamplesInput::Count(0)) => {
                errors.push(FieldError::new(
                    "/samples",
                    "must be at least 1, or \"all\"",
                ));
                0
            }
            Some(SamplesInput::Count(n)) => (*n).min(usize::MAX as u64) as usize,
            Some(SamplesInput::Keyword(k)) if k == "all" => usize::MAX,
            Some(SamplesInput::Keyword(k)) => {
                errors.push(FieldError::new(
                    "/samples",
                    format!("`{k}` is neither a count nor \"all\""),
                ));
                0
            }
        };
        if let Some(t) = self.tolerance {
            if !t.is_finite() || t < 0.0 {
                errors.push(FieldError::new(
                    "/tolerance",
                    "must be a finite number >= 0",
                ));
            }
        }
        if !errors.is_empty() {
            return Err(errors);
        }
        Ok(FitJob {
            samples: samples.min(data.valid.len()),
            data,
            models,
            metric: self.metric,
            seed: self.seed,
            tolerance: self.tolerance,
            precision: match self.precision {
                PrecisionInput::Reference => Precision::Reference,
                PrecisionInput::Fast => Precision::Fast,
            },
        })
    }
}

/// Validates one model entry into its job.
fn model_job(
    spec: &ModelSpec,
    ptr: &str,
    name_ptr: &str,
    isotropic: bool,
) -> Result<ModelJob, Vec<FieldError>> {
    let mut errors = Vec::new();
    let Some(model) = crate::models::find(&spec.model) else {
        let known: Vec<&str> = FIT_SPECS.iter().map(|s| s.model).collect();
        return Err(vec![FieldError::new(
            name_ptr,
            format!(
                "unknown model `{}`; models that can be fitted: {}",
                spec.model,
                known.join(", ")
            ),
        )]);
    };
    let Some(fspec) = fit_spec(&spec.model) else {
        return Err(vec![FieldError::new(
            name_ptr,
            format!("model `{}` cannot be fitted", spec.model),
        )]);
    };
    let catalogue = model.info().parameters;
    for name in spec.fixed.keys() {
        if spec.start.contains_key(name) {
            errors.push(FieldError::new(
                format!("{ptr}/start/{name}"),
                "is also fixed; a parameter is either fixed or started",
            ));
        }
    }
    let resolve =
        |map: &BTreeMap<String, ParamInput>, field: &str, errors: &mut Vec<FieldError>| {
            if let Err(es) = Params::resolve(catalogue, map.iter().map(|(k, v)| (k.as_str(), v))) {
                errors.extend(
                    es.into_iter()
                        .map(|e| FieldError::new(format!("{ptr}/{field}/{}", e.param), e.detail)),
                );
            }
        };
    resolve(&spec.fixed, "fixed", &mut errors);
    resolve(&spec.start, "start", &mut errors);
    for name in spec.start.keys() {
        if catalogue
            .iter()
            .any(|c| c.name == name && c.kind == ParamKind::Enum)
        {
            errors.push(FieldError::new(
                format!("{ptr}/start/{name}"),
                "is a choice, not fitted: give it in `fixed`",
            ));
        }
    }
    let mut freed: Vec<&'static FreeParam> = Vec::new();
    for (j, name) in spec.free.iter().enumerate() {
        match fspec.params.iter().find(|p| p.name == name) {
            Some(p) if spec.fixed.contains_key(name) => errors.push(FieldError::new(
                format!("{ptr}/free/{j}"),
                format!("`{}` is also fixed", p.name),
            )),
            Some(p) => freed.push(p),
            None => errors.push(FieldError::new(
                format!("{ptr}/free/{j}"),
                format!(
                    "`{name}` is not a continuous parameter of {}; it has: {}",
                    fspec.model,
                    fspec
                        .params
                        .iter()
                        .map(|p| p.name)
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            )),
        }
    }
    if !errors.is_empty() {
        return Err(errors);
    }
    let merged = spec.fixed.iter().chain(spec.start.iter());
    let base = match Params::resolve(catalogue, merged.map(|(k, v)| (k.as_str(), v))) {
        Ok(p) => p,
        Err(es) => {
            return Err(es
                .into_iter()
                .map(|e| FieldError::new(format!("{ptr}/fixed/{}", e.param), e.detail))
                .collect())
        }
    };
    if let Err(e) = model.prepare(&base) {
        return Err(vec![FieldError::new(
            format!("{ptr}/fixed/{}", e.param),
            e.detail,
        )]);
    }
    let mut held = Vec::new();
    let mut ties = Vec::new();
    let mut free: Vec<&'static FreeParam> = Vec::new();
    for p in fspec.params {
        if spec.fixed.contains_key(p.name) {
            continue;
        }
        let requested = freed.iter().any(|f| f.name == p.name);
        let tie = fspec
            .isotropic_ties
            .iter()
            .find(|(follower, _)| *follower == p.name);
        if let (Some(&(follower, leader)), true, false) = (tie, isotropic, requested) {
            ties.push((follower, leader));
            held.push(Held {
                param: follower,
                reason: format!(
                    "tied to {leader}: the data's layout is isotropic (list both in `free` to fit them apart)"
                ),
            });
            continue;
        }
        if let (Some(reason), false) = (p.held, requested) {
            held.push(Held {
                param: p.name,
                reason: reason.to_string(),
            });
            continue;
        }
        free.push(p);
    }
    let width_free = free.iter().any(|p| p.name == fspec.width);
    let width_starts = if !width_free {
        Vec::new()
    } else if let Some(v) = spec.start.get(fspec.width) {
        match v {
            ParamInput::Number(x) => vec![*x],
            _ => Vec::new(),
        }
    } else {
        fspec.width_starts.to_vec()
    };
    Ok(ModelJob {
        setup: Setup::new(model, fspec, base, &free, ties),
        held,
        width_starts,
    })
}
