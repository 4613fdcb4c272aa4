//! The element type of a table as it is stored or sent: one definition for every endpoint.
//!
//! Requests may spell it as NumPy does (`float32`, `<f4`) or short (`f32`); lookup tables and
//! albedos hold f32 or f16 only (their values are computed in f32 or rounded to it), plain
//! tables also f64.

use serde::{Deserialize, Deserializer, Serialize};

/// Little-endian IEEE binary floats.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Dtype {
    F16,
    #[default]
    F32,
    F64,
}

impl Dtype {
    /// Every accepted spelling.
    pub const NAMES: [&'static str; 9] = [
        "float32", "float64", "float16", "<f4", "<f8", "<f2", "f32", "f64", "f16",
    ];

    pub fn parse(s: &str) -> Option<Dtype> {
        match s {
            "float32" | "<f4" | "f32" => Some(Dtype::F32),
            "float64" | "<f8" | "f64" => Some(Dtype::F64),
            "float16" | "<f2" | "f16" => Some(Dtype::F16),
            _ => None,
        }
    }

    /// The sentence a request with an unknown spelling gets.
    pub fn unknown(s: &str) -> String {
        format!("`{s}` is not one of: {}", Dtype::NAMES.join(", "))
    }

    /// The NumPy `descr`.
    pub fn descr(self) -> &'static str {
        match self {
            Dtype::F16 => "<f2",
            Dtype::F32 => "<f4",
            Dtype::F64 => "<f8",
        }
    }

    /// The NumPy name.
    pub fn name(self) -> &'static str {
        match self {
            Dtype::F16 => "float16",
            Dtype::F32 => "float32",
            Dtype::F64 => "float64",
        }
    }

    /// Bytes per element.
    pub fn size(self) -> usize {
        match self {
            Dtype::F16 => 2,
            Dtype::F32 => 4,
            Dtype::F64 => 8,
        }
    }

    /// For the tables whose values are f32 (`/v1/albedo` binary answers, `/v1/lut`): an error
    /// at `pointer` when f64 was asked for.
    pub fn check_f32_table(self, pointer: &str, errors: &mut Vec<crate::FieldError>) {
        if self == Dtype::F64 {
            errors.push(crate::FieldError::new(
                pointer,
                "this table is stored as f32 or f16; float64 is not offered",
            ));
        }
    }
}

impl<'de> Deserialize<'de> for Dtype {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        Dtype::parse(&s).ok_or_else(|| serde::de::Error::custom(Dtype::unknown(&s)))
    }
}
