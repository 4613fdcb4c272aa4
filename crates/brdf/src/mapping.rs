//! How a lookup table's roughness coordinate r ∈ [0, 1] maps to a model parameter: a leaf
//! module, so that the models (which declare their default mapping, [`crate::model::LutSupport`])
//! and the tables (`crate::lut`) both use it without depending on each other.

use serde::{Deserialize, Serialize};

/// r ∈ [0, 1] → the model parameter p over [lo, hi].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mapping {
    /// p = lo + (hi − lo) r.
    #[default]
    Direct,
    /// p = lo + (hi − lo) r² (Disney/UE4/Filament α = r²).
    Perceptual,
    /// p = lo (hi/lo)^r, lo > 0.
    Log,
}

impl Mapping {
    pub fn apply(self, r: f64, lo: f64, hi: f64) -> f64 {
        match self {
            Mapping::Direct => lo + (hi - lo) * r,
            Mapping::Perceptual => lo + (hi - lo) * r * r,
            Mapping::Log => lo * (hi / lo).powf(r),
        }
    }
}
