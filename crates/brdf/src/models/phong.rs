//! Phong lobe about the mirror direction (`docs/models/phong.md`).
//!
//! - `original`: B. T. Phong, "Illumination for Computer Generated Pictures", CACM 18(6), 1975:
//!   the shading term ks·(R·V)ⁿ written as a BRDF, f_s = ks·cⁿ / cos θi (not reciprocal).
//! - `normalized`: R. R. Lewis, "Making Shaders More Physically Plausible", CGF 13(2), 1994,
//!   and Lafortune & Willems, KU Leuven CW197, 1994: f_s = ks·(n + 2)/(2π)·cⁿ.
//!
//! Here c = R(wi)·wo with R(wi) = (−wi_x, −wi_y, wi_z). The lobe is evaluated as
//! exp(n·log1p(−d)) with d = 1 − c = |R(wi) − wo|²/2 formed from components, so exponents up
//! to 1e6 keep their digits near the peak.

use super::fast_block::{gated, lobe_exp, per_block_lobe, DispatchedFast, LobeBlock, BLOCK};
use crate::model::{Brdf, Component, Components, FastBrdf, Model, ModelInfo};
use crate::params::{ParamError, ParamSpec, Params};
use crate::simd::Isa;
use crate::special::f32_math;
use glam::DVec3;
use std::f64::consts::PI;

pub struct Phong;

static INFO: ModelInfo = ModelInfo {
    name: "phong",
    title: "Phong specular lobe (energy-normalised or original)",
    citation: "B. T. Phong, Illumination for Computer Generated Pictures, CACM 18(6), 1975; \
               R. R. Lewis, Making Shaders More Physically Plausible, CGF 13(2), 1994",
    components: &[Component::Diffuse, Component::Specular],
    isotropic: true,
    // `original` divides by cos θi, so not every variant is reciprocal.
    reciprocal: false,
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
        ParamSpec::scalar("exponent", 32.0, 0.0, 1e6, "Phong exponent n of the lobe"),
        ParamSpec::choice(
            "variant",
            &["normalized", "original"],
            "lobe scale: normalized (n+2)/(2pi), or original 1975 term divided by cos(theta_i)",
        ),
    ],
};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Variant {
    Normalized,
    Original,
}

impl Model for Phong {
    fn info(&self) -> &'static ModelInfo {
        &INFO
    }

    fn prepare(&self, params: &Params) -> Result<Box<dyn Brdf>, ParamError> {
        Ok(Box::new(prepare_concrete(params)))
    }
}

fn prepare_concrete(params: &Params) -> Prepared {
    {
        let variant = match params.choice("variant") {
            "original" => Variant::Original,
            _ => Variant::Normalized,
        };
        let exponent = params.scalar("exponent");
        let ks = params.rgb("ks");
        let scale = match variant {
            Variant::Normalized => (exponent + 2.0) / (2.0 * PI),
            Variant::Original => 1.0,
        };
        let specular = ks.map(|k| k * scale);
        let diffuse = super::lambertian(params.rgb("kd"));
        Prepared {
            variant,
            exponent,
            diffuse,
            specular,
            diffuse_f32: diffuse.map(|v| v as f32),
            specular_f32: specular.map(|v| (v * super::f32_lobe_unbias()) as f32),
            isa: Isa::best(),
        }
    }
}

struct Prepared {
    variant: Variant,
    exponent: f64,
    /// kd/π per channel.
    diffuse: [f64; 3],
    /// ks times the variant's lobe scale, per channel.
    specular: [f64; 3],
    diffuse_f32: [f32; 3],
    /// `specular` times e^(−F32_LOBE_BIAS).
    specular_f32: [f32; 3],
    /// The instruction set of the f32 loop, chosen once per request.
    isa: Isa,
}

/// d = 1 − R(wi)·wo = |R(wi) − wo|²/2, from the components (no cancellation near the peak).
#[inline(always)]
fn one_minus_cos_alpha(wi: DVec3, wo: DVec3) -> f64 {
    let sx = wi.x + wo.x;
    let sy = wi.y + wo.y;
    let dz = wi.z - wo.z;
    0.5 * (sx * sx + sy * sy + dz * dz)
}

impl Prepared {
    /// cⁿ for c = 1 − d > 0, else 0 (also for n = 0: no pow(0, 0) = 1 past the clamp).
    #[inline]
    fn lobe(&self, d: f64) -> f64 {
        if d >= 1.0 {
            return 0.0;
        }
        let x = self.exponent * (-d).ln_1p();
        if x < -745.0 {
            0.0
        } else {
            x.exp()
        }
    }

    /// The f32 loop, monomorphised per variant so the inner loop has no variant branch.
    #[inline(always)]
    fn fast_loop<const ORIGINAL: bool>(
        &self,
        wi: &[DVec3],
        wo: &[DVec3],
        components: Components,
        out: &mut [[f32; 3]],
    ) {
        let diffuse = gated(components, Component::Diffuse, self.diffuse_f32);
        let specular = gated(components, Component::Specular, self.specular_f32);
        let lobe = PhongLobe::<ORIGINAL> {
            n: self.exponent,
            d: [0.0; BLOCK],
            c: [0.0; BLOCK],
            cos_i: [1.0; BLOCK],
            x: [0.0; BLOCK],
        };
        per_block_lobe(wi, wo, out, diffuse, specular, lobe);
    }
}

/// The f32 path's lobe per block: d, c = 1 − d, the exponent n ln c (f64: it reaches ~100,
/// see `ln_complement_f64`) and cos θi in f64 from the f64 directions (README, "f32 and sharp
/// lobes"); then the exponential and the rest in f32.
struct PhongLobe<const ORIGINAL: bool> {
    n: f64,
    d: [f64; BLOCK],
    c: [f64; BLOCK],
    cos_i: [f32; BLOCK],
    x: [f64; BLOCK],
}

impl<const ORIGINAL: bool> LobeBlock for PhongLobe<ORIGINAL> {
    #[inline(always)]
    fn fill(&mut self, wi: &[DVec3], wo: &[DVec3], s: &mut [f32; BLOCK]) {
        for (k, (a, b)) in wi.iter().zip(wo).enumerate() {
            self.d[k] = one_minus_cos_alpha(*a, *b);
            // Exact in f64 for d ≥ 1/2, where c is the small one.
            self.c[k] = 1.0 - self.d[k];
            if ORIGINAL {
                self.cos_i[k] = a.z as f32;
            }
        }
        // The log and the exp in loops of their own over the whole block (contiguous, fixed
        // trip count): each vectorises, and the core overlaps several iterations of each
        // one's long dependency chain.
        for k in 0..BLOCK {
            self.x[k] = self.n * f32_math::ln_complement_f64(self.d[k], self.c[k]);
        }
        for (k, s) in s.iter_mut().enumerate() {
            // c ≤ 0 selects 0 (also for n = 0: no pow(0, 0) = 1 past the clamp).
            let lobe = if self.c[k] > 0.0 {
                lobe_exp(self.x[k])
            } else {
                0.0
            };
            *s = if ORIGINAL { lobe / self.cos_i[k] } else { lobe };
        }
    }
}

impl Brdf for Prepared {
    fn eval(&self, wi: DVec3, wo: DVec3, components: Components) -> [f64; 3] {
        super::diffuse_plus_lobe(components, self.diffuse, self.specular, || {
            let lobe = self.lobe(one_minus_cos_alpha(wi, wo));
            if self.variant == Variant::Original {
                // wi.z is already raised to the cosine floor by the driver.
                lobe / wi.z
            } else {
                lobe
            }
        })
    }

    /// The lobe c^n about the mirror direction falls to 1/e at about √(2/n) rad.
    fn integration_lobe(
        &self,
        component: Component,
        _channel: usize,
    ) -> crate::quadrature::Lobe<'_> {
        match component {
            Component::Specular => crate::quadrature::Lobe::Peaked {
                axis: crate::quadrature::LobeAxis::Mirror,
                width: (2.0 / self.exponent).sqrt().min(std::f64::consts::PI),
            },
            _ => crate::quadrature::Lobe::Diffuse,
        }
    }

    fn reciprocal(&self) -> bool {
        self.variant == Variant::Normalized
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
        match self.variant {
            Variant::Normalized => self.fast_loop::<false>(wi, wo, components, out),
            Variant::Original => self.fast_loop::<true>(wi, wo, components, out),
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
        for variant in ["normalized", "original"] {
            for exponent in [0.0, 1.0, 30.0, 1e4, 1e6] {
                let mut params = Params::defaults(INFO.parameters);
                params.set("variant", ParamValue::Enum(variant));
                params.set("exponent", ParamValue::Scalar(exponent));
                sets.push((format!("{variant} n {exponent}"), prepare_concrete(&params)));
            }
        }
        let comps = Components::of(&[Component::Diffuse, Component::Specular]);
        super::super::fast_block::check_dispatched("phong kernels", comps, &sets);
    }
}
