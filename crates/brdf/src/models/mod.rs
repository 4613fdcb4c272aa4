//! One model per file, all behind [`crate::Model`].

pub mod bagher_sgd;
pub mod cook_torrance;
pub mod guo_retro;
pub mod lambert;
pub mod low_microfacet;
pub mod low_smooth;

use crate::model::Model;

/// Every model of the service, in the order `/v1/models` lists them.
pub static MODELS: &[&dyn Model] = &[
    &lambert::Lambert,
    &cook_torrance::CookTorrance,
    &bagher_sgd::BagherSgd,
    &low_smooth::LowSmooth,
    &low_microfacet::LowMicrofacet,
    &guo_retro::GuoRetro,
];

/// The model of that name.
pub fn find(name: &str) -> Option<&'static dyn Model> {
    MODELS.iter().copied().find(|m| m.info().name == name)
}

/// kd/π per channel: the one diffuse term every model shares, so diffuse parts agree across
/// models bit for bit (`lambert.md`).
#[inline]
pub fn lambertian(kd: [f64; 3]) -> [f64; 3] {
    kd.map(|k| k * std::f64::consts::FRAC_1_PI)
}
