//! Cook–Torrance microfacet reflection (`docs/models/cook_torrance.md`):
//! f = kd/π + ks · F(cos θd) · D(h) · G(wi, wo) / (4 cos θi cos θo).
//!
//! - R. L. Cook, K. E. Torrance, "A Reflectance Model for Computer Graphics", ACM TOG 1(1),
//!   1982: the defaults (Beckmann D, V-cavity G, exact dielectric F with η from f0).
//! - B. Walter et al., "Microfacet Models for Refraction through Rough Surfaces", EGSR 2007:
//!   the normalised form with the constant 4 (eq. 20), GGX (eq. 33) and the Smith Λ terms.
//! - E. Heitz, JCGT 3(2), 2014: height-correlated Smith G2 (eq. 99) for `geometry = smith`.
//! - C. Schlick, CGF 13(3), 1994: `fresnel = schlick`.
//!
//! The pieces live in [`crate::microfacet`]; this file combines them and owns the f32 path.

use super::fast_block::avx2_available;
use super::fast_block::{self, BLOCK};
use crate::mapping::Mapping;
use crate::microfacet::beckmann::Beckmann;
use crate::microfacet::fresnel::dielectric_f32_parts;
use crate::microfacet::fresnel::{schlick, Dielectric};
use crate::microfacet::ggx::Ggx;
use crate::microfacet::shadowing::{smith_correlated, smith_separable, v_cavity};
use crate::microfacet::{Distribution, HalfVector, SmithLambda};
use crate::model::{Brdf, Component, Components, FastBrdf, LutSupport, Model, ModelInfo};
use crate::params::{ParamError, ParamSpec, ParamValue, Params};
use crate::special::f32_math;
use glam::DVec3;
use std::f64::consts::PI;

pub struct CookTorrance;

static INFO: ModelInfo = ModelInfo {
    name: "cook_torrance",
    title: "Cook–Torrance microfacet reflection",
    citation: "R. L. Cook, K. E. Torrance, \"A Reflectance Model for Computer Graphics\", \
               ACM Transactions on Graphics 1(1), 1982, pp. 7-24, doi:10.1145/357290.357293; \
               B. Walter, S. Marschner, H. Li, K. Torrance, \"Microfacet Models for Refraction \
               through Rough Surfaces\", EGSR 2007; E. Heitz, \"Understanding the \
               Masking-Shadowing Function in Microfacet-Based BRDFs\", JCGT 3(2), 2014; \
               C. Schlick, \"An Inexpensive BRDF Model for Physically-based Rendering\", \
               Computer Graphics Forum 13(3), 1994",
    components: &[Component::Diffuse, Component::Specular],
    isotropic: true,
    reciprocal: true,
    parameters: &[
        ParamSpec::rgb(
            "kd",
            0.0,
            0.0,
            1.0,
            "diffuse reflectance; the diffuse term is kd/pi, not weighted by 1 - F",
        ),
        ParamSpec::rgb(
            "ks",
            1.0,
            0.0,
            4.0,
            "specular scale; 1 keeps energy, 4 gives the 1982 paper's pi-normalised printing",
        ),
        ParamSpec::scalar(
            "roughness",
            0.3,
            1e-4,
            2.0,
            "RMS microfacet slope m for beckmann, alpha for ggx, used as given",
        ),
        ParamSpec::rgb(
            "f0",
            0.04,
            0.0,
            1.0,
            "reflectance at normal incidence; dielectric uses eta = (1 + sqrt f0)/(1 - sqrt f0)",
        ),
        ParamSpec::choice(
            "distribution",
            &["beckmann", "ggx"],
            "microfacet normal distribution D",
        ),
        ParamSpec::choice(
            "geometry",
            &["v_cavity", "smith", "smith_separable"],
            "masking-shadowing G: Torrance-Sparrow V-cavities, height-correlated Smith, or G1(wi)G1(wo)",
        ),
        ParamSpec::choice(
            "fresnel",
            &["dielectric", "schlick"],
            "Fresnel term: exact unpolarised dielectric, or Schlick's quintic",
        ),
    ],
};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Dist {
    Beckmann,
    Ggx,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Geom {
    VCavity,
    Smith,
    SmithSeparable,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Fres {
    Dielectric,
    Schlick,
}

impl Model for CookTorrance {
    fn info(&self) -> &'static ModelInfo {
        &INFO
    }

    /// Beckmann with Smith shadowing evaluates erfc and exp per direction: 1.7 units; every
    /// other variant at most 1 (`examples/eval_cost.rs`).
    fn evaluation_cost(&self, params: &Params) -> f64 {
        match (params.choice("distribution"), params.choice("geometry")) {
            ("beckmann", "smith" | "smith_separable") => 1.7,
            _ => 1.0,
        }
    }

    /// The roughness axis sweeps `roughness` on [0, 1]; F ≡ 1 is f0 = 1 (η = ∞ for the
    /// dielectric form, Schlick's quintic at f0 = 1).
    fn lut_support(&self) -> Option<LutSupport> {
        Some(LutSupport {
            roughness: "roughness",
            range: [0.0, 1.0],
            mapping: Mapping::Direct,
            unit_fresnel_specular: |params| {
                let mut p = params.clone();
                p.set("f0", ParamValue::Rgb([1.0; 3]));
                CookTorrance.prepare(&p)
            },
        })
    }

    fn prepare(&self, params: &Params) -> Result<Box<dyn Brdf>, ParamError> {
        let bad = |name: &str, v: &str| ParamError {
            param: name.to_string(),
            detail: format!("unknown value `{v}`"),
        };
        let dist = match params.choice("distribution") {
            "beckmann" => Dist::Beckmann,
            "ggx" => Dist::Ggx,
            v => return Err(bad("distribution", v)),
        };
        let geom = match params.choice("geometry") {
            "v_cavity" => Geom::VCavity,
            "smith" => Geom::Smith,
            "smith_separable" => Geom::SmithSeparable,
            v => return Err(bad("geometry", v)),
        };
        let fres = match params.choice("fresnel") {
            "dielectric" => Fres::Dielectric,
            "schlick" => Fres::Schlick,
            v => return Err(bad("fresnel", v)),
        };
        let roughness = params.scalar("roughness");
        let f0 = params.rgb("f0");
        let ks = params.rgb("ks");
        let kd_pi = super::lambertian(params.rgb("kd"));
        let dielectric = f0.map(Dielectric::from_f0);
        let fast = FastParams::new(dist, geom, fres, roughness, f0, ks, kd_pi, &dielectric);
        Ok(Box::new(Prepared {
            dist,
            geom,
            fres,
            beckmann: Beckmann::new(roughness),
            ggx: Ggx::new(roughness),
            kd_pi,
            ks,
            f0,
            dielectric,
            fast_kernel: kernel(&fast, avx2_available()),
            fast,
        }))
    }
}

struct Prepared {
    dist: Dist,
    geom: Geom,
    fres: Fres,
    beckmann: Beckmann,
    ggx: Ggx,
    kd_pi: [f64; 3],
    ks: [f64; 3],
    f0: [f64; 3],
    dielectric: [Dielectric; 3],
    fast: FastParams,
    /// The f32 loop for this enum combination and CPU, chosen once here.
    fast_kernel: Kernel,
}

impl Prepared {
    /// D·G/(4 cos θi cos θo) and cos θd: everything but ks·F, shared by the three channels.
    #[inline]
    fn dg<D: Distribution + SmithLambda>(&self, dist: &D, wi: DVec3, wo: DVec3) -> (f64, f64) {
        let hv = HalfVector::new(wi, wo);
        let d = dist.d(hv.tan2_theta_h);
        if d == 0.0 {
            return (0.0, hv.cos_theta_d);
        }
        let g = match self.geom {
            Geom::VCavity => v_cavity(wi, wo, &hv),
            Geom::Smith => smith_correlated(dist, wi, wo),
            Geom::SmithSeparable => smith_separable(dist, wi, wo),
        };
        // wi.z·wo.z is formed before the 4 so that swapping the directions gives the same bits.
        (d * g / (4.0 * (wi.z * wo.z)), hv.cos_theta_d)
    }

    #[inline]
    fn fresnel(&self, ch: usize, c: f64) -> f64 {
        match self.fres {
            Fres::Dielectric => self.dielectric[ch].eval(c),
            Fres::Schlick => schlick(self.f0[ch], c),
        }
    }
}

impl Brdf for Prepared {
    fn eval(&self, wi: DVec3, wo: DVec3, components: Components) -> [f64; 3] {
        let mut out = if components.has(Component::Diffuse) {
            self.kd_pi
        } else {
            [0.0; 3]
        };
        if components.has(Component::Specular) {
            let (dg, c) = match self.dist {
                Dist::Beckmann => self.dg(&self.beckmann, wi, wo),
                Dist::Ggx => self.dg(&self.ggx, wi, wo),
            };
            if dg > 0.0 {
                for (ch, o) in out.iter_mut().enumerate() {
                    *o += self.ks[ch] * self.fresnel(ch, c) * dg;
                }
            }
        }
        out
    }

    fn integration_lobe(
        &self,
        component: Component,
        _channel: usize,
    ) -> crate::quadrature::Lobe<'_> {
        match (component, self.dist) {
            (Component::Specular, Dist::Beckmann) => {
                crate::quadrature::Lobe::Microfacet(&self.beckmann)
            }
            (Component::Specular, Dist::Ggx) => crate::quadrature::Lobe::Microfacet(&self.ggx),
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

// ---------------------------------------------------------------------------------------------
// f32 path.
//
// Per block of pairs: (1) in f64, H = wi + wo and tan²θh = (Hx² + Hy²)/Hz² (and, for Beckmann,
// the whole exponent ln(1/(π r²)) − tan²θh/r²), then rounded to f32; (2) everything else in
// f32 over structure-of-arrays buffers, one monomorphised loop per enum combination, so the
// inner loop has no branches on the variant and vectorises; (3) interleave into the output.

/// Below this exponent the f32 lobe is 0 (`docs/models/README.md` §3, rule 3).
const EXP_MIN_F32: f32 = -104.0;
/// The Beckmann exponent is stored biased by this (formed in f64, so the bias adds no
/// rounding), and e^(−bias) travels in `ks`: the biased exponent lies in [−84, 37.3] for every
/// roughness in range, so e^x is a normal f32 there and one exponent split suffices
/// (see `F32_LOBE_BIAS`).
const EXP_BIAS: f32 = super::F32_LOBE_BIAS;
const FRAC_1_SQRT_PI_F32: f32 = 0.564_189_6;

const BECKMANN: u8 = 0;
const GGX: u8 = 1;
const V_CAVITY: u8 = 0;
const SMITH: u8 = 1;
const SMITH_SEPARABLE: u8 = 2;
/// Exact dielectric F with one division (every channel has η² − 1 ≤ `ONE_DIVISION_MAX`).
const DIELECTRIC: u8 = 0;
const SCHLICK: u8 = 1;
/// Exact dielectric F with two divisions, for η² − 1 up to ~1e33 (f0 within 4e-6 of 1).
const DIELECTRIC_WIDE: u8 = 2;
/// Largest η² − 1 for the one-division F (η ≤ 1e4, f0 ≤ 0.9996), where its parts are normal
/// f32 (see [`dielectric_f32_parts`]).
const ONE_DIVISION_MAX: f32 = 1e8;

/// Per-request f32 constants of the fast path.
#[derive(Clone, Copy, Debug)]
struct FastParams {
    dist: u8,
    geom: u8,
    fres: u8,
    /// All three f0 equal: F is computed once per pair.
    mono: bool,
    /// ks, times e^(−EXP_BIAS) for Beckmann (whose D is evaluated biased).
    ks: [f32; 3],
    kd_pi: [f32; 3],
    f0: [f32; 3],
    /// η² − 1 per channel (1 where f0 = 1, whose F is forced to 1 by `f_min`).
    eta2_minus_1: [f32; 3],
    /// Lower bound applied to the dielectric F: 1 for f0 = 1 (η = ∞), else 0.
    f_min: [f32; 3],
    /// ln(1/(π r²)) + EXP_BIAS, folded into the Beckmann exponent so that D stays a normal
    /// f32 for as long as the product can matter.
    ln_d0_biased: f64,
    inv_r2_f64: f64,
    inv_r2: f32,
    r2: f32,
    /// r²/π (GGX).
    ggx_d0: f32,
}

impl FastParams {
    #[allow(clippy::too_many_arguments)]
    fn new(
        dist: Dist,
        geom: Geom,
        fres: Fres,
        roughness: f64,
        f0: [f64; 3],
        ks: [f64; 3],
        kd_pi: [f64; 3],
        dielectric: &[Dielectric; 3],
    ) -> FastParams {
        let r2 = roughness * roughness;
        let mut eta2_minus_1 = [0.0f32; 3];
        let mut f_min = [0.0f32; 3];
        for ch in 0..3 {
            match dielectric[ch] {
                Dielectric::Zero => {}
                Dielectric::One => {
                    eta2_minus_1[ch] = 1.0;
                    f_min[ch] = 1.0;
                }
                Dielectric::Index { eta2_minus_1: e } => eta2_minus_1[ch] = e as f32,
            }
        }
        FastParams {
            dist: match dist {
                Dist::Beckmann => BECKMANN,
                Dist::Ggx => GGX,
            },
            geom: match geom {
                Geom::VCavity => V_CAVITY,
                Geom::Smith => SMITH,
                Geom::SmithSeparable => SMITH_SEPARABLE,
            },
            fres: match fres {
                Fres::Dielectric if eta2_minus_1.iter().all(|&e| e <= ONE_DIVISION_MAX) => {
                    DIELECTRIC
                }
                Fres::Dielectric => DIELECTRIC_WIDE,
                Fres::Schlick => SCHLICK,
            },
            mono: f0[0] == f0[1] && f0[1] == f0[2],
            ks: match dist {
                Dist::Beckmann => ks.map(|v| (v * super::f32_lobe_unbias()) as f32),
                Dist::Ggx => ks.map(|v| v as f32),
            },
            kd_pi: kd_pi.map(|v| v as f32),
            f0: f0.map(|v| v as f32),
            eta2_minus_1,
            f_min,
            ln_d0_biased: -(PI * r2).ln() + f64::from(EXP_BIAS),
            inv_r2_f64: 1.0 / r2,
            inv_r2: (1.0 / r2) as f32,
            r2: r2 as f32,
            ggx_d0: (r2 / PI) as f32,
        }
    }
}

/// The exact unpolarised dielectric F in f32, with g − c = (η² − 1)/(g + c).
#[inline(always)]
fn fresnel_dielectric_wide_f32(c: f32, eta2_minus_1: f32, f_min: f32) -> f32 {
    let g = (eta2_minus_1 + c * c).sqrt();
    let g_plus_c = g + c;
    let inv = 1.0 / g_plus_c;
    let g_minus_c = eta2_minus_1 * inv;
    let a = g_minus_c * inv;
    let b = (c * g_plus_c - 1.0) / (c * g_minus_c + 1.0);
    (0.5 * a * a * (1.0 + b * b)).max(f_min)
}

/// The same F with one division and one square root, for η² − 1 = e ≤ `ONE_DIVISION_MAX`,
/// from c² alone (see [`dielectric_f32_parts`]).
#[inline(always)]
fn fresnel_dielectric_f32(c2: f32, eta2_minus_1: f32, f_min: f32) -> f32 {
    let (num, den) = dielectric_f32_parts(eta2_minus_1, c2);
    (num / den).max(f_min)
}

/// Schlick from m = 1 − c, which the geometry stage forms in f64: near c = 1, 1 − c in f32
/// has no correct digits, and with f0 → 0 the value is (1 − c)⁵ alone.
#[inline(always)]
fn fresnel_schlick_f32(one_minus_c: f32, f0: f32) -> f32 {
    let m = one_minus_c.max(0.0);
    let m2 = m * m;
    f0 + (1.0 - f0) * (m2 * m2 * m)
}

/// Beckmann Λ of both directions, from s = x² + y² and z of each:
/// a² = z²/(r² s) (capped at 36, where Λ < 1e-17), Λ = ½ e^(−a²) (1/(a√π) − e^(a²) erfc(a)).
/// The two directions share their divisions: one for both a², one for both 1/(a(2 + a)),
/// which gives 1/a and t = 2/(2 + a) (the erfcx variable). With s floored at 1e-18 the
/// product of the s is a normal f32; where r²·s_i·s_o is so small that the quotient
/// overflows, each a² is ∞ and capped (z ≥ 1e-6, so no 0·∞); a(2 + a) ∈ [1e-6, 48], so
/// their product is normal too.
#[inline(always)]
fn beckmann_lambda_pair_f32(s_i: f32, z_i: f32, s_o: f32, z_o: f32, inv_r2: f32) -> (f32, f32) {
    let (s_i, s_o) = (s_i.max(1e-18), s_o.max(1e-18));
    let q = inv_r2 / (s_i * s_o);
    let a2_i = (z_i * z_i * s_o * q).min(36.0);
    let a2_o = (z_o * z_o * s_i * q).min(36.0);
    let (a_i, a_o) = (a2_i.sqrt(), a2_o.sqrt());
    let (d_i, d_o) = (a_i * (2.0 + a_i), a_o * (2.0 + a_o));
    let r = 1.0 / (d_i * d_o);
    let lambda = |a2: f32, a: f32, inv_d: f32| {
        let inv_a = (2.0 + a) * inv_d;
        let t = 2.0 * a * inv_d;
        let v =
            0.5 * f32_math::exp_d5(-a2) * (FRAC_1_SQRT_PI_F32 * inv_a - f32_math::erfcx_from_t(t));
        v.max(0.0)
    };
    (lambda(a2_i, a_i, d_o * r), lambda(a2_o, a_o, d_i * r))
}

/// G/(4 cos θi cos θo) for GGX Smith with one division. With x = r² s/z² per direction
/// (both from one division of r² by z_i² z_o² ≥ 1e-24) and P = 1 + sqrt(1 + x), Λ = x/(2P):
/// correlated 1/(1 + Λi + Λo) = 2PiPo/(2PiPo + xiPo + xoPi), separable
/// 1/((1 + Λi)(1 + Λo)) = 4PiPo/((2Pi + xi)(2Po + xo)). x ≤ 4e12, so every product stays
/// below 1e27.
#[inline(always)]
fn ggx_g_over_f32<const GEOM: u8>(s_i: f32, z_i: f32, s_o: f32, z_o: f32, r2: f32) -> f32 {
    let (zi2, zo2) = (z_i * z_i, z_o * z_o);
    let q = r2 / (zi2 * zo2);
    let (x_i, x_o) = (s_i * zo2 * q, s_o * zi2 * q);
    let (p_i, p_o) = (1.0 + (1.0 + x_i).sqrt(), 1.0 + (1.0 + x_o).sqrt());
    let four_cc = 4.0 * (z_i * z_o);
    if GEOM == SMITH {
        let pp2 = 2.0 * (p_i * p_o);
        pp2 / ((pp2 + (x_i * p_o + x_o * p_i)) * four_cc)
    } else {
        (4.0 * (p_i * p_o)) / (((2.0 * p_i + x_i) * (2.0 * p_o + x_o)) * four_cc)
    }
}

/// SoA buffers of one block.
struct Block {
    /// tan²θh.
    t: [f32; BLOCK],
    /// Beckmann: ln(1/(π r²)) − tan²θh/r² + EXP_BIAS, formed in f64.
    expo: [f32; BLOCK],
    /// |H|².
    len2: [f32; BLOCK],
    /// 1 − c, c = |H|/2, formed in f64 (Schlick).
    one_minus_c: [f32; BLOCK],
    hz: [f32; BLOCK],
    cos_i: [f32; BLOCK],
    cos_o: [f32; BLOCK],
    /// x² + y² of wi and wo (Smith).
    sin2_i: [f32; BLOCK],
    sin2_o: [f32; BLOCK],
    spec: [[f32; BLOCK]; 3],
}

impl Block {
    fn new() -> Block {
        Block {
            t: [0.0; BLOCK],
            expo: [0.0; BLOCK],
            len2: [0.0; BLOCK],
            one_minus_c: [0.0; BLOCK],
            hz: [0.0; BLOCK],
            cos_i: [0.0; BLOCK],
            cos_o: [0.0; BLOCK],
            sin2_i: [0.0; BLOCK],
            sin2_o: [0.0; BLOCK],
            spec: [[0.0; BLOCK]; 3],
        }
    }
}

#[inline(always)]
fn stage_geometry<const DIST: u8, const GEOM: u8, const FRES: u8>(
    p: &FastParams,
    wi: &[DVec3],
    wo: &[DVec3],
    b: &mut Block,
) {
    let n = wi.len().min(wo.len()).min(BLOCK);
    for k in 0..n {
        let (a, c) = (wi[k], wo[k]);
        let hx = a.x + c.x;
        let hy = a.y + c.y;
        let hz = a.z + c.z;
        let s2 = hx * hx + hy * hy;
        let hz2 = hz * hz;
        if DIST == BECKMANN {
            // The exponent needs tan²θh to ~1e-9 (it reaches ~100), so divide in f64.
            let t = s2 / hz2;
            b.t[k] = t as f32;
            b.expo[k] = (p.ln_d0_biased - t * p.inv_r2_f64) as f32;
        } else {
            // GGX is a rational function of t: f32 relative accuracy of t suffices.
            b.t[k] = s2 as f32 / hz2 as f32;
        }
        b.len2[k] = (s2 + hz2) as f32;
        if FRES == SCHLICK {
            // 1 − |H|/2 = (4 − |H|²)/(4 + 2|H|) with 4 − |H|² = |wi − wo|² + 2(2 − |wi|² − |wo|²),
            // which keeps its digits as wi → wo.
            let (dx, dy, dz) = (a.x - c.x, a.y - c.y, a.z - c.z);
            let four_minus = (dx * dx + dy * dy + dz * dz)
                + 2.0 * ((1.0 - a.length_squared()) + (1.0 - c.length_squared()));
            b.one_minus_c[k] = (four_minus.max(0.0) / (4.0 + 2.0 * (s2 + hz2).sqrt())) as f32;
        }
        b.hz[k] = hz as f32;
        b.cos_i[k] = a.z as f32;
        b.cos_o[k] = c.z as f32;
        if GEOM != V_CAVITY {
            b.sin2_i[k] = (a.x * a.x + a.y * a.y) as f32;
            b.sin2_o[k] = (c.x * c.x + c.y * c.y) as f32;
        }
    }
}

#[inline(always)]
fn stage_value<const DIST: u8, const GEOM: u8, const FRES: u8, const MONO: bool>(
    p: &FastParams,
    n: usize,
    b: &mut Block,
) {
    let n = n.min(BLOCK);
    let [spec_r, spec_g, spec_b] = &mut b.spec;
    for k in 0..n {
        let t = b.t[k];
        let one_t = 1.0 + t;
        let d = if DIST == BECKMANN {
            let x = b.expo[k];
            let v = f32_math::exp_d5(x) * (one_t * one_t);
            if x < EXP_MIN_F32 + EXP_BIAS {
                0.0
            } else {
                v
            }
        } else {
            let q = one_t / (p.r2 + t);
            p.ggx_d0 * (q * q)
        };
        let (ci, co) = (b.cos_i[k], b.cos_o[k]);
        // G/(4 cos θi cos θo) with one division. It is at most ~1e12, and D is multiplied last
        // so that D keeps its digits.
        let g_over = if GEOM == V_CAVITY {
            // G = min(1, 2 (Hz/|H|) min(cos)/c) with c = |H|/2, i.e. min(|H|², 4 Hz min)/|H|².
            let len2 = b.len2[k];
            (4.0 * b.hz[k] * ci.min(co)).min(len2) / (len2 * (4.0 * (ci * co)))
        } else if DIST == GGX {
            ggx_g_over_f32::<GEOM>(b.sin2_i[k], ci, b.sin2_o[k], co, p.r2)
        } else {
            let (li, lo) = beckmann_lambda_pair_f32(b.sin2_i[k], ci, b.sin2_o[k], co, p.inv_r2);
            let inv_g = if GEOM == SMITH {
                1.0 + (li + lo)
            } else {
                (1.0 + li) * (1.0 + lo)
            };
            1.0 / (inv_g * (4.0 * (ci * co)))
        };
        let dg = d * g_over;
        let c2 = 0.25 * b.len2[k];
        let fres = |ch: usize| {
            if FRES == DIELECTRIC {
                fresnel_dielectric_f32(c2, p.eta2_minus_1[ch], p.f_min[ch])
            } else if FRES == DIELECTRIC_WIDE {
                fresnel_dielectric_wide_f32(c2.sqrt(), p.eta2_minus_1[ch], p.f_min[ch])
            } else {
                fresnel_schlick_f32(b.one_minus_c[k], p.f0[ch])
            }
        };
        let (f_r, f_g, f_b) = if MONO {
            let f = fres(0);
            (f, f, f)
        } else {
            (fres(0), fres(1), fres(2))
        };
        spec_r[k] = p.ks[0] * f_r * dg;
        spec_g[k] = p.ks[1] * f_g * dg;
        spec_b[k] = p.ks[2] * f_b * dg;
    }
}

#[inline(always)]
fn run<const DIST: u8, const GEOM: u8, const FRES: u8, const MONO: bool>(
    p: &FastParams,
    wi: &[DVec3],
    wo: &[DVec3],
    diffuse: [f32; 3],
    out: &mut [[f32; 3]],
) {
    let mut b = Block::new();
    for (wi, wo, out) in fast_block::blocks(wi, wo, out) {
        stage_geometry::<DIST, GEOM, FRES>(p, wi, wo, &mut b);
        stage_value::<DIST, GEOM, FRES, MONO>(p, out.len(), &mut b);
        fast_block::write_rows(out, diffuse, &b.spec);
    }
}

type Kernel = fn(&FastParams, &[DVec3], &[DVec3], [f32; 3], &mut [[f32; 3]]);

/// The loop compiled for the build's baseline target (SSE2 on x86-64).
fn run_baseline<const DIST: u8, const GEOM: u8, const FRES: u8, const MONO: bool>(
    p: &FastParams,
    wi: &[DVec3],
    wo: &[DVec3],
    diffuse: [f32; 3],
    out: &mut [[f32; 3]],
) {
    run::<DIST, GEOM, FRES, MONO>(p, wi, wo, diffuse, out);
}

/// The same loop compiled with AVX2 enabled (8 f32 lanes instead of 4). Same operations in
/// the same order (no FMA contraction), so the values equal the baseline's.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn run_avx2_inner<const DIST: u8, const GEOM: u8, const FRES: u8, const MONO: bool>(
    p: &FastParams,
    wi: &[DVec3],
    wo: &[DVec3],
    diffuse: [f32; 3],
    out: &mut [[f32; 3]],
) {
    run::<DIST, GEOM, FRES, MONO>(p, wi, wo, diffuse, out);
}

#[cfg(target_arch = "x86_64")]
fn run_avx2<const DIST: u8, const GEOM: u8, const FRES: u8, const MONO: bool>(
    p: &FastParams,
    wi: &[DVec3],
    wo: &[DVec3],
    diffuse: [f32; 3],
    out: &mut [[f32; 3]],
) {
    // SAFETY: `pick` hands out this function only after `is_x86_feature_detected!("avx2")`
    // returned true, so the CPU executes every instruction of `run_avx2_inner`.
    unsafe { run_avx2_inner::<DIST, GEOM, FRES, MONO>(p, wi, wo, diffuse, out) }
}

/// `avx2` must only be true when [`avx2_available`] is.
fn pick<const DIST: u8, const GEOM: u8, const FRES: u8, const MONO: bool>(avx2: bool) -> Kernel {
    #[cfg(target_arch = "x86_64")]
    if avx2 && avx2_available() {
        return run_avx2::<DIST, GEOM, FRES, MONO>;
    }
    let _ = avx2;
    run_baseline::<DIST, GEOM, FRES, MONO>
}

fn kernel_for<const DIST: u8, const GEOM: u8>(fres: u8, mono: bool, avx2: bool) -> Kernel {
    match (fres, mono) {
        (DIELECTRIC, true) => pick::<DIST, GEOM, DIELECTRIC, true>(avx2),
        (DIELECTRIC, false) => pick::<DIST, GEOM, DIELECTRIC, false>(avx2),
        (DIELECTRIC_WIDE, true) => pick::<DIST, GEOM, DIELECTRIC_WIDE, true>(avx2),
        (DIELECTRIC_WIDE, false) => pick::<DIST, GEOM, DIELECTRIC_WIDE, false>(avx2),
        (_, true) => pick::<DIST, GEOM, SCHLICK, true>(avx2),
        (_, false) => pick::<DIST, GEOM, SCHLICK, false>(avx2),
    }
}

/// The kernel for this parameter set: AVX2 when asked for and available, else baseline.
fn kernel(p: &FastParams, avx2: bool) -> Kernel {
    let (f, m) = (p.fres, p.mono);
    match (p.dist, p.geom) {
        (BECKMANN, V_CAVITY) => kernel_for::<BECKMANN, V_CAVITY>(f, m, avx2),
        (BECKMANN, SMITH) => kernel_for::<BECKMANN, SMITH>(f, m, avx2),
        (BECKMANN, _) => kernel_for::<BECKMANN, SMITH_SEPARABLE>(f, m, avx2),
        (_, V_CAVITY) => kernel_for::<GGX, V_CAVITY>(f, m, avx2),
        (_, SMITH) => kernel_for::<GGX, SMITH>(f, m, avx2),
        (_, _) => kernel_for::<GGX, SMITH_SEPARABLE>(f, m, avx2),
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
        let p = &self.fast;
        let diffuse = fast_block::gated(components, Component::Diffuse, p.kd_pi);
        if !components.has(Component::Specular) {
            out.fill(diffuse);
            return;
        }
        (self.fast_kernel)(p, wi, wo, diffuse, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Both f32 dielectric forms against the f64 piece (reference: `microfacet::fresnel`,
    /// itself checked against the spec's values), for η² − 1 from 1e-6 to the one-division
    /// limit and, for the two-division form, far past it; c from the cosine floor to 1.
    #[test]
    fn f32_dielectric_forms_match_f64() {
        let mut worst = [0.0f64; 2];
        for e in [
            1e-6, 1e-3, 0.5, 1.25, 40.0, 1443.0, 1e6, 0.99e8, 1e8, 1e10, 1e14,
        ] {
            let exact = Dielectric::Index { eta2_minus_1: e };
            for i in 0..=2000 {
                let c64 = 1e-6f64.powf(1.0 - i as f64 / 2000.0);
                let c = c64 as f32;
                let want = exact.eval(f64::from(c));
                let c2 = c * c;
                if e <= f64::from(ONE_DIVISION_MAX) {
                    let got = fresnel_dielectric_f32(c2, e as f32, 0.0);
                    worst[0] = worst[0].max((f64::from(got) / want - 1.0).abs());
                }
                let got = fresnel_dielectric_wide_f32(c, e as f32, 0.0);
                worst[1] = worst[1].max((f64::from(got) / want - 1.0).abs());
            }
        }
        // η² − 1 itself is rounded to f32 here (as in `FastParams`), which moves F by up to
        // ~2 ulp near grazing; the forms add a few more.
        assert!(worst[0] < 1.5e-6 && worst[1] < 1.5e-6, "{worst:?}");
    }

    /// The AVX2 and baseline builds of every kernel give the same bits (same operations in
    /// the same order; only the vector width differs).
    #[test]
    fn avx2_and_baseline_kernels_agree() {
        if !avx2_available() {
            return;
        }
        let n = 1000;
        let mut wi = Vec::with_capacity(n);
        let mut wo = Vec::with_capacity(n);
        for k in 0..n {
            let x = k as f64;
            let a = crate::geometry::from_angles((x * 0.61803).rem_euclid(1.5), x * 0.37);
            let b = crate::geometry::from_angles((x * 0.41421).rem_euclid(1.5), -x * 0.91);
            wi.push(DVec3::new(a.x, a.y, a.z.max(1e-6)));
            wo.push(DVec3::new(b.x, b.y, b.z.max(1e-6)));
        }
        for dist in [Dist::Beckmann, Dist::Ggx] {
            for geom in [Geom::VCavity, Geom::Smith, Geom::SmithSeparable] {
                for fres in [Fres::Dielectric, Fres::Schlick] {
                    for f0 in [[0.04; 3], [0.0, 0.3, 1.0], [1.0 - 1e-9, 0.5, 0.02]] {
                        for roughness in [1e-4, 0.05, 0.7, 2.0] {
                            let d = f0.map(Dielectric::from_f0);
                            let p = FastParams::new(
                                dist, geom, fres, roughness, f0, [1.5; 3], [0.1; 3], &d,
                            );
                            let mut a = vec![[0.0f32; 3]; n];
                            let mut b = vec![[0.0f32; 3]; n];
                            kernel(&p, false)(&p, &wi, &wo, [0.1; 3], &mut a);
                            kernel(&p, true)(&p, &wi, &wo, [0.1; 3], &mut b);
                            for k in 0..n {
                                for ch in 0..3 {
                                    assert_eq!(
                                        a[k][ch].to_bits(),
                                        b[k][ch].to_bits(),
                                        "{dist:?} {geom:?} {fres:?} {f0:?} {roughness} pair {k}"
                                    );
                                }
                            }
                        }
                    }
                }
            }
        }
    }
}
