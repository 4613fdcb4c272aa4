//! Cook–Torrance with the Shifted Gamma Distribution (M. M. Bagher, C. Soler, N. Holzschuch,
//! "Accurate fitting of measured reflectances using a Shifted Gamma micro-facet distribution",
//! CGF 31(4), 2012; `bagher_sgd.md`):
//!
//! ```text
//! f = ρd/π + ρs F(cos θd) D(θh) G1(θi) G1(θo) / (π cos θi cos θo)
//! ```
//!
//! with the SGD D ([`crate::microfacet::sgd`]), Bagher's fitted Fresnel
//! ([`crate::microfacet::fresnel_bagher`]) and either the published fitted G1
//! ([`crate::microfacet::sgd_fitted_g1`]) or the exact Smith G1 of the SGD
//! ([`crate::microfacet::sgd_smith`]). Every channel is its own fit and is clamped on its own.

use crate::microfacet::fresnel_bagher::BagherFresnel;
use crate::microfacet::sgd::Sgd;
use crate::microfacet::sgd_fitted_g1::FittedG1;
use crate::microfacet::sgd_smith::{mu_of, MTable, SgdSmith};
use crate::microfacet::{Distribution, HalfVector};
use crate::model::{Brdf, Component, Components, FastBrdf, Model, ModelInfo};
use crate::params::{ParamError, ParamSpec, Params};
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
        Ok(Box::new(Prepared {
            diffuse: super::lambertian(rho_d),
            channels,
            shadowing,
            smith_cache: std::array::from_fn(|_| Mutex::new(HashMap::new())),
            fast_tables: OnceLock::new(),
        }))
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

impl Brdf for Prepared {
    fn eval(&self, wi: DVec3, wo: DVec3, components: Components) -> [f64; 3] {
        let mut out = if components.has(Component::Diffuse) {
            self.diffuse
        } else {
            [0.0; 3]
        };
        if components.has(Component::Specular) {
            let hv = HalfVector::new(wi, wo);
            let (g_i, g_o) = self.shadowing_pair(wi, wo);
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

/// Per-channel f32 constants of the fast path, built in f64 once per request.
struct FastTables {
    diffuse: [f32; 3],
    rho_s: [f32; 3],
    alpha: [f32; 3],
    inv_alpha: [f32; 3],
    p: [f32; 3],
    ln_k_over_pi: [f32; 3],
    /// Fitted G1 (f64 constants): its exponent is formed in f64 per direction, and where
    /// 1 − λ·expm1(·) cancels (G1 < 0.1) the whole term is, since the 1/cos θ of grazing
    /// directions would amplify an f32 rounding of it.
    fitted: [FittedG1; 3],
    /// Smith G1 tables (built only for `shadowing = smith`).
    m_tables: Option<[MTable; 3]>,
}

impl FastTables {
    fn new(p: &Prepared) -> Self {
        let ch = &p.channels;
        FastTables {
            diffuse: p.diffuse.map(|v| v as f32),
            rho_s: ch.map(|c| c.rho_s as f32),
            alpha: ch.map(|c| c.sgd.alpha as f32),
            inv_alpha: ch.map(|c| (1.0 / c.sgd.alpha) as f32),
            p: ch.map(|c| c.sgd.p as f32),
            ln_k_over_pi: ch.map(|c| c.sgd.ln_k_over_pi() as f32),
            fitted: ch.map(|c| c.fitted),
            m_tables: match p.shadowing {
                Shadowing::Smith => Some(ch.map(|c| c.smith.table())),
                Shadowing::Fitted => None,
            },
        }
    }
}

/// Pairs per block of the fast path: the f64 direction work fills these arrays, then one
/// straight-line f32 loop per channel runs over them.
const BLOCK: usize = 64;

/// The direction quantities of one block, formed in f64 and rounded once.
struct Block {
    len: usize,
    tan2: [f32; BLOCK],
    /// F per channel: f0 − f1 c + (1 − f0)(1 − c)⁵ cancels near its zero for large f0, f1
    /// (up to 10), so this short polynomial is formed in f64.
    fresnel: [[f32; BLOCK]; 3],
    inv_norm: [f32; BLOCK],
    /// θ (fitted) or μ (smith) of wi and wo, in f64.
    a_i: [f64; BLOCK],
    a_o: [f64; BLOCK],
}

/// The G1 flavour of the fast loop, chosen once outside it (monomorphised).
trait FastShadow {
    /// The f64 quantity of a direction that G1 depends on (θ or μ).
    fn direction_quantity(w: DVec3) -> f64;
    /// G1 of one channel for each quantity of a block.
    fn fill(t: &FastTables, ch: usize, a: &[f64], g: &mut [f32]);
}

struct FastFitted;
struct FastSmith;

impl FastShadow for FastFitted {
    fn direction_quantity(w: DVec3) -> f64 {
        FittedG1::theta_of(w)
    }

    fn fill(t: &FastTables, ch: usize, a: &[f64], g: &mut [f32]) {
        let fitted = &t.fitted[ch];
        if !fitted.active {
            g.fill(1.0);
            return;
        }
        let lambda = fitted.lambda as f32;
        for (gj, theta) in g.iter_mut().zip(a) {
            let above = theta - fitted.theta0;
            if above <= 0.0 {
                *gj = 1.0;
                continue;
            }
            // The exponent in f64 (k (θ − θ0) is sharp for large k), the rest in f32. Below
            // G1 = 0.1 the subtraction 1 − λ·expm1(·) cancels past the f32 budget, so those
            // directions take the f64 form.
            let ln_inner = (fitted.ln_c + fitted.k * above.ln()).min(88.0) as f32;
            let g32 = 1.0 - lambda * ln_inner.exp().exp_m1();
            *gj = if g32 >= 0.1 {
                g32.min(1.0)
            } else {
                fitted.g1(*theta) as f32
            };
        }
    }
}

impl FastShadow for FastSmith {
    fn direction_quantity(w: DVec3) -> f64 {
        mu_of(w)
    }

    fn fill(t: &FastTables, ch: usize, a: &[f64], g: &mut [f32]) {
        if let Some(tables) = &t.m_tables {
            let table = &tables[ch];
            for (gj, aj) in g.iter_mut().zip(a) {
                *gj = table.g1(*aj as f32);
            }
        } else {
            g.fill(1.0);
        }
    }
}

impl Prepared {
    fn fast_loop<S: FastShadow>(
        &self,
        wi: &[DVec3],
        wo: &[DVec3],
        components: Components,
        out: &mut [[f32; 3]],
    ) {
        let t = self.fast_tables();
        let diffuse = if components.has(Component::Diffuse) {
            t.diffuse
        } else {
            [0.0; 3]
        };
        let specular = components.has(Component::Specular);
        let n = wi.len().min(wo.len()).min(out.len());
        let mut block = Block {
            len: 0,
            tan2: [0.0; BLOCK],
            fresnel: [[0.0; BLOCK]; 3],
            inv_norm: [0.0; BLOCK],
            a_i: [0.0; BLOCK],
            a_o: [0.0; BLOCK],
        };
        let mut g_i = [0.0f32; BLOCK];
        let mut g_o = [0.0f32; BLOCK];
        let mut start = 0;
        while start < n {
            let len = BLOCK.min(n - start);
            let out_block = &mut out[start..start + len];
            out_block.fill(diffuse);
            if specular {
                block.len = len;
                for j in 0..len {
                    let (a, b) = (wi[start + j], wo[start + j]);
                    let hv = HalfVector::new(a, b);
                    block.tan2[j] = hv.tan2_theta_h as f32;
                    for (f, ch) in block.fresnel.iter_mut().zip(&self.channels) {
                        f[j] = ch.fresnel.eval(hv.cos_theta_d) as f32;
                    }
                    block.inv_norm[j] = (FRAC_1_PI / (a.z * b.z)) as f32;
                    block.a_i[j] = S::direction_quantity(a);
                    block.a_o[j] = S::direction_quantity(b);
                }
                for ch in 0..3 {
                    S::fill(t, ch, &block.a_i[..len], &mut g_i[..len]);
                    S::fill(t, ch, &block.a_o[..len], &mut g_o[..len]);
                    specular_channel(t, ch, &block, &g_i, &g_o, out_block);
                }
            }
            start += len;
        }
    }
}

/// The straight-line f32 specular loop of one channel over a block.
#[inline]
fn specular_channel(
    t: &FastTables,
    ch: usize,
    block: &Block,
    g_i: &[f32; BLOCK],
    g_o: &[f32; BLOCK],
    out: &mut [[f32; 3]],
) {
    let (alpha, inv_alpha, p) = (t.alpha[ch], t.inv_alpha[ch], t.p[ch]);
    let (ln_k_over_pi, rho_s) = (t.ln_k_over_pi[ch], t.rho_s[ch]);
    for j in 0..block.len {
        let tan2 = block.tan2[j];
        let tt = alpha + tan2 * inv_alpha;
        // One exponent: ln K − ln π − t − p ln t + 2 ln(1 + tan²θh); far tails underflow to 0.
        let ln_d = ln_k_over_pi - tt - p * tt.ln() + 2.0 * tan2.ln_1p();
        let d = ln_d.exp();
        let f = block.fresnel[ch][j];
        out[j][ch] += rho_s * f * d * g_i[j] * g_o[j] * block.inv_norm[j];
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
        match self.shadowing {
            Shadowing::Fitted => self.fast_loop::<FastFitted>(wi, wo, components, out),
            Shadowing::Smith => self.fast_loop::<FastSmith>(wi, wo, components, out),
        }
    }
}
