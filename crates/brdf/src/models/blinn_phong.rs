//! Blinn–Phong half-vector lobe (`docs/models/blinn_phong.md`).
//!
//! f_s = ks·C(n)·(cos θh)ⁿ with
//! - `original`: C = 1 (J. F. Blinn, "Models of Light Reflection for Computer Synthesized
//!   Pictures", SIGGRAPH 1977);
//! - `normalized`: C = (n + 2)(n + 4) / (8π (2^(−n/2) + n)) (F. Giesen, "Derivation of Phong
//!   and Blinn-Phong BRDF normalization factors", 2009), exact albedo ks at normal incidence;
//! - `approximate`: C = (n + 8)/(8π) (Akenine-Möller, Haines, Hoffman, *Real-Time Rendering*,
//!   3rd ed., 2008).
//!
//! The lobe is exp((n/2)·log(cos²θh)) with cos²θh and sin²θh taken from the components of the
//! unnormalised H = wi + wo, never pow(h_z, n).

use super::fast_block::{gated, lobe_exp, per_block_lobe, DispatchedFast, LobeBlock, BLOCK};
use crate::model::{Brdf, Component, Components, FastBrdf, Model, ModelInfo};
use crate::params::{ParamError, ParamSpec, Params};
use crate::simd::Isa;
use crate::special::f32_math;
use glam::DVec3;
use std::f64::consts::PI;

pub struct BlinnPhong;

static INFO: ModelInfo = ModelInfo {
    name: "blinn_phong",
    title: "Blinn-Phong specular lobe (exactly normalised, approximately normalised, or original)",
    citation: "J. F. Blinn, Models of Light Reflection for Computer Synthesized Pictures, \
               SIGGRAPH 1977; F. Giesen, Derivation of Phong and Blinn-Phong BRDF \
               normalization factors, 2009",
    components: &[Component::Diffuse, Component::Specular],
    isotropic: true,
    reciprocal: true,
    parameters: &[
        ParamSpec::rgb(
            "kd",
            0.5,
            0.0,
            1.0,
            "diffuse reflectance; diffuse term kd/pi",
        ),
        ParamSpec::rgb(
            "ks",
            0.5,
            0.0,
            1.0,
            "specular reflectance; the lobe's normal-incidence albedo when normalized",
        ),
        ParamSpec::scalar(
            "exponent",
            32.0,
            0.0,
            1e6,
            "Blinn-Phong exponent n on cos(theta_h)",
        ),
        ParamSpec::choice(
            "variant",
            &["normalized", "approximate", "original"],
            "lobe scale: exact normal-incidence normalisation, (n+8)/(8pi), or 1",
        ),
    ],
};

/// The lobe scale C(n) of each variant.
fn scale(variant: &str, n: f64) -> f64 {
    match variant {
        // 2^(−n/2) underflows harmlessly to 0 for n > 2148.
        "normalized" => (n + 2.0) * (n + 4.0) / (8.0 * PI * ((-0.5 * n).exp2() + n)),
        "approximate" => (n + 8.0) / (8.0 * PI),
        _ => 1.0,
    }
}

impl Model for BlinnPhong {
    fn info(&self) -> &'static ModelInfo {
        &INFO
    }

    fn prepare(&self, params: &Params) -> Result<Box<dyn Brdf>, ParamError> {
        Ok(Box::new(prepare_concrete(params)))
    }
}

fn prepare_concrete(params: &Params) -> Prepared {
    {
        let exponent = params.scalar("exponent");
        let c = scale(params.choice("variant"), exponent);
        let specular = params.rgb("ks").map(|k| k * c);
        let diffuse = super::lambertian(params.rgb("kd"));
        Prepared {
            half_exponent: 0.5 * exponent,
            diffuse,
            specular,
            diffuse_f32: diffuse.map(|v| v as f32),
            specular_f32: specular.map(|v| (v * super::f32_lobe_unbias()) as f32),
            isa: Isa::best(),
        }
    }
}

struct Prepared {
    /// n/2: the lobe is (cos²θh)^(n/2).
    half_exponent: f64,
    /// kd/π per channel.
    diffuse: [f64; 3],
    /// ks·C(n) per channel (the variant lives entirely in this constant).
    specular: [f64; 3],
    diffuse_f32: [f32; 3],
    /// `specular` times e^(−F32_LOBE_BIAS).
    specular_f32: [f32; 3],
    /// The instruction set of the f32 loop, chosen once per request.
    isa: Isa,
}

impl Prepared {
    /// (cos θh)ⁿ from the unnormalised H.
    #[inline]
    fn lobe(&self, wi: DVec3, wo: DVec3) -> f64 {
        let big_h = wi + wo;
        let sin2_part = big_h.x * big_h.x + big_h.y * big_h.y;
        let cos2_part = big_h.z * big_h.z;
        let len2 = sin2_part + cos2_part;
        let sin2 = sin2_part / len2;
        // log cos²θh: log1p(−sin²) near the normal, ln(cos²) where cos² is the small one.
        let log_cos2 = if sin2 < 0.5 {
            (-sin2).ln_1p()
        } else {
            (cos2_part / len2).ln()
        };
        let x = self.half_exponent * log_cos2;
        if x < -745.0 {
            0.0
        } else {
            x.exp()
        }
    }
}

impl Brdf for Prepared {
    fn eval(&self, wi: DVec3, wo: DVec3, components: Components) -> [f64; 3] {
        super::diffuse_plus_lobe(components, self.diffuse, self.specular, || {
            self.lobe(wi, wo)
        })
    }

    /// (cos θh)^n falls to 1/e at θh ≈ √(2/n) = 1/√(n/2).
    fn integration_lobe(
        &self,
        component: Component,
        _channel: usize,
    ) -> crate::quadrature::Lobe<'_> {
        match component {
            Component::Specular => crate::quadrature::Lobe::Peaked {
                axis: crate::quadrature::LobeAxis::Half,
                width: (1.0 / self.half_exponent)
                    .sqrt()
                    .min(std::f64::consts::FRAC_PI_2),
            },
            _ => crate::quadrature::Lobe::Diffuse,
        }
    }

    fn reciprocal(&self) -> bool {
        true
    }

    fn fast(&self) -> Option<&dyn FastBrdf> {
        Some(self)
    }
}

impl DispatchedFast for Prepared {
    fn isa(&self) -> Isa {
        self.isa
    }

    #[inline(always)]
    fn fast_body(&self, wi: &[DVec3], wo: &[DVec3], components: Components, out: &mut [[f32; 3]]) {
        let diffuse = gated(components, Component::Diffuse, self.diffuse_f32);
        let specular = gated(components, Component::Specular, self.specular_f32);
        let lobe = BlinnLobe {
            half_n: self.half_exponent,
            sin2: [0.0; BLOCK],
            cos2: [1.0; BLOCK],
            x: [0.0; BLOCK],
        };
        per_block_lobe(wi, wo, out, diffuse, specular, lobe);
    }
}

/// The f32 path's lobe per block: sin²θh and cos²θh from the components of H = wi + wo in
/// f64 (README, "f32 and sharp lobes": the sums cancel near the mirror configuration, the
/// squares do not), and the exponent (n/2) ln cos²θh in f64 (it reaches ~100, see
/// `ln_complement_f64`); then the exponential in f32.
struct BlinnLobe {
    half_n: f64,
    sin2: [f64; BLOCK],
    cos2: [f64; BLOCK],
    x: [f64; BLOCK],
}

impl LobeBlock for BlinnLobe {
    #[inline(always)]
    fn fill(&mut self, wi: &[DVec3], wo: &[DVec3], s: &mut [f32; BLOCK]) {
        for (k, (a, b)) in wi.iter().zip(wo).enumerate() {
            let big_h = *a + *b;
            let sin2_part = big_h.x * big_h.x + big_h.y * big_h.y;
            let cos2_part = big_h.z * big_h.z;
            let inv_len2 = 1.0 / (sin2_part + cos2_part);
            self.sin2[k] = sin2_part * inv_len2;
            self.cos2[k] = cos2_part * inv_len2;
        }
        // The log and the exp in loops of their own over the whole block: each vectorises,
        // and the core overlaps iterations of each one's dependency chain.
        for k in 0..BLOCK {
            self.x[k] = self.half_n * f32_math::ln_complement_f64(self.sin2[k], self.cos2[k]);
        }
        for (s, x) in s.iter_mut().zip(&self.x) {
            *s = lobe_exp(*x);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::ParamValue;

    /// Each variant at extreme and ordinary exponents (`fast_block::check_dispatched`:
    /// baseline against the f64 reference to 1e-5, other builds against it bit for bit).
    #[test]
    fn kernels_match_reference_and_each_other() {
        let mut sets = Vec::new();
        for variant in ["normalized", "approximate", "original"] {
            for exponent in [0.0, 1.0, 30.0, 1e4, 1e6] {
                let mut params = Params::defaults(INFO.parameters);
                params.set("variant", ParamValue::Enum(variant));
                params.set("exponent", ParamValue::Scalar(exponent));
                sets.push((format!("{variant} n {exponent}"), prepare_concrete(&params)));
            }
        }
        let comps = Components::of(&[Component::Diffuse, Component::Specular]);
        super::super::fast_block::check_dispatched("blinn_phong kernels", comps, &sets);
    }
}
