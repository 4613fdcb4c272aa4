//! Special functions the models need to full double accuracy.

pub mod gamma;
pub mod pow_f32;
