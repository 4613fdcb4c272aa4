//! The core's refusal of `precision: "fast"` for a model without a fast path. Every registered
//! model has one, so the refusal is exercised with a test double: a constant BRDF whose
//! `Brdf::fast` is the trait's default, `None`.

use brdf::{
    evaluate_into, Brdf, Component, Components, Directions, EvalError, EvalOptions, Model,
    ModelInfo, ParamError, Params, Precision,
};
use glam::DVec3;
use std::sync::atomic::AtomicBool;

/// f = 0.25/sr in every channel, reference path only.
struct ConstantModel;
struct Constant;

static INFO: ModelInfo = ModelInfo {
    name: "test_constant",
    title: "constant BRDF without a fast path (test double)",
    citation: "none",
    components: &[Component::Diffuse],
    isotropic: true,
    reciprocal: true,
    parameters: &[],
};

impl Model for ConstantModel {
    fn info(&self) -> &'static ModelInfo {
        &INFO
    }
    fn prepare(&self, _params: &Params) -> Result<Box<dyn Brdf>, ParamError> {
        Ok(Box::new(Constant))
    }
}

impl Brdf for Constant {
    fn eval(&self, _wi: DVec3, _wo: DVec3, _components: Components) -> [f64; 3] {
        [0.25; 3]
    }
    fn reciprocal(&self) -> bool {
        true
    }
}

fn pairs() -> Directions {
    Directions::Pairs {
        wi: vec![DVec3::new(0.0, 0.0, 1.0), DVec3::new(0.6, 0.0, 0.8)],
        wo: vec![DVec3::new(0.0, 0.6, 0.8), DVec3::new(0.0, 0.0, 1.0)],
    }
}

fn options(precision: Precision) -> EvalOptions {
    EvalOptions {
        components: Components::of(&[Component::Diffuse]),
        cosine_weighted: false,
        precision,
    }
}

#[test]
fn fast_is_refused_for_a_model_without_a_fast_path() {
    let brdf = brdf::prepare(&ConstantModel, std::iter::empty()).expect("no parameters");
    assert!(brdf.fast().is_none());
    let dirs = pairs();
    let never = AtomicBool::new(false);
    // Reference: answered (the double's constant, exactly).
    let mut out = vec![0.0f64; 3 * dirs.len()];
    evaluate_into(
        brdf.as_ref(),
        &dirs,
        &options(Precision::Reference),
        &mut out,
        &never,
    )
    .expect("reference is available");
    assert_eq!(out, vec![0.25; 6]);
    // Fast: refused with its own error, in both output element types, before anything is
    // written.
    let mut out = vec![-1.0f64; 3 * dirs.len()];
    let err = evaluate_into(
        brdf.as_ref(),
        &dirs,
        &options(Precision::Fast),
        &mut out,
        &never,
    )
    .expect_err("no fast path");
    assert!(matches!(err, EvalError::FastUnsupported), "{err:?}");
    assert_eq!(
        err.to_string(),
        "precision \"fast\" is not available for this model"
    );
    assert_eq!(out, vec![-1.0; 6]);
    let mut out32 = vec![-1.0f32; 3 * dirs.len()];
    let err = evaluate_into(
        brdf.as_ref(),
        &dirs,
        &options(Precision::Fast),
        &mut out32,
        &never,
    )
    .expect_err("no fast path");
    assert!(matches!(err, EvalError::FastUnsupported), "{err:?}");
}
