//! `plot`: pictures of BRDFs for `POST /v1/plot` (`docs/api.md`), as SVG or PNG. A plain library:
//! no async, no HTTP.
//!
//! ```no_run
//! use std::sync::atomic::AtomicBool;
//! let request: plot::PlotRequest = serde_json::from_str(
//!     r#"{"view": "lobe", "model": "cook_torrance", "params": {"roughness": 0.2},
//!         "theta_i": [0.0, 0.785], "scale": "log"}"#,
//! ).unwrap();
//! let job = request.validate().map_err(|errors| errors.len()).unwrap();
//! let svg = job.render(plot::ImageFormat::Svg, &AtomicBool::new(false)).unwrap();
//! ```
//!
//! Views: [`View::Lobe`] (f in the plane of incidence, polar or Cartesian, linear or log),
//! [`View::Slice`] (a heat map of an `isotropic_grid` or `rusinkiewicz` slice) and
//! [`View::Lut`] (a `/v1/lut` table as images). Several models are drawn together with
//! `layers`. Text is measured with an embedded DejaVu Sans, PNG text is rasterised from it,
//! and nothing reads the clock, the environment or the machine's fonts: the same request gives
//! the same bytes everywhere.

mod heat;
mod layout;
pub mod lobe;
mod lut_view;
mod render;
pub mod request;
mod slice;
pub mod text;

pub use layout::{FRAME, PALETTE};
pub use render::ImageFormat;
pub use request::{
    Arrange, AxesInput, Channel, Layer, LayerInput, LayerSource, LobeAxes, PlotJob, PlotRequest,
    Scale, View, ViewJob,
};

use std::sync::atomic::AtomicBool;

/// Why a validated picture could not be drawn.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PlotError {
    /// The caller's cancel flag was raised.
    Cancelled,
    /// The evaluation driver refused (cancellation inside a table counts as `Cancelled`).
    Eval(brdf::EvalError),
    /// The LUT computation failed.
    Lut(String),
    /// The drawing library failed (a defect, not a client error).
    Draw(String),
}

impl std::fmt::Display for PlotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PlotError::Cancelled => write!(f, "plot cancelled"),
            PlotError::Eval(e) => write!(f, "{e}"),
            PlotError::Lut(e) => write!(f, "{e}"),
            PlotError::Draw(e) => write!(f, "drawing failed: {e}"),
        }
    }
}

impl std::error::Error for PlotError {}

impl PlotJob {
    /// Evaluates what the picture shows and draws it; `cancel` is polled between curves,
    /// evaluation chunks and LUT rows.
    pub fn render(&self, format: ImageFormat, cancel: &AtomicBool) -> Result<Vec<u8>, PlotError> {
        match &self.view {
            ViewJob::Lobe {
                theta_i,
                polar,
                panels,
            } => {
                let curves = lobe::sample(self, theta_i, cancel)?;
                let picture = lobe::LobePicture {
                    job: self,
                    theta_i,
                    polar: *polar,
                    panels: *panels,
                    curves,
                };
                render::render(&picture, self.size, format)
            }
            ViewJob::Slice(slice) => {
                let data = slice::sample(self, slice, cancel).map_err(|e| match e {
                    PlotError::Eval(brdf::EvalError::Cancelled) => PlotError::Cancelled,
                    other => other,
                })?;
                let picture = slice::SlicePicture {
                    job: self,
                    slice,
                    data,
                };
                render::render(&picture, self.size, format)
            }
            ViewJob::Lut(job) => {
                let table = job.run(cancel).map_err(|e| match e {
                    brdf::lut::LutError::Cancelled => PlotError::Cancelled,
                    other => PlotError::Lut(other.to_string()),
                })?;
                let picture = lut_view::LutPicture {
                    job,
                    table,
                    scale: self.scale,
                    range: self.range,
                };
                render::render(&picture, self.size, format)
            }
        }
    }
}
