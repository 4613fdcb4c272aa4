//! Cook–Torrance with the Shifted Gamma Distribution (M. M. Bagher, C. Soler, N. Holzschuch,
//! "Accurate fitting of measured reflectances using a Shifted Gamma micro-facet distribution",
//! CGF 31(4), 2012; `docs/models/bagher_sgd.md`):
//!
//! ```text
//! f = ρd/π + ρs F(cos θd) D(θh) G1(θi) G1(θo) / (π cos θi cos θo)
//! ```
//!
//! with the SGD D ([`crate::microfacet::sgd`]), Bagher's fitted Fresnel
//! ([`crate::microfacet::fresnel_bagher`]) and either the published fitted G1
//! ([`crate::microfacet::sgd_fitted_g1`]) or the exact Smith G1 of the SGD
//! ([`crate::microfacet::sgd_smith`]). Every channel is its own fit and is clamped on its own.
//! At reference precision the exact G1 is the direct quadrature for single values (`eval`,
//! cached per distinct θ) and a per-request Chebyshev table of it for batches (`eval_batch`,
//! [`crate::microfacet::sgd_smith::G1Table`], ≤ 1e-13 of the quadrature).

use super::fast_block::{self, BLOCK};
use super::F32_LOBE_BIAS;
use crate::mapping::Mapping;
use crate::microfacet::fresnel_bagher::BagherFresnel;
use crate::microfacet::sgd::Sgd;
use crate::microfacet::sgd_fitted_g1::FittedG1;
use crate::microfacet::sgd_smith::{mu_of, G1Table, MTable, SgdSmith};
use crate::microfacet::{Distribution, HalfVector};
use crate::model::{Brdf, Component, Components, FastBrdf, LutSupport, Model, ModelInfo};
use crate::params::{ParamError, ParamSpec, ParamValue, Params};
use crate::simd::{self, Isa};
use crate::special::f32_math;
use glam::DVec3;
use std::collections::HashMap;
use std::f64::consts::{FRAC_1_PI, FRAC_PI_2};
use std::sync::{Mutex, OnceLock};

pub struct BagherSgd;

const SHADOWING: &[&str] = &["fitted", "smith"];

static INFO: ModelInfo = ModelInfo {
    name: "bagher_sgd",
    title: "Shifted Gamma microfacet distribution (SGD) BRDF",
    citation: "M. M. Bagher, C. Soler, N. Holzschuch, \"Accurate fitting of measured \
               reflectances using a Shifted Gamma micro-facet distribution\", Computer Graphics \
               Forum 31(4) (EGSR 2012), pp. 1509-1518, doi:10.1111/j.1467-8659.2012.03147.x",
    components: &[Component::Diffuse, Component::Specular],
    isotropic: true,
    reciprocal: true,
    parameters: &[
        ParamSpec::rgb3(
            "rho_d",
            [0.0178625, 0.00995704, 0.00335044],
            0.0,
            1.0,
            "diffuse albedo; the diffuse term is rho_d/pi",
        ),
        ParamSpec::rgb3(
            "rho_s",
            [0.17127, 0.120714, 0.115473],
            0.0,
            10.0,
            "scale of the specular lobe",
        ),
        ParamSpec::rgb3(
            "alpha",
            [0.127954, 0.127825, 0.109623],
            1e-6,
            2.0,
            "SGD roughness; p = 0 is Beckmann with m^2 = alpha",
        ),
        ParamSpec::rgb3(
            "p",
            [0.781093, 0.795517, 0.661313],
            0.0,
            1.99,
            "SGD tail exponent; larger p gives a heavier tail",
        ),
        ParamSpec::rgb3(
            "f0",
            [1.00776e-12, 1.22243e-15, 6.18432e-13],
            0.0,
            10.0,
            "constant term of the fitted Fresnel curve",
        ),
        ParamSpec::rgb3(
            "f1",
            [-1.0, -1.0, -0.334497],
            -1.0,
            10.0,
            "linear term of the fitted Fresnel curve; F at normal incidence is f0 - f1",
        ),
        ParamSpec::choice(
            "shadowing",
            SHADOWING,
            "fitted: the published closed-form G1; smith: the exact Smith G1 of the SGD",
        ),
        ParamSpec::rgb3(
            "lambda",
            [2.7548, 2.7057, 2.94348],
            0.0,
            1e8,
            "amplitude of the fitted G1 fall-off",
        ),
        ParamSpec::rgb3(
            "c",
            [9.46481e-08, 1.06951e-07, 1.10733e-07],
            0.0,
            1e300,
            "scale of the fitted G1 fall-off",
        ),
        ParamSpec::rgb3(
            "k",
            [23.8811, 23.9059, 24.2972],
            0.001,
            1e4,
            "power of the fitted G1 fall-off",
        ),
        ParamSpec::rgb3(
            "theta0",
            [-0.303345, -0.293778, -0.267019],
            -FRAC_PI_2,
            FRAC_PI_2,
            "polar angle (rad) where the fitted G1 starts to fall below 1",
        ),
    ],
};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Shadowing {
    Fitted,
    Smith,
}

impl Model for BagherSgd {
    fn info(&self) -> &'static ModelInfo {
        &INFO
    }

    fn prepare(&self, params: &Params) -> Result<Box<dyn Brdf>, ParamError> {
        Ok(Box::new(prepare_concrete(params)?))
    }

    /// 6.2 units with the fitted G1, 7.8 with exact Smith G1 (`examples/eval_cost.rs`, on the
    /// quadrature path with its per-request G1 tables warm).
    fn evaluation_cost(&self, params: &Params) -> f64 {
        match params.choice("shadowing") {
            "smith" => 7.8,
            _ => 6.2,
        }
    }

    /// The roughness axis sweeps `alpha` on [0, 1]; F ≡ 1 is the fitted Fresnel curve with
    /// f0 = 1 and f1 = 0.
    fn lut_support(&self) -> Option<LutSupport> {
        Some(LutSupport {
            roughness: "alpha",
            range: [0.0, 1.0],
            mapping: Mapping::Direct,
            unit_fresnel_specular: |params| {
                let mut p = params.clone();
                p.set("f0", ParamValue::Rgb([1.0; 3]));
                p.set("f1", ParamValue::Rgb([0.0; 3]));
                BagherSgd.prepare(&p)
            },
        })
    }
}

fn prepare_concrete(params: &Params) -> Result<Prepared, ParamError> {
    {
        let shadowing = match params.choice("shadowing") {
            "smith" => Shadowing::Smith,
            _ => Shadowing::Fitted,
        };
        let rho_d = params.rgb("rho_d");
        let rho_s = params.rgb("rho_s");
        let alpha = params.rgb("alpha");
        let p = params.rgb("p");
        let f0 = params.rgb("f0");
        let f1 = params.rgb("f1");
        let lambda = params.rgb("lambda");
        let c = params.rgb("c");
        let k = params.rgb("k");
        let theta0 = params.rgb("theta0");
        // K needs α > 0 (the catalogue's minimum is 1e-6; this guards other callers).
        if alpha.iter().any(|a| a.is_nan() || *a <= 0.0) {
            return Err(ParamError {
                param: "alpha".to_string(),
                detail: "must be > 0".to_string(),
            });
        }
        let channels = std::array::from_fn(|i| {
            let sgd = Sgd::new(alpha[i], p[i]);
            Channel {
                rho_s: rho_s[i],
                sgd,
                fresnel: BagherFresnel::new(f0[i], f1[i]),
                fitted: FittedG1::new(lambda[i], c[i], k[i], theta0[i]),
                smith: SgdSmith::new(&sgd),
            }
        });
        // The batch path's G1 tables: empty panels here, each built on first use.
        let smith_tables = match shadowing {
            Shadowing::Smith => Some(channels.map(|ch| G1Table::new(ch.smith))),
            Shadowing::Fitted => None,
        };
        Ok(Prepared {
            diffuse: super::lambertian(rho_d),
            channels,
            shadowing,
            smith_tables,
            smith_cache: std::array::from_fn(|_| Mutex::new(HashMap::new())),
            fast_tables: OnceLock::new(),
        })
    }
}

/// One channel's fit and its per-request constants (K inside [`Sgd`]).
#[derive(Clone, Copy, Debug)]
struct Channel {
    rho_s: f64,
    sgd: Sgd,
    fresnel: BagherFresnel,
    fitted: FittedG1,
    smith: SgdSmith,
}

/// Shards of the per-request cache of exact Smith G1 (keyed by the bits of μ), so that the
/// quadrature runs once per distinct direction, not once per value.
const CACHE_SHARDS: usize = 16;
/// Entries per shard after which new μ are computed without being stored.
const CACHE_MAX_PER_SHARD: usize = 1 << 14;

pub(crate) struct Prepared {
    diffuse: [f64; 3],
    channels: [Channel; 3],
    shadowing: Shadowing,
    /// Per-channel tabulated exact Smith G1 (`shadowing = smith`), used by `eval_batch`.
    smith_tables: Option<[G1Table; 3]>,
    smith_cache: [Mutex<HashMap<u64, [f64; 3]>>; CACHE_SHARDS],
    fast_tables: OnceLock<FastTables>,
}

impl Prepared {
    fn smith_g1(&self, w: DVec3) -> [f64; 3] {
        let mu = mu_of(w);
        let key = mu.to_bits();
        let shard = &self.smith_cache[(key.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 60) as usize];
        if let Ok(map) = shard.lock() {
            if let Some(g) = map.get(&key) {
                return *g;
            }
        }
        let g = self.channels.map(|ch| ch.smith.g1_mu(mu));
        if let Ok(mut map) = shard.lock() {
            if map.len() < CACHE_MAX_PER_SHARD {
                map.insert(key, g);
            }
        }
        g
    }

    fn shadowing_pair(&self, wi: DVec3, wo: DVec3) -> ([f64; 3], [f64; 3]) {
        match self.shadowing {
            Shadowing::Fitted => {
                let theta_i = FittedG1::theta_of(wi);
                let theta_o = FittedG1::theta_of(wo);
                (
                    self.channels.map(|ch| ch.fitted.g1(theta_i)),
                    self.channels.map(|ch| ch.fitted.g1(theta_o)),
                )
            }
            Shadowing::Smith => (self.smith_g1(wi), self.smith_g1(wo)),
        }
    }

    fn fast_tables(&self) -> &FastTables {
        self.fast_tables.get_or_init(|| FastTables::new(self))
    }
}

impl Prepared {
    /// f for given G1 of wi and wo per channel.
    #[inline]
    fn value(
        &self,
        wi: DVec3,
        wo: DVec3,
        components: Components,
        shadowing: impl FnOnce() -> ([f64; 3], [f64; 3]),
    ) -> [f64; 3] {
        let mut out = if components.has(Component::Diffuse) {
            self.diffuse
        } else {
            [0.0; 3]
        };
        if components.has(Component::Specular) {
            let hv = HalfVector::new(wi, wo);
            let (g_i, g_o) = shadowing();
            let inv_norm = FRAC_1_PI / (wi.z * wo.z);
            for (i, ch) in self.channels.iter().enumerate() {
                let d = ch.sgd.d(hv.tan2_theta_h);
                if d == 0.0 {
                    continue;
                }
                let f = ch.fresnel.eval(hv.cos_theta_d);
                out[i] += ch.rho_s * f * d * g_i[i] * g_o[i] * inv_norm;
            }
        }
        out
    }
}

impl Brdf for Prepared {
    /// Single values take the direct quadrature for the exact Smith G1 (cached per distinct
    /// θ): a few values need not pay for table panels.
    fn eval(&self, wi: DVec3, wo: DVec3, components: Components) -> [f64; 3] {
        self.value(wi, wo, components, || self.shadowing_pair(wi, wo))
    }

    /// Batches (the driver's tables) take the per-request G1 tables for `shadowing = smith`:
    /// ~1e-14 of the direct quadrature (contract 1e-11), without a quadrature per distinct θ.
    fn eval_batch(&self, wi: &[DVec3], wo: &[DVec3], components: Components, out: &mut [[f64; 3]]) {
        let pairs = wi.iter().zip(wo).zip(out.iter_mut());
        match &self.smith_tables {
            Some(tables) if components.has(Component::Specular) => {
                for ((a, b), o) in pairs {
                    *o = self.value(*a, *b, components, || {
                        let (mu_i, mu_o) = (mu_of(*a), mu_of(*b));
                        (
                            std::array::from_fn(|c| tables[c].g1_mu(mu_i)),
                            std::array::from_fn(|c| tables[c].g1_mu(mu_o)),
                        )
                    });
                }
            }
            _ => {
                for ((a, b), o) in pairs {
                    *o = self.eval(*a, *b, components);
                }
            }
        }
    }

    /// Each channel has its own SGD (α and p are rgb): integrate over h through its CDF.
    fn integration_lobe(
        &self,
        component: Component,
        channel: usize,
    ) -> crate::quadrature::Lobe<'_> {
        match component {
            Component::Specular => {
                crate::quadrature::Lobe::Microfacet(&self.channels[channel.min(2)].sgd)
            }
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
// Per block of pairs: (1) in f64, H, tan²θh and cos θd (`HalfVector`, the reference's own
// rounding, since Bagher's F cancels near its zero), 1/(π cos θi cos θo), and per direction θ
// (fitted, by a branch-free atan2) or μ = cot θ (smith); (2) per channel one straight-line loop
// for G1 over the block's directions and one for F·D·G1·G1 over its pairs, both vectorised (f64
// only where it forms a difference: F, the D exponent, θ − θ0); (3) the rows. The variant is a
// type parameter and the fitted G1's branch a const generic, chosen outside the loops.

/// Below this exponent the f32 D is 0 (`docs/models/README.md` §3, rule 3).
const EXP_MIN_F32: f32 = -104.0;
/// D = 0 once t > 800 (the reference's cut).
const T_MAX_F32: f32 = 800.0;
/// 1.5·2^23: adding and subtracting it rounds an f32 of magnitude < 2^22 to an integer.
const ROUND_MAGIC: f32 = 12_582_912.0;
/// Where the fitted G1 falls below this, 1 − λ·expm1(·) has cancelled a digit: those
/// directions take the f64 form (they are the rare near-grazing ones).
const G1_F64_BELOW: f32 = 0.1;
/// k from which the fitted G1 is set to 1 below u = −½ (see [`Pivot`]): there
/// 1 − G1 ≤ 0.9·2^−k ≤ 9e-7.
const STEEP_K: f64 = 20.0;

/// The fitted G1 of one channel, expanded about a pivot angle θc: with u = (θ − θc)/(θc − θ0),
/// c (θ − θ0)^k = E_c (1 + u)^k, E_c = c (θc − θ0)^k. θc is where G1 = 0.1 (clamped to the
/// angles that occur), so where G1 is sensitive k·ln(1 + u) is small and an f32 ln_1p of u
/// (θ − θc formed in f64) keeps the f64 digits of k (θ − θ0) that a sharp fit (large k) needs;
/// above θc G1 < 0.1 and the f64 form is used.
#[derive(Clone, Copy, Debug)]
struct Pivot {
    active: bool,
    steep: bool,
    theta_c: f64,
    theta0: f64,
    inv_w: f32,
    /// ln E_c as an f32 head (in [−60, 88]: below, G1 = 1 to f32) and tail.
    ln_e_c_hi: f32,
    ln_e_c_lo: f32,
    k: f32,
    lambda: f32,
}

impl Pivot {
    fn new(g: &FittedG1) -> Pivot {
        let mut pivot = Pivot {
            active: g.active,
            steep: g.k >= STEEP_K,
            theta_c: FRAC_PI_2,
            theta0: g.theta0,
            inv_w: 0.0,
            ln_e_c_hi: -60.0,
            ln_e_c_lo: 0.0,
            k: g.k as f32,
            lambda: g.lambda as f32,
        };
        if g.active {
            // G1 = 0.1 ⇔ c (θ − θ0)^k = ln(1 + 0.9/λ).
            let ln_target = (0.9 / g.lambda).ln_1p().ln();
            let theta_star = g.theta0 + ((ln_target - g.ln_c) / g.k).exp();
            let theta_c = theta_star.clamp(g.theta0.max(0.0), FRAC_PI_2);
            let w = theta_c - g.theta0;
            pivot.theta_c = theta_c;
            pivot.inv_w = (1.0 / w).min(f32::MAX as f64) as f32;
            let ln_e_c = (g.ln_c + g.k * w.ln()).clamp(-60.0, 88.0);
            pivot.ln_e_c_hi = ln_e_c as f32;
            pivot.ln_e_c_lo = (ln_e_c - pivot.ln_e_c_hi as f64) as f32;
        }
        pivot
    }
}

/// Intervals of [`G1Table32`].
const G1_TABLE_INTERVALS: usize = 1024;
/// G1 below 1 − this is tabulated; closer to 1 it is set to 1.
const G1_TABLE_EPS: f64 = 1e-9;
/// A table is used only if it holds G1 to this relative error at its interval midpoints.
const G1_TABLE_TOL: f64 = 2e-7;
/// 1.5·2^52: adding and subtracting it rounds an f64 of magnitude < 2^51 to an integer.
const ROUND_MAGIC_F64: f64 = 6_755_399_441_055_744.0;

/// The fitted G1 of a steep channel (k ≥ [`STEEP_K`]) as a cubic Hermite table in θ over
/// [θ_lo, θc], where it falls from 1 − [`G1_TABLE_EPS`] to 0.1: in y = k ln(1 + u) that is
/// y ∈ [ln(ε/0.9)-ish, 0] whatever k is, so a fixed node count holds it (checked when
/// built). The position is formed in f64 from θ (a sharp fit needs θ's f64 digits).
#[derive(Clone, Debug)]
struct G1Table32 {
    theta_lo: f64,
    inv_h: f64,
    /// Per interval: G1 = c0 + c1 τ + c2 τ² + c3 τ³, τ ∈ [0, 1].
    coeffs: Vec<[f32; 4]>,
}

impl G1Table32 {
    /// None where the table would not hold G1 to [`G1_TABLE_TOL`] (the analytic f32 form is
    /// used then).
    fn new(g: &FittedG1, pivot: &Pivot) -> Option<G1Table32> {
        if !g.active || !pivot.steep {
            return None;
        }
        let (theta0, theta_c, k) = (g.theta0, pivot.theta_c, g.k);
        let w = theta_c - theta0;
        // λ·E = ε at θ_lo: E = c (θ − θ0)^k.
        let ln_e_lo = (G1_TABLE_EPS / g.lambda).ln();
        let theta_lo = (theta0 + ((ln_e_lo - g.ln_c) / k).exp()).max(theta0 + 0.01 * w);
        if theta_lo.is_nan() || theta_lo >= theta_c || w.is_nan() || w <= 0.0 {
            return None;
        }
        let n = G1_TABLE_INTERVALS;
        let h = (theta_c - theta_lo) / n as f64;
        let g1 = |theta: f64| -> (f64, f64) {
            // G1 and dG1/dθ (unclamped: inside the window G1 ∈ [0.1, 1]).
            let ln_e = g.ln_c + k * (theta - theta0).ln();
            let e = ln_e.exp();
            (
                1.0 - g.lambda * e.exp_m1(),
                -g.lambda * e.exp() * e * k / (theta - theta0),
            )
        };
        let nodes: Vec<(f64, f64)> = (0..=n).map(|i| g1(theta_lo + i as f64 * h)).collect();
        let mut coeffs = Vec::with_capacity(n);
        for i in 0..n {
            let (y0, s0) = nodes[i];
            let (y1, s1) = nodes[i + 1];
            let (d0, d1) = (s0 * h, s1 * h);
            let c = [
                y0,
                d0,
                3.0 * (y1 - y0) - 2.0 * d0 - d1,
                2.0 * (y0 - y1) + d0 + d1,
            ];
            let c32 = c.map(|v| v as f32);
            for tau in [0.25f32, 0.5, 0.75] {
                let want = g.g1(theta_lo + (i as f64 + tau as f64) * h);
                let got = c32[0] + tau * (c32[1] + tau * (c32[2] + tau * c32[3]));
                let err = ((got as f64 - want) / want).abs();
                if err.is_nan() || err > G1_TABLE_TOL {
                    return None;
                }
            }
            coeffs.push(c32);
        }
        Some(G1Table32 {
            theta_lo,
            inv_h: 1.0 / h,
            coeffs,
        })
    }
}

/// Per-channel constants of the fast path, built in f64 once per request.
struct FastTables {
    diffuse: [f32; 3],
    /// ρs·e^−bias: D is formed as e^(ln D + [`F32_LOBE_BIAS`]), so it stays a normal f32
    /// down to the 1e-30 that the other factors (up to ~1e24) can still lift.
    rho_s: [f32; 3],
    alpha: [f64; 3],
    inv_alpha: [f64; 3],
    ln_k_over_pi: [f64; 3],
    p: [f32; 3],
    fresnel: [BagherFresnel; 3],
    fitted: [FittedG1; 3],
    pivots: [Pivot; 3],
    /// Tabulated fitted G1 of the steep channels (`shadowing = fitted`).
    g1_tables: [Option<G1Table32>; 3],
    /// Smith G1 tables (built only for `shadowing = smith`).
    m_tables: Option<[MTable; 3]>,
    /// The instruction set the loops run with, chosen once here.
    isa: Isa,
}

impl FastTables {
    fn new(p: &Prepared) -> Self {
        let ch = &p.channels;
        FastTables {
            diffuse: p.diffuse.map(|v| v as f32),
            rho_s: ch.map(|c| (c.rho_s * super::f32_lobe_unbias()) as f32),
            alpha: ch.map(|c| c.sgd.alpha),
            inv_alpha: ch.map(|c| 1.0 / c.sgd.alpha),
            ln_k_over_pi: ch.map(|c| c.sgd.ln_k_over_pi()),
            p: ch.map(|c| c.sgd.p as f32),
            fresnel: ch.map(|c| c.fresnel),
            fitted: ch.map(|c| c.fitted),
            pivots: ch.map(|c| Pivot::new(&c.fitted)),
            g1_tables: std::array::from_fn(|i| match p.shadowing {
                Shadowing::Fitted => G1Table32::new(&ch[i].fitted, &Pivot::new(&ch[i].fitted)),
                Shadowing::Smith => None,
            }),
            m_tables: match p.shadowing {
                Shadowing::Smith => Some(ch.map(|c| c.smith.table())),
                Shadowing::Fitted => None,
            },
            isa: Isa::best(),
        }
    }
}

/// The direction quantities of one block, formed in f64.
struct Block {
    tan2: [f64; BLOCK],
    cos_d: [f64; BLOCK],
    inv_norm: [f32; BLOCK],
    /// 2 ln(1 + tan²θh) = −ln cos⁴θh (shared by the channels' D).
    ln_sec4: [f32; BLOCK],
    /// θ (fitted) or μ (smith) of wi (first BLOCK) and wo (second BLOCK).
    dir: [f64; 2 * BLOCK],
    /// z of wi and wo, same layout.
    z: [f64; 2 * BLOCK],
    /// G1 per direction of the current channel, same layout.
    g: [f32; 2 * BLOCK],
    spec: [[f32; BLOCK]; 3],
}

/// The G1 flavour of the fast loop, chosen once outside it (monomorphised).
trait FastShadow {
    /// The f64 quantity of a direction that G1 depends on (θ or μ), from x² + y² and z.
    fn direction_quantity(r2: f64, z: f64) -> f64;
    /// G1 of one channel for each quantity of a block.
    fn fill(t: &FastTables, ch: usize, a: &[f64; 2 * BLOCK], g: &mut [f32; 2 * BLOCK]);
}

struct FastFitted;
struct FastSmith;

/// tan(π/8): above it atan(v) is taken as π/4 + atan((v − 1)/(v + 1)).
const TAN_PI_8: f64 = 0.414_213_562_373_095_03;
/// atan(v) = v + v s P(s), s = v² ≤ tan²(π/8): least-squares fit of this crate on Chebyshev
/// nodes against 40-digit mpmath atan; relative error of the whole form 2.1e-16.
const ATAN_P: [f64; 10] = [
    -0.333_333_333_333_332_5,
    0.199_999_999_999_012_75,
    -0.142_857_142_665_395_06,
    0.111_111_096_629_002_68,
    -0.090_908_533_441_293_42,
    0.076_910_683_614_072_45,
    -0.066_497_438_823_666_85,
    0.057_370_806_292_899_06,
    -0.044_856_558_466_269_89,
    0.022_780_530_526_983_894,
];

/// atan2(y, x) for y ≥ 0, x > 0 in f64 without a libm call (one division, selects), so the
/// direction loop vectorises; within a few 1e-16 of atan2.
#[inline(always)]
fn atan2_first_quadrant(y: f64, x: f64) -> f64 {
    let swap = y > x;
    let (n, d) = if swap { (x, y) } else { (y, x) };
    let big = n > TAN_PI_8 * d;
    let v = if big { n - d } else { n } / if big { n + d } else { d };
    let s = v * v;
    let mut poly = ATAN_P[9];
    for c in ATAN_P[..9].iter().rev() {
        poly = poly * s + c;
    }
    let a = v
        + v * s * poly
        + if big {
            std::f64::consts::FRAC_PI_4
        } else {
            0.0
        };
    if swap {
        FRAC_PI_2 - a
    } else {
        a
    }
}

impl FastShadow for FastFitted {
    /// θ = atan2(√(x² + y²), z) (the reference's form; z ≥ the cosine floor).
    #[inline(always)]
    fn direction_quantity(r2: f64, z: f64) -> f64 {
        atan2_first_quadrant(r2.sqrt(), z)
    }

    #[inline(always)]
    fn fill(t: &FastTables, ch: usize, a: &[f64; 2 * BLOCK], g: &mut [f32; 2 * BLOCK]) {
        let pivot = &t.pivots[ch];
        if !pivot.active {
            g.fill(1.0);
            return;
        }
        if let Some(table) = &t.g1_tables[ch] {
            fitted_table(pivot, table, a, g);
        } else if pivot.steep {
            fitted_loop::<true>(pivot, a, g);
        } else {
            fitted_loop::<false>(pivot, a, g);
        }
        // The directions flagged (−1) by the loop: G1 < 0.1 or above the pivot.
        let fitted = &t.fitted[ch];
        for (gj, theta) in g.iter_mut().zip(a) {
            if *gj < 0.0 {
                *gj = fitted.g1(*theta) as f32;
            }
        }
    }
}

/// The tabulated fitted G1 of a steep channel, or −1 where the f64 form must be used (above
/// θc, where G1 < 0.1).
#[inline(always)]
fn fitted_table(pv: &Pivot, table: &G1Table32, a: &[f64; 2 * BLOCK], g: &mut [f32; 2 * BLOCK]) {
    let last = table.coeffs.len() - 1;
    let last_f = last as f64;
    let mut idx = [0u32; 2 * BLOCK];
    let mut tau = [0.0f32; 2 * BLOCK];
    // Vectorised: node and τ in f64, floor as round(pos − ½) (at an exact node either
    // neighbour interval gives the same value).
    for ((ij, tj), &theta) in idx.iter_mut().zip(tau.iter_mut()).zip(a) {
        let pos = ((theta - table.theta_lo) * table.inv_h).clamp(0.0, last_f + 1.0);
        let shifted = (pos - 0.5) + ROUND_MAGIC_F64;
        let node = (shifted - ROUND_MAGIC_F64).clamp(0.0, last_f);
        let node_int = (shifted.to_bits() as i64).wrapping_sub(ROUND_MAGIC_F64.to_bits() as i64);
        *ij = node_int.clamp(0, last as i64) as u32;
        *tj = (pos - node) as f32;
    }
    // Scalar: the look-up.
    for ((gj, &ij), &tj) in g.iter_mut().zip(&idx).zip(&tau) {
        let c = table.coeffs[(ij as usize).min(last)];
        *gj = c[0] + tj * (c[1] + tj * (c[2] + tj * c[3]));
    }
    // Vectorised: 1 below the window, the f64 form above θc.
    for (gj, &theta) in g.iter_mut().zip(a) {
        let one = theta <= table.theta_lo;
        let f64_form = theta > pv.theta_c || gj.is_nan() || *gj < G1_F64_BELOW;
        *gj = if one {
            1.0
        } else if f64_form {
            -1.0
        } else {
            gj.min(1.0)
        };
    }
}

/// The f32 fitted G1 about the pivot, or −1 where the f64 form must be used. STEEP: k ≥
/// [`STEEP_K`], G1 = 1 below u = −½ (else ln(1 + u) from θ − θ0 there, small k needing its
/// relative digits as θ → θ0).
#[inline(always)]
fn fitted_loop<const STEEP: bool>(pv: &Pivot, a: &[f64; 2 * BLOCK], g: &mut [f32; 2 * BLOCK]) {
    for (gj, &theta) in g.iter_mut().zip(a) {
        let d1 = (theta - pv.theta_c) as f32;
        let u = d1 * pv.inv_w;
        let ln_1pu = if STEEP {
            f32_math::ln_1p(u.max(-0.5))
        } else {
            let d0 = (theta - pv.theta0) as f32;
            let far = f32_math::ln((d0 * pv.inv_w).max(f32::MIN_POSITIVE));
            if u >= -0.5 {
                f32_math::ln_1p(u.min(0.5))
            } else {
                far
            }
        };
        // E = E_c (1 + u)^k, kept ≥ e^−60 (normal f32s only: subnormals are slow, and
        // λ·e^−60 is invisible next to 1).
        let hi = pv.ln_e_c_hi;
        let lo = (pv.ln_e_c_lo + pv.k * ln_1pu).clamp(-60.0 - hi, 88.0 - hi);
        let inner = f32_math::exp_split(hi, lo);
        let g32 = 1.0 - pv.lambda * f32_math::exp_m1(inner);
        let one = theta <= pv.theta0 || (STEEP && u < -0.5);
        let f64_form = d1 > 0.0 || g32.is_nan() || g32 < G1_F64_BELOW;
        *gj = if one {
            1.0
        } else if f64_form {
            -1.0
        } else {
            g32.min(1.0)
        };
    }
}

impl FastShadow for FastSmith {
    #[inline(always)]
    /// μ = z/√(x² + y²) (`mu_of`; +∞ at the normal, since z > 0).
    fn direction_quantity(r2: f64, z: f64) -> f64 {
        z / r2.sqrt()
    }

    #[inline(always)]
    fn fill(t: &FastTables, ch: usize, a: &[f64; 2 * BLOCK], g: &mut [f32; 2 * BLOCK]) {
        let Some(tables) = &t.m_tables else {
            g.fill(1.0);
            return;
        };
        let table = &tables[ch];
        let last = table.coeffs.len() - 1;
        let last_f = last as f32;
        let mut idx = [0u32; 2 * BLOCK];
        let mut tau = [0.0f32; 2 * BLOCK];
        let mut inside = [0.0f32; 2 * BLOCK];
        // Vectorised: the node position, floor(pos) as round(pos − ½) by the rounding trick
        // (at an exact node either neighbour interval gives the same spline value).
        for (((ij, tj), inj), &mu64) in idx
            .iter_mut()
            .zip(tau.iter_mut())
            .zip(inside.iter_mut())
            .zip(a)
        {
            let x = mu64 as f32 * table.inv_alpha;
            // q = asinh(μ/α) = ln(x + √(x² + 1)): an f32 ln's absolute 1e-7 near 0 is far
            // below the node spacing.
            let q = f32_math::ln(x + (x * x + 1.0).sqrt());
            let pos = (q * table.inv_h).clamp(0.0, last_f);
            let shifted = (pos - 0.5) + ROUND_MAGIC;
            let node = (shifted - ROUND_MAGIC).max(0.0);
            let node_int = (shifted.to_bits() as i32).wrapping_sub(ROUND_MAGIC.to_bits() as i32);
            *ij = node_int.clamp(0, last as i32) as u32;
            *tj = pos - node;
            *inj = if q < table.q_max { 1.0 } else { 0.0 };
        }
        // Scalar: the look-up.
        for ((gj, &ij), &tj) in g.iter_mut().zip(&idx).zip(&tau) {
            let c = table.coeffs[(ij as usize).min(last)];
            *gj = c[0] + tj * (c[1] + tj * (c[2] + tj * c[3]));
        }
        // Vectorised: G1 = μ/(μ + M); M = 0 beyond the table (M/μ < e^−745 there).
        for ((gj, &mu64), &inj) in g.iter_mut().zip(a).zip(&inside) {
            let mu = mu64 as f32;
            let m = if inj > 0.0 { gj.max(0.0) } else { 0.0 };
            let g1 = mu / (mu + m);
            *gj = if mu.is_finite() { g1 } else { 1.0 };
        }
    }
}

impl Prepared {
    #[inline(always)]
    fn fast_loop<S: FastShadow>(
        &self,
        wi: &[DVec3],
        wo: &[DVec3],
        components: Components,
        out: &mut [[f32; 3]],
    ) {
        let t = self.fast_tables();
        let diffuse = fast_block::gated(components, Component::Diffuse, t.diffuse);
        let n = wi.len().min(wo.len()).min(out.len());
        let live: [bool; 3] = std::array::from_fn(|ch| t.rho_s[ch] != 0.0);
        if !components.has(Component::Specular) || live == [false; 3] {
            out[..n].fill(diffuse);
            return;
        }
        let mut block = Block {
            tan2: [0.0; BLOCK],
            cos_d: [1.0; BLOCK],
            inv_norm: [0.0; BLOCK],
            ln_sec4: [0.0; BLOCK],
            dir: [0.0; 2 * BLOCK],
            z: [1.0; 2 * BLOCK],
            g: [1.0; 2 * BLOCK],
            spec: [[0.0; BLOCK]; 3],
        };
        for (wi, wo, out) in fast_block::blocks(wi, wo, out) {
            let len = wi.len();
            for j in 0..len {
                let (a, b) = (wi[j], wo[j]);
                let hv = HalfVector::new(a, b);
                block.tan2[j] = hv.tan2_theta_h;
                block.cos_d[j] = hv.cos_theta_d;
                block.dir[j] = a.x * a.x + a.y * a.y;
                block.dir[BLOCK + j] = b.x * b.x + b.y * b.y;
                block.z[j] = a.z;
                block.z[BLOCK + j] = b.z;
            }
            // A short last block: its unused slots become normal incidence (G1 = 1 there for
            // most fits), so stale angles do not send them to the f64 G1.
            for j in len..BLOCK {
                block.tan2[j] = 0.0;
                block.cos_d[j] = 1.0;
                block.dir[j] = 0.0;
                block.dir[BLOCK + j] = 0.0;
                block.z[j] = 1.0;
                block.z[BLOCK + j] = 1.0;
            }
            // Vectorised over the block's pairs and directions (SoA).
            for j in 0..BLOCK {
                let (z_i, z_o) = (block.z[j], block.z[BLOCK + j]);
                block.inv_norm[j] = (FRAC_1_PI / (z_i * z_o)) as f32;
                // From the rounded 1 + tan²θh: an absolute 1.2e-7 on ln D.
                block.ln_sec4[j] = 2.0 * f32_math::ln(1.0 + block.tan2[j] as f32);
            }
            for (d, &z) in block.dir.iter_mut().zip(&block.z) {
                *d = S::direction_quantity(*d, z);
            }
            for (ch, &is_live) in live.iter().enumerate() {
                if !is_live {
                    block.spec[ch] = [0.0; BLOCK];
                    continue;
                }
                S::fill(t, ch, &block.dir, &mut block.g);
                specular_channel(t, ch, &mut block);
            }
            fast_block::write_rows(out, diffuse, &block.spec);
        }
    }
}

/// The straight-line specular loop of one channel over a block: F and the D exponent formed
/// in f64 (F cancels near its zero; t reaches 800, so −t is split into an exact f32 head and
/// a tail), the rest in f32.
#[inline(always)]
fn specular_channel(t: &FastTables, ch: usize, block: &mut Block) {
    let (alpha, inv_alpha) = (t.alpha[ch], t.inv_alpha[ch]);
    let ln_k_over_pi_biased = t.ln_k_over_pi[ch] + F32_LOBE_BIAS as f64;
    let (p, rho_s, fresnel) = (t.p[ch], t.rho_s[ch], t.fresnel[ch]);
    let (g_i, g_o) = block.g.split_at(BLOCK);
    for j in 0..BLOCK {
        let tan2 = block.tan2[j];
        let tt = alpha + tan2 * inv_alpha;
        let head64 = ln_k_over_pi_biased - tt;
        let head = head64 as f32;
        let tail = (head64 - head as f64) as f32;
        let tt32 = tt as f32;
        // ln D + bias = ln K − ln π + bias − t − p ln t + 2 ln(1 + tan²θh).
        let lo = tail - p * f32_math::ln(tt32) + block.ln_sec4[j];
        let hi = head.max(-150.0);
        let d = if tt32 <= T_MAX_F32 && hi + lo >= EXP_MIN_F32 + F32_LOBE_BIAS {
            f32_math::exp_split(hi, lo.clamp(-64.0, 64.0))
        } else {
            0.0
        };
        let f = fresnel.eval(block.cos_d[j]) as f32;
        block.spec[ch][j] = rho_s * f * d * g_i[j] * g_o[j] * block.inv_norm[j];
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
        self.fast_for(self.fast_tables().isa, wi, wo, components, out);
    }
}

impl Prepared {
    /// The f32 loops for this request's shadowing, built for `isa`.
    fn fast_for(
        &self,
        isa: Isa,
        wi: &[DVec3],
        wo: &[DVec3],
        components: Components,
        out: &mut [[f32; 3]],
    ) {
        match self.shadowing {
            Shadowing::Fitted => simd::dispatch(isa, || {
                self.fast_loop::<FastFitted>(wi, wo, components, out)
            }),
            Shadowing::Smith => {
                simd::dispatch(isa, || self.fast_loop::<FastSmith>(wi, wo, components, out))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::ParamInput;

    fn prepared(shadowing: &str, k: f64) -> Prepared {
        let sh = ParamInput::Name(shadowing.to_string());
        let k = ParamInput::Array(vec![k, 24.0, 3.0]);
        let input = vec![("shadowing", &sh), ("k", &k)];
        let params = Params::resolve(INFO.parameters, input).expect("valid");
        prepare_concrete(&params).expect("valid")
    }

    /// Both shadowings at a gentle, the default and a very steep fitted fall-off, for each
    /// instruction set this CPU runs (`fast_block::check_kernel`: baseline against the f64
    /// reference, with its G1 tables, to 1e-5; other builds against the baseline bit for bit).
    #[test]
    fn kernels_match_reference_and_each_other() {
        let comps = Components::of(&[Component::Diffuse, Component::Specular]);
        let mut worst = 0.0f64;
        simd::for_each_isa("bagher_sgd kernels", |isa| {
            for shadowing in ["fitted", "smith"] {
                for k in [0.5, 24.0, 900.0] {
                    let p = prepared(shadowing, k);
                    let run = |isa, wi: &[DVec3], wo: &[DVec3], out: &mut [[f32; 3]]| {
                        p.fast_for(isa, wi, wo, comps, out)
                    };
                    let label = format!("{shadowing} k {k}");
                    worst = worst.max(fast_block::check_kernel(&label, isa, &p, comps, &run));
                }
            }
        });
        eprintln!("bagher_sgd baseline kernels: worst relative error {worst:e}");
    }

    #[test]
    fn atan2_matches_libm() {
        let mut worst: f64 = 0.0;
        for i in 0..=100_000 {
            let theta = std::f64::consts::FRAC_PI_2 * i as f64 / 100_000.0;
            let (y, x) = (theta.sin(), theta.cos().max(1e-6));
            let want = y.atan2(x);
            worst = worst.max((atan2_first_quadrant(y, x) - want).abs());
        }
        assert!(worst < 1e-15, "atan2 abs error {worst:e}");
    }
}
