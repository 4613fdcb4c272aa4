//! Special functions: double-precision ones for `reference` (Γ(s, x)) and f32 ones written
//! so that the `fast` loops calling them vectorise.

pub mod fast_f32;
pub mod gamma;
pub mod lobe_f32;
pub mod pow_f32;
