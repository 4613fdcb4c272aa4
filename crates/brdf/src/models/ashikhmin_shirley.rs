//! Ashikhmin–Shirley anisotropic Phong BRDF (`docs/models/ashikhmin_shirley.md`): M. Ashikhmin,
//! P. Shirley, "An Anisotropic Phong BRDF Model", Journal of Graphics Tools 5(2), 2000,
//! eqs. 4 (specular) and 5 (coupled diffuse).
//!
//! With h the unit half vector, k = wi·h = wo·h and e = nu cos²φh + nv sin²φh:
//!
//!   f_s = sqrt((nu + 1)(nv + 1))/(8π) · hzᵉ · F(k) / (k · max(cos θi, cos θo)),
//!   F(k) = rs + (1 − rs)(1 − k)⁵,
//!   f_d = 28 rd/(23π) · (1 − rs) · (1 − (1 − cos θi/2)⁵) · (1 − (1 − cos θo/2)⁵).
//!
//! e and hzᵉ come from the components of the unnormalised H, so exponents up to 1e6 keep
//! their digits and h = n needs no special angle.

use super::fast_block::{blocks, gated, lobe_exp, DispatchedFast, BLOCK};
use crate::model::{Brdf, Component, Components, FastBrdf, Model, ModelInfo};
use crate::params::{ParamError, ParamSpec, Params};
use crate::simd::Isa;
use crate::special::f32_math;
use glam::DVec3;
use std::f64::consts::PI;

pub struct AshikhminShirley;

static INFO: ModelInfo = ModelInfo {
    name: "ashikhmin_shirley",
    title: "Ashikhmin-Shirley anisotropic Phong model",
    citation: "M. Ashikhmin, P. Shirley, An Anisotropic Phong BRDF Model, Journal of Graphics \
               Tools 5(2), 2000, pp. 25-32",
    components: &[Component::Diffuse, Component::Specular],
    isotropic: false,
    reciprocal: true,
    parameters: &[
        ParamSpec::rgb(
            "rd",
            0.5,
            0.0,
            1.0,
            "diffuse reflectance of the coupled diffuse term",
        ),
        ParamSpec::rgb(
            "rs",
            0.05,
            0.0,
            1.0,
            "specular reflectance at normal incidence (Schlick F0)",
        ),
        ParamSpec::scalar("nu", 100.0, 0.0, 1e6, "lobe exponent along the tangent +x"),
        ParamSpec::scalar(
            "nv",
            100.0,
            0.0,
            1e6,
            "lobe exponent along the bitangent +y",
        ),
    ],
};

impl Model for AshikhminShirley {
    fn info(&self) -> &'static ModelInfo {
        &INFO
    }

    fn prepare(&self, params: &Params) -> Result<Box<dyn Brdf>, ParamError> {
        Ok(Box::new(prepare_concrete(params)))
    }
}

fn prepare_concrete(params: &Params) -> Prepared {
    {
        let nu = params.scalar("nu");
        let nv = params.scalar("nv");
        let rs = params.rgb("rs");
        let rd = params.rgb("rd");
        let prefactor = ((nu + 1.0) * (nv + 1.0)).sqrt() / (8.0 * PI);
        let mut diffuse = [0.0; 3];
        for ch in 0..3 {
            diffuse[ch] = 28.0 * rd[ch] * (1.0 - rs[ch]) / (23.0 * PI);
        }
        Prepared {
            nu,
            nv,
            prefactor,
            rs,
            diffuse,
            prefactor_f32: (prefactor * super::f32_lobe_unbias()) as f32,
            rs_f32: rs.map(|v| v as f32),
            diffuse_f32: diffuse.map(|v| v as f32),
            isa: Isa::best(),
        }
    }
}

struct Prepared {
    nu: f64,
    nv: f64,
    /// sqrt((nu + 1)(nv + 1))/(8π).
    prefactor: f64,
    rs: [f64; 3],
    /// 28 rd (1 − rs)/(23π) per channel.
    diffuse: [f64; 3],
    /// `prefactor` times e^(−F32_LOBE_BIAS).
    prefactor_f32: f32,
    rs_f32: [f32; 3],
    diffuse_f32: [f32; 3],
    /// The instruction set of the f32 loop, chosen once per request.
    isa: Isa,
}

/// 1 − (1 − c/2)⁵ as (c/2)(1 + y + y² + y³ + y⁴) with y = 1 − c/2: all terms positive, so
/// it keeps its relative accuracy as c → 0 (the direct form cancels at grazing angles).
#[inline(always)]
fn diffuse_factor(c: f64) -> f64 {
    let x = 0.5 * c;
    let y = 1.0 - x;
    x * (1.0 + y * (1.0 + y * (1.0 + y * (1.0 + y))))
}

#[inline(always)]
fn diffuse_factor_f32(c: f32) -> f32 {
    let x = 0.5 * c;
    let y = 1.0 - x;
    x * (1.0 + y * (1.0 + y * (1.0 + y * (1.0 + y))))
}

/// The direction-pair quantities shared by both precisions, formed in f64.
struct PairGeometry {
    /// Hx², Hy², Hz² of the unnormalised H.
    hx2: f64,
    hy2: f64,
    hz2: f64,
    /// k = |H|/2 = ½(wi·h + wo·h) (exactly, since (wi + wo)·h = |H|): symmetric.
    k: f64,
    /// 1 − k = (1 − k²)/(1 + k) with 1 − k² = |wi − wo|²/4 for unit directions: no
    /// cancellation near k = 1, where (1 − k)⁵ alone is F when rs = 0.
    one_minus_k: f64,
}

#[inline(always)]
fn pair_geometry(wi: DVec3, wo: DVec3) -> PairGeometry {
    let big_h = wi + wo;
    let diff = wi - wo;
    let (hx2, hy2, hz2) = (big_h.x * big_h.x, big_h.y * big_h.y, big_h.z * big_h.z);
    let k = 0.5 * (hx2 + hy2 + hz2).sqrt();
    let one_minus_k = 0.25 * diff.length_squared() / (1.0 + k);
    PairGeometry {
        hx2,
        hy2,
        hz2,
        k,
        one_minus_k,
    }
}

impl Prepared {
    /// hzᵉ: (cos²θh)^(e/2) in log space.
    #[inline]
    fn lobe(&self, g: &PairGeometry) -> f64 {
        let sin2_part = g.hx2 + g.hy2;
        // At h = n the weight of nu and nv is undefined, and hzᵉ = 1 for any e.
        let e = if sin2_part > 0.0 {
            (self.nu * g.hx2 + self.nv * g.hy2) / sin2_part
        } else {
            self.nu
        };
        let len2 = sin2_part + g.hz2;
        let sin2 = sin2_part / len2;
        let log_cos2 = if sin2 < 0.5 {
            (-sin2).ln_1p()
        } else {
            (g.hz2 / len2).ln()
        };
        let x = 0.5 * e * log_cos2;
        if x < -745.0 {
            0.0
        } else {
            x.exp()
        }
    }
}

impl Brdf for Prepared {
    fn eval(&self, wi: DVec3, wo: DVec3, components: Components) -> [f64; 3] {
        let mut f = [0.0; 3];
        if components.has(Component::Diffuse) {
            let shape = diffuse_factor(wi.z) * diffuse_factor(wo.z);
            for (v, d) in f.iter_mut().zip(self.diffuse) {
                *v = d * shape;
            }
        }
        if components.has(Component::Specular) {
            let g = pair_geometry(wi, wo);
            let lobe = self.lobe(&g);
            if lobe > 0.0 {
                let schlick = g.one_minus_k.powi(5);
                let common = self.prefactor * lobe / (g.k * wi.z.max(wo.z));
                for (v, rs) in f.iter_mut().zip(self.rs) {
                    *v += common * (rs + (1.0 - rs) * schlick);
                }
            }
        }
        f
    }

    /// hz^e ≈ exp(−(nu s_x² + nv s_y²)/2) in the slope s = tan θh (cos φh, sin φh): 1/e at
    /// s = √(2/nu) along x and √(2/nv) along y (capped where an exponent is ~0).
    fn integration_lobe(
        &self,
        component: Component,
        _channel: usize,
    ) -> crate::quadrature::Lobe<'_> {
        match component {
            // Isotropic: the polar rule about n, with horizon arcs, is the more accurate.
            Component::Specular if self.nu == self.nv => crate::quadrature::Lobe::Peaked {
                axis: crate::quadrature::LobeAxis::Half,
                width: (2.0 / self.nu).sqrt().min(std::f64::consts::FRAC_PI_2),
            },
            Component::Specular => crate::quadrature::Lobe::Slopes {
                width_x: (2.0 / self.nu).sqrt().min(10.0),
                width_y: (2.0 / self.nv).sqrt().min(10.0),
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
        let prefactor = gated(components, Component::Specular, self.prefactor_f32);
        let rs = self.rs_f32;
        let mut b = FastBlock::new();
        for (wi, wo, out) in blocks(wi, wo, out) {
            // e/2 from nu/2 and nv/2 (exact halvings).
            b.geometry(0.5 * self.nu, 0.5 * self.nv, wi, wo);
            b.lobe_terms(prefactor);
            for (k, o) in out.iter_mut().enumerate() {
                let (shape, common, schlick) = (b.shape[k], b.common[k], b.common_schlick[k]);
                for ch in 0..3 {
                    o[ch] = diffuse[ch] * shape + common * rs[ch] + (1.0 - rs[ch]) * schlick;
                }
            }
        }
    }
}

/// The structure-of-arrays buffers of one block of the f32 path.
struct FastBlock {
    /// e/2, sin²θh and cos²θh in f64 (for the exponent).
    half_e: [f64; BLOCK],
    sin2: [f64; BLOCK],
    cos2: [f64; BLOCK],
    /// |H|² and |wi − wo|², formed in f64 and rounded once.
    len2: [f32; BLOCK],
    diff2: [f32; BLOCK],
    cos_i: [f32; BLOCK],
    cos_o: [f32; BLOCK],
    /// (e/2)·ln cos²θh, the lobe's exponent, in f64.
    x: [f64; BLOCK],
    /// The diffuse shape, prefactor·hzᵉ/(k max(cos)) (first hzᵉ alone), and that times
    /// (1 − k)⁵.
    shape: [f32; BLOCK],
    common: [f32; BLOCK],
    common_schlick: [f32; BLOCK],
}

impl FastBlock {
    fn new() -> FastBlock {
        FastBlock {
            half_e: [0.0; BLOCK],
            sin2: [0.0; BLOCK],
            cos2: [1.0; BLOCK],
            len2: [4.0; BLOCK],
            diff2: [0.0; BLOCK],
            cos_i: [1.0; BLOCK],
            cos_o: [1.0; BLOCK],
            x: [0.0; BLOCK],
            shape: [0.0; BLOCK],
            common: [0.0; BLOCK],
            common_schlick: [0.0; BLOCK],
        }
    }

    /// Stage 1, in f64 from the f64 directions (README, "f32 and sharp lobes"): the sums and
    /// differences of the directions, and e/2 itself (its relative rounding error reaches
    /// the lobe multiplied by the exponent's size, up to 104).
    #[inline(always)]
    fn geometry(&mut self, half_nu: f64, half_nv: f64, wi: &[DVec3], wo: &[DVec3]) {
        for (k, (a, b)) in wi.iter().zip(wo).enumerate() {
            let big_h = *a + *b;
            let (hx2, hy2, hz2) = (big_h.x * big_h.x, big_h.y * big_h.y, big_h.z * big_h.z);
            let sin2_part = hx2 + hy2;
            let len2 = sin2_part + hz2;
            // One division for 1/sin2_part and 1/len2, with sin2_part floored at 1e-200 so
            // that the product cannot underflow. Below the floor (h = n included) sin²θh
            // rounds to 0 in f32, so the lobe is e^0 = 1 whatever e is (and hzᵉ = 1 at
            // h = n, where the weight of nu and nv is undefined); e stays within [0, max(nu,
            // nv)] there.
            let inv = 1.0 / (sin2_part.max(1e-200) * len2);
            let inv_len2 = sin2_part.max(1e-200) * inv;
            let half_e = (half_nu * hx2 + half_nv * hy2) * (len2 * inv);
            let (sin2, cos2) = (sin2_part * inv_len2, hz2 * inv_len2);
            self.half_e[k] = half_e;
            self.sin2[k] = sin2;
            self.cos2[k] = cos2;
            self.len2[k] = len2 as f32;
            self.diff2[k] = (*a - *b).length_squared() as f32;
            self.cos_i[k] = a.z as f32;
            self.cos_o[k] = b.z as f32;
        }
    }

    /// Stage 2: straight-line f32 loops over the whole block (the log, the exp and the rest
    /// apart, so that the core overlaps iterations of each one's long dependency chain).
    #[inline(always)]
    fn lobe_terms(&mut self, prefactor: f32) {
        // The exponent (e/2) ln cos²θh reaches ~100: formed in f64 (`ln_complement_f64`).
        for k in 0..BLOCK {
            self.x[k] = self.half_e[k] * f32_math::ln_complement_f64(self.sin2[k], self.cos2[k]);
        }
        for k in 0..BLOCK {
            self.common[k] = lobe_exp(self.x[k]);
            // The diffuse shape here: independent work beside the exp's chain.
            self.shape[k] = diffuse_factor_f32(self.cos_i[k]) * diffuse_factor_f32(self.cos_o[k]);
        }
        for k in 0..BLOCK {
            let lobe = self.common[k];
            let (ci, co) = (self.cos_i[k], self.cos_o[k]);
            // k = |H|/2, and 1 − k = (1 − k²)/(1 + k) with 1 − k² = |wi − wo|²/4: no
            // cancellation near k = 1. One division gives 1/(k max(cos)) and 1/(1 + k).
            let half_len = 0.5 * self.len2[k].sqrt();
            let k_max_cos = half_len * ci.max(co);
            let inv = 1.0 / (k_max_cos * (1.0 + half_len));
            let one_minus_k = 0.25 * self.diff2[k] * (k_max_cos * inv);
            // Large factors first, so no intermediate leaves f32's normal range: the lobe
            // over k·max(cos) is ≤ 5e20, and (1 − k)⁵ is multiplied into it one factor at a
            // time instead of being formed alone (it is subnormal for 1 − k < 2e-8).
            let common = lobe * ((1.0 + half_len) * inv) * prefactor;
            let omk2 = one_minus_k * one_minus_k;
            self.common[k] = common;
            self.common_schlick[k] = common * one_minus_k * omk2 * omk2;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::ParamValue;

    /// The defaults and extreme exponents (`fast_block::check_dispatched`: baseline against
    /// the f64 reference to 1e-5, other builds against it bit for bit).
    #[test]
    fn kernels_match_reference_and_each_other() {
        let mut sets = Vec::new();
        for (nu, nv) in [
            (100.0, 100.0),
            (0.0, 0.0),
            (1.0, 1e6),
            (1e6, 1e6),
            (3e4, 7.0),
        ] {
            let mut params = Params::defaults(INFO.parameters);
            params.set("nu", ParamValue::Scalar(nu));
            params.set("nv", ParamValue::Scalar(nv));
            sets.push((format!("nu {nu} nv {nv}"), prepare_concrete(&params)));
        }
        let comps = Components::of(&[Component::Diffuse, Component::Specular]);
        super::super::fast_block::check_dispatched("ashikhmin_shirley kernels", comps, &sets);
    }
}
