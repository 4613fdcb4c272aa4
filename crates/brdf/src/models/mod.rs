//! One model per file, all behind [`crate::Model`].

pub mod ashikhmin_shirley;
pub mod bagher_sgd;
pub mod blinn_phong;
pub mod cook_torrance;
pub(crate) mod fast_block;
pub mod guo_retro;
pub mod lambert;
pub mod low_microfacet;
pub mod low_smooth;
pub mod phong;
pub mod ward;

use crate::model::Model;

/// Every model of the service, in the order `/v1/models` lists them.
pub static MODELS: &[&dyn Model] = &[
    &lambert::Lambert,
    &phong::Phong,
    &blinn_phong::BlinnPhong,
    &cook_torrance::CookTorrance,
    &ward::Ward,
    &ashikhmin_shirley::AshikhminShirley,
    &bagher_sgd::BagherSgd,
    &low_smooth::LowSmooth,
    &low_microfacet::LowMicrofacet,
    &guo_retro::GuoRetro,
];

/// The model of that name.
pub fn find(name: &str) -> Option<&'static dyn Model> {
    MODELS.iter().copied().find(|m| m.info().name == name)
}

/// The reference value of a model whose terms are a constant diffuse row plus an amplitude
/// row times one scalar lobe: each term only when its component is asked for, and the lobe
/// not evaluated at all when the specular component is not (the f64 counterpart of
/// `fast_block::row`).
#[inline]
pub(crate) fn diffuse_plus_lobe(
    components: crate::model::Components,
    diffuse: [f64; 3],
    amplitude: [f64; 3],
    lobe: impl FnOnce() -> f64,
) -> [f64; 3] {
    use crate::model::Component;
    let mut f = if components.has(Component::Diffuse) {
        diffuse
    } else {
        [0.0; 3]
    };
    if components.has(Component::Specular) {
        let s = lobe();
        for (v, a) in f.iter_mut().zip(amplitude) {
            *v += a * s;
        }
    }
    f
}

/// kd/π per channel: the one diffuse term every model shares, so diffuse parts agree across
/// models bit for bit (`docs/models/lambert.md`).
#[inline]
pub fn lambertian(kd: [f64; 3]) -> [f64; 3] {
    kd.map(|k| k * std::f64::consts::FRAC_1_PI)
}

/// The f32 paths evaluate a lobe e^x (x ≤ 0, x ≥ −104) as e^(x + F32_LOBE_BIAS) times the
/// geometric factors, and fold e^(−F32_LOBE_BIAS) into the per-request constant. Without the
/// bias, e^x is subnormal below x ≈ −87 and loses its digits while factors up to 2.5e23
/// (1/cos, H·H/Hz⁴ at the floor) would still lift the product far above 1e-30; with it, the
/// intermediate stays normal (≥ e^−84) and below f32's maximum (e^20 · 2.5e23 ≈ 1.2e32).
pub const F32_LOBE_BIAS: f32 = 20.0;

/// e^(−F32_LOBE_BIAS), applied to per-request constants in f64 before rounding to f32.
pub fn f32_lobe_unbias() -> f64 {
    (-(F32_LOBE_BIAS as f64)).exp()
}
