//! `POST /v1/fit`: which model reproduces a measured material, with which parameters, how
//! well and at what cost. The request, the measurements, the fits, the errors and the costs
//! are the core's (`brdf::fit`, `brdf::measured`); here are the transport (JSON with inline
//! data, or multipart with a MERL `.binary` or `.npy` part), the work limit and the slot.

use crate::answer::{ms_since, Encoded};
use crate::encode::{self, npy};
use crate::extract::{Endpoint, TableRequest, Upload};
use crate::format::Format;
use crate::pool::{self, Failure, Lane, Placement};
use crate::problem::{FieldError, Problem};
use crate::progress::Progress;
use crate::state::SharedState;
use axum::body::Bytes;
use axum::extract::State;
use axum::Extension;
use brdf::fit::{self, DataFormat, FitRequest};
use std::sync::atomic::Ordering;
use std::time::Instant;

impl Endpoint for FitRequest {
    const PATH: &'static str = "/v1/fit";
    const FORMATS: &'static [Format] = &[Format::Json];
    const UPLOADS: bool = true;
    const JSON_IS_UPLOAD: bool = true;
}

pub async fn fit(
    State(st): State<SharedState>,
    progress: Option<Extension<Progress>>,
    TableRequest { body, data, .. }: TableRequest<FitRequest>,
) -> Result<Encoded, Problem> {
    let Extension(progress) = progress.unwrap_or_default();
    let expects = body.expects_part();
    match (expects, &data) {
        (Some(_), None) => {
            return Err(Problem::field(
                "/data/format",
                "names a data part: send multipart/form-data with a `request` part (this JSON) and a `data` part (the file)",
            )
            .timed(0.0))
        }
        (None, Some(_)) => {
            return Err(Problem::field(
                "/data",
                "a `data` part was sent: say what it holds with \"format\": \"merl\" or \"npy\"",
            )
            .timed(0.0))
        }
        _ => {}
    }
    let limit = st.config.max_fit_work;
    let started = Instant::now();
    let encoded = pool::run(&st, FitRequest::PATH, Placement::Pool(Lane::Batch), move |cancel| {
        let upload = decode_upload(expects, data)?;
        let measured = body.measured_data(upload).map_err(Problem::from)?;
        let job = body.validate(measured).map_err(Problem::from)?;
        let work = job.estimated_work();
        if work > limit {
            let detail = format!(
                "these fits need about {work} model evaluations, over the limit of {limit} per request (--max-fit-work / REFLECTANCE_MAX_FIT_WORK); ask for less: a smaller `samples`, or fewer `models`"
            );
            return Err(Problem::new("work-limit", detail.clone())
                .with_errors(vec![FieldError::new("/samples", detail)])
                .into());
        }
        progress
            .total
            .store(usize::try_from(work).unwrap_or(usize::MAX), Ordering::Relaxed);
        let t0 = Instant::now();
        let answer = job
            .run(cancel, &progress.done)
            .map_err(|_: fit::FitError| Failure::Cancelled)?;
        let eval_ms = ms_since(t0);
        let t1 = Instant::now();
        let body = serde_json::to_vec(&answer).map_err(|e| encode::failed(&e.to_string()))?;
        Ok(Encoded {
            body: Bytes::from(body),
            content_type: Format::Json.media_type(),
            headers: Vec::new(),
            eval_ms,
            encode_ms: ms_since(t1),
            values: 0,
        })
    })
    .await
    .map_err(|p| p.timed(ms_since(started)))?;
    Ok(encoded)
}

/// The `data` part as the core takes it (parsed on the CPU pool: a MERL file is 35 MB).
fn decode_upload(
    expects: Option<DataFormat>,
    data: Option<Upload>,
) -> Result<Option<fit::Upload>, Failure> {
    let (Some(format), Some(data)) = (expects, data) else {
        return Ok(None);
    };
    let upload = match format {
        DataFormat::Merl => fit::Upload::Merl(data.read_merl()?),
        DataFormat::Npy => {
            let a = npy::decode(&data.bytes)
                .map_err(|e| Problem::field("/data", format!("the data part: {e}")))?;
            fit::Upload::Array {
                shape: a.shape,
                values: a.values,
            }
        }
    };
    Ok(Some(upload))
}
