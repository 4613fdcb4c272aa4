//! The body of `POST /v1/plot` (`docs/api.md`), its validation into a [`PlotJob`], and the work
//! estimate the server's limit is checked against.

use crate::text;
use brdf::directions::{Axis, DirectionsInput, IsotropicGridInput, RusinkiewiczInput};
use brdf::lut::{LutJob, LutKind, LutRequest};
use brdf::measured::{measured_options, Interpolation, MeasuredMaterial, MEASURED, NEEDS_MATERIAL};
use brdf::request::{resolve_model, Resolved};
use brdf::{FieldError, ParamInput};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::sync::Arc;

/// Which picture.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum View {
    /// f in the plane of incidence against θo ∈ [−90°, 90°], one curve per θi and layer.
    #[default]
    Lobe,
    /// A heat map over two axes of an `isotropic_grid` or `rusinkiewicz` grid.
    Slice,
    /// A `/v1/lut` table drawn as an image.
    Lut,
}

/// How values map to the radius, the y axis or the colour.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scale {
    #[default]
    Linear,
    /// Base-10 logarithm; values below the range's low end are drawn at it.
    Log,
}

/// The lobe view's geometry.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LobeAxes {
    /// Radius = value, angle = θo from the normal (the default).
    #[default]
    Polar,
    /// x = θo in degrees, y = value.
    Cartesian,
}

/// `axes`: `"polar"`/`"cartesian"` (lobe) or the two grid axes to draw (slice: x, then y).
#[derive(Clone, Debug, PartialEq, Eq, Deserialize)]
#[serde(untagged)]
pub enum AxesInput {
    Lobe(LobeAxes),
    Slice([String; 2]),
}

/// Several layers together (lobe view): on one set of axes, or one panel each.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Arrange {
    /// One set of axes, told apart by colour and the legend (the default).
    #[default]
    Overlay,
    /// One panel per layer, side by side in rows.
    Panels,
}

/// The value drawn from the three colour channels.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Channel {
    /// Rec. 709 luminance 0.2126 r + 0.7152 g + 0.0722 b (the default).
    #[default]
    Luminance,
    R,
    G,
    B,
}

impl Channel {
    pub fn of(self, rgb: [f64; 3]) -> f64 {
        match self {
            Channel::Luminance => 0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2],
            Channel::R => rgb[0],
            Channel::G => rgb[1],
            Channel::B => rgb[2],
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Channel::Luminance => "luminance",
            Channel::R => "r",
            Channel::G => "g",
            Channel::B => "b",
        }
    }
}

/// One model of a picture, as in `/v1/evaluate`, or `"model": "measured"`: the MERL material
/// sent as the multipart `data` part (`params` may hold only `interpolation`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LayerInput {
    pub model: String,
    #[serde(default)]
    pub params: BTreeMap<String, ParamInput>,
    #[serde(default, deserialize_with = "brdf::request::present")]
    pub components: Option<Vec<String>>,
    /// The legend's text (default: the model's name and the parameters given).
    #[serde(default, deserialize_with = "brdf::request::present")]
    pub label: Option<String>,
}

/// The body of `POST /v1/plot`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlotRequest {
    #[serde(default)]
    pub view: View,
    /// One model (or give `layers`).
    #[serde(default, deserialize_with = "brdf::request::present")]
    pub model: Option<String>,
    #[serde(default)]
    pub params: BTreeMap<String, ParamInput>,
    #[serde(default, deserialize_with = "brdf::request::present")]
    pub components: Option<Vec<String>>,
    /// Several models drawn together.
    #[serde(default)]
    pub layers: Option<Vec<LayerInput>>,
    /// Incident polar angles of the lobe view, radians (default [0, π/6, π/3]).
    #[serde(default)]
    pub theta_i: Option<Vec<f64>>,
    #[serde(default)]
    pub scale: Scale,
    #[serde(default)]
    pub axes: Option<AxesInput>,
    /// Lobe view with several layers: `overlay` (default) or `panels`.
    #[serde(default)]
    pub arrange: Arrange,
    /// The slice view's grid: `{"isotropic_grid": ...}` or `{"rusinkiewicz": ...}`.
    #[serde(default)]
    pub directions: Option<DirectionsInput>,
    /// The lut view's table: a `/v1/lut` request body.
    #[serde(default)]
    pub lut: Option<LutRequest>,
    /// [lo, hi] of the value axis or colour scale, 1/sr (default: from the data).
    #[serde(default)]
    pub range: Option<[f64; 2]>,
    /// The picture's [width, height] in pixels.
    #[serde(default)]
    pub size: Option<[u64; 2]>,
    /// Which value of the rgb triple is drawn (default `luminance`; lobe and slice views).
    #[serde(default)]
    pub channel: Option<Channel>,
}

/// The smallest and largest picture side in pixels.
pub const MIN_SIDE: u64 = 240;
pub const MAX_SIDE: u64 = 4096;
/// At most this many layers, incident angles and heat-map cells per axis.
pub const MAX_LAYERS: usize = 16;
pub const MAX_THETA_I: usize = 16;
pub const MAX_CELLS_PER_AXIS: u64 = 2048;
/// Samples of θo per lobe curve (0.5° apart, see [`crate::lobe::sample_angle`]).
pub const LOBE_SAMPLES: usize = 360;

/// Where a layer's values come from: a model, or a measured material looked up per direction
/// pair (a fit drawn over its measurement). The views only call [`Layer::value`] (lobes) and
/// [`Layer::table`] (slices); a direction in an unmeasured bin gives NaN, which the views draw
/// as a gap (lobes) or the missing colour (heat maps), never as a value.
pub enum LayerSource {
    Model(Resolved),
    Measured {
        material: Arc<MeasuredMaterial>,
        interpolation: Interpolation,
    },
}

/// A validated layer.
pub struct Layer {
    pub source: LayerSource,
    /// The model's name.
    pub name: &'static str,
    /// Legend text.
    pub label: String,
    /// Every parameter, `name = value, ...` (for titles).
    pub params_text: String,
}

impl Layer {
    /// f(wi, wo) per channel with the service's rules (horizon, cosine floor, components).
    pub fn value(&self, wi: glam::DVec3, wo: glam::DVec3) -> [f64; 3] {
        match &self.source {
            LayerSource::Model(r) => brdf::eval_pair(r.brdf.as_ref(), wi, wo, r.components),
            LayerSource::Measured {
                material,
                interpolation,
            } => material
                .lookup(wi, wo, *interpolation)
                .unwrap_or([f64::NAN; 3]),
        }
    }

    /// A whole direction set, channels last (the batch driver: horizon, floor, threads);
    /// `cancel` is polled between chunks.
    pub fn table(
        &self,
        directions: &brdf::Directions,
        cancel: &std::sync::atomic::AtomicBool,
    ) -> Result<Vec<f64>, brdf::EvalError> {
        match &self.source {
            LayerSource::Model(r) => {
                let options = brdf::EvalOptions {
                    components: r.components,
                    cosine_weighted: false,
                    precision: brdf::Precision::Reference,
                };
                let mut out = vec![0.0f64; 3 * directions.len()];
                brdf::evaluate_into(r.brdf.as_ref(), directions, &options, &mut out, cancel)?;
                Ok(out)
            }
            LayerSource::Measured {
                material,
                interpolation,
            } => {
                let mut out = vec![0.0f64; 3 * directions.len()];
                let mut unmeasured = Vec::new();
                material.evaluate(directions, *interpolation, false, &mut out, &mut unmeasured);
                for i in unmeasured {
                    out[3 * i..3 * i + 3].fill(f64::NAN);
                }
                Ok(out)
            }
        }
    }

    /// The model's components drawn, when not all of them.
    pub fn components_text(&self) -> Option<String> {
        match &self.source {
            LayerSource::Model(r) => {
                let all = r.model.info().all_components();
                (r.components != all).then(|| {
                    r.components
                        .list()
                        .iter()
                        .map(|c| c.name())
                        .collect::<Vec<_>>()
                        .join(" + ")
                })
            }
            LayerSource::Measured { .. } => None,
        }
    }
}

/// Which grid a slice is cut from, with the two drawn axes (positions 0..3 in the grid's
/// axis order) and the fixed one.
pub struct SliceJob {
    pub kind: &'static str,
    /// The grid's axis names, in its order.
    pub names: [&'static str; 3],
    pub axes: [Vec<f64>; 3],
    pub x: usize,
    pub y: usize,
    pub fixed: usize,
}

/// What a validated request draws.
pub enum ViewJob {
    Lobe {
        theta_i: Vec<f64>,
        polar: bool,
        panels: bool,
    },
    Slice(SliceJob),
    Lut(Box<LutJob>),
}

/// A validated `/v1/plot` request, ready to render.
pub struct PlotJob {
    pub view: ViewJob,
    pub layers: Vec<Layer>,
    pub scale: Scale,
    pub range: Option<[f64; 2]>,
    pub size: (u32, u32),
    pub channel: Channel,
}

/// Prefixes every error pointer (`/model` of a layer becomes `/layers/2/model`).
fn rebase(prefix: &str, errors: Vec<FieldError>, into: &mut Vec<FieldError>) {
    into.extend(
        errors
            .into_iter()
            .map(|e| FieldError::new(format!("{prefix}{}", e.pointer), e.detail)),
    );
}

fn layer(
    prefix: &str,
    model: &str,
    params: &BTreeMap<String, ParamInput>,
    components: Option<&[String]>,
    label: Option<&str>,
    material: Option<&Arc<MeasuredMaterial>>,
    errors: &mut Vec<FieldError>,
) -> Option<Layer> {
    if model == MEASURED {
        return measured_layer(prefix, params, components, label, material, errors);
    }
    let mut own = Vec::new();
    let resolved = resolve_model(model, params, components, &mut own);
    rebase(prefix, own, errors);
    let resolved = resolved?;
    let name = resolved.model.info().name;
    let params_text = text::param_list(resolved.params.iter());
    let label = match label {
        Some(l) => l.to_string(),
        None => {
            // The parameters the request gave, in the catalogue's order (they set this layer
            // apart from another of the same model); the title lists all of them.
            let given: Vec<(&str, &brdf::ParamValue)> = resolved
                .params
                .iter()
                .filter(|(k, _)| params.contains_key(*k))
                .collect();
            if given.is_empty() {
                name.to_string()
            } else {
                format!("{name} ({})", text::param_list(given))
            }
        }
    };
    Some(Layer {
        source: LayerSource::Model(resolved),
        name,
        label,
        params_text,
    })
}

/// The layer of the uploaded material.
fn measured_layer(
    prefix: &str,
    params: &BTreeMap<String, ParamInput>,
    components: Option<&[String]>,
    label: Option<&str>,
    material: Option<&Arc<MeasuredMaterial>>,
    errors: &mut Vec<FieldError>,
) -> Option<Layer> {
    // With refused params the whole request is refused; the layer is still built so that
    // the other checks run.
    let interpolation = measured_options(prefix, params, components.is_some(), errors);
    let Some(material) = material else {
        errors.push(FieldError::new(format!("{prefix}/model"), NEEDS_MATERIAL));
        return None;
    };
    let how = interpolation.name();
    Some(Layer {
        source: LayerSource::Measured {
            material: Arc::clone(material),
            interpolation,
        },
        name: MEASURED,
        label: label.map_or_else(|| format!("measured ({how})"), str::to_string),
        params_text: format!("interpolation = {how}"),
    })
}

fn axis_values(a: &Axis) -> Vec<f64> {
    (0..a.len() as usize).map(|i| a.at(i)).collect()
}

impl PlotRequest {
    fn theta_i_or_default(&self) -> Vec<f64> {
        self.theta_i.clone().unwrap_or_else(|| {
            vec![
                0.0,
                std::f64::consts::FRAC_PI_6,
                std::f64::consts::FRAC_PI_3,
            ]
        })
    }

    fn layer_count(&self) -> usize {
        match &self.layers {
            Some(l) => l.len(),
            None => 1,
        }
    }

    fn layers(
        &self,
        material: Option<&Arc<MeasuredMaterial>>,
        errors: &mut Vec<FieldError>,
    ) -> Vec<Layer> {
        match (&self.model, &self.layers) {
            (Some(_), Some(_)) => {
                errors.push(FieldError::new(
                    "/layers",
                    "give either `model` (with `params`, `components`) or `layers`, not both",
                ));
                Vec::new()
            }
            (None, None) => {
                errors.push(FieldError::new("/model", "required (or give `layers`)"));
                Vec::new()
            }
            (Some(model), None) => layer(
                "",
                model,
                &self.params,
                self.components.as_deref(),
                None,
                material,
                errors,
            )
            .into_iter()
            .collect(),
            (None, Some(list)) => {
                if !self.params.is_empty() {
                    errors.push(FieldError::new("/params", "only with `model`"));
                }
                if self.components.is_some() {
                    errors.push(FieldError::new("/components", "only with `model`"));
                }
                if list.is_empty() {
                    errors.push(FieldError::new("/layers", "must not be empty"));
                }
                if list.len() > MAX_LAYERS {
                    errors.push(FieldError::new(
                        "/layers",
                        format!("at most {MAX_LAYERS} layers"),
                    ));
                    return Vec::new();
                }
                list.iter()
                    .enumerate()
                    .filter_map(|(i, l)| {
                        layer(
                            &format!("/layers/{i}"),
                            &l.model,
                            &l.params,
                            l.components.as_deref(),
                            l.label.as_deref(),
                            material,
                            errors,
                        )
                    })
                    .collect()
            }
        }
    }

    /// Validates everything; all errors are reported, each with its JSON pointer.
    pub fn validate(&self) -> Result<PlotJob, Vec<FieldError>> {
        self.validate_with(None)
    }

    /// Whether a layer is the measured material (which comes as an upload).
    pub fn wants_material(&self) -> bool {
        self.model.as_deref() == Some(MEASURED)
            || self.layers.iter().flatten().any(|l| l.model == MEASURED)
    }

    /// [`PlotRequest::validate`] with the uploaded material that `measured` layers draw.
    pub fn validate_with(
        &self,
        material: Option<Arc<MeasuredMaterial>>,
    ) -> Result<PlotJob, Vec<FieldError>> {
        let material = material.as_ref();
        let mut errors = Vec::new();
        let only = |field: &str, present: bool, views: &str, errors: &mut Vec<FieldError>| {
            if present {
                errors.push(FieldError::new(
                    format!("/{field}"),
                    format!("only for view {views}"),
                ));
            }
        };
        let size = self.size.map_or((0, 0), |s| (s[0], s[1]));
        if let Some(s) = self.size {
            for (i, side) in s.iter().enumerate() {
                if !(MIN_SIDE..=MAX_SIDE).contains(side) {
                    errors.push(FieldError::new(
                        format!("/size/{i}"),
                        format!("must be an integer in [{MIN_SIDE}, {MAX_SIDE}]"),
                    ));
                }
            }
        }
        if let Some([lo, hi]) = self.range {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                errors.push(FieldError::new(
                    "/range",
                    "must be two finite numbers [lo, hi] with lo < hi",
                ));
            } else if self.scale == Scale::Log && lo <= 0.0 {
                errors.push(FieldError::new("/range/0", "a `log` scale needs lo > 0"));
            } else if self.view == View::Lobe
                && self.scale == Scale::Linear
                && !matches!(self.axes, Some(AxesInput::Lobe(LobeAxes::Cartesian)))
                && lo != 0.0
            {
                errors.push(FieldError::new(
                    "/range/0",
                    "a linear polar lobe starts at radius 0: lo must be 0",
                ));
            }
        }
        let view = match self.view {
            View::Lobe => {
                only(
                    "directions",
                    self.directions.is_some(),
                    "`slice`",
                    &mut errors,
                );
                only("lut", self.lut.is_some(), "`lut`", &mut errors);
                let theta_i = self.theta_i_or_default();
                if theta_i.is_empty() {
                    errors.push(FieldError::new("/theta_i", "must not be empty"));
                }
                if theta_i.len() > MAX_THETA_I {
                    errors.push(FieldError::new(
                        "/theta_i",
                        format!("at most {MAX_THETA_I} angles"),
                    ));
                }
                for (i, t) in theta_i.iter().enumerate() {
                    if !(t.is_finite() && (0.0..=std::f64::consts::FRAC_PI_2).contains(t)) {
                        errors.push(FieldError::new(
                            format!("/theta_i/{i}"),
                            "must be an angle in [0, π/2] (radians)",
                        ));
                    }
                }
                let polar = match &self.axes {
                    None | Some(AxesInput::Lobe(LobeAxes::Polar)) => true,
                    Some(AxesInput::Lobe(LobeAxes::Cartesian)) => false,
                    Some(AxesInput::Slice(_)) => {
                        errors.push(FieldError::new(
                            "/axes",
                            "the lobe view takes `polar` or `cartesian`",
                        ));
                        true
                    }
                };
                Some(ViewJob::Lobe {
                    theta_i,
                    polar,
                    panels: self.arrange == Arrange::Panels,
                })
            }
            View::Slice => {
                only("theta_i", self.theta_i.is_some(), "`lobe`", &mut errors);
                only("lut", self.lut.is_some(), "`lut`", &mut errors);
                self.slice(&mut errors).map(ViewJob::Slice)
            }
            View::Lut => {
                only("theta_i", self.theta_i.is_some(), "`lobe`", &mut errors);
                if self.channel.is_some() {
                    errors.push(FieldError::new(
                        "/channel",
                        "the lut view takes its colour channel from `lut.channel`",
                    ));
                }
                only(
                    "directions",
                    self.directions.is_some(),
                    "`slice`",
                    &mut errors,
                );
                only(
                    "axes",
                    self.axes.is_some(),
                    "`lobe` and `slice`",
                    &mut errors,
                );
                for (field, present) in [
                    ("model", self.model.is_some()),
                    ("layers", self.layers.is_some()),
                    ("params", !self.params.is_empty()),
                    ("components", self.components.is_some()),
                ] {
                    if present {
                        errors.push(FieldError::new(
                            format!("/{field}"),
                            "the lut view takes its model from `lut`",
                        ));
                    }
                }
                match &self.lut {
                    None => {
                        errors.push(FieldError::new("/lut", "required for view `lut`"));
                        None
                    }
                    Some(lut) => match lut.validate() {
                        Ok(job) => Some(ViewJob::Lut(Box::new(job))),
                        Err(es) => {
                            rebase("/lut", es, &mut errors);
                            None
                        }
                    },
                }
            }
        };
        if self.arrange != Arrange::Overlay && self.view != View::Lobe {
            errors.push(FieldError::new("/arrange", "only for view `lobe`"));
        }
        let layers = if self.view == View::Lut {
            Vec::new()
        } else {
            self.layers(material, &mut errors)
        };
        let (Some(view), true) = (view, errors.is_empty()) else {
            return Err(errors);
        };
        let size = if size.0 > 0 {
            let (cols, rows) = crate::layout::grid(panel_count(&view, layers.len()));
            let bar = if has_colour_bar(&view) { COLOUR_BAR } else { 0 };
            let need = (MIN_PANEL[0] * cols as u64 + bar, MIN_PANEL[1] * rows as u64);
            if size.0 < need.0 || size.1 < need.1 {
                return Err(vec![FieldError::new(
                    "/size",
                    format!(
                        "{cols} × {rows} panels{} need at least {} × {} pixels",
                        if bar > 0 { " and a colour bar" } else { "" },
                        need.0,
                        need.1
                    ),
                )]);
            }
            (size.0 as u32, size.1 as u32)
        } else {
            default_size(&view, layers.len())
        };
        Ok(PlotJob {
            view,
            layers,
            scale: self.scale,
            range: self.range,
            size,
            channel: self.channel.unwrap_or_default(),
        })
    }

    fn slice(&self, errors: &mut Vec<FieldError>) -> Option<SliceJob> {
        let (kind, names, axes): (&'static str, [&'static str; 3], [&Axis; 3]) =
            match &self.directions {
                None => {
                    errors.push(FieldError::new(
                        "/directions",
                        "required for view `slice`: an `isotropic_grid` or `rusinkiewicz` grid",
                    ));
                    return None;
                }
                Some(DirectionsInput::IsotropicGrid(IsotropicGridInput {
                    theta_i,
                    theta_o,
                    phi_d,
                })) => (
                    "isotropic_grid",
                    ["theta_i", "theta_o", "phi_d"],
                    [theta_i, theta_o, phi_d],
                ),
                Some(DirectionsInput::Rusinkiewicz(RusinkiewiczInput {
                    theta_h,
                    theta_d,
                    phi_d,
                })) => (
                    "rusinkiewicz",
                    ["theta_h", "theta_d", "phi_d"],
                    [theta_h, theta_d, phi_d],
                ),
                Some(other) => {
                    errors.push(FieldError::new(
                        format!("/directions/{}", other.kind()),
                        "the slice view takes an `isotropic_grid` or `rusinkiewicz` grid",
                    ));
                    return None;
                }
            };
        let before = errors.len();
        for (name, axis) in names.iter().zip(axes) {
            axis.validate(&format!("/directions/{kind}/{name}"), errors);
            if axis.len() > MAX_CELLS_PER_AXIS {
                errors.push(FieldError::new(
                    format!("/directions/{kind}/{name}"),
                    format!("at most {MAX_CELLS_PER_AXIS} values per axis in a picture"),
                ));
            }
        }
        let (x, y) = match &self.axes {
            Some(AxesInput::Slice([a, b])) => {
                let find = |n: &str, i: usize, errors: &mut Vec<FieldError>| {
                    let pos = names.iter().position(|k| *k == n);
                    if pos.is_none() {
                        errors.push(FieldError::new(
                            format!("/axes/{i}"),
                            format!("`{n}` is not an axis of {kind}: {}", names.join(", ")),
                        ));
                    }
                    pos
                };
                let (x, y) = (find(a, 0, errors), find(b, 1, errors));
                if x.is_some() && x == y {
                    errors.push(FieldError::new("/axes/1", "must differ from axes/0"));
                }
                (x.unwrap_or(0), y.unwrap_or(1))
            }
            Some(AxesInput::Lobe(_)) => {
                errors.push(FieldError::new(
                    "/axes",
                    format!(
                        "the slice view takes two of the grid's axes, e.g. [\"{}\", \"{}\"]",
                        names[1], names[0]
                    ),
                ));
                (0, 1)
            }
            // The default: the two axes a person reads such a table by.
            None => match kind {
                "isotropic_grid" => (1, 0),
                _ => (0, 1),
            },
        };
        if errors.len() > before {
            return None;
        }
        let fixed = 3 - x - y;
        Some(SliceJob {
            kind,
            names,
            axes: axes.map(axis_values),
            x,
            y,
            fixed,
        })
    }

    /// An upper bound of the BRDF evaluations (or LUT integrand evaluations) the picture
    /// costs, for the server's work limit (before validation; counts the request as given).
    pub fn max_work(&self) -> u64 {
        let layers = self.layer_count().max(1) as u64;
        match self.view {
            View::Lobe => {
                let angles = self.theta_i.as_ref().map_or(3, |t| t.len().max(1)) as u64;
                layers
                    .saturating_mul(angles)
                    .saturating_mul(LOBE_SAMPLES as u64)
            }
            View::Slice => {
                let cells = match &self.directions {
                    Some(DirectionsInput::IsotropicGrid(g)) => {
                        drawn_cells(&[&g.theta_i, &g.theta_o, &g.phi_d])
                    }
                    Some(DirectionsInput::Rusinkiewicz(g)) => {
                        drawn_cells(&[&g.theta_h, &g.theta_d, &g.phi_d])
                    }
                    Some(other) => other.count(),
                    None => 0,
                };
                layers.saturating_mul(cells)
            }
            View::Lut => self.lut.as_ref().map_or(0, |l| l.max_work()),
        }
    }
}

/// The cells of the two drawn axes (the product of the two largest, when the axes named are
/// not yet known to be valid).
fn drawn_cells(axes: &[&Axis; 3]) -> u64 {
    let mut n: Vec<u64> = axes.iter().map(|a| a.len()).collect();
    n.sort_unstable();
    n[1].saturating_mul(n[2])
}

/// The smallest panel, in pixels, that leaves room for its axes and captions.
pub const MIN_PANEL: [u64; 2] = [240, 240];
/// The width of a heat map's colour bar, in pixels.
pub const COLOUR_BAR: u64 = 110;

fn has_colour_bar(view: &ViewJob) -> bool {
    match view {
        ViewJob::Lobe { .. } => false,
        ViewJob::Slice(_) => true,
        ViewJob::Lut(job) => job.kind != LutKind::AlbedoAverage,
    }
}

/// How many panels the picture is split into.
fn panel_count(view: &ViewJob, layers: usize) -> usize {
    match view {
        ViewJob::Lobe { panels: true, .. } | ViewJob::Slice(_) => layers,
        ViewJob::Lobe { .. } => 1,
        ViewJob::Lut(job) => match job.kind {
            LutKind::AlbedoAverage => 1,
            _ => job.channel_names().len(),
        },
    }
}

fn default_size(view: &ViewJob, layers: usize) -> (u32, u32) {
    match view {
        ViewJob::Lobe { panels: true, .. } if layers > 1 => {
            let (cols, rows) = crate::layout::grid(layers);
            (420 * cols as u32, 400 * rows as u32 + 40)
        }
        ViewJob::Lobe { .. } => (900, 620),
        ViewJob::Slice(_) => {
            let (cols, rows) = crate::layout::grid(layers);
            (520 * cols as u32 + 80, 460 * rows as u32 + 40)
        }
        ViewJob::Lut(job) => match job.kind {
            LutKind::AlbedoAverage => (800, 520),
            _ => {
                let channels = job.channel_names().len() as u32;
                (440 * channels + 90, 520)
            }
        },
    }
}
