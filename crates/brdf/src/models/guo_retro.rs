//! Retroreflective prismatic sheeting: rough surface reflection, corner-cube retroreflection
//! and a trapped diffuse substrate (J. Guo, Y.-w. Guo, J.-g. Pan, "A retroreflective BRDF model
//! based on prismatic sheeting and microfacet theory", Graphical Models 2018; eqs. 2, 3 and 5
//! for the surface term, 12–14 for retroreflection, 15, 16 and 18 for the diffuse term;
//! `guo_retro.md`).
//!
//! f = f_sr + f_rr + f_d, per channel, with Beckmann D, separable exact Smith G1 and the exact
//! dielectric Fresnel at index η:
//!
//! - f_sr = ks F(wi·h) D(h) G1(wi) G1(wo) / (4 ci co)
//! - f_rr = E(θt) T(ci) T(co) G1(wi) G1(θt)² G1(wo) D_o(wo) / co, D_o a Beckmann lobe of width
//!   α_o about wi (`lobe_width` chooses the Jacobian that sets α_o)
//! - f_d = T(ci) T(co) (1 − E(θt)) kd / (π η² (1 − kd F_d))
//!
//! with T = 1 − F. Not reciprocal: E, θt and α_o depend on wi only.

use crate::microfacet::beckmann::Beckmann;
use crate::microfacet::corner_cube;
use crate::microfacet::refraction::Interface;
use crate::microfacet::{tan2_theta, Distribution, HalfVector, SmithLambda};
use crate::model::{Brdf, Component, Components, FastBrdf, Model, ModelInfo};
use crate::params::{ParamError, ParamSpec, Params};
use glam::DVec3;
use std::f64::consts::PI;

pub struct GuoRetro;

const LOBE_WIDTHS: &[&str] = &["derived", "as_ported"];

static INFO: ModelInfo = ModelInfo {
    name: "guo_retro",
    title: "Guo–Guo–Pan retroreflective BRDF for corner-cube sheeting",
    citation: "J. Guo, Y.-w. Guo, J.-g. Pan, \"A retroreflective BRDF model based on prismatic \
               sheeting and microfacet theory\", Graphical Models, 2018, pp. 38–46, \
               doi:10.1016/j.gmod.2018.01.002",
    components: &[Component::Specular, Component::Retro, Component::Diffuse],
    isotropic: true,
    reciprocal: false,
    parameters: &[
        ParamSpec::rgb(
            "kd",
            0.5,
            0.0,
            1.0,
            "albedo of the diffuse substrate behind the prisms (the sheet colour)",
        ),
        ParamSpec::scalar(
            "alpha",
            0.1,
            1e-3,
            1.0,
            "Beckmann RMS slope of the front face; sets the gloss and the retro-lobe width",
        ),
        ParamSpec::scalar(
            "eta",
            1.56,
            1.1,
            3.0,
            "refractive index of the prism material",
        ),
        ParamSpec::scalar("ks", 1.0, 0.0, 1.0, "scale of the front-face reflection"),
        ParamSpec::choice(
            "lobe_width",
            LOBE_WIDTHS,
            "Jacobian for the retro lobe width: derived (project's) or as_ported (shigon255)",
        ),
    ],
};

/// Which Jacobian sets the width α_o of the retro lobe.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum LobeWidth {
    /// J1 = J2 = ci/(ci − η ct)²: α_o² = 2α²(η ct − ci)²/ci.
    Derived,
    /// The shigon255 port: α_o² = α²(ci + η ct)²(1/ct + 1/ci).
    AsPorted,
}

impl Model for GuoRetro {
    fn info(&self) -> &'static ModelInfo {
        &INFO
    }

    fn prepare(&self, params: &Params) -> Result<Box<dyn Brdf>, ParamError> {
        let kd = params.rgb("kd");
        let alpha = params.scalar("alpha");
        let eta = params.scalar("eta");
        let ks = params.scalar("ks");
        let lobe_width = match params.choice("lobe_width") {
            "as_ported" => LobeWidth::AsPorted,
            _ => LobeWidth::Derived,
        };
        let interface = Interface::new(eta);
        let f_d = interface.internal_diffuse_reflectance();
        // kd/(π η² (1 − kd F_d)) per channel; 1 − kd F_d ≥ 1 − F_d > 0.
        let kd_over_pi = super::lambertian(kd);
        let mut diffuse_scale = [0.0; 3];
        for ch in 0..3 {
            diffuse_scale[ch] = kd_over_pi[ch] / (interface.eta2 * (1.0 - kd[ch] * f_d));
        }
        let prepared = Prepared {
            ks,
            alpha2: alpha * alpha,
            inv_alpha2: 1.0 / (alpha * alpha),
            beckmann: Beckmann::new(alpha),
            interface,
            lobe_width,
            diffuse_scale,
            fast: FastConstants {
                ks: ks as f32,
                inv_alpha: (1.0 / alpha) as f32,
                inv_pi_alpha2: (1.0 / (PI * alpha * alpha)) as f32,
                eta2: interface.eta2 as f32,
                eta2_minus_1: interface.eta2_minus_1 as f32,
                diffuse_scale: diffuse_scale.map(|v| v as f32),
            },
        };
        Ok(Box::new(prepared))
    }
}

/// Per-request constants of the f32 path.
#[derive(Clone, Copy, Debug)]
struct FastConstants {
    ks: f32,
    inv_alpha: f32,
    inv_pi_alpha2: f32,
    eta2: f32,
    eta2_minus_1: f32,
    diffuse_scale: [f32; 3],
}

struct Prepared {
    ks: f64,
    alpha2: f64,
    inv_alpha2: f64,
    beckmann: Beckmann,
    interface: Interface,
    lobe_width: LobeWidth,
    diffuse_scale: [f64; 3],
    fast: FastConstants,
}

impl Prepared {
    /// Smith G1 of a direction with this tan²θ.
    #[inline]
    fn g1(&self, tan2: f64) -> f64 {
        1.0 / (1.0 + self.beckmann.lambda(tan2))
    }

    /// α_o² of the retro lobe for the light's ci and η ct.
    #[inline]
    fn alpha_o2(&self, ci: f64, eta_ct: f64) -> f64 {
        lobe_alpha_o2(self.lobe_width, self.alpha2, self.interface.eta, ci, eta_ct)
    }
}

/// α_o² for either Jacobian. η ct − ci is formed as (η² − 1)/(η ct + ci), which is exact for
/// unit wi and never cancels.
#[inline]
fn lobe_alpha_o2(lobe_width: LobeWidth, alpha2: f64, eta: f64, ci: f64, eta_ct: f64) -> f64 {
    match lobe_width {
        LobeWidth::Derived => {
            let d = (eta - 1.0) * (eta + 1.0) / (eta_ct + ci);
            2.0 * alpha2 * d * d / ci
        }
        LobeWidth::AsPorted => {
            let s = ci + eta_ct;
            let ct = eta_ct / eta;
            alpha2 * s * s * (1.0 / ct + 1.0 / ci)
        }
    }
}

impl Brdf for Prepared {
    fn eval(&self, wi: DVec3, wo: DVec3, components: Components) -> [f64; 3] {
        let ci = wi.z;
        let co = wo.z;
        let mut surface = 0.0;
        if components.has(Component::Specular) && self.ks > 0.0 {
            let hv = HalfVector::new(wi, wo);
            let d = self.beckmann.d(hv.tan2_theta_h);
            if d > 0.0 {
                let f = self.interface.reflectance(hv.cos_theta_d);
                let g = self.g1(tan2_theta(wi)) * self.g1(tan2_theta(wo));
                surface = self.ks * f * d * g / (4.0 * ci * co);
            }
        }
        let want_retro = components.has(Component::Retro);
        let want_diffuse = components.has(Component::Diffuse);
        let mut diffuse = [0.0; 3];
        if want_retro || want_diffuse {
            let sin2_i = wi.x * wi.x + wi.y * wi.y;
            let theta_t = self.interface.theta_t(sin2_i);
            let era = corner_cube::era(theta_t);
            let t_in = self.interface.transmittance(ci);
            let t_out = self.interface.transmittance(co);
            if want_retro && era > 0.0 {
                surface += era * t_in * t_out * self.retro_lobe(wi, wo, sin2_i);
            }
            if want_diffuse {
                let common = t_in * t_out * (1.0 - era);
                diffuse = self.diffuse_scale.map(|s| s * common);
            }
        }
        diffuse.map(|d| d + surface)
    }

    /// Specular: Beckmann over h. Retro: a lobe about the light direction whose width α_o is
    /// at least about 0.8α (normal incidence, `derived`) and grows towards grazing.
    fn integration_lobe(
        &self,
        component: Component,
        _channel: usize,
    ) -> crate::quadrature::Lobe<'_> {
        match component {
            Component::Specular => crate::quadrature::Lobe::Microfacet(&self.beckmann),
            Component::Retro => crate::quadrature::Lobe::Peaked {
                axis: crate::quadrature::LobeAxis::Retro,
                width: 0.7 * self.alpha2.sqrt(),
            },
            _ => crate::quadrature::Lobe::Diffuse,
        }
    }

    fn reciprocal(&self) -> bool {
        false
    }

    fn fast(&self) -> Option<&dyn FastBrdf> {
        Some(self)
    }
}

impl Prepared {
    /// G1(wi) G1(θt)² G1(wo) D_o(wo)/co: the retro term without E and the two transmittances.
    #[inline]
    fn retro_lobe(&self, wi: DVec3, wo: DVec3, sin2_i: f64) -> f64 {
        let cos_p = wi.dot(wo);
        if cos_p <= 0.0 {
            return 0.0;
        }
        // tan²θ′ from the cross product: the peak is exactly at θ′ = 0.
        let tan2_p = wi.cross(wo).length_squared() / (cos_p * cos_p);
        let eta_ct = self.interface.eta_cos_t(sin2_i);
        let alpha_o2 = self.alpha_o2(wi.z, eta_ct);
        if tan2_p / alpha_o2 > 745.0 {
            return 0.0;
        }
        let lobe = Beckmann::new(alpha_o2.sqrt()).d(tan2_p);
        let g1_t = self.g1(self.interface.tan2_t(sin2_i));
        self.g1(tan2_theta(wi)) * g1_t * g1_t * self.g1(tan2_theta(wo)) * lobe / wo.z
    }
}

// ---------------------------------------------------------------------------------------------
// f32 path. The direction-derived quantities (tan²θh, cos θd, tan²θ′ from the cross product,
// η cos θt, α_o², the two lobe exponents, the position in the E table and E itself) are formed
// in f64 and rounded once; everything after that (G1 with erfc, Fresnel, transmittances, the
// exponentials and all products) is f32. Exponentials are split as exp(−e/2)·P·exp(−e/2) so that no intermediate becomes
// subnormal while the result is a normal f32.

/// f32 exponent cut: beyond it the lobe is below 1e-30 for every parameter in range.
const EXP_CUT_F32: f32 = 104.0;

/// Smith G1 for Beckmann from a = 1/(α tan θ) (erfc form, as in the f64 piece). Λ < 1e-9 for
/// a > 4, so G1 = 1 in f32 there.
#[inline(always)]
fn g1_f32(a: f32) -> f32 {
    let lambda = 0.5 * (libm::expf(-a * a) / (a * 1.772_453_9) - libm::erfcf(a));
    let lambda = if a > 4.0 { 0.0 } else { lambda.max(0.0) };
    1.0 / (1.0 + lambda)
}

/// Cook's exact dielectric F(c) (see `microfacet::fresnel`), in f32.
#[inline(always)]
fn fresnel_f32(eta2_minus_1: f32, c: f32) -> f32 {
    let g = (eta2_minus_1 + c * c).sqrt();
    let g_plus_c = g + c;
    let g_minus_c = eta2_minus_1 / g_plus_c;
    let a = g_minus_c / g_plus_c;
    let b = (c * g_plus_c - 1.0) / (c * g_minus_c + 1.0);
    0.5 * a * a * (1.0 + b * b)
}

/// T = 1 − F without cancellation (see `microfacet::refraction`), in f32.
#[inline(always)]
fn transmittance_f32(eta2: f32, eta2_minus_1: f32, c: f32) -> f32 {
    let g = (eta2_minus_1 + c * c).sqrt();
    let s = c + g;
    let p = eta2 * c + g;
    2.0 * c * g * (1.0 / (s * s) + eta2 / (p * p))
}

/// The f64 geometry of one pair, rounded to f32. The two lobe exponents are formed here too:
/// with e up to 104, an f32 exponent argument carrying the few roundings of α_o² would cost
/// e·3e-7 ≈ 3e-5 in relative error, while one rounding of the f64 value costs e·6e-8.
struct Geometry {
    ci: f32,
    co: f32,
    sin2_i: f32,
    sin2_o: f32,
    tan2_h: f32,
    cos_d: f32,
    /// tan²θh/α².
    exponent_h: f32,
    /// tan²θ′ about wi (clamped to 1e30).
    tan2_p: f32,
    /// tan²θ′/α_o², or 1e30 when wi·wo ≤ 0 (the lobe is then cut).
    exponent_p: f32,
    /// η cos θt and 1/α_o².
    eta_ct: f32,
    inv_alpha_o2: f32,
    era: f32,
    one_minus_era: f32,
}

#[inline(always)]
fn geometry(p: &Prepared, wi: DVec3, wo: DVec3) -> Geometry {
    let big_h = wi + wo;
    let hz2 = big_h.z * big_h.z;
    let h_len = big_h.length();
    let tan2_h = (big_h.x * big_h.x + big_h.y * big_h.y) / hz2;
    let sin2_i = wi.x * wi.x + wi.y * wi.y;
    let sin2_o = wo.x * wo.x + wo.y * wo.y;
    let eta_ct = p.interface.eta_cos_t(sin2_i);
    let inv_alpha_o2 = 1.0 / p.alpha_o2(wi.z, eta_ct);
    let cos_p = wi.dot(wo);
    let (tan2_p, exponent_p) = if cos_p > 0.0 {
        let t = wi.cross(wo).length_squared() / (cos_p * cos_p);
        (t.min(1e30), (t * inv_alpha_o2).min(1e30))
    } else {
        (1e30, 1e30)
    };
    // θt = atan2(sin θi, η cos θt) (the factor 1/η cancels).
    let (k, below, above) = corner_cube::position(sin2_i.sqrt().atan2(eta_ct));
    let table = corner_cube::table();
    let era = table[k] * below + table[k + 1] * above;
    Geometry {
        ci: wi.z as f32,
        co: wo.z as f32,
        sin2_i: sin2_i as f32,
        sin2_o: sin2_o as f32,
        tan2_h: tan2_h as f32,
        // ½(wi·h + wo·h), the symmetric form of HalfVector.
        cos_d: (0.5 * (wi.dot(big_h) + wo.dot(big_h)) / h_len) as f32,
        exponent_h: (tan2_h * p.inv_alpha2).min(1e30) as f32,
        tan2_p: tan2_p as f32,
        exponent_p: exponent_p as f32,
        eta_ct: eta_ct as f32,
        inv_alpha_o2: inv_alpha_o2 as f32,
        era: era as f32,
        one_minus_era: (1.0 - era) as f32,
    }
}

/// One pair in f32; `AS_PORTED` selects the lobe width at compile time.
#[inline(always)]
fn eval_f32<const AS_PORTED: bool>(
    k: &FastConstants,
    g: &Geometry,
    want: (bool, bool, bool),
) -> [f32; 3] {
    let (want_specular, want_retro, want_diffuse) = want;
    let inv_ci = 1.0 / g.ci;
    let inv_co = 1.0 / g.co;
    // a = cos θ/(α sin θ) for G1; ∞ at the normal gives G1 = 1 through the a > 4 cut.
    let g1_i = g1_f32(g.ci * k.inv_alpha / g.sin2_i.sqrt());
    let g1_o = g1_f32(g.co * k.inv_alpha / g.sin2_o.sqrt());

    let mut surface = 0.0f32;
    if want_specular {
        let e = g.exponent_h;
        let half = libm::expf(-0.5 * e);
        let one_t = 1.0 + g.tan2_h;
        let rest = k.ks
            * fresnel_f32(k.eta2_minus_1, g.cos_d)
            * (g1_i * inv_ci)
            * (g1_o * inv_co)
            * 0.25
            * one_t
            * one_t
            * k.inv_pi_alpha2;
        let v = half * rest * half;
        surface += if e <= EXP_CUT_F32 { v } else { 0.0 };
    }

    let t_in = transmittance_f32(k.eta2, k.eta2_minus_1, g.ci);
    let t_out = transmittance_f32(k.eta2, k.eta2_minus_1, g.co);
    if want_retro {
        let eta_ct = g.eta_ct;
        let inv_alpha_o2 = g.inv_alpha_o2;
        let e = g.exponent_p;
        let half = libm::expf(-0.5 * e);
        let one_t = 1.0 + g.tan2_p;
        // a at θt: 1/(α tan θt) = η ct/(α sin θi).
        let g1_t = g1_f32(eta_ct * k.inv_alpha / g.sin2_i.sqrt());
        let rest = g.era
            * t_in
            * t_out
            * g1_i
            * g1_t
            * g1_t
            * (g1_o * inv_co)
            * one_t
            * one_t
            * (inv_alpha_o2 * std::f32::consts::FRAC_1_PI);
        let v = half * rest * half;
        surface += if e <= EXP_CUT_F32 { v } else { 0.0 };
    }

    let mut out = [surface; 3];
    if want_diffuse {
        let common = t_in * t_out * g.one_minus_era;
        for (o, scale) in out.iter_mut().zip(k.diffuse_scale) {
            *o += scale * common;
        }
    }
    out
}

impl Prepared {
    fn batch_f32<const AS_PORTED: bool>(
        &self,
        wi: &[DVec3],
        wo: &[DVec3],
        components: Components,
        out: &mut [[f32; 3]],
    ) {
        let want = (
            components.has(Component::Specular) && self.ks > 0.0,
            components.has(Component::Retro),
            components.has(Component::Diffuse),
        );
        let k = self.fast;
        super::fast_block::per_pair(wi, wo, out, |a, b| {
            eval_f32::<AS_PORTED>(&k, &geometry(self, a, b), want)
        });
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
        match self.lobe_width {
            LobeWidth::Derived => self.batch_f32::<false>(wi, wo, components, out),
            LobeWidth::AsPorted => self.batch_f32::<true>(wi, wo, components, out),
        }
    }
}

/// α_o, the width of the retro lobe, for light from `wi` (above the horizon): exposed so that
/// tests can check it against `guo_retro.md`. `as_ported` selects the shigon255 Jacobian.
pub fn retro_alpha_o(alpha: f64, eta: f64, as_ported: bool, wi: DVec3) -> f64 {
    let interface = Interface::new(eta);
    let sin2_i = wi.x * wi.x + wi.y * wi.y;
    let lobe_width = if as_ported {
        LobeWidth::AsPorted
    } else {
        LobeWidth::Derived
    };
    lobe_alpha_o2(
        lobe_width,
        alpha * alpha,
        eta,
        wi.z,
        interface.eta_cos_t(sin2_i),
    )
    .sqrt()
}
