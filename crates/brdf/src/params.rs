//! Parameter catalogue and validated parameter sets.
//!
//! Each model publishes a static catalogue of [`ParamSpec`]s; a request's raw parameters
//! ([`ParamInput`]) are checked against it once, giving a [`Params`] that model code reads
//! with typed getters. Every refusal names the parameter and the allowed range.

use serde::{Deserialize, Serialize};
use std::fmt;

/// How a parameter is given.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ParamKind {
    /// One number shared by all channels.
    Scalar,
    /// One number per channel (a single number means the same in all three).
    Rgb,
    /// One of a fixed list of names.
    Enum,
}

/// A parameter's default value.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum ParamDefault {
    Number(f64),
    Rgb([f64; 3]),
    Name(&'static str),
}

/// One entry of a model's parameter catalogue, published as it is by the server.
#[derive(Clone, Debug, Serialize)]
pub struct ParamSpec {
    pub name: &'static str,
    pub kind: ParamKind,
    pub default: ParamDefault,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub values: Option<&'static [&'static str]>,
    pub description: &'static str,
}

impl ParamSpec {
    /// A scalar with an inclusive range.
    pub const fn scalar(
        name: &'static str,
        default: f64,
        min: f64,
        max: f64,
        description: &'static str,
    ) -> Self {
        ParamSpec {
            name,
            kind: ParamKind::Scalar,
            default: ParamDefault::Number(default),
            min: Some(min),
            max: Some(max),
            values: None,
            description,
        }
    }

    /// An rgb parameter whose default is the same in all channels.
    pub const fn rgb(
        name: &'static str,
        default: f64,
        min: f64,
        max: f64,
        description: &'static str,
    ) -> Self {
        Self::rgb3(name, [default; 3], min, max, description)
    }

    /// An rgb parameter with a per-channel default.
    pub const fn rgb3(
        name: &'static str,
        default: [f64; 3],
        min: f64,
        max: f64,
        description: &'static str,
    ) -> Self {
        ParamSpec {
            name,
            kind: ParamKind::Rgb,
            default: ParamDefault::Rgb(default),
            min: Some(min),
            max: Some(max),
            values: None,
            description,
        }
    }

    /// An enum; the first value is the default.
    pub const fn choice(
        name: &'static str,
        values: &'static [&'static str],
        description: &'static str,
    ) -> Self {
        ParamSpec {
            name,
            kind: ParamKind::Enum,
            default: ParamDefault::Name(values[0]),
            min: None,
            max: None,
            values: Some(values),
            description,
        }
    }
}

/// A raw parameter value as a client sent it.
///
/// Any JSON value deserialises: what is not a number, an array of numbers or a string becomes
/// [`ParamInput::Invalid`], so that a wrongly typed parameter is reported by
/// [`Params::resolve`] beside every other mistake of the request, with the same sentence on
/// every endpoint, instead of stopping the parse.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum ParamInput {
    Number(f64),
    Array(Vec<f64>),
    Name(String),
    /// Neither of the above (`true`, `null`, an object, an array holding a non-number).
    #[serde(serialize_with = "serialize_invalid")]
    Invalid,
}

fn serialize_invalid<S: serde::Serializer>(s: S) -> Result<S::Ok, S::Error> {
    s.serialize_unit()
}

impl<'de> Deserialize<'de> for ParamInput {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(ParamInputVisitor)
    }
}

struct ParamInputVisitor;

impl<'de> serde::de::Visitor<'de> for ParamInputVisitor {
    type Value = ParamInput;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("a number, an array of numbers or a name")
    }
    fn visit_f64<E>(self, v: f64) -> Result<ParamInput, E> {
        Ok(ParamInput::Number(v))
    }
    fn visit_i64<E>(self, v: i64) -> Result<ParamInput, E> {
        Ok(ParamInput::Number(v as f64))
    }
    fn visit_u64<E>(self, v: u64) -> Result<ParamInput, E> {
        Ok(ParamInput::Number(v as f64))
    }
    fn visit_str<E>(self, v: &str) -> Result<ParamInput, E> {
        Ok(ParamInput::Name(v.to_string()))
    }
    fn visit_bool<E>(self, _: bool) -> Result<ParamInput, E> {
        Ok(ParamInput::Invalid)
    }
    fn visit_unit<E>(self) -> Result<ParamInput, E> {
        Ok(ParamInput::Invalid)
    }
    fn visit_none<E>(self) -> Result<ParamInput, E> {
        Ok(ParamInput::Invalid)
    }
    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<ParamInput, A::Error> {
        // Every element is read (so the parse goes on); one non-number spoils the array.
        let mut values = Vec::new();
        let mut all_numbers = true;
        while let Some(item) = seq.next_element::<ParamInput>()? {
            match item {
                ParamInput::Number(x) if all_numbers => values.push(x),
                _ => all_numbers = false,
            }
        }
        Ok(if all_numbers {
            ParamInput::Array(values)
        } else {
            ParamInput::Invalid
        })
    }
    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<ParamInput, A::Error> {
        while map
            .next_entry::<serde::de::IgnoredAny, serde::de::IgnoredAny>()?
            .is_some()
        {}
        Ok(ParamInput::Invalid)
    }
}

/// A validated parameter value.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum ParamValue {
    Scalar(f64),
    Rgb([f64; 3]),
    Enum(&'static str),
}

/// Why a parameter was refused.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParamError {
    /// The parameter's name, as the client wrote it.
    pub param: String,
    pub detail: String,
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "parameter `{}`: {}", self.param, self.detail)
    }
}

impl std::error::Error for ParamError {}

/// A complete, validated parameter set: every catalogue entry has a value.
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    values: Vec<(&'static str, ParamValue)>,
}

fn range_text(spec: &ParamSpec) -> String {
    match (spec.min, spec.max) {
        (Some(lo), Some(hi)) => format!("[{lo}, {hi}]"),
        _ => String::from("any finite number"),
    }
}

fn check_number(spec: &ParamSpec, v: f64) -> Result<f64, String> {
    if !v.is_finite() {
        return Err(format!("must be a finite number in {}", range_text(spec)));
    }
    let lo = spec.min.unwrap_or(f64::NEG_INFINITY);
    let hi = spec.max.unwrap_or(f64::INFINITY);
    if v < lo || v > hi {
        return Err(format!(
            "{v} is outside the allowed range {}",
            range_text(spec)
        ));
    }
    Ok(v)
}

impl Params {
    /// Every parameter at its default.
    pub fn defaults(catalogue: &[ParamSpec]) -> Params {
        let values = catalogue
            .iter()
            .map(|s| {
                let v = match s.default {
                    ParamDefault::Number(x) => ParamValue::Scalar(x),
                    ParamDefault::Rgb(x) => ParamValue::Rgb(x),
                    ParamDefault::Name(n) => ParamValue::Enum(n),
                };
                (s.name, v)
            })
            .collect();
        Params { values }
    }

    /// Validates client input against the catalogue; absent names take their defaults.
    /// All errors are reported, not only the first.
    pub fn resolve<'a, I>(catalogue: &[ParamSpec], input: I) -> Result<Params, Vec<ParamError>>
    where
        I: IntoIterator<Item = (&'a str, &'a ParamInput)>,
    {
        let mut params = Params::defaults(catalogue);
        let mut errors = Vec::new();
        for (name, raw) in input {
            let Some(spec) = catalogue.iter().find(|s| s.name == name) else {
                let known: Vec<&str> = catalogue.iter().map(|s| s.name).collect();
                errors.push(ParamError {
                    param: name.to_string(),
                    detail: format!("unknown parameter; this model has: {}", known.join(", ")),
                });
                continue;
            };
            match Self::check(spec, raw) {
                Ok(v) => params.set(spec.name, v),
                Err(detail) => errors.push(ParamError {
                    param: name.to_string(),
                    detail,
                }),
            }
        }
        if errors.is_empty() {
            Ok(params)
        } else {
            Err(errors)
        }
    }

    fn check(spec: &ParamSpec, raw: &ParamInput) -> Result<ParamValue, String> {
        match (spec.kind, raw) {
            (ParamKind::Scalar, ParamInput::Number(x)) => {
                check_number(spec, *x).map(ParamValue::Scalar)
            }
            (ParamKind::Scalar, _) => Err(format!("must be a number in {}", range_text(spec))),
            (ParamKind::Rgb, ParamInput::Number(x)) => {
                check_number(spec, *x).map(|x| ParamValue::Rgb([x; 3]))
            }
            (ParamKind::Rgb, ParamInput::Array(a)) if a.len() == 3 => {
                let mut rgb = [0.0; 3];
                for (c, v) in a.iter().enumerate() {
                    rgb[c] = check_number(spec, *v)
                        .map_err(|e| format!("channel {}: {e}", ["r", "g", "b"][c]))?;
                }
                Ok(ParamValue::Rgb(rgb))
            }
            (ParamKind::Rgb, _) => Err(format!(
                "must be a number or an array [r, g, b] of numbers in {}",
                range_text(spec)
            )),
            (ParamKind::Enum, ParamInput::Name(n)) => {
                let values = spec.values.unwrap_or(&[]);
                values
                    .iter()
                    .find(|v| **v == n.as_str())
                    .map(|v| ParamValue::Enum(v))
                    .ok_or_else(|| format!("`{n}` is not one of: {}", values.join(", ")))
            }
            (ParamKind::Enum, _) => Err(format!(
                "must be one of: {}",
                spec.values.unwrap_or(&[]).join(", ")
            )),
        }
    }

    /// Sets a value by catalogue name (used by callers that sweep a parameter, e.g. LUTs).
    /// The caller is responsible for keeping it in range.
    pub fn set(&mut self, name: &'static str, value: ParamValue) {
        if let Some(slot) = self.values.iter_mut().find(|(n, _)| *n == name) {
            slot.1 = value;
        }
    }

    /// The validated value of a parameter, if the model has it.
    pub fn get(&self, name: &str) -> Option<&ParamValue> {
        self.values.iter().find(|(n, _)| *n == name).map(|(_, v)| v)
    }

    /// A scalar parameter. Panics if the model's own catalogue lacks it (a programming error,
    /// never a client error: client input is validated by [`Params::resolve`]).
    pub fn scalar(&self, name: &str) -> f64 {
        match self.get(name) {
            Some(ParamValue::Scalar(x)) => *x,
            Some(ParamValue::Rgb(x)) => x[0],
            _ => panic!("model bug: no scalar parameter `{name}` in its catalogue"),
        }
    }

    /// An rgb parameter (a scalar is broadcast).
    pub fn rgb(&self, name: &str) -> [f64; 3] {
        match self.get(name) {
            Some(ParamValue::Rgb(x)) => *x,
            Some(ParamValue::Scalar(x)) => [*x; 3],
            _ => panic!("model bug: no rgb parameter `{name}` in its catalogue"),
        }
    }

    /// An enum parameter's chosen name.
    pub fn choice(&self, name: &str) -> &'static str {
        match self.get(name) {
            Some(ParamValue::Enum(n)) => n,
            _ => panic!("model bug: no enum parameter `{name}` in its catalogue"),
        }
    }

    /// All values, in catalogue order (for metadata in responses).
    pub fn iter(&self) -> impl Iterator<Item = (&'static str, &ParamValue)> {
        self.values.iter().map(|(n, v)| (*n, v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CAT: &[ParamSpec] = &[
        ParamSpec::rgb("kd", 0.5, 0.0, 1.0, "diffuse"),
        ParamSpec::scalar("roughness", 0.3, 1e-4, 2.0, "roughness"),
        ParamSpec::choice("variant", &["a", "b"], "variant"),
    ];

    #[test]
    fn defaults_and_overrides() {
        let input = [
            ("kd".to_string(), ParamInput::Array(vec![0.1, 0.2, 0.3])),
            ("variant".to_string(), ParamInput::Name("b".into())),
        ];
        let p = Params::resolve(CAT, input.iter().map(|(k, v)| (k.as_str(), v))).unwrap();
        assert_eq!(p.rgb("kd"), [0.1, 0.2, 0.3]);
        assert_eq!(p.scalar("roughness"), 0.3);
        assert_eq!(p.choice("variant"), "b");
    }

    #[test]
    fn errors_name_the_parameter() {
        let input = [
            ("roughness".to_string(), ParamInput::Number(5.0)),
            ("nope".to_string(), ParamInput::Number(1.0)),
            ("kd".to_string(), ParamInput::Array(vec![0.1, 0.2])),
            ("variant".to_string(), ParamInput::Name("c".into())),
        ];
        let e = Params::resolve(CAT, input.iter().map(|(k, v)| (k.as_str(), v))).unwrap_err();
        let names: Vec<&str> = e.iter().map(|e| e.param.as_str()).collect();
        assert_eq!(names, ["roughness", "nope", "kd", "variant"]);
        assert!(e[0].detail.contains("[0.0001, 2]"), "{}", e[0].detail);
    }
}
