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
//! The pieces, f64 and f32 forms, live in [`crate::microfacet`]; this file combines them.

use super::fast_block::{self, BLOCK};
use crate::geometry::merl::RunPairs;
use crate::mapping::Mapping;
use crate::microfacet::beckmann::{Beckmann, BeckmannF32};
use crate::microfacet::fresnel::{
    schlick, Dielectric, DielectricF32, DielectricWideF32, FastFresnel, FresnelOneF32, SchlickF32,
};
use crate::microfacet::ggx::{Ggx, GgxF32};
use crate::microfacet::shadowing::{
    smith_correlated, smith_separable, v_cavity, FastShadowing, SmithCorrelated, SmithSeparable,
    VCavity,
};
use crate::microfacet::{Distribution, FastDistribution, HalfVector, PairF32, SmithLambda};
use crate::model::{Brdf, Component, Components, FastBrdf, LutSupport, Model, ModelInfo};
use crate::params::{ParamError, ParamSpec, ParamValue, Params};
use crate::simd::{self, Isa};
use glam::DVec3;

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
        Ok(Box::new(prepare_concrete(params)?))
    }
}

fn prepare_concrete(params: &Params) -> Result<Prepared, ParamError> {
    {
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
        Ok(Prepared {
            dist,
            geom,
            fres,
            beckmann: Beckmann::new(roughness),
            ggx: Ggx::new(roughness),
            kd_pi,
            ks,
            f0,
            dielectric,
            fast,
        })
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
        use crate::quadrature::Lobe;
        if component != Component::Specular {
            return Lobe::Diffuse;
        }
        let d: &dyn crate::microfacet::Distribution = match self.dist {
            Dist::Beckmann => &self.beckmann,
            Dist::Ggx => &self.ggx,
        };
        match self.geom {
            Geom::VCavity => Lobe::VCavity(d),
            Geom::Smith | Geom::SmithSeparable => Lobe::Microfacet(d),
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
// f32 path: a composition of the pieces' f32 forms (`FastDistribution`, `FastShadowing`,
// `FastFresnel`), one monomorphised loop per combination, chosen once per batch.
//
// Per block of pairs: (1) in f64, H = wi + wo and what the distribution stages from it
// (tan²θh; Beckmann's whole exponent), |H|², 1 − cos θd for Schlick, then rounded to f32;
// (2) everything else in f32 over structure-of-arrays buffers, so the inner loop has no
// branches on the variant and vectorises; (3) interleave into the output.

/// The f32 Fresnel of the three channels, the form chosen per request.
#[derive(Clone, Copy, Debug)]
enum FresnelF32 {
    /// f0 = 1 in every channel: F ≡ 1 in either form.
    One([FresnelOneF32; 3]),
    /// Every channel has η² − 1 within the one-division form's range.
    Dielectric([DielectricF32; 3]),
    Wide([DielectricWideF32; 3]),
    Schlick([SchlickF32; 3]),
}

/// Per-request f32 constants of the fast path.
#[derive(Clone, Copy, Debug)]
struct FastParams {
    dist: Dist,
    geom: Geom,
    beckmann: BeckmannF32,
    ggx: GgxF32,
    fresnel: FresnelF32,
    /// All three f0 equal: F is computed once per pair.
    mono: bool,
    /// ks times the distribution's amplitude scale.
    ks: [f32; 3],
    kd_pi: [f32; 3],
    /// The instruction set the loops run with, chosen once here.
    isa: Isa,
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
        let beckmann = BeckmannF32::new(roughness);
        let ggx = GgxF32::new(roughness);
        let scale = match dist {
            Dist::Beckmann => beckmann.amplitude_scale(),
            Dist::Ggx => ggx.amplitude_scale(),
        };
        let one_division = dielectric.map(|d| DielectricF32::new(&d));
        let fresnel = match (fres, one_division) {
            _ if f0 == [1.0; 3] => FresnelF32::One([FresnelOneF32; 3]),
            (Fres::Schlick, _) => FresnelF32::Schlick(f0.map(SchlickF32::new)),
            (Fres::Dielectric, [Some(r), Some(g), Some(b)]) => FresnelF32::Dielectric([r, g, b]),
            (Fres::Dielectric, _) => {
                FresnelF32::Wide(dielectric.map(|d| DielectricWideF32::new(&d)))
            }
        };
        FastParams {
            dist,
            geom,
            beckmann,
            ggx,
            fresnel,
            mono: f0[0] == f0[1] && f0[1] == f0[2],
            ks: ks.map(|v| (v * scale) as f32),
            kd_pi: kd_pi.map(|v| v as f32),
            isa: Isa::best(),
        }
    }
}

/// SoA buffers of one block.
struct Block {
    /// tan²θh and the distribution's staged value.
    t: [f32; BLOCK],
    staged: [f32; BLOCK],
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
            staged: [0.0; BLOCK],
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
fn stage_geometry<D: FastDistribution, G: FastShadowing, F: FastFresnel>(
    dist: &D,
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
        let (t, staged) = dist.stage(s2, hz2);
        b.t[k] = t;
        if D::STAGED {
            b.staged[k] = staged;
        }
        b.len2[k] = (s2 + hz2) as f32;
        if F::USES_ONE_MINUS_C {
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
        if G::USES_SIN2 {
            b.sin2_i[k] = (a.x * a.x + a.y * a.y) as f32;
            b.sin2_o[k] = (c.x * c.x + c.y * c.y) as f32;
        }
    }
}

#[inline(always)]
fn stage_value<D: FastDistribution, G: FastShadowing, F: FastFresnel, const MONO: bool>(
    dist: &D,
    fresnel: &[F; 3],
    ks: [f32; 3],
    n: usize,
    b: &mut Block,
) {
    let n = n.min(BLOCK);
    let [spec_r, spec_g, spec_b] = &mut b.spec;
    for k in 0..n {
        let d = dist.d(b.t[k], b.staged[k]);
        let pair = PairF32 {
            cos_i: b.cos_i[k],
            cos_o: b.cos_o[k],
            sin2_i: b.sin2_i[k],
            sin2_o: b.sin2_o[k],
            hz: b.hz[k],
            len2: b.len2[k],
        };
        // D is multiplied last so that it keeps its digits.
        let dg = d * G::g_over(dist, &pair);
        let c2 = 0.25 * b.len2[k];
        let m = b.one_minus_c[k];
        let (f_r, f_g, f_b) = if MONO {
            let f = fresnel[0].eval(c2, m);
            (f, f, f)
        } else {
            (
                fresnel[0].eval(c2, m),
                fresnel[1].eval(c2, m),
                fresnel[2].eval(c2, m),
            )
        };
        spec_r[k] = ks[0] * f_r * dg;
        spec_g[k] = ks[1] * f_g * dg;
        spec_b[k] = ks[2] * f_b * dg;
    }
}

/// The f32 loop of one combination of pieces.
#[inline(always)]
fn run<D: FastDistribution, G: FastShadowing, F: FastFresnel, const MONO: bool>(
    dist: &D,
    fresnel: &[F; 3],
    ks: [f32; 3],
    wi: &[DVec3],
    wo: &[DVec3],
    diffuse: [f32; 3],
    out: &mut [[f32; 3]],
) {
    let mut b = Block::new();
    for (wi, wo, out) in fast_block::blocks(wi, wo, out) {
        stage_geometry::<D, G, F>(dist, wi, wo, &mut b);
        stage_value::<D, G, F, MONO>(dist, fresnel, ks, out.len(), &mut b);
        fast_block::write_rows(out, diffuse, &b.spec);
    }
}

impl FastParams {
    /// The specular loop over a batch, with the pieces of this request, built for `isa`.
    fn eval_specular(
        &self,
        isa: Isa,
        wi: &[DVec3],
        wo: &[DVec3],
        diffuse: [f32; 3],
        out: &mut [[f32; 3]],
    ) {
        match self.dist {
            Dist::Beckmann => self.with_distribution(&self.beckmann, isa, wi, wo, diffuse, out),
            Dist::Ggx => self.with_distribution(&self.ggx, isa, wi, wo, diffuse, out),
        }
    }

    fn with_distribution<D: FastDistribution>(
        &self,
        dist: &D,
        isa: Isa,
        wi: &[DVec3],
        wo: &[DVec3],
        diffuse: [f32; 3],
        out: &mut [[f32; 3]],
    ) {
        match self.geom {
            Geom::VCavity => self.with_shadowing::<D, VCavity>(dist, isa, wi, wo, diffuse, out),
            Geom::Smith => {
                self.with_shadowing::<D, SmithCorrelated>(dist, isa, wi, wo, diffuse, out)
            }
            Geom::SmithSeparable => {
                self.with_shadowing::<D, SmithSeparable>(dist, isa, wi, wo, diffuse, out)
            }
        }
    }

    fn with_shadowing<D: FastDistribution, G: FastShadowing>(
        &self,
        dist: &D,
        isa: Isa,
        wi: &[DVec3],
        wo: &[DVec3],
        diffuse: [f32; 3],
        out: &mut [[f32; 3]],
    ) {
        match &self.fresnel {
            FresnelF32::One(f) => self.with_all::<D, G, _>(dist, f, isa, wi, wo, diffuse, out),
            FresnelF32::Dielectric(f) => {
                self.with_all::<D, G, _>(dist, f, isa, wi, wo, diffuse, out)
            }
            FresnelF32::Wide(f) => self.with_all::<D, G, _>(dist, f, isa, wi, wo, diffuse, out),
            FresnelF32::Schlick(f) => self.with_all::<D, G, _>(dist, f, isa, wi, wo, diffuse, out),
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn with_all<D: FastDistribution, G: FastShadowing, F: FastFresnel>(
        &self,
        dist: &D,
        fresnel: &[F; 3],
        isa: Isa,
        wi: &[DVec3],
        wo: &[DVec3],
        diffuse: [f32; 3],
        out: &mut [[f32; 3]],
    ) {
        let ks = self.ks;
        if self.mono {
            simd::dispatch(
                isa,
                #[inline(always)]
                || run::<D, G, F, true>(dist, fresnel, ks, wi, wo, diffuse, out),
            )
        } else {
            simd::dispatch(
                isa,
                #[inline(always)]
                || run::<D, G, F, false>(dist, fresnel, ks, wi, wo, diffuse, out),
            )
        }
    }

    /// The row of every pair: the diffuse term alone when no specular is asked for.
    fn eval(&self, wi: &[DVec3], wo: &[DVec3], components: Components, out: &mut [[f32; 3]]) {
        let diffuse = fast_block::gated(components, Component::Diffuse, self.kd_pi);
        if !components.has(Component::Specular) {
            out.fill(diffuse);
            return;
        }
        self.eval_specular(self.isa, wi, wo, diffuse, out);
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
        self.fast.eval(wi, wo, components, out);
    }

    fn takes_runs(&self) -> bool {
        true
    }

    /// D and F are functions of θh and θd alone, so along a run ks·F·D per channel is one
    /// constant, from the reference's own f64 pieces; per pair only G/(4 cos θi cos θo) is
    /// left, from the f32 shadowing piece ([`run_rows`], [`fast_block::run_row`]).
    fn eval_run_f32(&self, run: RunPairs<'_>, components: Components, out: &mut [[f32; 3]]) {
        let diffuse = fast_block::gated(components, Component::Diffuse, self.fast.kd_pi);
        if !components.has(Component::Specular) {
            out.fill(diffuse);
            return;
        }
        let tan2 = run.tan2_theta_h();
        let d = match self.dist {
            Dist::Beckmann => self.beckmann.d(tan2),
            Dist::Ggx => self.ggx.d(tan2),
        };
        let c = run.cos_theta_d();
        let amp: [f64; 3] = std::array::from_fn(|ch| self.ks[ch] * self.fresnel(ch, c) * d);
        let fast = &self.fast;
        match (self.dist, self.geom) {
            (Dist::Beckmann, Geom::VCavity) => {
                fast.run_in::<_, VCavity>(&fast.beckmann, run, amp, diffuse, out)
            }
            (Dist::Beckmann, Geom::Smith) => {
                fast.run_in::<_, SmithCorrelated>(&fast.beckmann, run, amp, diffuse, out)
            }
            (Dist::Beckmann, Geom::SmithSeparable) => {
                fast.run_in::<_, SmithSeparable>(&fast.beckmann, run, amp, diffuse, out)
            }
            (Dist::Ggx, Geom::VCavity) => {
                fast.run_in::<_, VCavity>(&fast.ggx, run, amp, diffuse, out)
            }
            (Dist::Ggx, Geom::Smith) => {
                fast.run_in::<_, SmithCorrelated>(&fast.ggx, run, amp, diffuse, out)
            }
            (Dist::Ggx, Geom::SmithSeparable) => {
                fast.run_in::<_, SmithSeparable>(&fast.ggx, run, amp, diffuse, out)
            }
        }
    }
}

impl FastParams {
    /// The rows of a MERL run, diffuse + amp·G/(4 cos θi cos θo), built for this request's
    /// instruction set.
    fn run_in<D: FastDistribution, G: FastShadowing>(
        &self,
        dist: &D,
        run: RunPairs<'_>,
        amp: [f64; 3],
        diffuse: [f32; 3],
        out: &mut [[f32; 3]],
    ) {
        simd::dispatch(
            self.isa,
            #[inline(always)]
            || run_rows::<D, G>(dist, run, amp, diffuse, out),
        )
    }
}

#[inline(always)]
fn run_rows<D: FastDistribution, G: FastShadowing>(
    dist: &D,
    run: RunPairs<'_>,
    amp: [f64; 3],
    diffuse: [f32; 3],
    out: &mut [[f32; 3]],
) {
    let n = run.len().min(out.len());
    let h = run.half_vector();
    let (hz, len2) = (h.z as f32, h.length_squared() as f32);
    let (iz, oz, ir2, or2) = (
        &run.wi_z[..n],
        &run.wo_z[..n],
        &run.wi_r2[..n],
        &run.wo_r2[..n],
    );
    let amp = amp.map(fast_block::run_amplitude);
    // Blocks of f32 quantities (cos θi, cos θo, x² + y² of each), each rounded once from f64,
    // then the value over a block in f32 lanes; a block's unused slots hold normal incidence.
    let mut q = [[0.0f32; BLOCK]; 4];
    let mut s = [0.0f32; BLOCK];
    for start in (0..n).step_by(BLOCK) {
        let m = (n - start).min(BLOCK);
        let range = start..start + m;
        let (iz, oz) = (&iz[range.clone()], &oz[range.clone()]);
        let (ir2, or2) = (&ir2[range.clone()], &or2[range]);
        for j in 0..m {
            q[0][j] = iz[j] as f32;
            q[1][j] = oz[j] as f32;
            q[2][j] = ir2[j] as f32;
            q[3][j] = or2[j] as f32;
        }
        if m < BLOCK {
            for (a, v) in q.iter_mut().zip([1.0, 1.0, 0.0, 0.0]) {
                a[m..].fill(v);
            }
        }
        for j in 0..BLOCK {
            let pair = PairF32 {
                cos_i: q[0][j],
                cos_o: q[1][j],
                sin2_i: q[2][j],
                sin2_o: q[3][j],
                hz,
                len2,
            };
            s[j] = G::g_over(dist, &pair);
        }
        for (row, &g) in out[start..start + m].iter_mut().zip(&s) {
            *row = fast_block::run_row(diffuse, amp, g);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every combination of pieces, for each instruction set this CPU runs
    /// (`fast_block::check_kernel`: baseline against the f64 reference to 1e-5, other builds
    /// against the baseline bit for bit).
    #[test]
    fn kernels_match_reference_and_each_other() {
        let comps = Components::of(&[Component::Diffuse, Component::Specular]);
        let mut worst = 0.0f64;
        simd::for_each_isa("cook_torrance kernels", |isa| {
            for dist in ["beckmann", "ggx"] {
                for geom in ["v_cavity", "smith", "smith_separable"] {
                    for fres in ["dielectric", "schlick"] {
                        for f0 in [
                            [0.04; 3],
                            [0.0, 0.3, 1.0],
                            [1.0 - 1e-9, 0.5, 0.02],
                            [1.0; 3],
                        ] {
                            for roughness in [1e-4, 0.05, 0.7, 2.0] {
                                let mut params = Params::defaults(INFO.parameters);
                                params.set("distribution", ParamValue::Enum(dist));
                                params.set("geometry", ParamValue::Enum(geom));
                                params.set("fresnel", ParamValue::Enum(fres));
                                params.set("f0", ParamValue::Rgb(f0));
                                params.set("ks", ParamValue::Rgb([1.5; 3]));
                                params.set("kd", ParamValue::Rgb([0.1; 3]));
                                params.set("roughness", ParamValue::Scalar(roughness));
                                let brdf = prepare_concrete(&params).expect("valid");
                                let fast = &brdf.fast;
                                let label = format!("{dist} {geom} {fres} {f0:?} {roughness}");
                                let run =
                                    |isa, wi: &[DVec3], wo: &[DVec3], out: &mut [[f32; 3]]| {
                                        fast.eval_specular(isa, wi, wo, fast.kd_pi, out)
                                    };
                                let w = fast_block::check_kernel(&label, isa, &brdf, comps, &run);
                                worst = worst.max(w);
                            }
                        }
                    }
                }
            }
        });
        eprintln!("cook_torrance baseline kernels: worst relative error {worst:e}");
    }
}
