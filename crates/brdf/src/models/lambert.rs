//! Lambertian diffuse reflection: f = ρ/π (J. H. Lambert, *Photometria*, 1760;
//! `docs/models/lambert.md`).

use crate::geometry::merl::RunPairs;
use crate::model::{Brdf, Component, Components, FastBrdf, Model, ModelInfo};
use crate::params::{ParamError, ParamSpec, Params};
use glam::DVec3;

pub struct Lambert;

static INFO: ModelInfo = ModelInfo {
    name: "lambert",
    title: "Lambertian diffuse reflection",
    citation: "J. H. Lambert, Photometria, 1760",
    components: &[Component::Diffuse],
    isotropic: true,
    reciprocal: true,
    parameters: &[ParamSpec::rgb(
        "albedo",
        0.5,
        0.0,
        1.0,
        "directional-hemispherical reflectance rho; f = rho/pi",
    )],
};

impl Model for Lambert {
    fn info(&self) -> &'static ModelInfo {
        &INFO
    }

    fn prepare(&self, params: &Params) -> Result<Box<dyn Brdf>, ParamError> {
        let value = super::lambertian(params.rgb("albedo"));
        Ok(Box::new(Prepared {
            value,
            value_f32: value.map(|v| v as f32),
        }))
    }
}

struct Prepared {
    value: [f64; 3],
    value_f32: [f32; 3],
}

impl Brdf for Prepared {
    fn eval(&self, _wi: DVec3, _wo: DVec3, components: Components) -> [f64; 3] {
        if components.has(Component::Diffuse) {
            self.value
        } else {
            [0.0; 3]
        }
    }

    fn reciprocal(&self) -> bool {
        true
    }

    fn fast(&self) -> Option<&dyn FastBrdf> {
        Some(self)
    }
}

impl Prepared {
    /// The constant row: no direction is read.
    fn fill(&self, components: Components, out: &mut [[f32; 3]]) {
        out.fill(super::fast_block::gated(
            components,
            Component::Diffuse,
            self.value_f32,
        ));
    }
}

impl FastBrdf for Prepared {
    fn eval_batch_f32(
        &self,
        _wi: &[DVec3],
        _wo: &[DVec3],
        components: Components,
        out: &mut [[f32; 3]],
    ) {
        self.fill(components, out);
    }

    fn takes_runs(&self) -> bool {
        true
    }

    /// A constant along every run: the cosines (validity, weighting) are all the driver needs.
    fn run_reads_sin2(&self) -> bool {
        false
    }

    fn eval_run_f32(&self, _run: RunPairs<'_>, components: Components, out: &mut [[f32; 3]]) {
        self.fill(components, out);
    }
}
