//! Lookup tables for renderers (`/v1/lut`; `docs/formats.md` §3): the split-sum DFG table
//! (scale A and bias B, optionally the diffuse albedo E_d), the single-scattering albedo
//! E(μ, r) and its cosine-weighted average E_avg(r), for the microfacet models.
//!
//! f_s is the model's specular component with its Fresnel factor replaced by 1, and
//! Fc = (1 − wo·h)⁵ (Karis 2013):
//!   A = ∫ f_s (1 − Fc) cos θi dωi,  B = ∫ f_s Fc cos θi dωi,  E = A + B,
//!   E_avg = 2 ∫₀¹ E(μ) μ dμ,  E_d = ∫ f_d cos θi dωi.
//! Every texel is a fixed Gauss–Legendre product rule over h (the model's own inverse CDF of
//! D cos θh), so tables are deterministic; rows are computed in parallel.

use crate::albedo::{Accuracy, AccuracyInput, MAX_NODES};
use crate::directions::FieldError;
pub use crate::dtype::Dtype;
use crate::evaluate::eval_pair;
use crate::microfacet::abc::Abc;
use crate::microfacet::beckmann::Beckmann;
use crate::microfacet::shadowing::v_cavity;
use crate::microfacet::{tan2_theta, Distribution, HalfVector, SmithLambda};
use crate::model::{Brdf, Component, Components};
use crate::params::{ParamInput, ParamKind, ParamValue, Params};
use crate::quadrature::{integrate, Estimate, GaussLegendre, Lobe, Rule};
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

/// r ∈ [0, 1] → the model parameter p over [lo, hi].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mapping {
    /// p = lo + (hi − lo) r.
    #[default]
    Direct,
    /// p = lo + (hi − lo) r² (Disney/UE4/Filament α = r²).
    Perceptual,
    /// p = lo (hi/lo)^r, lo > 0.
    Log,
}

impl Mapping {
    pub fn apply(self, r: f64, lo: f64, hi: f64) -> f64 {
        match self {
            Mapping::Direct => lo + (hi - lo) * r,
            Mapping::Perceptual => lo + (hi - lo) * r * r,
            Mapping::Log => lo * (hi / lo).powf(r),
        }
    }
}

/// The roughness axis of a request.
#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RoughnessAxisInput {
    /// The model parameter the axis sweeps (default per model, see [`default_roughness`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub param: Option<String>,
    #[serde(default)]
    pub mapping: Mapping,
    /// [lo, hi] of the parameter (default [0, 1]; [10, 1e7] for `b`).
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
}

/// The largest table side.
pub const MAX_SIZE: u64 = 1024;
/// Default texel rule: 64 × 32 nodes over h (error estimates are reported per table).
pub const DEFAULT_RULE: Rule = Rule::new(64, 32);
pub const DEFAULT_MU_NODES: usize = 32;

/// The parameter a model's roughness axis sweeps by default, with its default range.
pub fn default_roughness(model: &str) -> Option<(&'static str, [f64; 2])> {
    match model {
        "cook_torrance" => Some(("roughness", [0.0, 1.0])),
        "bagher_sgd" => Some(("alpha", [0.0, 1.0])),
        "guo_retro" => Some(("alpha", [0.0, 1.0])),
        "low_microfacet" => Some(("b", [10.0, 1e7])),
        _ => None,
    }
}

/// The models a LUT can be made of.
pub const LUT_MODELS: &[&str] = &["cook_torrance", "bagher_sgd", "low_microfacet", "guo_retro"];

/// The specular component of `model` at `params` with its Fresnel factor replaced by 1.
///
/// `cook_torrance` and `bagher_sgd` reach F ≡ 1 through their own parameters (f0 = 1, and
/// f1 = 0 for SGD). `guo_retro`'s surface term with F = 1 is ks·D·G1·G1/(4 cos θi cos θo) with
/// Beckmann D and exact Smith G1, assembled here from the same pieces.
pub fn unit_fresnel_specular(
    resolved: &Resolved,
    params: &Params,
) -> Result<Box<dyn Brdf>, String> {
    let name = resolved.model.info().name;
    let mut p = params.clone();
    match name {
        "cook_torrance" => {
            p.set("f0", ParamValue::Rgb([1.0; 3]));
        }
        "bagher_sgd" => {
            p.set("f0", ParamValue::Rgb([1.0; 3]));
            p.set("f1", ParamValue::Rgb([0.0; 3]));
        }
        "low_microfacet" => {
            let k = if p.choice("normalization") == "one" {
                1.0
            } else {
                std::f64::consts::PI
            };
            return Ok(Box::new(AbcVCavity {
                d: Abc::new(p.scalar("b"), p.scalar("c")),
                a_over_k: p.rgb("a").map(|a| a / k),
            }));
        }
        "guo_retro" => {
            return Ok(Box::new(SeparableBeckmann {
                d: Beckmann::new(p.scalar("alpha")),
                ks: p.scalar("ks"),
            }));
        }
        _ => {
            return Err(format!(
                "no lookup table for `{name}`: tables are made of the microfacet models ({})",
                LUT_MODELS.join(", ")
            ))
        }
    }
    resolved.model.prepare(&p).map_err(|e| e.to_string())
}

/// ks·D·G1(wi)·G1(wo)/(4 cos θi cos θo) with Beckmann D and exact Smith G1: `guo_retro`'s
/// surface reflection (`docs/models/guo_retro.md`) with F = 1.
struct SeparableBeckmann {
    d: Beckmann,
    ks: f64,
}

impl Brdf for SeparableBeckmann {
    fn eval(&self, wi: DVec3, wo: DVec3, components: Components) -> [f64; 3] {
        if !components.has(Component::Specular) {
            return [0.0; 3];
        }
        let hv = HalfVector::new(wi, wo);
        let d = self.d.d(hv.tan2_theta_h);
        let g1 = |w: DVec3| 1.0 / (1.0 + self.d.lambda(tan2_theta(w)));
        [self.ks * d * g1(wi) * g1(wo) / (4.0 * wi.z * wo.z); 3]
    }
    fn reciprocal(&self) -> bool {
        true
    }
    fn integration_lobe(&self, component: Component, _channel: usize) -> Lobe<'_> {
        match component {
            Component::Specular => Lobe::Microfacet(&self.d),
            _ => Lobe::Diffuse,
        }
    }
}

/// A·D·G/(k cos θi cos θo) with the ABC D and the V-cavity G: `low_microfacet`'s specular
/// term (`docs/models/low_microfacet.md`) with F = 1.
struct AbcVCavity {
    d: Abc,
    a_over_k: [f64; 3],
}

impl Brdf for AbcVCavity {
    fn eval(&self, wi: DVec3, wo: DVec3, components: Components) -> [f64; 3] {
        if !components.has(Component::Specular) {
            return [0.0; 3];
        }
        let hv = HalfVector::new(wi, wo);
        // 1 − cos θh from the components, without cancellation.
        let h = hv.h;
        let d = self
            .d
            .d_of_one_minus_cos((h.x * h.x + h.y * h.y) / (1.0 + h.z));
        let s = d * v_cavity(wi, wo, &hv) / (wi.z * wo.z);
        self.a_over_k.map(|a| a * s)
    }
    fn reciprocal(&self) -> bool {
        true
    }
    fn integration_lobe(&self, component: Component, _channel: usize) -> Lobe<'_> {
        match component {
            Component::Specular => Lobe::Microfacet(&self.d),
            _ => Lobe::Diffuse,
        }
    }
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

/// A and B of `specular` (F = 1), and E_d of `diffuse` if given, at μ for colour `channel`.
pub fn dfg_point(
    specular: &dyn Brdf,
    diffuse: Option<&dyn Brdf>,
    mu: f64,
    channel: usize,
    rule: Rule,
) -> DfgPoint {
    let wo = view(mu);
    let spec = Components::of(&[Component::Specular]);
    let lobe = specular.integration_lobe(Component::Specular, channel);
    let g = |wi: DVec3| -> [f64; 3] {
        let f = eval_pair(specular, wi, wo, spec)[channel];
        if f == 0.0 {
            return [0.0; 3];
        }
        // Fc = (1 − wo·h)⁵ with wo·h = |wi + wo|/2 for unit vectors.
        let c = (0.5 * (wi + wo).length()).min(1.0);
        let m = 1.0 - c;
        let fc = m * m * m * m * m;
        [f * (1.0 - fc), f * fc, 0.0]
    };
    let e = integrate(&lobe, wo, true, rule, &g);
    let mut point = DfgPoint {
        scale: e.value[0],
        bias: e.value[1],
        scale_error: e.error[0],
        bias_error: e.error[1],
        ..DfgPoint::default()
    };
    if let Some(d) = diffuse {
        let only = Components::of(&[Component::Diffuse]);
        let lobe = d.integration_lobe(Component::Diffuse, channel);
        let gd = |wi: DVec3| -> [f64; 3] { [eval_pair(d, wi, wo, only)[channel], 0.0, 0.0] };
        let ed = integrate(&lobe, wo, true, rule, &gd);
        point.diffuse = ed.value[0];
        point.diffuse_error = ed.error[0];
    }
    point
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
    pub width: usize,
    pub height: usize,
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
    pub rule: Rule,
    pub mu_nodes: usize,
}

/// One axis as described in the metadata.
#[derive(Clone, Debug, Serialize)]
pub struct AxisInfo {
    pub name: &'static str,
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
    /// The parameter value of every row, after clamping into its documented range.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub values: Option<Vec<f64>>,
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
    /// [H, W, C] (dfg, albedo) or [N] (albedo_average); row 0 = smallest roughness.
    pub shape: Vec<usize>,
    pub axes: Vec<AxisInfo>,
    pub row_order: &'static str,
    pub dtype: Dtype,
    pub integration: &'static str,
    pub rule: Rule,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mu_nodes: Option<usize>,
    pub precision: &'static str,
    pub fresnel: &'static str,
    /// The largest error estimate over all values.
    pub max_error: f64,
    /// Values, row-major in `shape` (not serialised with the metadata).
    #[serde(skip)]
    pub values: Vec<f32>,
}

const ROW_ORDER: &str = "row 0 holds the smallest roughness coordinate and comes first in memory \
     (GL/Vulkan t = 0; EXR line 0)";
const INTEGRATION: &str = "Gauss-Legendre product rule over the half vector through the inverse \
     CDF of D cos(theta_h), azimuth on the arc above the horizon; error estimate = |rule - rule \
     with half the nodes in each dimension|";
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
        let defaults = default_roughness(&self.model);
        if resolved.is_some() && defaults.is_none() {
            errors.push(FieldError::new(
                "/model",
                format!(
                    "no lookup table for `{}`: tables are made of the microfacet models ({})",
                    self.model,
                    LUT_MODELS.join(", ")
                ),
            ));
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
        let accuracy = AccuracyInput::resolve(
            self.accuracy.as_ref(),
            DEFAULT_RULE,
            "/accuracy",
            &mut errors,
        );
        let rule = match accuracy {
            Accuracy::Nodes(rule) => rule,
            Accuracy::Tolerance(_) => {
                errors.push(FieldError::new(
                    "/accuracy/tolerance",
                    "tables take node counts (`nodes`), not a tolerance",
                ));
                DEFAULT_RULE
            }
        };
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
        if let (Some(r), Some((default_param, default_range))) = (&resolved, defaults) {
            let info = r.model.info();
            let wanted = self.roughness.param.as_deref().unwrap_or(default_param);
            match info
                .parameters
                .iter()
                .find(|s| s.name == wanted && s.kind != ParamKind::Enum)
            {
                Some(spec) => {
                    param = spec.name;
                    param_kind = spec.kind;
                    bounds = [spec.min.unwrap_or(f64::MIN), spec.max.unwrap_or(f64::MAX)];
                    range = if spec.name == default_param {
                        default_range
                    } else {
                        bounds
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
            if self.roughness.mapping == Mapping::Log && !(range[0] > 0.0 && range[1] > 0.0) {
                errors.push(FieldError::new(
                    "/roughness/range",
                    "`log` mapping needs lo > 0 and hi > 0",
                ));
            }
        }
        let Some(resolved) = resolved else {
            return Err(errors);
        };
        if !errors.is_empty() {
            return Err(errors);
        }
        Ok(LutJob {
            kind: self.kind,
            resolved,
            width,
            height,
            layout: self.layout,
            diffuse: self.diffuse,
            texel: self.texel,
            param,
            param_kind,
            mapping: self.roughness.mapping,
            range,
            param_bounds: bounds,
            channel,
            dtype: self.dtype,
            rule,
            mu_nodes,
        })
    }

    /// An upper bound of the integrand evaluations (for the server's work limit).
    pub fn max_work(&self) -> u64 {
        let (w, h) = match self.size.as_deref() {
            Some([n]) => (*n, *n),
            Some([w, h]) => (*w, *h),
            _ => (128, 128),
        };
        let mut errs = Vec::new();
        let rule = match AccuracyInput::resolve(self.accuracy.as_ref(), DEFAULT_RULE, "", &mut errs)
        {
            Accuracy::Nodes(r) => r,
            Accuracy::Tolerance(_) => DEFAULT_RULE,
        };
        let per = rule.evaluations() * if self.diffuse { 2 } else { 1 };
        match self.kind {
            LutKind::AlbedoAverage => {
                let mu = self.mu_nodes.unwrap_or(DEFAULT_MU_NODES as u64);
                h.saturating_mul(mu + mu / 2).saturating_mul(per)
            }
            _ => w.saturating_mul(h).saturating_mul(per),
        }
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

    /// Computes the table (rows in parallel); `cancel` is polled between rows.
    pub fn run(&self, cancel: &AtomicBool) -> Result<LutTable, LutError> {
        self.run_with_progress(cancel, &AtomicUsize::new(0))
    }

    /// Rows of the table (the unit of [`LutJob::run_with_progress`]'s counter).
    pub fn rows(&self) -> usize {
        self.height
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
        let mut values = vec![0.0f32; row_len * self.height];
        let errors: Vec<Result<f64, LutError>> = values
            .par_chunks_mut(row_len)
            .enumerate()
            .map(|(j, row)| {
                if cancel.load(Ordering::Relaxed) {
                    return Err(LutError::Cancelled);
                }
                let e = self.fill_row(j, row, channels);
                rows_done.fetch_add(1, Ordering::Relaxed);
                e
            })
            .collect();
        let mut max_error: f64 = 0.0;
        for e in errors {
            max_error = max_error.max(e?);
        }
        let r = &self.resolved;
        let rows: Vec<f64> = (0..self.height).map(|j| self.row_parameter(j)).collect();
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
            values: Some(rows),
        });
        let shape = match self.kind {
            LutKind::AlbedoAverage => vec![self.height],
            _ => vec![self.height, self.width, channels],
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
            axes,
            row_order: ROW_ORDER,
            dtype: self.dtype,
            integration: INTEGRATION,
            rule: self.rule,
            mu_nodes: (self.kind == LutKind::AlbedoAverage).then_some(self.mu_nodes),
            precision: "reference",
            fresnel: FRESNEL,
            max_error,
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
        let spec = unit_fresnel_specular(&self.resolved, &params).map_err(LutError::Model)?;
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

    fn fill_row(&self, j: usize, row: &mut [f32], channels: usize) -> Result<f64, LutError> {
        let (spec, diffuse) = self.row_brdfs(j)?;
        let mut max_error: f64 = 0.0;
        if self.kind == LutKind::AlbedoAverage {
            let e = albedo_average(spec.as_ref(), self.channel, self.rule, self.mu_nodes);
            row[0] = e.value[0] as f32;
            return Ok(e.error[0]);
        }
        for i in 0..self.width {
            let mu = self.coordinate(i, self.width);
            let p = dfg_point(
                spec.as_ref(),
                diffuse.as_deref(),
                mu,
                self.channel,
                self.rule,
            );
            let out = &mut row[i * channels..(i + 1) * channels];
            match self.kind {
                LutKind::Albedo => {
                    out[0] = (p.scale + p.bias) as f32;
                    max_error = max_error.max(p.scale_error + p.bias_error);
                }
                _ => {
                    match self.layout {
                        Layout::ScaleBias => {
                            out[0] = p.scale as f32;
                            out[1] = p.bias as f32;
                        }
                        Layout::FilamentMultiscatter => {
                            out[0] = p.bias as f32;
                            out[1] = (p.scale + p.bias) as f32;
                        }
                    }
                    max_error = max_error.max(p.scale_error).max(p.bias_error);
                    if self.diffuse {
                        out[2] = p.diffuse as f32;
                        max_error = max_error.max(p.diffuse_error);
                    }
                }
            }
        }
        Ok(max_error)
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
