//! Request resolution shared by every endpoint: the model by name, its parameters, the
//! components asked for and the precision. Each mistake gets one sentence and one JSON
//! Pointer (RFC 6901, `~` and `/` escaped) whichever endpoint it was sent to.

use crate::directions::FieldError;
use crate::evaluate::Precision;
use crate::model::{Brdf, Component, Components, Model, ModelInfo};
use crate::params::{ParamInput, Params};
use serde::{Deserialize, Deserializer};
use std::collections::BTreeMap;

/// The most mistakes of one list that a request's answer names.
pub const MAX_LISTED_ERRORS: usize = 20;

/// Escapes one JSON Pointer reference token (RFC 6901: `~` → `~0`, `/` → `~1`).
pub fn escape_token(token: &str) -> String {
    token.replace('~', "~0").replace('/', "~1")
}

/// For optional request fields that, when present, must not be `null` (the contract has no
/// nulls): `#[serde(default, deserialize_with = "present")]`.
pub fn present<'de, D, T>(d: D) -> Result<Option<T>, D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    T::deserialize(d).map(Some)
}

/// The model, validated parameters and prepared evaluator of a request.
pub struct Resolved {
    pub model: &'static dyn Model,
    pub params: Params,
    pub brdf: Box<dyn Brdf>,
    pub components: Components,
}

/// The registered model called `name`, or an error at `/model`.
pub fn find_model(name: &str, errors: &mut Vec<FieldError>) -> Option<&'static dyn Model> {
    let found = crate::models::find(name);
    if found.is_none() {
        let known: Vec<&str> = crate::models::MODELS
            .iter()
            .map(|m| m.info().name)
            .collect();
        errors.push(FieldError::new(
            "/model",
            format!("unknown model `{name}`; one of: {}", known.join(", ")),
        ));
    }
    found
}

/// The components a request names (`None`: all the model has), errors at `/components...`.
pub fn resolve_components(
    info: &ModelInfo,
    list: Option<&[String]>,
    errors: &mut Vec<FieldError>,
) -> Components {
    let Some(list) = list else {
        return info.all_components();
    };
    if list.is_empty() {
        errors.push(FieldError::new(
            "/components",
            "must name at least one component (leave it out for all)",
        ));
        return info.all_components();
    }
    let mut set = Components::NONE;
    let mut listed = 0;
    for (i, name) in list.iter().enumerate() {
        if listed == MAX_LISTED_ERRORS {
            // A hostile list of a million names gets a bounded answer (and bounded work).
            errors.push(FieldError::new(
                "/components",
                format!(
                    "{} names in all; only the first mistakes are listed",
                    list.len()
                ),
            ));
            break;
        }
        match Component::from_name(name).filter(|c| info.components.contains(c)) {
            Some(c) => set = set.with(c),
            None => {
                listed += 1;
                let names: Vec<&str> = info.components.iter().map(|c| c.name()).collect();
                errors.push(FieldError::new(
                    format!("/components/{i}"),
                    format!(
                        "`{name}` is not a component of {}; it has: {}",
                        info.name,
                        names.join(", ")
                    ),
                ));
            }
        }
    }
    set
}

/// `precision` of a request (default reference), errors at `/precision`.
pub fn resolve_precision(name: Option<&str>, errors: &mut Vec<FieldError>) -> Precision {
    match name {
        None | Some("reference") => Precision::Reference,
        Some("fast") => Precision::Fast,
        Some(other) => {
            errors.push(FieldError::new(
                "/precision",
                format!("`{other}` is not one of: reference, fast"),
            ));
            Precision::Reference
        }
    }
}

/// Looks the model up, validates parameters and components and prepares the evaluator.
/// Errors carry JSON pointers into the request (`/model`, `/params/<name>`,
/// `/components/<i>`); every mistake found is reported.
pub fn resolve_model(
    name: &str,
    params: &BTreeMap<String, ParamInput>,
    components: Option<&[String]>,
    errors: &mut Vec<FieldError>,
) -> Option<Resolved> {
    let model = find_model(name, errors)?;
    let info = model.info();
    let components = resolve_components(info, components, errors);
    let param_error = |param: &str, detail: String| {
        FieldError::new(format!("/params/{}", escape_token(param)), detail)
    };
    let params = match Params::resolve(info.parameters, params.iter().map(|(k, v)| (k.as_str(), v)))
    {
        Ok(p) => p,
        Err(es) => {
            errors.extend(es.into_iter().map(|e| param_error(&e.param, e.detail)));
            return None;
        }
    };
    let brdf = match model.prepare(&params) {
        Ok(b) => b,
        Err(e) => {
            errors.push(param_error(&e.param, e.detail));
            return None;
        }
    };
    Some(Resolved {
        model,
        params,
        brdf,
        components,
    })
}
