//! Special functions the models need to full double accuracy.

pub mod fast_f32;
pub mod gamma;
pub mod pow_f32;
