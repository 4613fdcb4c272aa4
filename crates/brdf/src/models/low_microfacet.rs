//! Löw et al. microfacet BRDF: J. Löw, J. Kronander, A. Ynnerman, J. Unger, "BRDF models for
//! accurate and efficient rendering of glossy surfaces", ACM TOG 31(1), 2012, eq. 15 as
//! implemented by bsdfbenchmark/bbm `lowmicrofacet.h` (`docs/models/low_microfacet.md`).
//!
//! f = ρd/π + A·D(h)·G·F(η, cos θd)/(k cos θi cos θo), assembled from the pieces
//! [`crate::microfacet::abc::Abc`] (D, unnormalised), [`crate::microfacet::shadowing::v_cavity`]
//! (G) and [`crate::microfacet::fresnel::Dielectric`] (F). k = π reproduces the published fits
//! (bbm: their supplement carries an extra factor π); k = 1 is eq. 15 as printed.

use super::fast_block::{gated, per_block, BLOCK};
use crate::mapping::Mapping;
use crate::microfacet::abc::Abc;
use crate::microfacet::fresnel::Dielectric;
use crate::microfacet::shadowing::v_cavity;
use crate::microfacet::HalfVector;
use crate::model::{Brdf, Component, Components, FastBrdf, LutSupport, Model, ModelInfo};
use crate::models::low_smooth::fresnel_f32;
use crate::params::{ParamError, ParamSpec, Params};
use crate::special::f32_math;
use glam::DVec3;
use std::f64::consts::PI;

pub struct LowMicrofacet;

static INFO: ModelInfo = ModelInfo {
    name: "low_microfacet",
    title: "Löw et al. microfacet BRDF (ABC distribution, V-cavity shadowing, exact Fresnel)",
    citation: "J. Löw, J. Kronander, A. Ynnerman, J. Unger, \"BRDF models for accurate and \
               efficient rendering of glossy surfaces\", ACM Transactions on Graphics 31(1), \
               Article 9, 2012, doi:10.1145/2077341.2077350 (eq. 15)",
    components: &[Component::Diffuse, Component::Specular],
    isotropic: true,
    reciprocal: true,
    parameters: &[
        ParamSpec::rgb3(
            "rho_d",
            [0.0998, 0.1003, 0.0922],
            0.0,
            1.0,
            "albedo of the Lambertian term",
        ),
        ParamSpec::rgb3(
            "a",
            [208.92433, 204.2308, 203.08614],
            0.0,
            1e6,
            "scale of the unnormalised ABC distribution",
        ),
        ParamSpec::scalar(
            "b",
            33710.691139,
            1e-4,
            1e8,
            "lobe sharpness: D halves near 1 - cos(theta_h) = 1/B when C = 1",
        ),
        ParamSpec::scalar(
            "c",
            1.023289,
            1e-3,
            10.0,
            "tail exponent of the ABC distribution",
        ),
        ParamSpec::scalar(
            "eta",
            1.40044,
            1.0,
            100.0,
            "real effective refractive index used in the Fresnel factor",
        ),
        ParamSpec::choice(
            "normalization",
            &["pi", "one"],
            "divide by pi as the published fits do, or by 1 as eq. 15 is printed",
        ),
    ],
};

impl Model for LowMicrofacet {
    fn info(&self) -> &'static ModelInfo {
        &INFO
    }

    fn prepare(&self, params: &Params) -> Result<Box<dyn Brdf>, ParamError> {
        let fresnel = Dielectric::from_eta(params.scalar("eta"));
        Ok(Box::new(Prepared::new(params, fresnel)))
    }

    /// 1.9 units (`examples/eval_cost.rs`).
    fn evaluation_cost(&self, _params: &Params) -> f64 {
        1.9
    }

    /// The roughness axis sweeps `b` from 10 to 1e7 on a log scale (six decades: a linear
    /// axis of 128 rows would start at b ≈ 39,000, `docs/formats.md`); F ≡ 1 is this model with
    /// the Fresnel factor 1 (η = ∞), on both paths.
    fn lut_support(&self) -> Option<LutSupport> {
        Some(LutSupport {
            roughness: "b",
            range: [10.0, 1e7],
            mapping: Mapping::Log,
            unit_fresnel_specular: |params| Ok(Box::new(Prepared::new(params, Dielectric::One))),
        })
    }
}

impl Prepared {
    /// The evaluator with this Fresnel factor.
    fn new(params: &Params, fresnel: Dielectric) -> Prepared {
        let k = match params.choice("normalization") {
            "one" => 1.0,
            _ => PI,
        };
        let eta2_minus_1 = match fresnel {
            Dielectric::Index { eta2_minus_1 } => eta2_minus_1,
            // η = 1: F ≡ 0, handled in f32 by a zero amplitude (the dummy keeps 0/0 away).
            _ => 1.0,
        };
        let f_zero = matches!(fresnel, Dielectric::Zero);
        let a_over_k = params.rgb("a").map(|a| a / k);
        let diffuse = super::lambertian(params.rgb("rho_d"));
        let b = params.scalar("b");
        let c = params.scalar("c");
        Prepared {
            diffuse,
            a_over_k,
            distribution: Abc::new(b, c),
            fresnel,
            unit_fresnel: matches!(fresnel, Dielectric::One),
            diffuse_f32: diffuse.map(|v| v as f32),
            a_over_k_f32: if f_zero {
                [0.0; 3]
            } else {
                a_over_k.map(|v| v as f32)
            },
            c_f32: c as f32,
            eta2_minus_1_f32: eta2_minus_1 as f32,
        }
    }
}

struct Prepared {
    diffuse: [f64; 3],
    /// A/k per channel.
    a_over_k: [f64; 3],
    distribution: Abc,
    fresnel: Dielectric,
    /// F ≡ 1 (a LUT's specular): the f32 path skips its Fresnel factor.
    unit_fresnel: bool,
    diffuse_f32: [f32; 3],
    /// A/k per channel, or 0 when η = 1 (F ≡ 0).
    a_over_k_f32: [f32; 3],
    c_f32: f32,
    eta2_minus_1_f32: f32,
}

/// 1 − cos θh = (hx² + hy²)/(1 + hz) from the unit half vector: no cancellation near h = n.
#[inline(always)]
fn one_minus_cos_theta_h(hv: &HalfVector) -> f64 {
    let h = hv.h;
    (h.x * h.x + h.y * h.y) / (1.0 + h.z)
}

impl Prepared {
    /// D·G·F/(cos θi cos θo), without A/k.
    #[inline]
    fn specular(&self, wi: DVec3, wo: DVec3) -> f64 {
        let hv = HalfVector::new(wi, wo);
        let d = self
            .distribution
            .d_of_one_minus_cos(one_minus_cos_theta_h(&hv));
        if d == 0.0 {
            return 0.0;
        }
        let g = v_cavity(wi, wo, &hv);
        let f = self.fresnel.eval(hv.cos_theta_d).max(0.0);
        d * g * f / (wi.z * wo.z)
    }
}

impl Brdf for Prepared {
    fn eval(&self, wi: DVec3, wo: DVec3, components: Components) -> [f64; 3] {
        super::diffuse_plus_lobe(components, self.diffuse, self.a_over_k, || {
            self.specular(wi, wo)
        })
    }

    fn integration_lobe(
        &self,
        component: Component,
        _channel: usize,
    ) -> crate::quadrature::Lobe<'_> {
        match component {
            Component::Specular => crate::quadrature::Lobe::VCavity(&self.distribution),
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

impl FastBrdf for Prepared {
    fn eval_batch_f32(
        &self,
        wi: &[DVec3],
        wo: &[DVec3],
        components: Components,
        out: &mut [[f32; 3]],
    ) {
        let diffuse = gated(components, Component::Diffuse, self.diffuse_f32);
        let amp = gated(components, Component::Specular, self.a_over_k_f32);
        let b = self.distribution.b;
        let c_exp = self.c_f32;
        let e = self.eta2_minus_1_f32;
        let unit_fresnel = self.unit_fresnel;
        // The f32 loop runs over all BLOCK slots (a constant trip count, no bounds checks)
        // and only the block's own pairs are copied out. Unused slots hold the benign pair
        // wi = wo = n (or pairs of an earlier block).
        let mut y = [0.0f32; BLOCK];
        let mut hz = [1.0f32; BLOCK];
        let mut cd = [1.0f32; BLOCK];
        let mut zi = [1.0f32; BLOCK];
        let mut zo = [1.0f32; BLOCK];
        per_block(wi, wo, out, diffuse, amp, |wi, wo, spec| {
            // Geometry in f64 (README "f32 and sharp lobes"): B(1 − cos θh), cos θh, cos θd.
            let geometry = y
                .iter_mut()
                .zip(hz.iter_mut())
                .zip(cd.iter_mut())
                .zip(zi.iter_mut())
                .zip(zo.iter_mut());
            for (((((y, hz), cd), zi), zo), (wi, wo)) in geometry.zip(wi.iter().zip(wo)) {
                let big_h = *wi + *wo;
                let len_h = big_h.length();
                let h = big_h / len_h;
                let t = (big_h.x * big_h.x + big_h.y * big_h.y) / (len_h * (len_h + big_h.z));
                *y = (b * t) as f32;
                *hz = h.z as f32;
                *cd = (0.5 * (wi.dot(h) + wo.dot(h))) as f32;
                *zi = wi.z as f32;
                *zo = wo.z as f32;
            }
            // Straight-line f32 arithmetic: vectorisable.
            for k in 0..BLOCK {
                // G/(cos θi cos θo) = min(1/(cos θi cos θo), 2 cos θh/(cos θd max(cos θi, cos θo))),
                // at most 1e12 at the cosine floor.
                let ratio = (1.0 / (zi[k] * zo[k])).min(2.0 * hz[k] / (cd[k] * zi[k].max(zo[k])));
                // Fold the ratio's binary exponent into the exponent of D, so that a D below
                // the f32 range multiplied by a large 1/cos² keeps its digits.
                let bits = ratio.to_bits();
                let ratio_exp = (((bits >> 23) & 0xff) as i32).wrapping_sub(127);
                let ratio_mant = f32::from_bits((bits & 0x007f_ffff) | 0x3f80_0000);
                let t = ratio_exp as f32 - c_exp * f32_math::log2(1.0 + y[k]);
                // A request-wide constant: a select, not a branch per pair.
                let f = if unit_fresnel {
                    1.0
                } else {
                    fresnel_f32(e, cd[k])
                };
                spec[k] = ratio_mant * f * f32_math::exp2(t);
            }
        });
    }
}
