//! `POST /v1/plot`: pictures of a BRDF (lobes, slices, lookup tables) as SVG or PNG. The
//! request, its validation and the drawing are the `plot` crate's; here are the work limit,
//! the memory budget and the slot.

use crate::answer::{ms_since, Encoded, METADATA_BYTES};
use crate::extract::{Endpoint, TableRequest, Upload};
use crate::format::Format;
use crate::pool::{self, Failure, Lane, Placement};
use crate::problem::{FieldError, Problem};
use crate::state::SharedState;
use axum::body::Bytes;
use axum::extract::State;
use brdf::measured::read_merl;
use plot::{ImageFormat, PlotError, PlotRequest};
use std::sync::Arc;
use std::time::Instant;

impl Endpoint for PlotRequest {
    const PATH: &'static str = "/v1/plot";
    const FORMATS: &'static [Format] = &[Format::Svg, Format::Png];
    /// A `measured` layer comes with its material as a `data` part.
    const UPLOADS: bool = true;
}

pub async fn plot(
    State(st): State<SharedState>,
    TableRequest {
        format, body, data, ..
    }: TableRequest<PlotRequest>,
) -> Result<Encoded, Problem> {
    // Evaluations (or LUT integrand evaluations) the picture costs, against the table limit.
    let work = body.max_work();
    let limit = st.config.max_table_work;
    if work > limit {
        let detail = format!(
            "this picture needs up to {work} evaluations, over the limit of {limit} per request (--max-table-work / REFLECTANCE_MAX_TABLE_WORK)"
        );
        return Err(Problem::new("work-limit", detail.clone())
            .with_errors(vec![FieldError::new("", detail)])
            .timed(0.0));
    }
    let memory =
        pool::reserve_memory(&st, picture_bytes(&body), "/size").map_err(|p| p.timed(0.0))?;
    // Without a material everything is validated at once; with one, after it is read (in
    // the job: a MERL file takes tens of milliseconds to decode).
    let pending = match (data, body.wants_material()) {
        (None, _) => Pending::Ready(body.validate().map_err(|e| Problem::from(e).timed(0.0))?),
        (Some(upload), true) => Pending::Material(Box::new(body), upload),
        (Some(_), false) => {
            return Err(Problem::field(
                "/layers",
                "a `data` part was sent: it is the material of a `\"model\": \"measured\"` layer, and no layer is measured",
            )
            .timed(0.0))
        }
    };
    let image = match format {
        Format::Png => ImageFormat::Png,
        _ => ImageFormat::Svg,
    };
    let started = Instant::now();
    let bytes = pool::run(
        &st,
        PlotRequest::PATH,
        Placement::Pool(Lane::Interactive),
        move |cancel| {
            let job = match pending {
                Pending::Ready(job) => job,
                Pending::Material(body, upload) => {
                    let material = read_merl(&upload.bytes)
                        .map_err(|e| Problem::field("/data", e.to_string()))?;
                    drop(upload);
                    body.validate_with(Some(Arc::new(material)))
                        .map_err(Problem::from)?
                }
            };
            job.render(image, cancel).map_err(|e| match e {
                PlotError::Cancelled => Failure::Cancelled,
                PlotError::Lut(m) => Failure::Problem(Problem::field("/lut", m)),
                other => Failure::Problem(Problem::internal(&format!("plot: {other}"))),
            })
        },
    )
    .await
    .map_err(|p| p.timed(ms_since(started)))?;
    let eval_ms = ms_since(started);
    Ok(Encoded {
        body: Bytes::from(bytes),
        content_type: format.media_type(),
        headers: Vec::new(),
        eval_ms,
        encode_ms: 0.0,
        values: 0,
    }
    .holding(memory))
}

/// A picture validated at once, or one that waits for its material to be read.
enum Pending {
    Ready(plot::PlotJob),
    Material(Box<PlotRequest>, Upload),
}

/// The most bytes drawing holds: the canvas (RGB) twice over, and the file.
fn picture_bytes(req: &PlotRequest) -> u64 {
    let [w, h] = req.size.unwrap_or([1200, 800]);
    let side = |n: u64| n.min(plot::request::MAX_SIDE);
    side(w) * side(h) * 3 * 3 + METADATA_BYTES
}
