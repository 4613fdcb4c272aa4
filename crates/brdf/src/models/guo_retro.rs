//! Retroreflective prismatic sheeting: rough surface reflection, corner-cube retroreflection
//! and a trapped diffuse substrate (J. Guo, Y.-w. Guo, J.-g. Pan, "A retroreflective BRDF model
//! based on prismatic sheeting and microfacet theory", Graphical Models 2018; eqs. 2, 3 and 5
//! for the surface term, 12–14 for retroreflection, 15, 16 and 18 for the diffuse term;
//! `docs/models/guo_retro.md`).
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

use super::fast_block::BLOCK;
use crate::geometry::merl::RunPairs;
use crate::mapping::Mapping;
use crate::microfacet::beckmann::{self, Beckmann};
use crate::microfacet::corner_cube;
use crate::microfacet::fresnel::dielectric_f32_parts;
use crate::microfacet::refraction::Interface;
use crate::microfacet::{tan2_theta, Distribution, HalfVector, SmithLambda};
use crate::model::{Brdf, Component, Components, FastBrdf, LutSupport, Model, ModelInfo};
use crate::params::{ParamError, ParamSpec, Params};
use crate::simd::{self, Isa};
use glam::DVec3;
use std::cell::RefCell;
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
        Ok(Box::new(prepare_concrete(params, false)))
    }

    /// 1.8 units with all three components (`examples/eval_cost.rs`).
    fn evaluation_cost(&self, _params: &Params) -> f64 {
        1.8
    }

    /// The roughness axis sweeps `alpha` on [0, 1] (clamped to its minimum 1e-3); F ≡ 1 is
    /// the surface reflection ks·D·G1·G1/(4 cos θi cos θo) of this model without its
    /// dielectric Fresnel factor (on both paths).
    fn lut_support(&self) -> Option<LutSupport> {
        Some(LutSupport {
            roughness: "alpha",
            range: [0.0, 1.0],
            mapping: Mapping::Direct,
            unit_fresnel_specular: |params| Ok(Box::new(prepare_concrete(params, true))),
        })
    }
}

/// The evaluator; `unit_fresnel` replaces the surface term's Fresnel factor by 1.
fn prepare_concrete(params: &Params, unit_fresnel: bool) -> Prepared {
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
    Prepared {
        ks,
        alpha2: alpha * alpha,
        beckmann: Beckmann::new(alpha),
        interface,
        lobe_width,
        diffuse_scale,
        unit_fresnel,
        fast: FastConstants::new(alpha, eta, ks, lobe_width, diffuse_scale, unit_fresnel),
    }
}

struct Prepared {
    ks: f64,
    alpha2: f64,
    beckmann: Beckmann,
    interface: Interface,
    lobe_width: LobeWidth,
    diffuse_scale: [f64; 3],
    /// The surface term without its Fresnel factor (LUTs).
    unit_fresnel: bool,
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
                let (gi, go) = (self.g1(tan2_theta(wi)), self.g1(tan2_theta(wo)));
                surface = if self.unit_fresnel {
                    self.ks * d * gi * go / (4.0 * ci * co)
                } else {
                    let f = self.interface.reflectance(hv.cos_theta_d);
                    self.ks * f * d * (gi * go) / (4.0 * ci * co)
                };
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
// f32 path, in blocks of `BLOCK` pairs:
// (1) f64, from the f64 inputs: the two lobe exponents (each split into an f32 hi + lo pair,
//     so that their rounding never enters the exponential), 1 + tan² of both lobes, α_o⁻²,
//     the squared sines and θt (by half angles and a series: no atan2 call, so the loop
//     vectorises), then, in a short scalar loop, E(θt) from the table;
// (2) one straight-line f32 loop (selects only, `f32_math` special functions) for G1 ×3,
//     Fresnel, the transmittances and the products;
// (3) the rows. The requested components are const generics, chosen once per call.
// The pairs come as packed vectors or as a MERL run ([`Pairs`]); a run forms what its pairs
// share (the specular shape and Fresnel factor, the retro lobe's tan²θ′) once.

/// The lobes are evaluated as e^(F32_LOBE_BIAS − e) (see [`super::F32_LOBE_BIAS`]), cut at
/// e > `EXP_CUT`: the argument stays in [−84, 20], so the f32 exponential is a normal number
/// while the factors (up to ~1e18) can still lift the product above 1e-30.
const EXP_CUT: f64 = 104.0;
/// hi part of a cut exponent (any value below −84 − 1 selects 0 in stage 2).
const CUT_SENTINEL: f32 = -1.0e4;

/// Per-request constants of the f32 path.
#[derive(Clone, Copy, Debug)]
struct FastConstants {
    inv_alpha2: f64,
    eta: f64,
    eta2: f64,
    inv_eta: f64,
    /// `derived`: 1/(2α²(η² − 1)²), so α_o⁻² = ci (η ct + ci)²·lobe_k with no division.
    /// `as_ported`: α² (α_o⁻² = ct ci/(α² (ci + η ct)² (ct + ci))).
    lobe_k: f64,
    inv_alpha_f32: f32,
    eta2_f32: f32,
    eta2_minus_1_f32: f32,
    /// ks e^(−bias)/(4π α²): the specular amplitude with the lobe bias undone.
    spec_k: f32,
    /// e^(−bias)/π for the retro lobe.
    retro_k: f32,
    /// a = η ct/(α sin θi) ≥ sqrt(η² − 1)/α ≥ 4.5 for every light direction: then
    /// Λ(θt) < 1e-9 and 1 + Λ rounds to 1 in f32, so G1(θt) = 1 is skipped (same bits).
    g1_t_is_one: bool,
    diffuse_scale: [f32; 3],
    /// The surface term's Fresnel factor is 1 (a LUT's F ≡ 1 specular).
    unit_fresnel: bool,
    /// The instruction set the loops run with, chosen once here.
    isa: Isa,
}

impl FastConstants {
    fn new(
        alpha: f64,
        eta: f64,
        ks: f64,
        lobe_width: LobeWidth,
        diffuse_scale: [f64; 3],
        unit_fresnel: bool,
    ) -> Self {
        let alpha2 = alpha * alpha;
        let eta2_minus_1 = (eta - 1.0) * (eta + 1.0);
        let unbias = super::f32_lobe_unbias();
        FastConstants {
            inv_alpha2: 1.0 / alpha2,
            eta,
            eta2: eta * eta,
            inv_eta: 1.0 / eta,
            lobe_k: match lobe_width {
                LobeWidth::Derived => 1.0 / (2.0 * alpha2 * eta2_minus_1 * eta2_minus_1),
                LobeWidth::AsPorted => alpha2,
            },
            inv_alpha_f32: (1.0 / alpha) as f32,
            eta2_f32: (eta * eta) as f32,
            eta2_minus_1_f32: eta2_minus_1 as f32,
            spec_k: (ks * unbias / (4.0 * PI * alpha2)) as f32,
            retro_k: (unbias / PI) as f32,
            g1_t_is_one: eta2_minus_1.sqrt() >= 4.5 * alpha,
            diffuse_scale: diffuse_scale.map(|v| v as f32),
            unit_fresnel,
            isa: Isa::best(),
        }
    }
}

/// Structure-of-arrays buffers of one block.
struct Block {
    ci: [f32; BLOCK],
    co: [f32; BLOCK],
    /// sin θi (from the f64 square root) and x² + y² of wo, both floored (1e-9, 1e-18) so that
    /// 1/(sin θi sin θo) stays finite; G1 is exactly 1 far above the floors (a ≥ 6 already).
    sin_i: [f32; BLOCK],
    sin2_o: [f32; BLOCK],
    /// η cos θt.
    eta_ct: [f32; BLOCK],
    /// |H|² (cos θd = |H|/2).
    len2: [f32; BLOCK],
    /// Specular exponent bias − tan²θh/α² as hi + lo (hi = `CUT_SENTINEL` when cut).
    eh_hi: [f32; BLOCK],
    eh_lo: [f32; BLOCK],
    /// 1 + tan²θh.
    one_th: [f32; BLOCK],
    /// Retro exponent bias − tan²θ′/α_o² as hi + lo.
    ep_hi: [f32; BLOCK],
    ep_lo: [f32; BLOCK],
    /// 1 + tan²θ′ (capped at 1e10: larger values are always cut).
    one_tp: [f32; BLOCK],
    inv_alpha_o2: [f32; BLOCK],
    /// f64 sin²θi and η cos θt, for θt.
    sin2_i_f64: [f64; BLOCK],
    eta_ct_f64: [f64; BLOCK],
    /// The E table position: index and the two interpolation weights.
    era_k: [u32; BLOCK],
    era_below: [f64; BLOCK],
    era_above: [f64; BLOCK],
    era: [f32; BLOCK],
    one_minus_era: [f32; BLOCK],
    /// (ci co)/(G1(wi) G1(wo) G1(θt)²) (G1(θt) only with the retro term) and 1/G1(θt)².
    g_den: [f32; BLOCK],
    g_pt: [f32; BLOCK],
    /// Results: the channel-independent part, and T(ci) T(co) (1 − E) for the diffuse rows.
    surface: [f32; BLOCK],
    diffuse: [f32; BLOCK],
}

impl Block {
    fn new() -> Block {
        Block {
            ci: [0.0; BLOCK],
            co: [0.0; BLOCK],
            sin_i: [0.0; BLOCK],
            sin2_o: [0.0; BLOCK],
            eta_ct: [0.0; BLOCK],
            len2: [0.0; BLOCK],
            eh_hi: [0.0; BLOCK],
            eh_lo: [0.0; BLOCK],
            one_th: [0.0; BLOCK],
            ep_hi: [0.0; BLOCK],
            ep_lo: [0.0; BLOCK],
            one_tp: [0.0; BLOCK],
            inv_alpha_o2: [0.0; BLOCK],
            sin2_i_f64: [0.0; BLOCK],
            eta_ct_f64: [0.0; BLOCK],
            era_k: [0; BLOCK],
            era_below: [0.0; BLOCK],
            era_above: [0.0; BLOCK],
            era: [0.0; BLOCK],
            one_minus_era: [0.0; BLOCK],
            g_den: [0.0; BLOCK],
            g_pt: [0.0; BLOCK],
            surface: [0.0; BLOCK],
            diffuse: [0.0; BLOCK],
        }
    }
}

impl Block {
    /// Stage 1a's per-pair polar quantities of pair k: cos θi, cos θo, sin²θi, sin²θo and
    /// η ct, all formed in f64 by the caller.
    #[inline(always)]
    fn put_polar(&mut self, k: usize, [ci, co, sin2_i, sin2_o, eta_ct]: [f64; 5]) {
        self.ci[k] = ci as f32;
        self.co[k] = co as f32;
        self.sin2_o[k] = sin2_o.max(1e-18) as f32;
        self.sin2_i_f64[k] = sin2_i;
        self.eta_ct_f64[k] = eta_ct;
        self.eta_ct[k] = eta_ct as f32;
    }
}

/// bias − e as an f32 pair hi + lo (exact to ~1e-15), or the cut sentinel when e > `EXP_CUT`.
#[inline(always)]
fn split_exponent(e: f64) -> (f32, f32) {
    let x = super::F32_LOBE_BIAS as f64 - e;
    let hi = x as f32;
    let lo = (x - hi as f64) as f32;
    if e <= EXP_CUT {
        (hi, lo)
    } else {
        (CUT_SENTINEL, 0.0)
    }
}

/// θt = atan2(sin θi, η ct) without atan2 and with a short dependent chain: with A = η + η ct,
/// tan(θt/2) = sin θi/A, and θt = 2 t P(z)/Q(z), t = sin θi/A, z = t² = sin²θi/A², with P/Q
/// the [5/5] Padé approximant of atan(√z)/√z = Σ (−1)ⁿ zⁿ/(2n + 1) (coefficients exact
/// rationals; relative error 5.5e-14 for θt < 55°, where E > 0, and 3e-12 up to
/// asin(1/1.1) = 65.4°, where only x ≥ 550 matters). At 5.5e-14 the table position moves
/// by < 3e-11 steps, far below f32 resolution of E except within 1e-6 steps of E's zero at
/// 54.74°. P and Q are evaluated homogeneously in u = sin²θi and w = A² (all terms
/// positive, no cancellation), so the only division is the last one.
#[inline(always)]
fn theta_t_f64(sin_i: f64, sin2_i: f64, eta: f64, eta_ct: f64) -> f64 {
    const P: [f64; 6] = [
        1.0,
        16.0 / 7.0,
        1546.0 / 855.0,
        3904.0 / 6783.0,
        8963.0 / 142443.0,
        65536.0 / 61108047.0,
    ];
    const Q: [f64; 6] = [
        1.0,
        55.0 / 21.0,
        330.0 / 133.0,
        330.0 / 323.0,
        55.0 / 323.0,
        33.0 / 4199.0,
    ];
    let a = eta + eta_ct;
    let (u, w) = (sin2_i, a * a);
    // Monomials u^i w^(5−i) = w³·(w², uw, u²) and u³·(w², uw, u²).
    let (w2, uw, u2) = (w * w, u * w, u * u);
    let (w3, u3) = (w2 * w, u2 * u);
    let hom = |c: &[f64; 6]| {
        w3 * (c[0] * w2 + c[1] * uw + c[2] * u2) + u3 * (c[3] * w2 + c[4] * uw + c[5] * u2)
    };
    // θt = 2 (sin θi/A) P̃/Q̃ = 2 sin θi A P̃/(w Q̃).
    2.0 * sin_i * a * hom(&P) / (w * hom(&Q))
}

/// Table positions per radian of θt.
const ERA_STEPS_PER_RADIAN: f64 = 1800.0 / PI;
/// 1.5·2^52: adding and subtracting it rounds an f64 below 2^51 to an integer.
const ROUND_MAGIC_F64: f64 = 6_755_399_441_055_744.0;

/// The E table with one more 0 at the end, so that position 550 can read entry k + 1.
fn era_table_padded() -> &'static [f64; corner_cube::ENTRIES + 1] {
    static TABLE: std::sync::OnceLock<[f64; corner_cube::ENTRIES + 1]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let mut t = [0.0; corner_cube::ENTRIES + 1];
        t[..corner_cube::ENTRIES].copy_from_slice(corner_cube::table());
        // E = 0 from 54.7356° on, so the last entry (55°) is 0 and clamping θt to 55° below
        // gives the reference's 0 beyond the table.
        t[corner_cube::ENTRIES - 1] = 0.0;
        t
    })
}

/// Where a kernel's pairs come from: packed vectors, or one run of the MERL layout with the
/// angles its pairs share. Each fills stage 1's per-pair f64 geometry of a block; the rest of
/// the kernel is the same for both.
trait Pairs: Copy {
    fn len(&self) -> usize;

    /// Stage 1a for the pairs `start..start + n` (n ≤ [`BLOCK`]): the block's cosines, sines,
    /// η ct and the two lobes' exponents, rounded once.
    fn geometry<const SPEC: bool, const RETRO: bool, const DIFF: bool, const AS_PORTED: bool>(
        &self,
        p: &FastConstants,
        start: usize,
        n: usize,
        b: &mut Block,
    );

    /// What the specular term of every pair shares, when it does; else stage 2b forms each
    /// pair's.
    #[inline(always)]
    fn spec_once(&self) -> Option<SpecOnce> {
        None
    }
}

/// The specular factors a run's pairs share, each formed as stage 2b forms it per pair (the
/// same bits): the exponent's head (which says whether the lobe is cut), the Beckmann shape
/// ([`beckmann::shape_f32_split`]) and the Fresnel factor's numerator and denominator.
#[derive(Clone, Copy)]
struct SpecOnce {
    head: f32,
    shape: f32,
    fresnel: (f32, f32),
}

/// α_o⁻² = num/den of the retro lobe, from ci and η ct (den is 1 for `derived`).
#[inline(always)]
fn inv_alpha_o2_parts<const AS_PORTED: bool>(
    p: &FastConstants,
    ci: f64,
    eta_ct: f64,
) -> (f64, f64) {
    if AS_PORTED {
        let ct = eta_ct * p.inv_eta;
        let s = ci + eta_ct;
        (ct * ci, p.lobe_k * s * s * (ct + ci))
    } else {
        let s = eta_ct + ci;
        (ci * s * s * p.lobe_k, 1.0)
    }
}

/// The pairs as vectors.
#[derive(Clone, Copy)]
struct Vectors<'a> {
    wi: &'a [DVec3],
    wo: &'a [DVec3],
}

impl Pairs for Vectors<'_> {
    fn len(&self) -> usize {
        self.wi.len().min(self.wo.len())
    }

    #[inline(always)]
    fn geometry<const SPEC: bool, const RETRO: bool, const DIFF: bool, const AS_PORTED: bool>(
        &self,
        p: &FastConstants,
        start: usize,
        n: usize,
        b: &mut Block,
    ) {
        // E(θt) enters both the retro and the diffuse term.
        let trans = RETRO || DIFF;
        let (wi, wo) = (&self.wi[start..start + n], &self.wo[start..start + n]);
        for k in 0..n.min(BLOCK) {
            let (a, c) = (wi[k], wo[k]);
            let sin2_i = a.x * a.x + a.y * a.y;
            let sin2_o = c.x * c.x + c.y * c.y;
            // η ct (θt, T, G1(θt) and α_o need it; the specular term alone does not).
            let eta_ct = if trans { (p.eta2 - sin2_i).sqrt() } else { 1.0 };
            b.put_polar(k, [a.z, c.z, sin2_i, sin2_o, eta_ct]);
            // The specular and retro quotients share one f64 division: q = 1/(Hz² · (wi·wo)² den).
            let (hx, hy, hz) = (a.x + c.x, a.y + c.y, a.z + c.z);
            let s2 = hx * hx + hy * hy;
            let hz2 = hz * hz;
            let spec_den = if SPEC { hz2 } else { 1.0 };
            let cos_p = a.dot(c);
            // Floored so that the product stays normal; below the floor the lobe is cut anyway
            // (the exponent is then > 1e100).
            let cos_p2 = (cos_p * cos_p).max(1e-150);
            let (num, den) = inv_alpha_o2_parts::<AS_PORTED>(p, a.z, eta_ct);
            let retro_den = if RETRO { cos_p2 * den } else { 1.0 };
            let q = 1.0 / (spec_den * retro_den);
            if SPEC {
                // The exponent reaches 104: it needs tan²θh to ~1e-9, so divide in f64.
                let tan2_h = s2 * retro_den * q;
                let (hi, lo) = split_exponent(tan2_h * p.inv_alpha2);
                b.eh_hi[k] = hi;
                b.eh_lo[k] = lo;
                b.one_th[k] = (1.0 + tan2_h.min(1e10)) as f32;
                b.len2[k] = (s2 + hz2) as f32;
            }
            if RETRO {
                // r = 1/((wi·wo)² den).
                let r = spec_den * q;
                let cross2 = a.cross(c).length_squared();
                let e = cross2 * num * r;
                let (hi, lo) = split_exponent(if cos_p > 0.0 { e } else { f64::INFINITY });
                b.ep_hi[k] = hi;
                b.ep_lo[k] = lo;
                // 1 + tan²θ′ = (|wi × wo|² + (wi·wo)²)/(wi·wo)².
                b.one_tp[k] = ((cross2 + cos_p2) * den * r).min(1e10) as f32;
                b.inv_alpha_o2[k] = if AS_PORTED { num * (cos_p2 * r) } else { num } as f32;
            }
        }
    }
}

/// One run of the MERL layout ([`RunPairs`]): θh and θd are the run's, so the specular
/// term's Beckmann shape and Fresnel factor (from tan²θh and |H|²) and the angle 2θd between
/// wi and wo (tan²θ′ of the retro lobe) are formed once per run; per pair are only what
/// depends on the directions' own polar angles (η ct, α_o, and in later stages θt, E, T and
/// G1).
#[derive(Clone, Copy)]
struct Run<'a> {
    pairs: RunPairs<'a>,
    /// The specular factors of every pair.
    spec: SpecOnce,
    /// tan²θ′ = tan²(2θd) (∞ when 2θd ≥ 90°, where the lobe is cut) and 1 + tan²θ′.
    tan2_p: f64,
    one_tp: f32,
}

impl<'a> Run<'a> {
    fn new(p: &FastConstants, pairs: RunPairs<'a>) -> Self {
        let tan2_h = pairs.tan2_theta_h();
        let (hi, lo) = split_exponent(tan2_h * p.inv_alpha2);
        let len2 = pairs.half_vector().length_squared();
        let (sd, cd) = pairs.theta_d;
        // cos 2θd and sin² 2θd without cancellation.
        let cos_p = (cd - sd) * (cd + sd);
        let sin_p = 2.0 * sd * cd;
        let tan2_p = if cos_p > 0.0 {
            sin_p * sin_p / (cos_p * cos_p)
        } else {
            f64::INFINITY
        };
        let (one_th, len2) = ((1.0 + tan2_h.min(1e10)) as f32, len2 as f32);
        let fresnel = if p.unit_fresnel {
            (1.0, 1.0)
        } else {
            dielectric_f32_parts(p.eta2_minus_1_f32, 0.25 * len2)
        };
        Run {
            pairs,
            spec: SpecOnce {
                head: hi,
                shape: beckmann::shape_f32_split(hi, lo, one_th),
                fresnel,
            },
            tan2_p,
            one_tp: (1.0 + tan2_p).min(1e10) as f32,
        }
    }
}

impl Pairs for Run<'_> {
    fn len(&self) -> usize {
        self.pairs.len()
    }

    #[inline(always)]
    fn spec_once(&self) -> Option<SpecOnce> {
        Some(self.spec)
    }

    #[inline(always)]
    fn geometry<const SPEC: bool, const RETRO: bool, const DIFF: bool, const AS_PORTED: bool>(
        &self,
        p: &FastConstants,
        start: usize,
        n: usize,
        b: &mut Block,
    ) {
        let trans = RETRO || DIFF;
        let n = n.min(BLOCK);
        let range = start..start + n;
        let pairs = &self.pairs;
        let (iz, oz) = (&pairs.wi_z[range.clone()], &pairs.wo_z[range.clone()]);
        let (ir2, or2) = (&pairs.wi_r2[range.clone()], &pairs.wo_r2[range]);
        for k in 0..n {
            let ci = iz[k];
            let (sin2_i, sin2_o) = (ir2[k], or2[k]);
            let eta_ct = if trans { (p.eta2 - sin2_i).sqrt() } else { 1.0 };
            b.put_polar(k, [ci, oz[k], sin2_i, sin2_o, eta_ct]);

            if RETRO {
                let (num, den) = inv_alpha_o2_parts::<AS_PORTED>(p, ci, eta_ct);
                let inv_alpha_o2 = if AS_PORTED { num / den } else { num };
                let (hi, lo) = split_exponent(self.tan2_p * inv_alpha_o2);
                b.ep_hi[k] = hi;
                b.ep_lo[k] = lo;
                b.one_tp[k] = self.one_tp;
                b.inv_alpha_o2[k] = inv_alpha_o2 as f32;
            }
        }
    }
}

/// Stage 1b: sin θi and, with the retro or diffuse term (`trans`, a constant where inlined), θt and E(θt) of the block's
/// first `n` pairs, from stage 1a's f64 sin²θi and η ct. Loops of their own, so that the long
/// dependent chain of θt overlaps between iterations.
#[inline(always)]
fn stage_era(p: &FastConstants, trans: bool, n: usize, b: &mut Block) {
    let n = n.min(BLOCK);
    for k in 0..n {
        let sin2_i = b.sin2_i_f64[k];
        let sin_i = sin2_i.sqrt();
        b.sin_i[k] = sin_i.max(1e-9) as f32;
        if trans {
            let theta_t = theta_t_f64(sin_i, sin2_i, p.eta, b.eta_ct_f64[k]);
            // The position as in `corner_cube::position`, clamped to the table's end (where
            // E = 0); k = floor(x) by the rounding trick (a tie at an integer x may give k − 1
            // with weight 1 on entry k: the same E).
            let x = (theta_t * ERA_STEPS_PER_RADIAN).clamp(0.0, (corner_cube::ENTRIES - 1) as f64);
            let shifted = (x - 0.5) + ROUND_MAGIC_F64;
            let kf = shifted - ROUND_MAGIC_F64;
            // k sits in the low mantissa bits (no float-to-int conversion, which would not
            // vectorise); x − 0.5 ≥ −0.5 rounds to −0 at worst, i.e. k = 0.
            b.era_k[k] = shifted.to_bits() as u32;
            b.era_below[k] = (kf + 1.0) - x;
            b.era_above[k] = x - kf;
        }
    }
    if trans {
        let table = era_table_padded();
        for k in 0..n {
            let j = (b.era_k[k] as usize).min(corner_cube::ENTRIES - 1);
            let era = table[j] * b.era_below[k] + table[j + 1] * b.era_above[k];
            b.era[k] = era as f32;
            b.one_minus_era[k] = (1.0 - era) as f32;
        }
    }
}

/// T(c) = 2cg [1/s² + η²/p²] (s = c + g, p = η² c + g) as a numerator and a denominator, so
/// that T(ci) T(co) takes one division.
#[inline(always)]
fn transmittance_parts(eta2: f32, eta2_minus_1: f32, c: f32) -> (f32, f32) {
    let g = (eta2_minus_1 + c * c).sqrt();
    let s = c + g;
    let pp = eta2 * c + g;
    let s2 = s * s;
    let p2 = pp * pp;
    (2.0 * c * g * (p2 + eta2 * s2), s2 * p2)
}

/// Stage 2a: the shadowing factors of one block.
#[inline(always)]
fn stage_shadowing<const SPEC: bool, const RETRO: bool>(
    p: &FastConstants,
    n: usize,
    b: &mut Block,
) {
    if RETRO && p.g1_t_is_one {
        stage_shadowing_inner::<SPEC, RETRO, false>(p, n, b)
    } else {
        stage_shadowing_inner::<SPEC, RETRO, RETRO>(p, n, b)
    }
}

/// Stage 2a for a known need of G1(θt) (`LAMBDA_T`).
#[inline(always)]
fn stage_shadowing_inner<const SPEC: bool, const RETRO: bool, const LAMBDA_T: bool>(
    p: &FastConstants,
    n: usize,
    b: &mut Block,
) {
    let n = n.min(BLOCK);
    for k in 0..n {
        let (ci, co) = (b.ci[k], b.co[k]);
        let (sin_i, sin_o) = (b.sin_i[k], b.sin2_o[k].sqrt());
        // a = cos θ/(α sin θ) for wi, wo and θt (η ct/(α sin θi)), from one division.
        let r = p.inv_alpha_f32 / (sin_i * sin_o);
        let a_i = (ci * sin_o * r).min(6.0);
        let a_o = (co * sin_i * r).min(6.0);
        let a_t = if LAMBDA_T {
            (b.eta_ct[k] * sin_o * r).min(6.0)
        } else {
            1.0
        };
        // 1/a and 2/(2 + a) of all three from one division of the product of a(2 + a)
        // (each in [2e-12, 48]: the product is a normal f32).
        let (d_i, d_o, d_t) = (a_i * (2.0 + a_i), a_o * (2.0 + a_o), a_t * (2.0 + a_t));
        let inv = 1.0 / (d_i * d_o * d_t);
        let (inv_di, inv_do, inv_dt) = (d_o * d_t * inv, d_i * d_t * inv, d_i * d_o * inv);
        // Beckmann Λ of each (a ≤ 6, where the piece's form holds).
        let l_i = beckmann::lambda_f32(a_i * a_i, (2.0 + a_i) * inv_di, 2.0 * a_i * inv_di);
        let l_o = beckmann::lambda_f32(a_o * a_o, (2.0 + a_o) * inv_do, 2.0 * a_o * inv_do);
        let pio = (1.0 + l_i) * (1.0 + l_o);
        let pt = if LAMBDA_T {
            let l = 1.0 + beckmann::lambda_f32(a_t * a_t, (2.0 + a_t) * inv_dt, 2.0 * a_t * inv_dt);
            l * l
        } else {
            1.0
        };
        // Divided in stage 2b, together with the Fresnel and transmittance denominators.
        b.g_den[k] = pio * pt * (ci * co);
        b.g_pt[k] = pt;
    }
}

/// Stage 2b: the f32 values of one block. The Fresnel, transmittance and shadowing
/// denominators share one division: with D = 1/(F_den T_den G_den),
/// F/G_den = F_num T_den D, T/G_den = T_num F_den D and T = T_num F_den G_den D (each
/// denominator is 1 when its term is not needed; all stay within 1e-16 … 1e13).
#[inline(always)]
fn stage_value<const SPEC: bool, const RETRO: bool, const DIFF: bool>(
    p: &FastConstants,
    n: usize,
    spec_once: Option<SpecOnce>,
    b: &mut Block,
) {
    let n = n.min(BLOCK);
    for k in 0..n {
        let (ci, co) = (b.ci[k], b.co[k]);
        // F ≡ 1 is a request-wide constant: a select, not a branch per pair.
        let (f_num, f_den) = if SPEC && !p.unit_fresnel {
            match spec_once {
                Some(once) => once.fresnel,
                None => dielectric_f32_parts(p.eta2_minus_1_f32, 0.25 * b.len2[k]),
            }
        } else {
            (1.0, 1.0)
        };
        let (t_num, t_den) = if RETRO || DIFF {
            let (num_i, den_i) = transmittance_parts(p.eta2_f32, p.eta2_minus_1_f32, ci);
            let (num_o, den_o) = transmittance_parts(p.eta2_f32, p.eta2_minus_1_f32, co);
            (num_i * num_o, den_i * den_o)
        } else {
            (1.0, 1.0)
        };
        let g_den = if SPEC || RETRO { b.g_den[k] } else { 1.0 };
        let d = 1.0 / (f_den * t_den * g_den);
        let mut surface = 0.0f32;
        if SPEC {
            let (hi, shape) = match spec_once {
                Some(once) => (once.head, once.shape),
                None => {
                    let hi = b.eh_hi[k];
                    (hi, beckmann::shape_f32_split(hi, b.eh_lo[k], b.one_th[k]))
                }
            };
            let v = shape * p.spec_k * (f_num * b.g_pt[k] * (t_den * d));
            surface += if hi > -1000.0 { v } else { 0.0 };
        }
        if RETRO {
            let hi = b.ep_hi[k];
            let shape = beckmann::shape_f32_split(hi, b.ep_lo[k], b.one_tp[k]);
            let v = shape * (b.inv_alpha_o2[k] * p.retro_k) * (b.era[k] * t_num * ci * (f_den * d));
            surface += if hi > -1000.0 { v } else { 0.0 };
        }
        if DIFF {
            b.diffuse[k] = t_num * b.one_minus_era[k] * ((f_den * g_den) * d);
        }
        b.surface[k] = surface;
    }
}

#[inline(always)]
fn run<S: Pairs, const SPEC: bool, const RETRO: bool, const DIFF: bool, const AS_PORTED: bool>(
    p: &FastConstants,
    pairs: S,
    b: &mut Block,
    out: &mut [[f32; 3]],
) {
    let scale = if DIFF { p.diffuse_scale } else { [0.0; 3] };
    let n = pairs.len().min(out.len());
    for (start, out) in (0..n).step_by(BLOCK).zip(out[..n].chunks_mut(BLOCK)) {
        let m = out.len();
        pairs.geometry::<SPEC, RETRO, DIFF, AS_PORTED>(p, start, m, b);
        stage_era(p, RETRO || DIFF, m, b);
        if SPEC || RETRO {
            stage_shadowing::<SPEC, RETRO>(p, m, b);
        }
        stage_value::<SPEC, RETRO, DIFF>(p, m, pairs.spec_once(), b);
        for (k, o) in out.iter_mut().enumerate() {
            let (s, d) = (b.surface[k], b.diffuse[k]);
            *o = [s + scale[0] * d, s + scale[1] * d, s + scale[2] * d];
        }
    }
}

type Kernel<S> = fn(Isa, &FastConstants, S, &mut Block, &mut [[f32; 3]]);

/// One component set's loop, built for `isa`.
fn run_for<
    S: Pairs,
    const SPEC: bool,
    const RETRO: bool,
    const DIFF: bool,
    const AS_PORTED: bool,
>(
    isa: Isa,
    p: &FastConstants,
    pairs: S,
    b: &mut Block,
    out: &mut [[f32; 3]],
) {
    simd::dispatch(
        isa,
        #[inline(always)]
        || run::<S, SPEC, RETRO, DIFF, AS_PORTED>(p, pairs, b, out),
    );
}

fn kernel_for<S: Pairs, const AS_PORTED: bool>(spec: bool, retro: bool, diff: bool) -> Kernel<S> {
    match (spec, retro, diff) {
        (true, true, true) => run_for::<S, true, true, true, AS_PORTED>,
        (true, true, false) => run_for::<S, true, true, false, AS_PORTED>,
        (true, false, true) => run_for::<S, true, false, true, AS_PORTED>,
        (true, false, false) => run_for::<S, true, false, false, AS_PORTED>,
        (false, true, true) => run_for::<S, false, true, true, AS_PORTED>,
        (false, true, false) => run_for::<S, false, true, false, AS_PORTED>,
        (false, false, true) => run_for::<S, false, false, true, AS_PORTED>,
        (false, false, false) => |_, _, _, _, out| out.fill([0.0; 3]),
    }
}

/// The loop for one lobe width and component set (chosen once per batch or run).
fn kernel<S: Pairs>(lobe_width: LobeWidth, spec: bool, retro: bool, diff: bool) -> Kernel<S> {
    match lobe_width {
        LobeWidth::Derived => kernel_for::<S, false>(spec, retro, diff),
        LobeWidth::AsPorted => kernel_for::<S, true>(spec, retro, diff),
    }
}

thread_local! {
    /// Each thread's block buffers: a MERL table hands over one run (about a hundred pairs)
    /// at a time, and buffers made per call (8 KiB, zeroed) cost more than the run's
    /// geometry stage.
    static BLOCK_BUFFERS: RefCell<Block> = RefCell::new(Block::new());
}

impl Prepared {
    /// This request's loop for `components` over `pairs`, in this thread's block buffers.
    fn eval_pairs<S: Pairs>(&self, pairs: S, components: Components, out: &mut [[f32; 3]]) {
        let spec = components.has(Component::Specular) && self.ks > 0.0;
        let retro = components.has(Component::Retro);
        let diff = components.has(Component::Diffuse);
        let kernel = kernel::<S>(self.lobe_width, spec, retro, diff);
        BLOCK_BUFFERS.with_borrow_mut(|b| kernel(self.fast.isa, &self.fast, pairs, b, out));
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
        let n = wi.len().min(wo.len()).min(out.len());
        let pairs = Vectors {
            wi: &wi[..n],
            wo: &wo[..n],
        };
        self.eval_pairs(pairs, components, &mut out[..n]);
    }

    fn takes_runs(&self) -> bool {
        true
    }

    /// The same stages as the vector form, with what a run's pairs share formed once
    /// ([`Run`]).
    fn eval_run_f32(&self, run: RunPairs<'_>, components: Components, out: &mut [[f32; 3]]) {
        let n = run.len().min(out.len());
        let run = Run::new(&self.fast, run);
        // With 2θd ≥ 90° the retro lobe is cut for every pair of the run (wi·wo = cos 2θd ≤
        // 0; [`Prepared::retro_lobe`] is 0 there, and so is the vector form's term), so the
        // run's loop leaves it out: about half the layout's runs.
        let components = if run.tan2_p.is_infinite() {
            components.without(Component::Retro)
        } else {
            components
        };
        self.eval_pairs(run, components, &mut out[..n]);
    }
}

/// α_o, the width of the retro lobe, for light from `wi` (above the horizon): exposed so that
/// tests can check it against `docs/models/guo_retro.md`. `as_ported` selects the shigon255
/// Jacobian.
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

#[cfg(test)]
mod tests {
    use super::*;

    /// θt by the Padé form against atan2, over the whole range of sin θi and η.
    #[test]
    fn theta_t_matches_atan2() {
        let mut worst = 0.0f64;
        for j in 0..=40 {
            let eta = 1.1 + 1.9 * j as f64 / 40.0;
            for i in 0..=2000 {
                let sin2_i = i as f64 / 2000.0;
                let sin_i = sin2_i.sqrt();
                let eta_ct = (eta * eta - sin2_i).sqrt();
                let want = sin_i.atan2(eta_ct);
                let got = theta_t_f64(sin_i, sin2_i, eta, eta_ct);
                if want > 0.0 && want < 55f64.to_radians() {
                    worst = worst.max(((got - want) / want).abs());
                }
                assert!(
                    (got - want).abs() <= 1e-11 * want,
                    "η {eta} sin²θi {sin2_i}"
                );
            }
        }
        assert!(worst < 1e-13, "worst relative error {worst:e}");
    }

    /// Every kernel, for each instruction set this CPU runs (`fast_block::check_kernel`:
    /// baseline against the f64 reference to 1e-5, other builds against the baseline bit for
    /// bit).
    #[test]
    fn kernels_match_reference_and_each_other() {
        let mut worst = 0.0f64;
        simd::for_each_isa("guo_retro kernels", |isa| {
            for (lobe_width, name) in [
                (LobeWidth::Derived, "derived"),
                (LobeWidth::AsPorted, "as_ported"),
            ] {
                for (alpha, eta, unit_fresnel) in [
                    (1e-3, 1.1, false),
                    (0.1, 1.56, false),
                    (1.0, 3.0, false),
                    (1e-3, 1.1, true),
                    (0.3, 1.56, true),
                ] {
                    let mut params = Params::defaults(INFO.parameters);
                    params.set("alpha", crate::params::ParamValue::Scalar(alpha));
                    params.set("eta", crate::params::ParamValue::Scalar(eta));
                    params.set("ks", crate::params::ParamValue::Scalar(0.7));
                    params.set("kd", crate::params::ParamValue::Rgb([0.1, 0.2, 0.3]));
                    params.set("lobe_width", crate::params::ParamValue::Enum(name));
                    let brdf = prepare_concrete(&params, unit_fresnel);
                    for comps in 1..8u8 {
                        let (spec, retro, diff) = (comps & 1 != 0, comps & 2 != 0, comps & 4 != 0);
                        let mut set = Components::NONE;
                        for (on, c) in [
                            (spec, Component::Specular),
                            (retro, Component::Retro),
                            (diff, Component::Diffuse),
                        ] {
                            if on {
                                set = set.with(c);
                            }
                        }
                        let label = format!("{name} α {alpha} η {eta} F≡1 {unit_fresnel} {comps}");
                        let run = |isa, wi: &[DVec3], wo: &[DVec3], out: &mut [[f32; 3]]| {
                            let kernel = kernel::<Vectors>(lobe_width, spec, retro, diff);
                            kernel(isa, &brdf.fast, Vectors { wi, wo }, &mut Block::new(), out)
                        };
                        let w =
                            super::super::fast_block::check_kernel(&label, isa, &brdf, set, &run);
                        worst = worst.max(w);
                    }
                }
            }
        });
        eprintln!("guo_retro baseline kernels: worst relative error {worst:e}");
    }
}
