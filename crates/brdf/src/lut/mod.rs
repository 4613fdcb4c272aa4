//! Lookup tables for renderers (`/v1/lut`; `docs/formats.md` §3): the split-sum DFG table
//! (scale A and bias B, optionally the diffuse albedo E_d), the single-scattering albedo
//! E(μ, r) and its cosine-weighted average E_avg(r), for the microfacet models.
//!
//! f_s is the model's specular component with its Fresnel factor replaced by 1, and
//! Fc = (1 − wo·h)⁵ (Karis 2013):
//!   A = ∫ f_s (1 − Fc) cos θi dωi,  B = ∫ f_s Fc cos θi dωi,  E = A + B,
//!   E_avg = 2 ∫₀¹ E(μ) μ dμ,  E_d = ∫ f_d cos θi dωi.
//! Every texel is a fixed Gauss–Legendre product rule over h (the model's own inverse CDF of
//! D cos θh), evaluated in batches ([`texel`]), so tables are deterministic; rows and texels
//! are computed in parallel.
//!
//! Accuracy: a tolerance (by default the one the storage dtype can show, [`default_tolerance`])
//! picks the rule per checked texel, refining from [`LADDER_START`] the dimension (radial or
//! azimuthal) that limits until the texel's estimate meets it; `nodes` fixes the rule. A
//! checked texel's value is checked against the rules that refine one dimension each
//! (doubled, or the ladder's next rung for a smooth microfacet lobe, [`texel::texel_lobe`]),
//! which makes the estimate close to the true error; on a wide row only texels 1/32 apart in
//! μ (for a smooth microfacet lobe 1/16, and π/32 in θo) and all below μ = 0.05 are checked,
//! and the ones between take the row's widest rule (for a smooth microfacet lobe, their
//! nearest checked texels', [`texel::CHECKS_PER_ROW`]). Tolerances of at least
//! [`texel::FAST_MIN_TOLERANCE`] integrate with the model's f32 `fast` evaluation (summed in
//! f64). Which model a table can be made of, and how, each model declares itself
//! ([`crate::model::LutSupport`]).

pub mod texel;

use crate::albedo::{Accuracy, AccuracyInput, MAX_NODES};
use crate::directions::FieldError;
pub use crate::dtype::Dtype;
use crate::microfacet::{tan2_theta, Distribution, SmithLambda};
use crate::model::{Brdf, Component, LutSupport};
use crate::params::{ParamInput, ParamKind, ParamValue, Params};
use crate::quadrature::{Estimate, GaussLegendre, Rule};
use crate::request::{resolve_model, Resolved};
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Why a table could not be computed after validation.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LutError {
    /// The caller's cancel flag was raised.
    Cancelled,
    /// The model refused a row's parameters.
    Model(String),
}

impl std::fmt::Display for LutError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LutError::Cancelled => write!(f, "table computation cancelled"),
            LutError::Model(m) => write!(f, "{m}"),
        }
    }
}

impl std::error::Error for LutError {}

/// The cosine floor used for μ = 0 texels (`node` texels).
pub const MU_MIN: f64 = crate::geometry::COS_MIN;

/// Which table.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LutKind {
    Dfg,
    Albedo,
    AlbedoAverage,
}

impl LutKind {
    /// The name a request uses (also in file names and EXR attributes).
    pub fn name(self) -> &'static str {
        match self {
            LutKind::Dfg => "dfg",
            LutKind::Albedo => "albedo",
            LutKind::AlbedoAverage => "albedo_average",
        }
    }
}

/// Channel layout of a DFG table.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Layout {
    /// [A, B] (UE4, Filament's DFG₁/DFG₂), or [A, B, E_d].
    #[default]
    ScaleBias,
    /// [B, A + B] (google/filament `CubemapIBL.cpp` multiscatter form), or [B, A + B, E_d].
    FilamentMultiscatter,
}

/// Where texels sample their axes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Texel {
    /// (i + ½)/W (Filament, LearnOpenGL).
    #[default]
    Center,
    /// i/(W − 1), both ends included (OSPRay); μ = 0 is evaluated at the cosine floor.
    Node,
}

pub use crate::mapping::Mapping;

/// The roughness axis of a request.
#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RoughnessAxisInput {
    /// The model parameter the axis sweeps (default: the model's [`LutSupport::roughness`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub param: Option<String>,
    /// Default: the model's [`LutSupport::mapping`] for its roughness parameter (`log` for
    /// `low_microfacet`'s `b`), `direct` for any other parameter.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mapping: Option<Mapping>,
    /// [lo, hi] of the parameter (default: the model's [`LutSupport::range`] for its
    /// roughness parameter, the documented range for any other).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub range: Option<[f64; 2]>,
}

/// The body of `POST /v1/lut`.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LutRequest {
    pub kind: LutKind,
    pub model: String,
    #[serde(default)]
    pub params: BTreeMap<String, ParamInput>,
    /// [W, H] (μ columns, roughness rows), or [N] for N × N; for `albedo_average` [N] entries.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size: Option<Vec<u64>>,
    #[serde(default)]
    pub layout: Layout,
    /// Add the diffuse albedo E_d as a third DFG channel.
    #[serde(default)]
    pub diffuse: bool,
    #[serde(default)]
    pub texel: Texel,
    #[serde(default)]
    pub roughness: RoughnessAxisInput,
    /// The colour channel rgb parameters are taken from: "r" (default), "g" or "b".
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub channel: Option<String>,
    #[serde(default)]
    pub dtype: Dtype,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accuracy: Option<AccuracyInput>,
    /// Gauss–Legendre nodes in μ for `albedo_average` (default 32).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mu_nodes: Option<u64>,
    /// A band of rows (half-open) to compute instead of the whole table: a tile. The bands
    /// of a partition, concatenated, are the whole table's values byte for byte.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rows: Option<RowRange>,
}

/// Rows `start` to `stop − 1` of a table.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RowRange {
    pub start: u64,
    pub stop: u64,
}

/// The largest table side.
pub const MAX_SIZE: u64 = 1024;
/// The rule of `dfg_point`'s callers that give none, and of `nodes` without
/// `azimuthal_nodes`' default: 64 × 32 nodes over h.
pub const DEFAULT_RULE: Rule = Rule::new(64, 32);
pub const DEFAULT_MU_NODES: usize = 32;
/// The first rule of every texel's ladder under a tolerance (checked against 32 × 4 and
/// 16 × 8), with at least [`texel::V_CAVITY_MIN_AZIMUTHAL`] azimuthal nodes for a V-cavity
/// lobe. The ladder ends where the texel's work would pass its budget
/// ([`texel::TEXEL_BUDGET`], [`texel::DEFAULT_TEXEL_BUDGET`] for the default tolerance).
/// Four azimuthal nodes: the smooth lobes' rings need few (the default GGX table's texels
/// settle at 4 or 6; from 8, 1.4× the evaluations for the same tolerance).
pub const LADDER_START: Rule = Rule::new(16, 4);

/// The tolerance of a request that gives no `accuracy`: what its storage can show. f16: half
/// the f16 step just below 1 (2⁻¹¹/2 ≈ 2.4e-4), so integration error never moves a value by
/// more than its rounding does; f32: 1e-5.
pub fn default_tolerance(dtype: Dtype) -> f64 {
    match dtype {
        Dtype::F16 => 2.4e-4,
        // f64 is refused for tables (`Dtype::check_f32_table`); its tolerance would be f32's.
        Dtype::F32 | Dtype::F64 => 1e-5,
    }
}

/// The models a LUT can be made of: those that declare [`LutSupport`], in registry order.
pub fn lut_models() -> Vec<&'static str> {
    crate::models::MODELS
        .iter()
        .filter(|m| m.lut_support().is_some())
        .map(|m| m.info().name)
        .collect()
}

/// The specular component of the resolved model at `params` with its Fresnel factor replaced
/// by 1, built by the model itself ([`LutSupport::unit_fresnel_specular`]).
pub fn unit_fresnel_specular(
    resolved: &Resolved,
    params: &Params,
) -> Result<Box<dyn Brdf>, String> {
    let support = lut_support_of(resolved)?;
    (support.unit_fresnel_specular)(params).map_err(|e| e.to_string())
}

fn lut_support_of(resolved: &Resolved) -> Result<LutSupport, String> {
    resolved.model.lut_support().ok_or_else(|| {
        format!(
            "no lookup table for `{}`: tables are made of the microfacet models ({})",
            resolved.model.info().name,
            lut_models().join(", ")
        )
    })
}

/// A, B and E_d at one (μ, parameter set), with error estimates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct DfgPoint {
    pub scale: f64,
    pub bias: f64,
    pub diffuse: f64,
    pub scale_error: f64,
    pub bias_error: f64,
    pub diffuse_error: f64,
}

/// The view direction of μ = cos θo in the x–z plane (μ floored at the cosine floor).
pub fn view(mu: f64) -> DVec3 {
    let mu = mu.clamp(MU_MIN, 1.0);
    DVec3::new((1.0 - mu * mu).max(0.0).sqrt(), 0.0, mu)
}

/// [A, B, E_d] at μ with one rule (E_d = 0 without `diffuse`), in f64; None once `cancel`
/// is raised.
pub fn dfg_rule(
    specular: &dyn Brdf,
    diffuse: Option<&dyn Brdf>,
    mu: f64,
    channel: usize,
    rule: Rule,
    cancel: &AtomicBool,
) -> Option<[f64; 3]> {
    use crate::quadrature::RingMemo;
    use texel::{lobe_sums, Integrand, LobeEval};
    let wo = view(mu);
    let spec = LobeEval::new(
        specular,
        Component::Specular,
        channel,
        Integrand::SplitFresnel,
        false,
    );
    let ab = lobe_sums(&spec, wo, rule, &mut RingMemo::default(), cancel)?.value;
    let mut out = [ab[0], ab[1], 0.0];
    if let Some(d) = diffuse {
        let eval = LobeEval::new(d, Component::Diffuse, channel, Integrand::Plain, false);
        out[2] = lobe_sums(&eval, wo, rule, &mut RingMemo::default(), cancel)?.value[0];
    }
    Some(out)
}

/// A and B of `specular` (F = 1), and E_d of `diffuse` if given, at μ for colour `channel`,
/// each with the classic estimate |rule − rule with half the nodes|.
pub fn dfg_point(
    specular: &dyn Brdf,
    diffuse: Option<&dyn Brdf>,
    mu: f64,
    channel: usize,
    rule: Rule,
) -> DfgPoint {
    let never = AtomicBool::new(false);
    let fine = dfg_rule(specular, diffuse, mu, channel, rule, &never).unwrap_or_default();
    let coarse =
        dfg_rule(specular, diffuse, mu, channel, rule.halved(), &never).unwrap_or_default();
    DfgPoint {
        scale: fine[0],
        bias: fine[1],
        diffuse: fine[2],
        scale_error: (fine[0] - coarse[0]).abs(),
        bias_error: (fine[1] - coarse[1]).abs(),
        diffuse_error: (fine[2] - coarse[2]).abs(),
    }
}

/// E_avg = 2∫₀¹ E(μ) μ dμ by `mu_nodes`-point Gauss–Legendre in μ, each E with `rule`. The
/// error estimate adds the μ rule's (against half the μ nodes) to the weighted E estimates.
pub fn albedo_average(
    specular: &dyn Brdf,
    channel: usize,
    rule: Rule,
    mu_nodes: usize,
) -> Estimate {
    let once = |n: usize| -> (f64, f64) {
        let gl = GaussLegendre::get(n);
        let mut sum = 0.0;
        let mut err = 0.0;
        for (mu, w) in gl.on(0.0, 1.0) {
            let p = dfg_point(specular, None, mu, channel, rule);
            sum += 2.0 * w * mu * (p.scale + p.bias);
            err += 2.0 * w * mu * (p.scale_error + p.bias_error);
        }
        (sum, err)
    };
    let (fine, fine_err) = once(mu_nodes);
    let (coarse, _) = once((mu_nodes / 2).max(1));
    let e = fine_err + (fine - coarse).abs();
    Estimate {
        value: [fine; 3],
        error: [e; 3],
    }
}

/// A row's unit-Fresnel specular and, for the diffuse channel, the model as requested.
type RowBrdfs = (Box<dyn Brdf>, Option<Box<dyn Brdf>>);

/// A validated `/v1/lut` request.
pub struct LutJob {
    pub kind: LutKind,
    pub resolved: Resolved,
    pub support: LutSupport,
    pub width: usize,
    /// Rows of the whole table.
    pub height: usize,
    /// The band of rows computed, half-open (the whole table by default).
    pub rows: [usize; 2],
    pub layout: Layout,
    pub diffuse: bool,
    pub texel: Texel,
    pub param: &'static str,
    pub param_kind: ParamKind,
    pub mapping: Mapping,
    pub range: [f64; 2],
    /// The documented range of the parameter, for clamping.
    pub param_bounds: [f64; 2],
    pub channel: usize,
    pub dtype: Dtype,
    /// A fixed rule (`nodes`) or a tolerance (by default the dtype's, [`default_tolerance`]).
    pub accuracy: Accuracy,
    /// The request gave no `accuracy`.
    pub default_accuracy: bool,
    pub mu_nodes: usize,
}

/// One axis as described in the metadata.
#[derive(Clone, Debug, Serialize)]
pub struct AxisInfo {
    pub name: &'static str,
    /// Texels along the axis in the whole table (a band holds `rows.stop − rows.start`).
    pub size: usize,
    /// The coordinate's range before mapping ([0, 1] for both axes).
    pub range: [f64; 2],
    pub texel: Texel,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub param: Option<&'static str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mapping: Option<Mapping>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub param_range: Option<[f64; 2]>,
    /// The parameter value of every row computed, after clamping into its documented range.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub values: Option<Vec<f64>>,
}

/// Per computed row: what the rule selection did (for `X-Lut-Metadata` and the JSON answer).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RowInfo {
    /// The row's index in the whole table.
    pub row: usize,
    /// The roughness parameter's value (clamped).
    pub param_value: f64,
    /// The largest rule (most nodes) of the row's texels (each texel picks its own under a
    /// tolerance).
    pub rule: Rule,
    /// The estimated largest integration error of the row's stored values (before rounding to
    /// the storage dtype).
    pub max_error: f64,
    /// False when a tolerance was asked for and a texel did not meet it within its budget.
    pub converged: bool,
    /// Integrand evaluations the row spent (every rule tried and its checks).
    pub evaluations: u64,
}

/// A computed table and everything a consumer needs to use it.
#[derive(Clone, Debug, Serialize)]
pub struct LutTable {
    pub kind: LutKind,
    pub model: &'static str,
    pub params: BTreeMap<&'static str, ParamValue>,
    pub component: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub layout: Option<Layout>,
    pub channels: Vec<&'static str>,
    /// The colour channel rgb parameters were taken from.
    pub colour_channel: &'static str,
    /// [H, W, C] (dfg, albedo) or [N] (albedo_average) of the rows computed (H = the band's
    /// rows for a tile); row 0 = smallest roughness.
    pub shape: Vec<usize>,
    /// The band of rows computed, half-open, in the whole table's row numbers.
    pub rows: [usize; 2],
    pub axes: Vec<AxisInfo>,
    pub row_order: &'static str,
    pub dtype: Dtype,
    pub integration: &'static str,
    /// The largest rule any row used.
    pub rule: Rule,
    /// The tolerance the rules were chosen for (None with fixed `nodes`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<f64>,
    /// True for the default tolerance (no `accuracy` in the request): it holds for values up
    /// to 1 and is relative above (times max(1, |value|) per texel), as the dtype's step is;
    /// a requested tolerance is absolute.
    pub tolerance_scaled: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mu_nodes: Option<usize>,
    pub precision: &'static str,
    pub fresnel: &'static str,
    pub error_estimate: &'static str,
    /// The largest error estimate over all rows.
    pub max_error: f64,
    /// Every row met the tolerance.
    pub converged: bool,
    /// Rule, estimate and parameter value of every computed row.
    pub row_info: Vec<RowInfo>,
    /// Values, row-major in `shape` (not serialised with the metadata).
    #[serde(skip)]
    pub values: Vec<f32>,
}

const ROW_ORDER: &str = "row 0 holds the smallest roughness coordinate and comes first in memory \
     (GL/Vulkan t = 0; EXR line 0)";
const INTEGRATION: &str = "Gauss-Legendre product rule over the half vector through the inverse \
     CDF of D cos(theta_h), azimuth on the arc above the horizon (half the plane of incidence, \
     doubled); per checked texel the radial or the azimuthal nodes, whichever limits, grow from \
     16x4 (16x8 for a V-cavity lobe; or the neighbouring checked texel's rule) through 16, 24, \
     32, 48, 64, ... until the texel's estimate meets the tolerance (or the rule is fixed by \
     `nodes`); checked are the texels at most 1/32 apart in mu from mu = 1 (for a smooth \
     microfacet lobe 1/16, and at most pi/32 apart in theta_o), the first and every one below \
     mu = 0.05 (all of a row of at most 63; every texel at a fixed rule); the texels between \
     take the row's widest rule (the largest of its checked texels' in each dimension; for a \
     smooth microfacet lobe the largest of the two nearest checked texels' on each side); the \
     radial rule in panels of u, GGX's tail (1 - u from 1/8 to 7.5e-9) one panel in \
     ln(1 - u), the other distributions' tails nine panels graded geometrically in 1 - u";
const ERROR_ESTIMATE: &str = "per checked texel and stored channel, 2 |I(n', m) - I(n, m)| + \
     3 |I(n, m') - I(n, m)|, I(n, m) the value given (n radial, m azimuthal nodes), n' = 2n and \
     m' = 2m (for a smooth microfacet lobe the next rung of 16, 24, 32, 48, ...), plus 2e-5 \
     times the integral of |f| with the f32 `fast` evaluation; the largest over a row's texels \
     and over the table; of the values before rounding to the dtype (which adds at most half \
     its step)";
const FRESNEL: &str = "the model's Fresnel factor replaced by 1; scale/bias split with \
     Fc = (1 - wo.h)^5";

impl LutRequest {
    /// Validates everything; each error carries its JSON pointer.
    pub fn validate(&self) -> Result<LutJob, Vec<FieldError>> {
        let mut errors = Vec::new();
        let resolved = resolve_model(
            &self.model,
            &self.params,
            Some(&["specular".to_string()]),
            &mut errors,
        );
        self.dtype.check_f32_table("/dtype", &mut errors);
        let support = resolved.as_ref().and_then(|r| r.model.lut_support());
        if let (Some(r), None) = (&resolved, support) {
            if let Err(m) = lut_support_of(r) {
                errors.push(FieldError::new("/model", m));
            }
        }
        let (w_default, h_default) = match self.kind {
            LutKind::Dfg => (128, 128),
            LutKind::Albedo => (32, 32),
            LutKind::AlbedoAverage => (1, 32),
        };
        let (mut width, mut height) = (w_default, h_default);
        if let Some(size) = &self.size {
            let ok = |n: u64| (1..=MAX_SIZE).contains(&n);
            let bad = |i: usize, errors: &mut Vec<FieldError>| {
                errors.push(FieldError::new(
                    format!("/size/{i}"),
                    format!("must be an integer in [1, {MAX_SIZE}]"),
                ))
            };
            match (self.kind, size.as_slice()) {
                (LutKind::AlbedoAverage, [n]) => {
                    if ok(*n) {
                        height = *n as usize;
                    } else {
                        bad(0, &mut errors);
                    }
                }
                (LutKind::AlbedoAverage, _) => errors.push(FieldError::new(
                    "/size",
                    "albedo_average is one-dimensional: give [N]",
                )),
                (_, [n]) => {
                    if ok(*n) {
                        width = *n as usize;
                        height = *n as usize;
                    } else {
                        bad(0, &mut errors);
                    }
                }
                (_, [w, h]) => {
                    if ok(*w) {
                        width = *w as usize;
                    } else {
                        bad(0, &mut errors);
                    }
                    if ok(*h) {
                        height = *h as usize;
                    } else {
                        bad(1, &mut errors);
                    }
                }
                _ => errors.push(FieldError::new("/size", "must be [W, H] or [N]")),
            }
        }
        if self.texel == Texel::Node
            && (width < 2 && self.kind != LutKind::AlbedoAverage || height < 2)
        {
            errors.push(FieldError::new(
                "/texel",
                "`node` texels need at least 2 texels per axis",
            ));
        }
        let mut rows = [0, height];
        if let Some(band) = self.rows {
            if band.stop > height as u64 {
                errors.push(FieldError::new(
                    "/rows/stop",
                    format!("must be at most the table's {height} rows"),
                ));
            } else if band.start >= band.stop {
                errors.push(FieldError::new(
                    "/rows/start",
                    "must be below `stop` (the band is half-open: rows start to stop - 1)",
                ));
            } else {
                rows = [band.start as usize, band.stop as usize];
            }
        }
        if self.kind != LutKind::Dfg {
            if self.diffuse {
                errors.push(FieldError::new("/diffuse", "only for kind `dfg`"));
            }
            if self.layout != Layout::ScaleBias {
                errors.push(FieldError::new("/layout", "only for kind `dfg`"));
            }
        }
        let channel = match self.channel.as_deref() {
            None | Some("r") => 0,
            Some("g") => 1,
            Some("b") => 2,
            Some(other) => {
                errors.push(FieldError::new(
                    "/channel",
                    format!("`{other}` is not one of: r, g, b"),
                ));
                0
            }
        };
        let accuracy = self.accuracy_or_default(&mut errors);
        let mu_nodes = match self.mu_nodes {
            None => DEFAULT_MU_NODES,
            Some(n) if (2..=MAX_NODES).contains(&n) => n as usize,
            Some(_) => {
                errors.push(FieldError::new(
                    "/mu_nodes",
                    format!("must be an integer in [2, {MAX_NODES}]"),
                ));
                DEFAULT_MU_NODES
            }
        };
        if self.mu_nodes.is_some() && self.kind != LutKind::AlbedoAverage {
            errors.push(FieldError::new(
                "/mu_nodes",
                "only for kind `albedo_average`",
            ));
        }
        // The roughness axis.
        let mut param: &'static str = "";
        let mut param_kind = ParamKind::Scalar;
        let mut bounds = [0.0, 0.0];
        let mut range = [0.0, 1.0];
        let mut mapping = Mapping::Direct;
        if let (Some(r), Some(support)) = (&resolved, support) {
            let info = r.model.info();
            let wanted = self.roughness.param.as_deref().unwrap_or(support.roughness);
            match info
                .parameters
                .iter()
                .find(|s| s.name == wanted && s.kind != ParamKind::Enum)
            {
                Some(spec) => {
                    param = spec.name;
                    param_kind = spec.kind;
                    bounds = [spec.min.unwrap_or(f64::MIN), spec.max.unwrap_or(f64::MAX)];
                    (range, mapping) = if spec.name == support.roughness {
                        (support.range, support.mapping)
                    } else {
                        (bounds, Mapping::Direct)
                    };
                }
                None => errors.push(FieldError::new(
                    "/roughness/param",
                    format!("`{wanted}` is not a numeric parameter of {}", info.name),
                )),
            }
            if let Some(given) = self.roughness.range {
                range = given;
                if !(given[0].is_finite() && given[1].is_finite()) {
                    errors.push(FieldError::new(
                        "/roughness/range",
                        "must be two finite numbers",
                    ));
                }
            }
            mapping = self.roughness.mapping.unwrap_or(mapping);
            if mapping == Mapping::Log && !(range[0] > 0.0 && range[1] > 0.0) {
                errors.push(FieldError::new(
                    "/roughness/range",
                    "`log` mapping needs lo > 0 and hi > 0",
                ));
            }
        }
        let (Some(resolved), Some(support)) = (resolved, support) else {
            return Err(errors);
        };
        if !errors.is_empty() {
            return Err(errors);
        }
        Ok(LutJob {
            kind: self.kind,
            resolved,
            support,
            width,
            height,
            rows,
            layout: self.layout,
            diffuse: self.diffuse,
            texel: self.texel,
            param,
            param_kind,
            mapping,
            range,
            param_bounds: bounds,
            channel,
            dtype: self.dtype,
            accuracy,
            default_accuracy: self.accuracy.is_none(),
            mu_nodes,
        })
    }

    /// `accuracy` as given (`nodes` fixes the rule, `tolerance` picks it per texel), or the
    /// dtype's [`default_tolerance`] when absent (scaled with values above 1:
    /// [`texel::Plan::scaled`]).
    fn accuracy_or_default(&self, errors: &mut Vec<FieldError>) -> Accuracy {
        match &self.accuracy {
            None => Accuracy::Tolerance(default_tolerance(self.dtype)),
            Some(a) => AccuracyInput::resolve(Some(a), DEFAULT_RULE, "/accuracy", errors),
        }
    }

    /// An upper bound of the integrand evaluations (for the server's work limit), before
    /// validation: every texel at the largest rule its accuracy allows (the whole ladder for a
    /// tolerance). [`LutJob::max_cost`] weights it by the model's cost.
    pub fn max_work(&self) -> u64 {
        let (w, h) = match self.size.as_deref() {
            Some([n]) => (*n, *n),
            Some([w, h]) => (*w, *h),
            _ => match self.kind {
                LutKind::Dfg => (128, 128),
                _ => (32, 32),
            },
        };
        let h = match self.rows {
            Some(r) if r.stop > r.start => (r.stop - r.start).min(h),
            _ => h,
        };
        let lobes = if self.diffuse { 2 } else { 1 };
        let per = ladder_evaluations(
            self.accuracy_or_default(&mut Vec::new()),
            lobes,
            self.accuracy.is_none(),
        );
        match self.kind {
            LutKind::AlbedoAverage => {
                let mu = self.mu_nodes.unwrap_or(DEFAULT_MU_NODES as u64);
                h.saturating_mul(mu + mu / 2).saturating_mul(per)
            }
            _ => w.saturating_mul(h).saturating_mul(per),
        }
    }
}

/// The most integrand evaluations one texel of `lobes` lobes can cost under `accuracy`: each
/// lobe's rule and its two checks (each doubling one dimension), or a tolerance's budget
/// (shared by the lobes; each lobe's first rule and checks always run).
fn ladder_evaluations(accuracy: Accuracy, lobes: u64, default_accuracy: bool) -> u64 {
    match accuracy {
        Accuracy::Nodes(rule) => lobes * texel::fixed_bound(rule),
        Accuracy::Tolerance(_) => {
            // The first rule of a V-cavity lobe, the largest a ladder starts from.
            let first = Rule::new(LADDER_START.radial, texel::V_CAVITY_MIN_AZIMUTHAL);
            texel_budget(default_accuracy).max(lobes * texel::fixed_bound(first))
        }
    }
}

/// The per-texel budget of a tolerance: the default's, or a requested one's.
fn texel_budget(default_accuracy: bool) -> u64 {
    if default_accuracy {
        texel::DEFAULT_TEXEL_BUDGET
    } else {
        texel::TEXEL_BUDGET
    }
}

impl LutJob {
    /// The coordinate of texel i of n on [0, 1].
    fn coordinate(&self, i: usize, n: usize) -> f64 {
        match self.texel {
            Texel::Center => (i as f64 + 0.5) / n as f64,
            Texel::Node => {
                if n <= 1 {
                    0.0
                } else {
                    i as f64 / (n - 1) as f64
                }
            }
        }
    }

    /// The parameter value of row j, clamped into the parameter's documented range.
    pub fn row_parameter(&self, j: usize) -> f64 {
        let r = self.coordinate(j, self.height);
        self.mapping
            .apply(r, self.range[0], self.range[1])
            .clamp(self.param_bounds[0], self.param_bounds[1])
    }

    pub fn channel_names(&self) -> Vec<&'static str> {
        match self.kind {
            LutKind::Dfg => {
                let mut c = match self.layout {
                    Layout::ScaleBias => vec!["scale", "bias"],
                    Layout::FilamentMultiscatter => vec!["bias", "albedo"],
                };
                if self.diffuse {
                    c.push("diffuse");
                }
                c
            }
            LutKind::Albedo | LutKind::AlbedoAverage => vec!["albedo"],
        }
    }

    /// An upper bound of the work, in reference-evaluation units: integrand evaluations
    /// (every texel at the largest rule its accuracy allows) weighted by what one evaluation
    /// of this model and variant costs relative to one reference evaluation of `cook_torrance`
    /// at its defaults ([`crate::Model::evaluation_cost`]). For admission: compare it with a
    /// budget calibrated in the same unit.
    pub fn max_cost(&self) -> f64 {
        let lobes = if self.diffuse { 2 } else { 1 };
        let per_texel = ladder_evaluations(self.accuracy, lobes, self.default_accuracy) as f64;
        let cost = self.resolved.model.evaluation_cost(&self.resolved.params);
        let rows = (self.rows[1] - self.rows[0]) as f64;
        let texels = match self.kind {
            LutKind::AlbedoAverage => (self.mu_nodes + (self.mu_nodes / 2).max(1)) as f64,
            _ => self.width as f64,
        };
        rows * texels * per_texel * cost
    }

    /// Computes the table (rows and texels in parallel); `cancel` is polled once per ring of
    /// every texel's rule (at most the rule's azimuthal nodes apart).
    pub fn run(&self, cancel: &AtomicBool) -> Result<LutTable, LutError> {
        self.run_with_progress(cancel, &AtomicUsize::new(0))
    }

    /// Rows of the band computed (the unit of [`LutJob::run_with_progress`]'s counter).
    pub fn rows(&self) -> usize {
        self.rows[1] - self.rows[0]
    }

    /// [`LutJob::run`], adding 1 to `rows_done` as each row finishes (for progress bars).
    pub fn run_with_progress(
        &self,
        cancel: &AtomicBool,
        rows_done: &AtomicUsize,
    ) -> Result<LutTable, LutError> {
        let channels = self.channel_names().len();
        let row_len = if self.kind == LutKind::AlbedoAverage {
            1
        } else {
            self.width * channels
        };
        let band = self.rows[0]..self.rows[1];
        let mut values = vec![0.0f32; row_len * band.len()];
        let infos: Vec<Result<RowInfo, LutError>> = values
            .par_chunks_mut(row_len)
            .zip(band.clone().into_par_iter())
            .map(|(row, j)| {
                if cancel.load(Ordering::Relaxed) {
                    return Err(LutError::Cancelled);
                }
                let info = self.fill_row(j, row, cancel);
                rows_done.fetch_add(1, Ordering::Relaxed);
                info
            })
            .collect();
        let row_info = infos.into_iter().collect::<Result<Vec<RowInfo>, _>>()?;
        let max_error = row_info.iter().fold(0.0f64, |m, r| m.max(r.max_error));
        let rule = row_info
            .iter()
            .map(|r| r.rule)
            .reduce(larger)
            .unwrap_or(LADDER_START);
        let r = &self.resolved;
        let mut axes = Vec::new();
        if self.kind != LutKind::AlbedoAverage {
            axes.push(AxisInfo {
                name: "mu",
                size: self.width,
                range: [0.0, 1.0],
                texel: self.texel,
                param: None,
                mapping: None,
                param_range: None,
                values: None,
            });
        }
        axes.push(AxisInfo {
            name: "roughness",
            size: self.height,
            range: [0.0, 1.0],
            texel: self.texel,
            param: Some(self.param),
            mapping: Some(self.mapping),
            param_range: Some(self.range),
            values: Some(row_info.iter().map(|r| r.param_value).collect()),
        });
        let shape = match self.kind {
            LutKind::AlbedoAverage => vec![band.len()],
            _ => vec![band.len(), self.width, channels],
        };
        Ok(LutTable {
            kind: self.kind,
            model: r.model.info().name,
            params: r
                .params
                .iter()
                .filter(|(k, _)| *k != self.param)
                .map(|(k, v)| (k, v.clone()))
                .collect(),
            component: "specular",
            layout: (self.kind == LutKind::Dfg).then_some(self.layout),
            channels: self.channel_names(),
            colour_channel: ["r", "g", "b"][self.channel],
            shape,
            rows: self.rows,
            axes,
            row_order: ROW_ORDER,
            dtype: self.dtype,
            integration: INTEGRATION,
            rule,
            tolerance: match self.accuracy {
                Accuracy::Tolerance(t) => Some(t),
                Accuracy::Nodes(_) => None,
            },
            tolerance_scaled: self.default_accuracy,
            mu_nodes: (self.kind == LutKind::AlbedoAverage).then_some(self.mu_nodes),
            precision: if self.uses_fast()? {
                "fast"
            } else {
                "reference"
            },
            fresnel: FRESNEL,
            error_estimate: ERROR_ESTIMATE,
            max_error,
            converged: row_info.iter().all(|r| r.converged),
            row_info,
            values,
        })
    }

    /// The evaluators of row j: the unit-Fresnel specular and (for the diffuse channel) the
    /// model as requested, both at the row's parameter value.
    fn row_brdfs(&self, j: usize) -> Result<RowBrdfs, LutError> {
        let p = self.row_parameter(j);
        let mut params = self.resolved.params.clone();
        params.set(
            self.param,
            match self.param_kind {
                ParamKind::Rgb => ParamValue::Rgb([p; 3]),
                _ => ParamValue::Scalar(p),
            },
        );
        let spec = (self.support.unit_fresnel_specular)(&params)
            .map_err(|e| LutError::Model(e.to_string()))?;
        let diffuse = if self.diffuse {
            Some(
                self.resolved
                    .model
                    .prepare(&params)
                    .map_err(|e| LutError::Model(e.to_string()))?,
            )
        } else {
            None
        };
        Ok((spec, diffuse))
    }

    /// The μ of every texel the row integrates: the columns, or for `albedo_average` the
    /// Gauss–Legendre nodes of its μ rule followed by those of the halved μ rule.
    fn row_mus(&self) -> Vec<f64> {
        match self.kind {
            LutKind::AlbedoAverage => {
                let fine = GaussLegendre::get(self.mu_nodes);
                let coarse = GaussLegendre::get((self.mu_nodes / 2).max(1));
                fine.on(0.0, 1.0)
                    .chain(coarse.on(0.0, 1.0))
                    .map(|(mu, _)| mu)
                    .collect()
            }
            _ => (0..self.width)
                .map(|i| self.coordinate(i, self.width))
                .collect(),
        }
    }

    /// The stored quantities of a row from its texels' [A, B, E_d] (in f64): the channels of
    /// every column, or for `albedo_average` [E_avg with the μ rule, E_avg with half its
    /// nodes].
    fn stored(&self, texels: &[[f64; 3]]) -> Vec<f64> {
        match self.kind {
            LutKind::AlbedoAverage => {
                let average = |n: usize, texels: &[[f64; 3]]| -> f64 {
                    let gl = GaussLegendre::get(n);
                    let mut sum = 0.0;
                    for ((mu, w), p) in gl.on(0.0, 1.0).zip(texels) {
                        sum += 2.0 * w * mu * (p[0] + p[1]);
                    }
                    sum
                };
                let n = self.mu_nodes;
                vec![
                    average(n, &texels[..n]),
                    average((n / 2).max(1), &texels[n..]),
                ]
            }
            LutKind::Albedo => texels.iter().map(|p| p[0] + p[1]).collect(),
            LutKind::Dfg => {
                let mut out = Vec::with_capacity(texels.len() * 3);
                for p in texels {
                    match self.layout {
                        Layout::ScaleBias => out.extend_from_slice(&[p[0], p[1]]),
                        Layout::FilamentMultiscatter => out.extend_from_slice(&[p[1], p[0] + p[1]]),
                    }
                    if self.diffuse {
                        out.push(p[2]);
                    }
                }
                out
            }
        }
    }

    /// The stored quantities of row j at one rule (texels in parallel), in f64.
    fn row_at(
        &self,
        brdfs: &RowBrdfs,
        mus: &[f64],
        rule: Rule,
        cancel: &AtomicBool,
    ) -> Result<Vec<f64>, LutError> {
        let (spec, diffuse) = brdfs;
        let texels: Option<Vec<[f64; 3]>> = mus
            .par_iter()
            .map(|&mu| {
                if cancel.load(Ordering::Relaxed) {
                    return None;
                }
                dfg_rule(
                    spec.as_ref(),
                    diffuse.as_deref(),
                    mu,
                    self.channel,
                    rule,
                    cancel,
                )
            })
            .collect();
        texels.map(|t| self.stored(&t)).ok_or(LutError::Cancelled)
    }

    /// Row j's stored values (f32) into `row`.
    fn fill_row(
        &self,
        j: usize,
        row: &mut [f32],
        cancel: &AtomicBool,
    ) -> Result<RowInfo, LutError> {
        let (fine, info) = self.row(j, cancel)?;
        for (out, v) in row.iter_mut().zip(&fine) {
            *out = *v as f32;
        }
        Ok(info)
    }

    /// Whether the texels integrate with the model's f32 `fast` evaluation: under a tolerance
    /// of at least [`texel::FAST_MIN_TOLERANCE`], when the model has one.
    fn uses_fast(&self) -> Result<bool, LutError> {
        let tolerant =
            matches!(self.accuracy, Accuracy::Tolerance(t) if t >= texel::FAST_MIN_TOLERANCE);
        if !tolerant {
            return Ok(false);
        }
        let (spec, diffuse) = self.row_brdfs(self.rows[0])?;
        Ok(spec.fast().is_some() && diffuse.is_none_or(|d| d.fast().is_some()))
    }

    /// How every texel picks its rule.
    fn plan(&self) -> texel::Plan {
        match self.accuracy {
            Accuracy::Nodes(rule) => texel::Plan {
                start: rule,
                tolerance: None,
                budget: u64::MAX,
                scaled: false,
            },
            Accuracy::Tolerance(t) => texel::Plan {
                start: LADDER_START,
                tolerance: Some(t),
                budget: texel_budget(self.default_accuracy),
                scaled: self.default_accuracy,
            },
        }
    }

    /// The stored channels the specular parts [A, B] make, up to two (the second 0 for a
    /// single channel): the ones whose errors the estimate bounds.
    fn stored_specular(&self, ab: [f64; 2]) -> [f64; 2] {
        match (self.kind, self.layout) {
            (LutKind::Dfg, Layout::ScaleBias) => ab,
            (LutKind::Dfg, Layout::FilamentMultiscatter) => [ab[1], ab[0] + ab[1]],
            _ => [ab[0] + ab[1], 0.0],
        }
    }

    /// Row j (of the whole table) in f64 before storage rounding: the row's stored quantities
    /// (for `albedo_average`, [E_avg]) and what the rule selection did.
    ///
    /// Every texel's lobes (the specular, and the diffuse for its channel) pick their rules
    /// and estimates on their own ([`texel::texel_lobe`]); the row reports the largest
    /// estimate and rule. For `albedo_average` the estimate is the μ-weighted sum of the
    /// texels' plus the μ rule's |E_avg(n) − E_avg(n/2)|.
    pub fn row(&self, j: usize, cancel: &AtomicBool) -> Result<(Vec<f64>, RowInfo), LutError> {
        use texel::{Integrand, LobeEval};
        let (spec, diffuse) = self.row_brdfs(j)?;
        let mus = self.row_mus();
        let plan = self.plan();
        let fast = self.uses_fast()?;
        let spec_eval = LobeEval::new(
            spec.as_ref(),
            Component::Specular,
            self.channel,
            Integrand::SplitFresnel,
            fast,
        );
        let diffuse_eval = diffuse
            .as_deref()
            .map(|d| LobeEval::new(d, Component::Diffuse, self.channel, Integrand::Plain, fast));
        let stored_spec = |ab: [f64; 2]| self.stored_specular(ab);
        let stored_diffuse = |e: [f64; 2]| [e[0], 0.0];
        let wos: Vec<DVec3> = mus.iter().map(|&mu| view(mu)).collect();
        let mut lobes: Vec<texel::RowLobe> = vec![(&spec_eval, &stored_spec)];
        if let Some(eval) = &diffuse_eval {
            lobes.push((eval, &stored_diffuse));
        }
        let solved = texel::row_lobes(&lobes, &wos, plan, cancel).ok_or(LutError::Cancelled)?;
        let mut texels: Vec<TexelParts> = solved[0]
            .iter()
            .map(|s| TexelParts {
                parts: [s.value[0], s.value[1], 0.0],
                error: s.error,
                rule: s.rule,
                converged: s.converged,
                evaluations: s.evaluations,
            })
            .collect();
        if let Some(diffuse) = solved.get(1) {
            for (t, d) in texels.iter_mut().zip(diffuse) {
                t.parts[2] = d.value[0];
                t.error = t.error.max(d.error);
                t.rule = larger(t.rule, d.rule);
                t.converged &= d.converged;
                t.evaluations += d.evaluations;
            }
        }
        let parts: Vec<[f64; 3]> = texels.iter().map(|t| t.parts).collect();
        let mut value = self.stored(&parts);
        let error = if self.kind == LutKind::AlbedoAverage {
            let gl = GaussLegendre::get(self.mu_nodes);
            let weighted: f64 = gl
                .on(0.0, 1.0)
                .zip(&texels)
                .map(|((mu, w), t)| 2.0 * w * mu * t.error)
                .sum();
            let e = weighted + (value[0] - value[1]).abs();
            value.truncate(1);
            e
        } else {
            texels.iter().fold(0.0f64, |m, t| m.max(t.error))
        };
        let info = RowInfo {
            row: j,
            param_value: self.row_parameter(j),
            rule: texels
                .iter()
                .map(|t| t.rule)
                .reduce(larger)
                .unwrap_or(plan.start),
            max_error: error,
            converged: texels.iter().all(|t| t.converged),
            evaluations: texels.iter().map(|t| t.evaluations).sum(),
        };
        Ok((value, info))
    }

    /// Row j's stored quantities (f64) at one rule, without an estimate (for comparisons).
    pub fn row_with_rule(
        &self,
        j: usize,
        rule: Rule,
        cancel: &AtomicBool,
    ) -> Result<Vec<f64>, LutError> {
        let brdfs = self.row_brdfs(j)?;
        let mut v = self.row_at(&brdfs, &self.row_mus(), rule, cancel)?;
        if self.kind == LutKind::AlbedoAverage {
            v.truncate(1);
        }
        Ok(v)
    }
}

/// One texel of a row: [A, B, E_d] and, over its lobes, the larger estimate and rule.
struct TexelParts {
    parts: [f64; 3],
    error: f64,
    rule: Rule,
    converged: bool,
    evaluations: u64,
}

/// The rule with more nodes (the radial count breaks ties).
fn larger(a: Rule, b: Rule) -> Rule {
    let key = |r: Rule| (r.radial * r.azimuthal, r.radial);
    if key(b) > key(a) {
        b
    } else {
        a
    }
}

impl LutTable {
    /// Whether every value fits the dtype (f16 tops out at 65504; such a table is refused, not
    /// written as inf).
    pub fn check_dtype(&self) -> Result<(), String> {
        if self.dtype == Dtype::F16 {
            if let Some(v) = self.values.iter().find(|v| v.abs() > 65504.0) {
                return Err(format!(
                    "a value ({v}) exceeds the largest f16 (65504); use dtype f32"
                ));
            }
        }
        Ok(())
    }
}

/// ∫ D(h) max(0, wo·h) dωh over the upper hemisphere of h, through D's inverse CDF. For a
/// normalised D with Smith Λ this is cos θo (1 + Λ(wo)), so multiplied by G1(wo)/cos θo it is
/// the weak white furnace (Heitz 2014): ∫ D G1(wo) / (4|cos θo|) dωi over the sphere = 1.
pub fn visible_projected_area(d: &dyn Distribution, wo: DVec3, rule: Rule) -> Estimate {
    crate::quadrature::visible_projected_area(d, wo, rule)
}

/// The weak white furnace value ∫ D(h) G1(wo) / (4 |cos θo|) dωi for D with Smith `lambda`.
pub fn weak_white_furnace(
    d: &dyn Distribution,
    lambda: &dyn SmithLambda,
    wo: DVec3,
    rule: Rule,
) -> Estimate {
    let g1 = 1.0 / (1.0 + lambda.lambda(tan2_theta(wo)));
    let e = visible_projected_area(d, wo, rule);
    let k = g1 / wo.z;
    Estimate {
        value: e.value.map(|v| v * k),
        error: e.error.map(|v| v * k),
    }
}

#[cfg(test)]
mod tests {
    use super::texel::{AZIMUTHAL_FACTOR, FAST_RELATIVE_ERROR, RADIAL_FACTOR};

    /// The description of the estimate that every table reports names the factors the code
    /// uses (session 16 changed the azimuthal one, and the text had kept the old).
    #[test]
    fn error_estimate_text_names_the_factors() {
        for part in [
            format!("{RADIAL_FACTOR} |I(n', m) - I(n, m)|"),
            format!("{AZIMUTHAL_FACTOR} |I(n, m') - I(n, m)|"),
            format!("plus {FAST_RELATIVE_ERROR:e} times"),
        ] {
            assert!(super::ERROR_ESTIMATE.contains(&part), "missing {part:?}");
        }
    }
}
