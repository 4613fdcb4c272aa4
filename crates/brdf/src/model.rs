//! The one trait every model implements, and the description each model publishes.

use crate::geometry::merl::RunPairs;
use crate::params::{ParamError, ParamSpec, Params};
use crate::quadrature::Lobe;
use glam::DVec3;
use serde::Serialize;

/// A term of a BRDF that a request can ask for on its own.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Component {
    Diffuse,
    Specular,
    Retro,
}

impl Component {
    pub const ALL: [Component; 3] = [Component::Diffuse, Component::Specular, Component::Retro];

    pub fn name(self) -> &'static str {
        match self {
            Component::Diffuse => "diffuse",
            Component::Specular => "specular",
            Component::Retro => "retro",
        }
    }

    pub fn from_name(name: &str) -> Option<Component> {
        Component::ALL.into_iter().find(|c| c.name() == name)
    }

    const fn bit(self) -> u8 {
        match self {
            Component::Diffuse => 1,
            Component::Specular => 2,
            Component::Retro => 4,
        }
    }
}

/// A set of components (a bit set, cheap to copy into inner loops).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Components(u8);

impl Components {
    pub const NONE: Components = Components(0);

    pub fn of(list: &[Component]) -> Components {
        Components(list.iter().fold(0, |m, c| m | c.bit()))
    }

    pub fn has(self, c: Component) -> bool {
        self.0 & c.bit() != 0
    }

    pub fn with(self, c: Component) -> Components {
        Components(self.0 | c.bit())
    }

    pub fn without(self, c: Component) -> Components {
        Components(self.0 & !c.bit())
    }

    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The members, in the order diffuse, specular, retro.
    pub fn list(self) -> Vec<Component> {
        self.iter().collect()
    }

    /// The components in the set, in [`Component::ALL`]'s order.
    pub fn iter(self) -> impl Iterator<Item = Component> {
        Component::ALL.into_iter().filter(move |c| self.has(*c))
    }
}

/// What a model says about itself; the server publishes it as it is.
#[derive(Clone, Debug, Serialize)]
pub struct ModelInfo {
    pub name: &'static str,
    pub title: &'static str,
    pub citation: &'static str,
    pub components: &'static [Component],
    pub isotropic: bool,
    /// True when every variant is reciprocal; a prepared instance says so per variant.
    pub reciprocal: bool,
    pub parameters: &'static [ParamSpec],
}

impl ModelInfo {
    pub fn all_components(&self) -> Components {
        Components::of(self.components)
    }
}

/// What a model declares about its lookup tables (`docs/formats.md` §3), kept beside the
/// model so that the table code names no model.
#[derive(Clone, Copy, Debug)]
pub struct LutSupport {
    /// The parameter the roughness axis sweeps by default.
    pub roughness: &'static str,
    /// Its default [lo, hi].
    pub range: [f64; 2],
    /// Its default mapping r ∈ [0, 1] → p.
    pub mapping: crate::mapping::Mapping,
    /// The specular component with its Fresnel factor replaced by 1, at validated `params`
    /// (the model builds it from its own pieces). Only its specular component is integrated.
    pub unit_fresnel_specular: fn(&Params) -> Result<Box<dyn Brdf>, ParamError>,
}

/// A model: a description and a factory for per-request evaluators.
pub trait Model: Send + Sync {
    fn info(&self) -> &'static ModelInfo;

    /// Does the per-request work once (normalisations, tables, Fresnel indices) and returns
    /// an evaluator. `params` has been validated against `info().parameters`; a model may
    /// still refuse combinations that its catalogue cannot express.
    fn prepare(&self, params: &Params) -> Result<Box<dyn Brdf>, ParamError>;

    /// What one reference evaluation of this model at `params` costs, in units of one
    /// reference evaluation of `cook_torrance` at its defaults (Beckmann, V-cavity, dielectric
    /// Fresnel; about 90 ns here), on the scalar path that albedo and LUT quadrature use, with
    /// the integrator's own work per node: `cargo run --release -p brdf --example eval_cost`.
    /// The default, 1, covers every model measured at or below the unit. Work limits weight
    /// evaluation counts by it (`LutJob::max_cost`, `AlbedoJob::max_cost`).
    fn evaluation_cost(&self, params: &Params) -> f64 {
        let _ = params;
        1.0
    }

    /// The model's lookup-table declaration; `None` (the default) when no LUT is made of it.
    fn lut_support(&self) -> Option<LutSupport> {
        None
    }
}

/// A prepared BRDF: pure functions of the direction pair, shared across threads.
///
/// Callers do not use this trait directly; they go through [`crate::evaluate`], which applies
/// the horizon rule and the cosine floor (`docs/models/README.md` §3) before calling it, so that
/// every direction a model sees has `z >= COS_MIN` and is unit length up to that floor.
pub trait Brdf: Send + Sync {
    /// f(wi, wo) per channel (r, g, b) in 1/sr, summed over the requested components.
    fn eval(&self, wi: DVec3, wo: DVec3, components: Components) -> [f64; 3];

    /// Batch form. Models may override it with a vectorised loop; the result must equal
    /// calling [`Brdf::eval`] pair by pair.
    fn eval_batch(&self, wi: &[DVec3], wo: &[DVec3], components: Components, out: &mut [[f64; 3]]) {
        for ((a, b), o) in wi.iter().zip(wo).zip(out.iter_mut()) {
            *o = self.eval(*a, *b, components);
        }
    }

    /// [`Self::eval_batch`] where only `channel` of each row need be right: a LUT integrates
    /// one channel at a time. Models whose channels cost apart (per-channel distributions)
    /// compute that one alone, bit for bit as in all three; the default computes all three.
    fn eval_batch_channel(
        &self,
        wi: &[DVec3],
        wo: &[DVec3],
        components: Components,
        channel: usize,
        out: &mut [[f64; 3]],
    ) {
        let _ = channel;
        self.eval_batch(wi, wo, components, out);
    }

    /// Whether this parameter set is reciprocal (`phong` original and `guo_retro` are not).
    fn reciprocal(&self) -> bool;

    /// The `fast` path (f32 arithmetic), if this model has one. Directions are given in f64
    /// so that sharp lobes can form their sums and differences before rounding.
    fn fast(&self) -> Option<&dyn FastBrdf> {
        None
    }

    /// Where `component`'s lobe lies for `channel` (0, 1, 2), so that albedo and LUT
    /// quadrature place their nodes there (`docs/formats.md` §4). Each requested component
    /// is integrated alone with the rule its lobe asks for. The default, a smooth lobe, is
    /// right for diffuse terms; models with sharp lobes override it.
    fn integration_lobe(&self, component: Component, channel: usize) -> Lobe<'_> {
        let _ = (component, channel);
        Lobe::Diffuse
    }
}

/// The f32 evaluation path of a model (`precision: "fast"`).
pub trait FastBrdf: Send + Sync {
    fn eval_batch_f32(
        &self,
        wi: &[DVec3],
        wo: &[DVec3],
        components: Components,
        out: &mut [[f32; 3]],
    );

    /// [`Self::eval_batch_f32`] where only `channel` of each row need be right: a LUT
    /// integrates one channel at a time. Models whose channels cost apart (per-channel
    /// distributions) compute that one alone; the default computes all three.
    fn eval_batch_f32_channel(
        &self,
        wi: &[DVec3],
        wo: &[DVec3],
        components: Components,
        channel: usize,
        out: &mut [[f32; 3]],
    ) {
        let _ = channel;
        self.eval_batch_f32(wi, wo, components, out);
    }

    /// Whether [`Self::eval_run_f32`] is implemented.
    fn takes_runs(&self) -> bool {
        false
    }

    /// Whether [`Self::eval_run_f32`] reads the runs' sin² arrays
    /// ([`RunPairs`]`::wi_r2`, `wo_r2`); the driver fills them only then.
    fn run_reads_sin2(&self) -> bool {
        true
    }

    /// [`Self::eval_batch_f32`] of one run of the MERL layout (`out.len()` pairs that share θh
    /// and θd, [`crate::geometry::merl::RunPairs`]): the MERL driver hands its runs over this
    /// way, without packing vectors, and a model computes what depends on θh and θd alone
    /// once per run. Held to the same `fast` contract against the reference as the vector
    /// path, not to its bits. A kernel without it ([`Self::takes_runs`] false) writes nothing.
    fn eval_run_f32(&self, run: RunPairs<'_>, components: Components, out: &mut [[f32; 3]]) {
        let _ = (run, components, out);
    }

    /// Builds what this request's f32 path tabulates, on the thread pool, before a parallel
    /// evaluation starts (a model whose tables cost milliseconds would otherwise build them
    /// in the first chunk while the other threads wait). By default nothing.
    fn warm_up(&self) {}
}
