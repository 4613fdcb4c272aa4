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

use super::fast_block::{self, DispatchedFast, BLOCK};
use crate::geometry::merl::{RunPairs, N_PHI_D};
use crate::mapping::Mapping;
use crate::microfacet::fresnel_bagher::BagherFresnel;
use crate::microfacet::sgd::{DHead, Sgd, SgdF32};
use crate::microfacet::sgd_fitted_g1::{FittedG1, FittedG1F32};
use crate::microfacet::sgd_smith::{mu_of, G1Table, LazyMTable, SgdSmith};
use crate::microfacet::{Distribution, FastG1, HalfVector};
use crate::model::{Brdf, Component, Components, FastBrdf, LutSupport, Model, ModelInfo};
use crate::params::{ParamError, ParamSpec, ParamValue, Params};
use crate::simd::{self, Isa};
use glam::DVec3;
use std::cell::RefCell;
use std::collections::HashMap;
use std::f64::consts::{FRAC_1_PI, FRAC_PI_2};
use std::sync::atomic::{AtomicU64, Ordering};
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
                fresnel: BagherFresnel::new(f0[i], f1[i]),
                fitted: FittedG1::new(lambda[i], c[i], k[i], theta0[i]),
                smith: SgdSmith::new(&sgd),
                sgd,
            }
        });
        // The batch path's G1 tables: empty panels here, each built on first use.
        let smith_tables = match shadowing {
            Shadowing::Smith => Some(channels.each_ref().map(|ch| G1Table::new(ch.smith))),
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
#[derive(Clone, Debug)]
struct Channel {
    rho_s: f64,
    sgd: Sgd,
    fresnel: BagherFresnel,
    fitted: FittedG1,
    smith: SgdSmith,
}

impl Channel {
    /// The channel's specular term ρs·F·D·G1(wi)·G1(wo)/(π cos θi cos θo), or None where D is
    /// 0 (its G1, `g1_pair`, then need not be computed). One definition for the three channels
    /// together and for one alone, so both give the same bits.
    #[inline]
    fn specular(
        &self,
        hv: &HalfVector,
        inv_norm: f64,
        g1_pair: impl FnOnce() -> (f64, f64),
    ) -> Option<f64> {
        let d = self.sgd.d(hv.tan2_theta_h);
        if d == 0.0 {
            return None;
        }
        let (g_i, g_o) = g1_pair();
        let f = self.fresnel.eval(hv.cos_theta_d);
        Some(self.rho_s * f * d * g_i * g_o * inv_norm)
    }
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
        let g = self.channels.each_ref().map(|ch| ch.smith.g1_mu(mu));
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
                    self.channels.each_ref().map(|ch| ch.fitted.g1(theta_i)),
                    self.channels.each_ref().map(|ch| ch.fitted.g1(theta_o)),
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
                if let Some(spec) = ch.specular(&hv, inv_norm, || (g_i[i], g_o[i])) {
                    out[i] += spec;
                }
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

    /// One channel's distribution, shadowing and Fresnel alone (each channel has its own):
    /// the same operations as that channel of [`Self::eval_batch`], so the same bits.
    fn eval_batch_channel(
        &self,
        wi: &[DVec3],
        wo: &[DVec3],
        components: Components,
        channel: usize,
        out: &mut [[f64; 3]],
    ) {
        let c = channel.min(2);
        let ch = &self.channels[c];
        let tables = self.smith_tables.as_ref();
        for ((a, b), o) in wi.iter().zip(wo).zip(out.iter_mut()) {
            let mut value = if components.has(Component::Diffuse) {
                self.diffuse
            } else {
                [0.0; 3]
            };
            if components.has(Component::Specular) {
                let hv = HalfVector::new(*a, *b);
                let inv_norm = FRAC_1_PI / (a.z * b.z);
                let g1_pair = || match (self.shadowing, tables) {
                    (Shadowing::Smith, Some(t)) => (t[c].g1_mu(mu_of(*a)), t[c].g1_mu(mu_of(*b))),
                    (Shadowing::Smith, None) => (self.smith_g1(*a)[c], self.smith_g1(*b)[c]),
                    (Shadowing::Fitted, _) => (
                        ch.fitted.g1(FittedG1::theta_of(*a)),
                        ch.fitted.g1(FittedG1::theta_of(*b)),
                    ),
                };
                if let Some(spec) = ch.specular(&hv, inv_norm, g1_pair) {
                    value[c] += spec;
                }
            }
            *o = value;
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

/// The f32 G1 of the three channels: the published fit (`shadowing = fitted`) or the exact
/// Smith G1 from its M table (`shadowing = smith`). One per request, read in place by the
/// loops, so the size difference of the variants costs nothing.
#[allow(clippy::large_enum_variant)]
enum FastG1s {
    Fitted([FittedG1F32; 3]),
    /// Built per channel on first use ([`LazyMTable`]).
    Smith([LazyMTable; 3]),
}

/// Per-channel constants of the fast path, built in f64 once per request.
struct FastTables {
    diffuse: [f32; 3],
    /// ρs times the SGD's amplitude scale (its D is evaluated biased).
    rho_s: [f32; 3],
    sgd: [SgdF32; 3],
    fresnel: [BagherFresnel; 3],
    /// The f32 G1 of each channel.
    g1: FastG1s,
    /// The instruction set the loops run with, chosen once here.
    isa: Isa,
    /// Unique to these tables (so to one request): what a thread keeps between runs is
    /// keyed by it ([`RunArrays::last_d`]).
    id: u64,
}

impl FastTables {
    fn new(p: &Prepared) -> Self {
        let ch = &p.channels;
        let sgd = ch.each_ref().map(|c| SgdF32::new(&c.sgd));
        FastTables {
            diffuse: p.diffuse.map(|v| v as f32),
            rho_s: std::array::from_fn(|i| (ch[i].rho_s * sgd[i].amplitude_scale()) as f32),
            sgd,
            fresnel: ch.each_ref().map(|c| c.fresnel),
            g1: match p.shadowing {
                Shadowing::Fitted => {
                    FastG1s::Fitted(FittedG1F32::for_channels(&ch.each_ref().map(|c| c.fitted)))
                }
                Shadowing::Smith => FastG1s::Smith(ch.each_ref().map(|c| LazyMTable::new(c.smith))),
            },
            isa: Isa::best(),
            id: NEXT_TABLES_ID.fetch_add(1, Ordering::Relaxed),
        }
    }
}

static NEXT_TABLES_ID: AtomicU64 = AtomicU64::new(0);

/// The direction quantities of one block: formed in f64 from the pairs, then kept in the
/// precision each loop needs, structure of arrays so that every loop is element-wise (f32
/// loops then run 8 lanes wide under AVX2, f64 ones 4).
struct Block<Q> {
    tan2: [f64; BLOCK],
    cos_d: [f64; BLOCK],
    /// tan²θh rounded to f32 (for ln_sec4).
    tan2_f32: [f32; BLOCK],
    inv_norm: [f32; BLOCK],
    /// 2 ln(1 + tan²θh) = −ln cos⁴θh (shared by the channels' D).
    ln_sec4: [f32; BLOCK],
    /// x² + y² of wi (first BLOCK) and wo (second BLOCK).
    r2: [f64; 2 * BLOCK],
    /// x, y and z of wi and wo, same layout.
    xyz: [[f64; 2 * BLOCK]; 3],
    /// θ (fitted) or μ (smith) of wi and wo, same layout.
    dir: [Q; 2 * BLOCK],
    /// G1 per direction of each channel, same layout.
    g: [[f32; 2 * BLOCK]; 3],
    /// The current channel's f64-formed part of D ([`SgdF32::d_head`]) and its F, per pair.
    head: [f32; BLOCK],
    tail: [f32; BLOCK],
    t: [f32; BLOCK],
    fresnel: [f32; BLOCK],
    spec: [[f32; BLOCK]; 3],
}

impl Prepared {
    #[inline(always)]
    fn fast_loop<S: FastG1>(
        &self,
        shadowing: &[S; 3],
        wi: &[DVec3],
        wo: &[DVec3],
        components: Components,
        only: Option<usize>,
        out: &mut [[f32; 3]],
    ) {
        let t = self.fast_tables();
        let diffuse = fast_block::gated(components, Component::Diffuse, t.diffuse);
        let n = wi.len().min(wo.len()).min(out.len());
        // Each channel has its own distribution and shadowing: with `only` the others are
        // skipped (their rows then hold the diffuse term alone).
        let live: [bool; 3] =
            std::array::from_fn(|ch| t.rho_s[ch] != 0.0 && only.is_none_or(|c| c == ch));
        if !components.has(Component::Specular) || live == [false; 3] {
            out[..n].fill(diffuse);
            return;
        }
        let mut block = Block {
            tan2: [0.0; BLOCK],
            cos_d: [1.0; BLOCK],
            tan2_f32: [0.0; BLOCK],
            inv_norm: [0.0; BLOCK],
            ln_sec4: [0.0; BLOCK],
            r2: [0.0; 2 * BLOCK],
            xyz: [[0.0; 2 * BLOCK]; 3],
            dir: [S::Quantity::default(); 2 * BLOCK],
            g: [[1.0; 2 * BLOCK]; 3],
            head: [0.0; BLOCK],
            tail: [0.0; BLOCK],
            t: [0.0; BLOCK],
            fresnel: [0.0; BLOCK],
            spec: [[0.0; BLOCK]; 3],
        };
        for (wi, wo, out) in fast_block::blocks(wi, wo, out) {
            // The pairs' components in SoA (a plain copy), so that the f64 loop below runs in
            // vector lanes. A short last block: its unused slots become normal incidence (G1 = 1
            // there for most fits), so stale angles do not send them to the f64 G1.
            let len = wi.len();
            for j in 0..BLOCK {
                let (a, b) = if j < len {
                    (wi[j], wo[j])
                } else {
                    (DVec3::Z, DVec3::Z)
                };
                block.xyz[0][j] = a.x;
                block.xyz[1][j] = a.y;
                block.xyz[2][j] = a.z;
                block.xyz[0][BLOCK + j] = b.x;
                block.xyz[1][BLOCK + j] = b.y;
                block.xyz[2][BLOCK + j] = b.z;
            }
            let [x, y, z] = &block.xyz;
            for j in 0..BLOCK {
                let a = DVec3::new(x[j], y[j], z[j]);
                let b = DVec3::new(x[BLOCK + j], y[BLOCK + j], z[BLOCK + j]);
                let hv = HalfVector::new(a, b);
                block.tan2[j] = hv.tan2_theta_h;
                block.cos_d[j] = hv.cos_theta_d;
            }
            for j in 0..2 * BLOCK {
                block.r2[j] = x[j] * x[j] + y[j] * y[j];
            }
            // f64, then f32 lanes.
            for j in 0..BLOCK {
                let (z_i, z_o) = (z[j], z[BLOCK + j]);
                block.inv_norm[j] = (FRAC_1_PI / (z_i * z_o)) as f32;
                block.tan2_f32[j] = block.tan2[j] as f32;
            }
            for (l, &t2) in block.ln_sec4.iter_mut().zip(&block.tan2_f32) {
                *l = SgdF32::ln_sec4(t2);
            }
            for ((d, &r2), &z) in block.dir.iter_mut().zip(&block.r2).zip(z) {
                *d = S::direction_quantity(r2, z);
            }
            S::fill_channels(shadowing, live, &block.dir, &mut block.g);
            for (ch, &is_live) in live.iter().enumerate() {
                if !is_live {
                    block.spec[ch] = [0.0; BLOCK];
                    continue;
                }
                specular_channel(t, ch, &mut block);
            }
            fast_block::write_rows(out, diffuse, &block.spec);
        }
    }
}

impl Prepared {
    /// The rows of a MERL run ([`FastBrdf::eval_run_f32`]): ρs·F·D of each channel depends on
    /// θh and θd alone, so it is one f64 constant per run, from the reference's own pieces;
    /// per pair only each channel's G1(wi)·G1(wo)/(π cos θi cos θo) is left, from the same f32
    /// G1 fills as the vector path.
    #[inline(always)]
    fn run_loop<S: FastG1>(
        &self,
        shadowing: &[S; 3],
        run: RunPairs<'_>,
        components: Components,
        arrays: &mut RunArrays,
        out: &mut [[f32; 3]],
    ) {
        let t = self.fast_tables();
        let diffuse = fast_block::gated(components, Component::Diffuse, t.diffuse);
        let n = run.len().min(out.len());
        let live: [bool; 3] = std::array::from_fn(|ch| t.rho_s[ch] != 0.0);
        if !components.has(Component::Specular) || live == [false; 3] {
            out[..n].fill(diffuse);
            return;
        }
        let (tan2, cos_d) = (run.tan2_theta_h(), run.cos_theta_d());
        // D depends on θh alone, and a thread's runs come in order of θh: each D is taken
        // from the last run's where that was this request's at the same θh.
        let key = (t.id, tan2.to_bits());
        let d = match arrays.last_d {
            Some((k, d)) if k == key => d,
            _ => {
                let d = self.channels.each_ref().map(|ch| ch.sgd.d(tan2));
                arrays.last_d = Some((key, d));
                d
            }
        };
        let amp: [f32; 3] = std::array::from_fn(|i| {
            let ch = &self.channels[i];
            let amplitude = ch.rho_s * ch.fresnel.eval(cos_d) * d[i];
            fast_block::run_amplitude(if live[i] { amplitude } else { 0.0 })
        });
        let (iz, oz) = (&run.wi_z[..n], &run.wo_z[..n]);
        let (ir2, or2) = (&run.wi_r2[..n], &run.wo_r2[..n]);
        // The directions whose G1 is computed, as x² + y² and z: the wi, then the wo of the
        // pairs outside `mirrored` (a wo and its mirror wi have the same G1,
        // [`RunPairs::mirrored`]).
        let (mirrored, c) = run.mirrored();
        let RunArrays {
            r2,
            z,
            g,
            inv_norm,
            q,
            g_o,
            ..
        } = arrays;
        // The wi at the end of the run whose G1 is 1 in every live channel (wi_z grows with
        // φd, so they are a suffix, found from the end) need no fill: the directions filled
        // are the wi before them, then the unmirrored wo.
        let unit_from = live
            .iter()
            .zip(shadowing)
            .filter(|(l, _)| **l)
            .map(|(_, s)| s.unit_from_cos())
            .try_fold(f64::NEG_INFINITY, |m, c| c.map(|c| m.max(c)));
        let mut need = n;
        if let Some(unit_from) = unit_from {
            while need > 0 && iz[need - 1] >= unit_from {
                need -= 1;
            }
        }
        for j in 0..need {
            (r2[j], z[j]) = (ir2[j], iz[j]);
        }
        let mut count = need;
        for j in (0..mirrored.start).chain(mirrored.end..n) {
            (r2[count], z[count]) = (or2[j], oz[j]);
            count += 1;
        }
        // G1 of each channel at those directions, in blocks of 2·BLOCK and, for what is
        // left, of a quarter of that (a run has up to 360 directions, and every lane of a
        // block is computed).
        let mut start = 0;
        while start < count {
            let left = count - start;
            start += if left > 3 * BLOCK / 2 {
                fill_span::<S, { 2 * BLOCK }>(shadowing, live, (&r2[..], &z[..]), start, left, g)
            } else {
                fill_span::<S, { BLOCK / 2 }>(shadowing, live, (&r2[..], &z[..]), start, left, g)
            };
        }
        // Then the wo's after the n wi, and 1 for the wi that needed no fill.
        for g in g.iter_mut() {
            g.copy_within(need..count, n);
            g[need..n].fill(1.0);
        }
        for ((v, &z_i), &z_o) in inv_norm[..n].iter_mut().zip(iz).zip(oz) {
            *v = (FRAC_1_PI / (z_i * z_o)) as f32;
        }
        // Per channel G1(wi)·G1(wo)/(π cos θi cos θo): wo's G1 from the mirrors, reversed,
        // and from the extra directions after the wi's.
        for (q, g) in q.iter_mut().zip(g.iter()) {
            let (g_i, extra) = g.split_at(n);
            let (head, rest) = g_o[..n].split_at_mut(mirrored.start);
            let (middle, tail) = rest.split_at_mut(mirrored.len());
            head.copy_from_slice(&extra[..head.len()]);
            tail.copy_from_slice(&extra[head.len()..head.len() + tail.len()]);
            if !middle.is_empty() {
                let from = &g_i[c + 1 - mirrored.end..=c - mirrored.start];
                for (o, &v) in middle.iter_mut().zip(from.iter().rev()) {
                    *o = v;
                }
            }
            for (((q, &a), &b), &w) in q[..n].iter_mut().zip(g_i).zip(&g_o[..n]).zip(&*inv_norm) {
                *q = a * b * w;
            }
        }
        for (j, row) in out[..n].iter_mut().enumerate() {
            *row = std::array::from_fn(|ch| fast_block::run_value(diffuse[ch], amp[ch], q[ch][j]));
        }
    }
}

/// G1 of each channel at directions `start..` (at most N of the `left` there, given as x² + y²
/// and z) into `g`, in one block of N lanes whose unused slots hold normal incidence (so that
/// stale angles cost nothing); returns N.
#[inline(always)]
fn fill_span<S: FastG1, const N: usize>(
    shadowing: &[S; 3],
    live: [bool; 3],
    (r2, z): (&[f64], &[f64]),
    start: usize,
    left: usize,
    g: &mut [[f32; 2 * N_PHI_D]; 3],
) -> usize {
    let m = left.min(N);
    let normal = S::direction_quantity(0.0, 1.0);
    let mut dir = [normal; N];
    for ((d, &r2), &z) in dir.iter_mut().zip(&r2[start..start + m]).zip(&z[start..]) {
        *d = S::direction_quantity(r2, z);
    }
    let mut block_g = [[1.0f32; N]; 3];
    S::fill_channels(shadowing, live, &dir, &mut block_g);
    for (g, block_g) in g.iter_mut().zip(&block_g) {
        g[start..start + m].copy_from_slice(&block_g[..m]);
    }
    N
}

/// The working arrays of [`Prepared::run_loop`] (every one written before it is read, up to a
/// run's length), kept per thread: zeroing them for every run of 180 pairs cost as much as
/// one of its loops.
struct RunArrays {
    /// x² + y² and z of the directions whose G1 is computed (the wi, then the unmirrored wo).
    r2: [f64; 2 * N_PHI_D],
    z: [f64; 2 * N_PHI_D],
    /// G1 of each channel at those directions.
    g: [[f32; 2 * N_PHI_D]; 3],
    /// 1/(π cos θi cos θo) per pair.
    inv_norm: [f32; N_PHI_D],
    /// G1(wi)·G1(wo)/(π cos θi cos θo) per channel and pair.
    q: [[f32; N_PHI_D]; 3],
    /// G1(wo) of the current channel per pair.
    g_o: [f32; N_PHI_D],
    /// The D of each channel at the last run's θh, with the request ([`FastTables::id`]) and
    /// the bits of tan²θh it is for.
    last_d: Option<((u64, u64), [f64; 3])>,
}

thread_local! {
    static RUN_ARRAYS: RefCell<RunArrays> = const {
        RefCell::new(RunArrays {
            r2: [0.0; 2 * N_PHI_D],
            z: [1.0; 2 * N_PHI_D],
            g: [[1.0; 2 * N_PHI_D]; 3],
            inv_norm: [0.0; N_PHI_D],
            q: [[0.0; N_PHI_D]; 3],
            g_o: [0.0; N_PHI_D],
            last_d: None,
        })
    };
}

/// The specular value of one channel over a block: first an f64 loop for what forms a
/// difference (F, which cancels near its zero, and the head of the D exponent), then an f32
/// loop for the rest of D and the product.
#[inline(always)]
fn specular_channel<Q>(t: &FastTables, ch: usize, block: &mut Block<Q>) {
    let (sgd, rho_s, fresnel) = (t.sgd[ch], t.rho_s[ch], t.fresnel[ch]);
    for j in 0..BLOCK {
        let h = sgd.d_head(block.tan2[j]);
        block.head[j] = h.head;
        block.tail[j] = h.tail;
        block.t[j] = h.t;
        block.fresnel[j] = fresnel.eval(block.cos_d[j]) as f32;
    }
    let (g_i, g_o) = block.g[ch].split_at(BLOCK);
    for j in 0..BLOCK {
        let h = DHead {
            head: block.head[j],
            tail: block.tail[j],
            t: block.t[j],
        };
        let d = sgd.d_from_head(h, block.ln_sec4[j]);
        let f = block.fresnel[j];
        block.spec[ch][j] = rho_s * f * d * g_i[j] * g_o[j] * block.inv_norm[j];
    }
}

impl DispatchedFast for Prepared {
    fn isa(&self) -> Isa {
        self.fast_tables().isa
    }

    const TAKES_RUNS: bool = true;

    /// The run loop of this request's shadowing, in this thread's [`RunArrays`] (borrowed
    /// outside the dispatch: a borrow's closure inside it would be compiled apart, for the
    /// baseline).
    fn run_for(&self, run: RunPairs<'_>, components: Components, out: &mut [[f32; 3]]) {
        RUN_ARRAYS.with_borrow_mut(|arrays| {
            simd::dispatch(
                self.isa(),
                #[inline(always)]
                || match &self.fast_tables().g1 {
                    FastG1s::Fitted(g1) => self.run_loop(g1, run, components, arrays, out),
                    FastG1s::Smith(g1) => {
                        let tables = LazyMTable::for_loop(g1, None);
                        self.run_loop(&tables, run, components, arrays, out)
                    }
                },
            )
        });
    }

    /// The Smith tables of the three channels, their nodes computed on the pool's threads.
    fn warm_up(&self) {
        if let FastG1s::Smith(tables) = &self.fast_tables().g1 {
            LazyMTable::build_parallel(tables);
        }
    }

    /// The f32 loops of this request's shadowing.
    #[inline(always)]
    fn fast_body(&self, wi: &[DVec3], wo: &[DVec3], components: Components, out: &mut [[f32; 3]]) {
        match &self.fast_tables().g1 {
            FastG1s::Fitted(g1) => self.fast_loop(g1, wi, wo, components, None, out),
            FastG1s::Smith(g1) => {
                let tables = LazyMTable::for_loop(g1, None);
                self.fast_loop(&tables, wi, wo, components, None, out)
            }
        }
    }

    #[inline(always)]
    fn fast_channel_body(
        &self,
        wi: &[DVec3],
        wo: &[DVec3],
        components: Components,
        channel: usize,
        out: &mut [[f32; 3]],
    ) {
        let only = Some(channel);
        match &self.fast_tables().g1 {
            FastG1s::Fitted(g1) => self.fast_loop(g1, wi, wo, components, only, out),
            FastG1s::Smith(g1) => {
                let tables = LazyMTable::for_loop(g1, only);
                self.fast_loop(&tables, wi, wo, components, only, out)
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

    /// A thread keeps the last run's D ([`RunArrays::last_d`]) between requests: a request
    /// that follows another at the same θh (the layout's first ten runs, all at θh = 0, on
    /// this thread) gets its own. Its MERL runs agree with its vector path (the same f32 pieces,
    /// pair by pair) within 2e-6, where another request's D would be off by far more.
    #[test]
    fn a_run_after_another_request_at_the_same_theta_h_has_its_own_d() {
        use crate::directions::Directions;
        use crate::evaluate::{evaluate_range_uninit, EvalOptions, Precision};
        use crate::geometry::merl::bin_directions;
        use std::mem::MaybeUninit;
        use std::sync::atomic::AtomicBool;
        let alpha = |a: f64| {
            let input = ParamInput::Array(vec![a; 3]);
            let params = Params::resolve(INFO.parameters, vec![("alpha", &input)]).unwrap();
            prepare_concrete(&params).unwrap()
        };
        let options = EvalOptions {
            components: INFO.all_components(),
            cosine_weighted: false,
            precision: Precision::Fast,
        };
        // 1,800 pairs, fewer than a chunk: evaluated on this thread.
        let bins = 0..1800;
        let mut checked = 0;
        for brdf in [alpha(0.05), alpha(0.5), alpha(0.05)] {
            let mut table = vec![MaybeUninit::<f32>::uninit(); 3 * bins.len()];
            let cancel = AtomicBool::new(false);
            evaluate_range_uninit(
                &brdf,
                &Directions::Merl,
                &options,
                bins.clone(),
                &mut table,
                &cancel,
            )
            .unwrap();
            for bin in bins.clone() {
                let Some((wi, wo)) = bin_directions(bin) else {
                    continue;
                };
                let mut row = [[0.0f32; 3]];
                brdf.fast()
                    .unwrap()
                    .eval_batch_f32(&[wi], &[wo], options.components, &mut row);
                for ch in 0..3 {
                    // SAFETY: an `Ok` evaluation has written every element.
                    let got = unsafe { table[3 * bin + ch].assume_init() };
                    let want = row[0][ch];
                    assert!(
                        (got - want).abs() <= 2e-6 * want.abs(),
                        "bin {bin} ch {ch}: run {got} vector {want}"
                    );
                    checked += 1;
                }
            }
        }
        assert!(checked > 3000, "{checked}");
    }

    /// Both shadowings at a gentle, the default and a very steep fitted fall-off
    /// (`fast_block::check_dispatched`: baseline against the f64 reference, with its G1
    /// tables, to 1e-5; other builds against it bit for bit).
    #[test]
    fn kernels_match_reference_and_each_other() {
        let mut sets = Vec::new();
        for shadowing in ["fitted", "smith"] {
            for k in [0.5, 24.0, 900.0] {
                sets.push((format!("{shadowing} k {k}"), prepared(shadowing, k)));
            }
        }
        let comps = Components::of(&[Component::Diffuse, Component::Specular]);
        fast_block::check_dispatched("bagher_sgd kernels", comps, &sets);
    }

    /// One channel alone on the f64 path (what a LUT asks for at a fine tolerance) is that
    /// channel of the three, bit for bit, for both shadowings and each component.
    #[test]
    fn one_f64_channel_is_that_channel_of_all_three() {
        let (wi, wo) = fast_block::test_pairs(700);
        for comps in [
            Components::of(&[Component::Diffuse, Component::Specular]),
            Components::of(&[Component::Specular]),
        ] {
            for shadowing in ["fitted", "smith"] {
                let brdf = prepared(shadowing, 24.0);
                let mut all = vec![[0.0f64; 3]; wi.len()];
                brdf.eval_batch(&wi, &wo, comps, &mut all);
                for ch in 0..3 {
                    let mut one = vec![[0.0f64; 3]; wi.len()];
                    brdf.eval_batch_channel(&wi, &wo, comps, ch, &mut one);
                    for (k, (a, o)) in all.iter().zip(&one).enumerate() {
                        assert_eq!(
                            a[ch].to_bits(),
                            o[ch].to_bits(),
                            "{shadowing} ch {ch} pair {k}"
                        );
                    }
                }
            }
        }
    }

    /// One channel alone (what a LUT asks for) is that channel of the three, bit for bit.
    #[test]
    fn one_channel_is_that_channel_of_all_three() {
        let (wi, wo) = fast_block::test_pairs(700);
        let comps = Components::of(&[Component::Diffuse, Component::Specular]);
        for shadowing in ["fitted", "smith"] {
            let brdf = prepared(shadowing, 24.0);
            let mut all = vec![[0.0f32; 3]; wi.len()];
            brdf.eval_batch_f32(&wi, &wo, comps, &mut all);
            for ch in 0..3 {
                let mut one = vec![[0.0f32; 3]; wi.len()];
                brdf.eval_batch_f32_channel(&wi, &wo, comps, ch, &mut one);
                for (k, (a, o)) in all.iter().zip(&one).enumerate() {
                    assert_eq!(
                        a[ch].to_bits(),
                        o[ch].to_bits(),
                        "{shadowing} ch {ch} pair {k}"
                    );
                }
            }
        }
    }
}
