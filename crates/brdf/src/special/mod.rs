//! Special functions: double-precision ones for `reference` (Γ(s, x)) and f32 ones written
//! so that the `fast` loops calling them vectorise.

pub mod f32_math;
pub mod gamma;
