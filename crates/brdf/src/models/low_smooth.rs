//! Löw et al. smooth-surface BRDF: J. Löw, J. Kronander, A. Ynnerman, J. Unger, "BRDF models
//! for accurate and efficient rendering of glossy surfaces", ACM TOG 31(1), 2012, eqs. 10, 12
//! and 14 as implemented by bsdfbenchmark/bbm `lowsmooth.h` (`docs/models/low_smooth.md`).
//!
//! f = ρd/π + A·S(‖Dp‖)·F(η, c), with the ABC spectral density S(f) = (1 + B f²)^(−C),
//! Dp = tangent-plane part of wi + wo, and F the exact unpolarised dielectric Fresnel
//! reflectance at c = cos θd′ (`projected`, bbm's eq. 14) or c = cos θd (`half`). No
//! obliquity factor and no shadowing (G′ = 1, as in the implementations).

use super::fast_block::{gated, per_block, BLOCK};
use crate::microfacet::fresnel::Dielectric;
use crate::model::{Brdf, Component, Components, FastBrdf, Model, ModelInfo};
use crate::params::{ParamError, ParamSpec, Params};
use crate::special::f32_math;
use glam::DVec3;

pub struct LowSmooth;

static INFO: ModelInfo = ModelInfo {
    name: "low_smooth",
    title: "Löw et al. smooth-surface BRDF",
    citation: "J. Löw, J. Kronander, A. Ynnerman, J. Unger, \"BRDF models for accurate and \
               efficient rendering of glossy surfaces\", ACM Transactions on Graphics 31(1), \
               Article 9, 2012, doi:10.1145/2077341.2077350",
    components: &[Component::Diffuse, Component::Specular],
    isotropic: true,
    reciprocal: true,
    parameters: &[
        ParamSpec::rgb3(
            "rho_d",
            [0.1008, 0.1012, 0.0931],
            0.0,
            1.0,
            "albedo of the Lambertian term",
        ),
        ParamSpec::rgb3(
            "a",
            [358.77979, 351.30116, 349.89396],
            0.0,
            1e6,
            "peak value of the specular lobe before Fresnel, in 1/sr",
        ),
        ParamSpec::scalar(
            "b",
            17117.907944,
            1e-4,
            1e8,
            "lobe sharpness: the lobe halves near |Dp| = 1/sqrt(B) when C = 1",
        ),
        ParamSpec::scalar(
            "c",
            0.954992,
            1e-3,
            10.0,
            "tail exponent: far from the peak the lobe falls like |Dp|^(-2C)",
        ),
        ParamSpec::scalar(
            "eta",
            1.24294,
            1.0,
            100.0,
            "real effective refractive index used in the Fresnel factor",
        ),
        ParamSpec::choice(
            "theta_d",
            &["projected", "half"],
            "Fresnel angle: projected difference angle (bbm) or the usual half-vector angle",
        ),
    ],
};

impl Model for LowSmooth {
    fn info(&self) -> &'static ModelInfo {
        &INFO
    }

    fn prepare(&self, params: &Params) -> Result<Box<dyn Brdf>, ParamError> {
        let fresnel = Dielectric::from_eta(params.scalar("eta"));
        let eta2_minus_1 = match fresnel {
            Dielectric::Index { eta2_minus_1 } => eta2_minus_1,
            // η = 1: F ≡ 0, handled in f32 by a zero amplitude (the dummy keeps 0/0 away).
            _ => 1.0,
        };
        let f_zero = matches!(fresnel, Dielectric::Zero);
        let a = params.rgb("a");
        let a_f32 = if f_zero {
            [0.0; 3]
        } else {
            a.map(|v| v as f32)
        };
        let diffuse = super::lambertian(params.rgb("rho_d"));
        Ok(Box::new(Prepared {
            diffuse,
            a,
            b: params.scalar("b"),
            c: params.scalar("c"),
            fresnel,
            half: params.choice("theta_d") == "half",
            diffuse_f32: diffuse.map(|v| v as f32),
            a_f32,
            c_f32: params.scalar("c") as f32,
            eta2_minus_1_f32: eta2_minus_1 as f32,
        }))
    }
}

struct Prepared {
    diffuse: [f64; 3],
    a: [f64; 3],
    b: f64,
    c: f64,
    fresnel: Dielectric,
    /// `theta_d = half` (else `projected`).
    half: bool,
    diffuse_f32: [f32; 3],
    /// A per channel, or 0 when η = 1 (F ≡ 0).
    a_f32: [f32; 3],
    c_f32: f32,
    eta2_minus_1_f32: f32,
}

/// ‖Dp‖² = (wi_x + wo_x)² + (wi_y + wo_y)², from the components (never from angles).
#[inline(always)]
fn dp2(wi: DVec3, wo: DVec3) -> f64 {
    let x = wi.x + wo.x;
    let y = wi.y + wo.y;
    x * x + y * y
}

/// The Fresnel argument c. `projected`: sqrt(1 − ¼‖(wi − wo)_xy‖²); `half`:
/// sqrt((1 + wi·wo)/2). Both are symmetric in wi and wo under rounding, and clamped to [0, 1]
/// (at the cosine floor the vectors are not exactly unit).
#[inline(always)]
fn cos_fresnel<const HALF: bool>(wi: DVec3, wo: DVec3) -> f64 {
    let c2 = if HALF {
        0.5 * (1.0 + wi.dot(wo))
    } else {
        let x = wi.x - wo.x;
        let y = wi.y - wo.y;
        1.0 - 0.25 * (x * x + y * y)
    };
    c2.clamp(0.0, 1.0).sqrt()
}

impl Prepared {
    #[inline]
    fn specular(&self, wi: DVec3, wo: DVec3) -> f64 {
        // S·F without A: S = exp(−C log1p(B‖Dp‖²)); the exponent is ≥ −C ln(1 + 4B) ≈ −200,
        // so no underflow guard is needed, but keep the rule of returning 0 below −745.
        let e = -self.c * (self.b * dp2(wi, wo)).ln_1p();
        if e < -745.0 {
            return 0.0;
        }
        let c = if self.half {
            cos_fresnel::<true>(wi, wo)
        } else {
            cos_fresnel::<false>(wi, wo)
        };
        e.exp() * self.fresnel.eval(c).max(0.0)
    }

    fn fast_chunk<const HALF: bool>(
        &self,
        wi: &[DVec3],
        wo: &[DVec3],
        diffuse: [f32; 3],
        amp: [f32; 3],
        out: &mut [[f32; 3]],
    ) {
        // The f32 loop runs over all BLOCK slots (a constant trip count, no bounds checks);
        // only the block's own pairs are copied out.
        let mut y = [0.0f32; BLOCK];
        let mut cs = [1.0f32; BLOCK];
        let b = self.b;
        let c_exp = self.c_f32;
        let e = self.eta2_minus_1_f32;
        per_block(wi, wo, out, diffuse, amp, |wi, wo, spec| {
            // Geometry in f64 (README "f32 and sharp lobes"): B‖Dp‖² and c, then rounded.
            for (((y, cs), wi), wo) in y.iter_mut().zip(cs.iter_mut()).zip(wi).zip(wo) {
                *y = (b * dp2(*wi, *wo)) as f32;
                *cs = cos_fresnel::<HALF>(*wi, *wo) as f32;
            }
            // Straight-line f32 arithmetic: vectorisable.
            for k in 0..BLOCK {
                let s = f32_math::inv_pow1p(y[k], c_exp);
                let f = fresnel_f32(e, cs[k]);
                spec[k] = s * f;
            }
        });
    }
}

/// bbm's specular albedo approximation (`lowsmooth::reflectance`; `docs/models/low_smooth.md`,
/// "Approximations"): ρ_spec ≈ 2πA R₀ (1 − (1 + B)^(1−C))/(2B(C − 1)) with
/// R₀ = ((η − 1)/(η + 1))², written as 2πA R₀ L·exprel((1 − C)L)/(2B), L = log1p(B), so that
/// it is continuous through C = 1. It ignores wo; an approximation, not a reference.
pub fn specular_albedo_approximation(a: f64, b: f64, c: f64, eta: f64) -> f64 {
    let r0 = ((eta - 1.0) / (eta + 1.0)).powi(2);
    let l = b.ln_1p();
    2.0 * std::f64::consts::PI * a * r0 * l * crate::microfacet::abc::exprel((1.0 - c) * l)
        / (2.0 * b)
}

/// The disk integral behind bbm's sampler (`docs/models/low_smooth.md`, eqs. 17–22 of the paper as
/// cited by bbm): ∫_{unit disk} dA/(1 + B|x + x_o|²) = πL/B with |x_o| = r_o,
/// L = ln[(1 + B(1 − r_o²) + √t)/2], t = 1 + 2B(1 + r_o²) + B²(1 − r_o²)². L is formed with
/// log1p and √t − 1 = (t − 1)/(√t + 1) so that small B keeps its digits.
pub fn disk_integral(b: f64, r_o: f64) -> f64 {
    let r2 = r_o * r_o;
    let one_minus = 1.0 - r2;
    let t_minus_1 = 2.0 * b * (1.0 + r2) + b * b * one_minus * one_minus;
    let sqrt_t_minus_1 = t_minus_1 / ((1.0 + t_minus_1).sqrt() + 1.0);
    let l = (0.5 * (b * one_minus + sqrt_t_minus_1)).ln_1p();
    std::f64::consts::PI * l / b
}

/// The exact dielectric Fresnel of `fresnel::Dielectric` in f32, with e = η² − 1 > 0 and
/// g − c = e/(g + c) so nothing cancels as η → 1.
#[inline(always)]
pub(crate) fn fresnel_f32(e: f32, c: f32) -> f32 {
    let g = (e + c * c).sqrt();
    let g_plus_c = g + c;
    let g_minus_c = e / g_plus_c;
    let a = g_minus_c / g_plus_c;
    let b = (c * g_plus_c - 1.0) / (c * g_minus_c + 1.0);
    0.5 * a * a * (1.0 + b * b)
}

impl Brdf for Prepared {
    fn eval(&self, wi: DVec3, wo: DVec3, components: Components) -> [f64; 3] {
        super::diffuse_plus_lobe(components, self.diffuse, self.a, || self.specular(wi, wo))
    }

    /// S falls to half at ‖Dp‖ ≈ 1/√B, about that angle from the mirror direction; its
    /// power-law tail is covered by the geometric panels.
    fn integration_lobe(
        &self,
        component: Component,
        _channel: usize,
    ) -> crate::quadrature::Lobe<'_> {
        match component {
            Component::Specular => crate::quadrature::Lobe::Peaked {
                axis: crate::quadrature::LobeAxis::Mirror,
                width: (1.0 / self.b).sqrt().min(std::f64::consts::PI),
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

impl FastBrdf for Prepared {
    fn eval_batch_f32(
        &self,
        wi: &[DVec3],
        wo: &[DVec3],
        components: Components,
        out: &mut [[f32; 3]],
    ) {
        let diffuse = gated(components, Component::Diffuse, self.diffuse_f32);
        let amp = gated(components, Component::Specular, self.a_f32);
        if self.half {
            self.fast_chunk::<true>(wi, wo, diffuse, amp, out);
        } else {
            self.fast_chunk::<false>(wi, wo, diffuse, amp, out);
        }
    }
}
