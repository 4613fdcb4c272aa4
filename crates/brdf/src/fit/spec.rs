//! What the fitter frees in each model: the continuous parameters, how each is kept inside its
//! documented range (a bijection from the real line onto the range), which lobe-width values
//! the multi-start tries, and which parameters are held unless the request frees them.

/// How an unbounded optimiser variable u maps onto a range [lo, hi].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Map {
    /// x = lo + (hi − lo)(1 + sin u)/2: reaches both ends (a true 0 is representable).
    Linear,
    /// ln x mapped as `Linear` onto [ln lo, ln hi]: for parameters that span decades.
    Log,
}

/// A continuous parameter the fitter can free.
#[derive(Clone, Copy, Debug)]
pub struct FreeParam {
    pub name: &'static str,
    pub map: Map,
    /// The fitting range: the catalogue's, or inside it where a log map needs lo > 0.
    pub lo: f64,
    pub hi: f64,
    /// `None`: fitted by default. `Some(reason)`: held at its start value unless the request
    /// lists it in `free`; the answer reports the reason.
    pub held: Option<&'static str>,
}

const fn lin(name: &'static str, lo: f64, hi: f64) -> FreeParam {
    FreeParam {
        name,
        map: Map::Linear,
        lo,
        hi,
        held: None,
    }
}

const fn log(name: &'static str, lo: f64, hi: f64) -> FreeParam {
    FreeParam {
        name,
        map: Map::Log,
        lo,
        hi,
        held: None,
    }
}

const fn held(p: FreeParam, reason: &'static str) -> FreeParam {
    FreeParam {
        held: Some(reason),
        ..p
    }
}

/// How one model is fitted.
#[derive(Clone, Copy, Debug)]
pub struct FitSpec {
    pub model: &'static str,
    pub params: &'static [FreeParam],
    /// (follower, leader): on isotropic data the follower is set equal to the leader unless
    /// the request frees both.
    pub isotropic_ties: &'static [(&'static str, &'static str)],
    /// The parameters the model is linear in (diffuse amplitude, specular amplitude): solved
    /// by weighted linear least squares at every start, so that starts differ only in shape.
    pub diffuse_amplitude: Option<&'static str>,
    pub specular_amplitude: Option<&'static str>,
    /// The lobe-width parameter and the values the multi-start tries.
    pub width: &'static str,
    pub width_starts: &'static [f64],
}

const G1_HELD: &str = "shape of the published fitted G1; held at its start (the model's \
                       default) because the measurement hardly constrains it; list it in `free` \
                       to fit it";

/// Every model that can be fitted.
pub static FIT_SPECS: &[FitSpec] = &[
    FitSpec {
        model: "lambert",
        params: &[lin("albedo", 0.0, 1.0)],
        isotropic_ties: &[],
        diffuse_amplitude: Some("albedo"),
        specular_amplitude: None,
        width: "",
        width_starts: &[],
    },
    FitSpec {
        model: "phong",
        params: &[
            lin("kd", 0.0, 1.0),
            lin("ks", 0.0, 1.0),
            log("exponent", 1e-2, 1e6),
        ],
        isotropic_ties: &[],
        diffuse_amplitude: Some("kd"),
        specular_amplitude: Some("ks"),
        width: "exponent",
        width_starts: &[10.0, 100.0, 1000.0],
    },
    FitSpec {
        model: "blinn_phong",
        params: &[
            lin("kd", 0.0, 1.0),
            lin("ks", 0.0, 1.0),
            log("exponent", 1e-2, 1e6),
        ],
        isotropic_ties: &[],
        diffuse_amplitude: Some("kd"),
        specular_amplitude: Some("ks"),
        width: "exponent",
        width_starts: &[10.0, 100.0, 1000.0],
    },
    FitSpec {
        model: "cook_torrance",
        params: &[
            lin("kd", 0.0, 1.0),
            lin("ks", 0.0, 4.0),
            log("roughness", 1e-4, 2.0),
            lin("f0", 0.0, 1.0),
        ],
        isotropic_ties: &[],
        diffuse_amplitude: Some("kd"),
        specular_amplitude: Some("ks"),
        width: "roughness",
        width_starts: &[0.05, 0.15, 0.4],
    },
    FitSpec {
        model: "ward",
        params: &[
            lin("kd", 0.0, 1.0),
            lin("ks", 0.0, 1.0),
            log("alpha_x", 1e-4, 1.0),
            log("alpha_y", 1e-4, 1.0),
        ],
        isotropic_ties: &[("alpha_y", "alpha_x")],
        diffuse_amplitude: Some("kd"),
        specular_amplitude: Some("ks"),
        width: "alpha_x",
        width_starts: &[0.05, 0.15, 0.4],
    },
    FitSpec {
        model: "ashikhmin_shirley",
        params: &[
            lin("rd", 0.0, 1.0),
            lin("rs", 0.0, 1.0),
            log("nu", 1e-2, 1e6),
            log("nv", 1e-2, 1e6),
        ],
        isotropic_ties: &[("nv", "nu")],
        diffuse_amplitude: None,
        specular_amplitude: None,
        width: "nu",
        width_starts: &[10.0, 100.0, 1000.0],
    },
    FitSpec {
        model: "bagher_sgd",
        params: &[
            lin("rho_d", 0.0, 1.0),
            lin("rho_s", 0.0, 10.0),
            log("alpha", 1e-6, 2.0),
            lin("p", 0.0, 1.99),
            lin("f0", 0.0, 10.0),
            lin("f1", -1.0, 10.0),
            held(log("lambda", 1e-6, 1e8), G1_HELD),
            held(log("c", 1e-300, 1e300), G1_HELD),
            held(log("k", 1e-3, 1e4), G1_HELD),
            held(
                lin(
                    "theta0",
                    -std::f64::consts::FRAC_PI_2,
                    std::f64::consts::FRAC_PI_2,
                ),
                G1_HELD,
            ),
        ],
        isotropic_ties: &[],
        diffuse_amplitude: Some("rho_d"),
        specular_amplitude: Some("rho_s"),
        width: "alpha",
        width_starts: &[0.005, 0.03, 0.15],
    },
    FitSpec {
        model: "low_smooth",
        params: &[
            lin("rho_d", 0.0, 1.0),
            log("a", 1e-6, 1e6),
            log("b", 1e-4, 1e8),
            log("c", 1e-3, 10.0),
            log("eta", 1.0, 100.0),
        ],
        isotropic_ties: &[],
        diffuse_amplitude: Some("rho_d"),
        specular_amplitude: Some("a"),
        width: "b",
        width_starts: &[100.0, 2000.0, 40000.0],
    },
    FitSpec {
        model: "low_microfacet",
        params: &[
            lin("rho_d", 0.0, 1.0),
            log("a", 1e-6, 1e6),
            log("b", 1e-4, 1e8),
            log("c", 1e-3, 10.0),
            log("eta", 1.0, 100.0),
        ],
        isotropic_ties: &[],
        diffuse_amplitude: Some("rho_d"),
        specular_amplitude: Some("a"),
        width: "b",
        width_starts: &[100.0, 2000.0, 40000.0],
    },
    FitSpec {
        model: "guo_retro",
        params: &[
            lin("kd", 0.0, 1.0),
            log("alpha", 1e-3, 1.0),
            lin("eta", 1.1, 3.0),
            lin("ks", 0.0, 1.0),
        ],
        isotropic_ties: &[],
        diffuse_amplitude: None,
        specular_amplitude: None,
        width: "alpha",
        width_starts: &[0.05, 0.15, 0.4],
    },
];

/// The fit specification of a model, if it can be fitted.
pub fn fit_spec(model: &str) -> Option<&'static FitSpec> {
    FIT_SPECS.iter().find(|s| s.model == model)
}
