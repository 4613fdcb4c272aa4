//! `POST /v1/albedo`: directional albedos with error estimates. The request, its validation
//! and the numbers are the core's (`brdf::albedo`); here are the work limit and the
//! encoders: JSON (values, errors and metadata), `.npy` and raw bytes (metadata in headers).

use super::{admit_table_work, cached_table, count_table_values};
use crate::answer::{ms_since, Encoded, HeaderText, JSON_BYTES_PER_NUMBER, METADATA_BYTES};
use crate::encode::{self, npy};
use crate::extract::{Endpoint, TableRequest};
use crate::format::Format;
use crate::pool::Failure;
use crate::problem::Problem;
use crate::progress::Progress;
use crate::state::SharedState;
use axum::body::Bytes;
use axum::extract::State;
use axum::http::HeaderMap;
use axum::http::HeaderName;
use axum::response::{IntoResponse, Response};
use axum::Extension;
use brdf::albedo::{AlbedoRequest, AlbedoTable};
use brdf::Dtype;
use serde::Serialize;
use std::sync::atomic::Ordering;
use std::time::Instant;

impl Endpoint for AlbedoRequest {
    const PATH: &'static str = "/v1/albedo";
    const CACHED: bool = true;
    /// `"model": "measured"` comes with its material as a `data` part.
    const UPLOADS: bool = true;
    const FORMATS: &'static [Format] = &[Format::Json, Format::Npy, Format::Raw];
}

pub async fn albedo(
    State(st): State<SharedState>,
    progress: Option<Extension<Progress>>,
    headers: HeaderMap,
    TableRequest {
        format,
        body,
        key,
        data,
    }: TableRequest<AlbedoRequest>,
) -> Result<Response, Problem> {
    if body.model == super::measured::MEASURED {
        let encoded = super::measured_albedo::albedo(&st, format, body, data).await?;
        count_table_values(&st, &encoded);
        return Ok(encoded.into_response());
    }
    if data.is_some() {
        return Err(Problem::field("/model", brdf::measured::DATA_WITHOUT_MEASURED).timed(0.0));
    }
    let Extension(progress) = progress.unwrap_or_default();
    admit_table_work(
        &st,
        body.max_work(),
        "/accuracy",
        "these points at this accuracy",
    )?;
    let dtype = body.dtype;
    let job = body.validate().map_err(|e| Problem::from(e).timed(0.0))?;
    progress.total.store(job.points(), Ordering::Relaxed);
    let bytes = answer_bytes(&body, format);
    cached_table(
        &st,
        AlbedoRequest::PATH,
        key,
        &headers,
        bytes,
        "/theta_o",
        move |cancel| {
            let t0 = Instant::now();
            let table = job
                .run_with_progress(cancel, &progress.done)
                .map_err(|e| match e {
                    brdf::EvalError::Cancelled => Failure::Cancelled,
                    other => encode::failed(&other.to_string()),
                })?;
            encode_albedo(table, dtype, format, ms_since(t0))
        },
    )
    .await
}

/// The most bytes the answer holds: values, errors and the axes, and their text for JSON.
fn answer_bytes(req: &AlbedoRequest, format: Format) -> u64 {
    let points = req
        .theta_o
        .len()
        .max(1)
        .saturating_mul(req.phi_o.as_ref().map_or(1, |a| a.len().max(1)));
    let values = points.saturating_mul(3);
    let encoded = match format {
        Format::Json => (2 * values + points).saturating_mul(JSON_BYTES_PER_NUMBER),
        _ => values.saturating_mul(4),
    };
    values
        .saturating_mul(16)
        .saturating_add(points.saturating_mul(16))
        .saturating_add(encoded)
        .saturating_add(METADATA_BYTES)
}

#[derive(Serialize)]
struct Timing {
    eval_ms: f64,
    encode_ms: f64,
}

#[derive(Serialize)]
struct AlbedoJson<'a> {
    #[serde(flatten)]
    meta: &'a AlbedoTable,
    timing: Timing,
}

fn encode_albedo(
    table: AlbedoTable,
    dtype: Dtype,
    format: Format,
    eval_ms: f64,
) -> Result<Encoded, Failure> {
    let t1 = Instant::now();
    if !table
        .values
        .iter()
        .chain(&table.errors)
        .all(|v| v.is_finite())
    {
        let params = serde_json::to_value(&table.params).unwrap_or_default();
        return Err(encode::non_finite(table.model, &params));
    }
    let values = table.values.len() as u64;
    let descr = match format {
        Format::Json => Dtype::F64.descr(),
        _ => dtype.descr(),
    };
    let mut headers = albedo_headers(&table, descr);
    let body = match format {
        Format::Json => {
            let answer = AlbedoJson {
                meta: &table,
                timing: Timing {
                    eval_ms,
                    encode_ms: ms_since(t1),
                },
            };
            serde_json::to_vec(&answer).map_err(|e| encode::failed(&e.to_string()))?
        }
        _ => {
            let npy = format == Format::Npy;
            if npy {
                headers.push((
                    header_name!("content-disposition"),
                    format!("attachment; filename=\"{}_albedo.npy\"", table.model).into(),
                ));
            }
            npy::encode_f64(&table.values, &table.shape, dtype, npy)?
        }
    };
    Ok(Encoded {
        body: Bytes::from(body),
        content_type: format.media_type(),
        headers,
        eval_ms,
        encode_ms: ms_since(t1),
        values,
    })
}

/// The metadata of albedo answers as headers (the per-point lists stay out: clients limit
/// header line lengths).
fn albedo_headers(table: &AlbedoTable, descr: &'static str) -> Vec<(HeaderName, HeaderText)> {
    let mut meta = serde_json::to_value(table).unwrap_or_default();
    if let Some(o) = meta.as_object_mut() {
        for k in ["values", "errors", "theta_o", "phi_o"] {
            o.remove(k);
        }
    }
    vec![
        (header_name!("x-model"), table.model.into()),
        (
            header_name!("x-shape"),
            encode::join_counts(&table.shape).into(),
        ),
        (header_name!("x-dtype"), descr.into()),
        (header_name!("x-channels"), "r,g,b".into()),
        (
            header_name!("x-components"),
            table.components.join(",").into(),
        ),
        (
            header_name!("x-precision"),
            table.precision.to_string().into(),
        ),
        (
            header_name!("x-rule"),
            format!("{}x{}", table.rule.radial, table.rule.azimuthal).into(),
        ),
        (
            header_name!("x-max-error"),
            format!("{:e}", table.max_error).into(),
        ),
        (
            header_name!("x-converged"),
            table.converged.to_string().into(),
        ),
        (header_name!("x-albedo-metadata"), meta.to_string().into()),
    ]
}
