//! The model-derived parts of `openapi/openapi.json`, generated from the registry.
//!
//! The document is hand-written except for these schemas under `components.schemas`, which
//! `reflectance openapi` rewrites in place (and a test checks are current):
//! `ModelName` (the enum of model names), `Params_<model>` (each model's parameters with
//! kinds, defaults and ranges), `EvaluateRequest_<model>` (a request for that model) and
//! `EvaluateRequest` (one of those, by `model`).

use brdf::model::Model;
use brdf::models::MODELS;
use brdf::params::{ParamDefault, ParamKind};
use brdf::Params;
use serde_json::{json, Map, Value};
use std::path::Path;
use std::process::ExitCode;

/// Names of the generated schemas (prefixes end with `_`).
pub const GENERATED_PREFIXES: [&str; 2] = ["Params_", "EvaluateRequest_"];

fn param_schema(spec: &brdf::ParamSpec) -> Value {
    let number = |default: Option<f64>| {
        let mut n = json!({"type": "number"});
        if let Some(lo) = spec.min {
            n["minimum"] = json!(lo);
        }
        if let Some(hi) = spec.max {
            n["maximum"] = json!(hi);
        }
        if let Some(d) = default {
            n["default"] = json!(d);
        }
        n
    };
    match (spec.kind, spec.default) {
        (ParamKind::Scalar, ParamDefault::Number(d)) => {
            let mut s = number(Some(d));
            s["description"] = json!(spec.description);
            s
        }
        (ParamKind::Rgb, d) => {
            let default = match d {
                ParamDefault::Rgb(v) => json!(v),
                ParamDefault::Number(x) => json!([x, x, x]),
                ParamDefault::Name(_) => Value::Null,
            };
            json!({
                "description": format!("{} (one number for all channels, or [r, g, b])", spec.description),
                "default": default,
                "oneOf": [
                    number(None),
                    {"type": "array", "items": number(None), "minItems": 3, "maxItems": 3}
                ]
            })
        }
        (ParamKind::Enum, d) => {
            let mut s = json!({
                "type": "string",
                "enum": spec.values.unwrap_or(&[]),
                "description": spec.description,
            });
            if let ParamDefault::Name(n) = d {
                s["default"] = json!(n);
            }
            s
        }
        (ParamKind::Scalar, _) => number(None),
    }
}

fn has_fast_path(model: &dyn Model) -> bool {
    let defaults = Params::defaults(model.info().parameters);
    model
        .prepare(&defaults)
        .map(|b| b.fast().is_some())
        .unwrap_or(false)
}

/// The generated schemas, by name.
pub fn generated_schemas() -> Map<String, Value> {
    let mut out = Map::new();
    let names: Vec<&str> = MODELS.iter().map(|m| m.info().name).collect();
    out.insert(
        "ModelName".into(),
        json!({"type": "string", "enum": names, "description": "A model of the registry (GET /v1/models)."}),
    );
    let mut one_of = Vec::new();
    let mut mapping = Map::new();
    for model in MODELS {
        let info = model.info();
        let mut props = Map::new();
        for p in info.parameters {
            props.insert(p.name.to_string(), param_schema(p));
        }
        out.insert(
            format!("Params_{}", info.name),
            json!({
                "type": "object",
                "description": format!("Parameters of `{}`; any left out take their defaults.", info.name),
                "properties": props,
                "additionalProperties": false,
            }),
        );
        let components: Vec<&str> = info.components.iter().map(|c| c.name()).collect();
        let precision: Vec<&str> = if has_fast_path(*model) {
            vec!["reference", "fast"]
        } else {
            vec!["reference"]
        };
        let req = format!("EvaluateRequest_{}", info.name);
        out.insert(
            req.clone(),
            json!({
                "type": "object",
                "description": format!("An evaluation of `{}` ({}).", info.name, info.title),
                "required": ["model", "directions"],
                "additionalProperties": false,
                "properties": {
                    "model": {"type": "string", "const": info.name},
                    "params": {"$ref": format!("#/components/schemas/Params_{}", info.name)},
                    "directions": {"$ref": "#/components/schemas/Directions"},
                    "components": {
                        "type": "array",
                        "description": "Terms to sum (default: all the model has).",
                        "minItems": 1,
                        "items": {"type": "string", "enum": components}
                    },
                    "cosine_weighted": {"type": "boolean", "default": false, "description": "Multiply by cos θi."},
                    "precision": {"type": "string", "enum": precision, "default": "reference",
                                  "description": "\"fast\" (f32 arithmetic) is offered where the model has a fast path."},
                    "dtype": {"$ref": "#/components/schemas/Dtype"}
                }
            }),
        );
        let r = format!("#/components/schemas/{req}");
        one_of.push(json!({"$ref": r}));
        mapping.insert(info.name.to_string(), json!(r));
    }
    out.insert(
        "EvaluateRequest".into(),
        json!({
            "description": "An evaluation request; its shape depends on `model`.",
            "oneOf": one_of,
            "discriminator": {"propertyName": "model", "mapping": mapping},
        }),
    );
    out
}

fn is_generated(name: &str) -> bool {
    name == "ModelName"
        || name == "EvaluateRequest"
        || GENERATED_PREFIXES.iter().any(|p| name.starts_with(p))
}

/// Replaces the generated schemas of `doc` with the registry's. Other schemas keep their
/// place; generated ones are removed and re-added at the end, in registry order.
pub fn sync_models(doc: &mut Value) {
    let Some(schemas) = doc
        .pointer_mut("/components/schemas")
        .and_then(Value::as_object_mut)
    else {
        return;
    };
    let keep: Vec<(String, Value)> = std::mem::take(schemas)
        .into_iter()
        .filter(|(k, _)| !is_generated(k))
        .collect();
    schemas.extend(keep);
    schemas.extend(generated_schemas());
}

/// The document text as the generator writes it (two-space indent, trailing newline).
pub fn render(doc: &Value) -> String {
    let mut s = serde_json::to_string_pretty(doc).unwrap_or_default();
    s.push('\n');
    s
}

/// `reflectance openapi [--check]`.
pub fn update_file(path: &Path, check: bool) -> ExitCode {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("{}: {e}", path.display());
            return ExitCode::FAILURE;
        }
    };
    let mut doc: Value = match serde_json::from_str(&text) {
        Ok(d) => d,
        Err(e) => {
            eprintln!("{}: not JSON: {e}", path.display());
            return ExitCode::FAILURE;
        }
    };
    sync_models(&mut doc);
    let new = render(&doc);
    if new == text {
        eprintln!("{} is up to date", path.display());
        return ExitCode::SUCCESS;
    }
    if check {
        eprintln!(
            "{} is out of date; run `cargo run -- openapi` to regenerate it",
            path.display()
        );
        return ExitCode::FAILURE;
    }
    if let Err(e) = std::fs::write(path, new) {
        eprintln!("{}: {e}", path.display());
        return ExitCode::FAILURE;
    }
    eprintln!("{} updated from the model registry", path.display());
    ExitCode::SUCCESS
}
