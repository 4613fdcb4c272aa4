//! Special functions the models need to full double accuracy.

pub mod lobe_f32;
