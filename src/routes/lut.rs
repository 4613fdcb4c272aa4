//! `POST /v1/lut`: lookup tables for renderers. The request, its validation and the numbers
//! are the core's (`brdf::lut`); here are the work limit and the encoders: JSON (values and
//! metadata), `.npy`, raw bytes (metadata in headers) and OpenEXR (metadata as attributes).

use super::{admit_table_work, cached_table};
use crate::answer::{ms_since, Encoded, HeaderText, JSON_BYTES_PER_NUMBER, METADATA_BYTES};
use crate::encode::{self, exr, npy, JsonValues};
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
use axum::response::Response;
use axum::Extension;
use brdf::lut::{LutError, LutRequest, LutTable};
use brdf::Dtype;
use serde::Serialize;
use std::sync::atomic::Ordering;
use std::time::Instant;

impl Endpoint for LutRequest {
    const PATH: &'static str = "/v1/lut";
    const CACHED: bool = true;
    const FORMATS: &'static [Format] = &[Format::Json, Format::Npy, Format::Raw, Format::Exr];
}

pub async fn lut(
    State(st): State<SharedState>,
    progress: Option<Extension<Progress>>,
    headers: HeaderMap,
    TableRequest {
        format, body, key, ..
    }: TableRequest<LutRequest>,
) -> Result<Response, Problem> {
    let Extension(progress) = progress.unwrap_or_default();
    admit_table_work(
        &st,
        body.max_work(),
        "/size",
        "a table of this size and accuracy",
    )?;
    let job = body.validate().map_err(|e| Problem::from(e).timed(0.0))?;
    progress.total.store(job.rows(), Ordering::Relaxed);
    let bytes = answer_bytes(&body, format);
    cached_table(
        &st,
        LutRequest::PATH,
        key,
        &headers,
        bytes,
        "/size",
        move |cancel| {
            let t0 = Instant::now();
            let table = job
                .run_with_progress(cancel, &progress.done)
                .map_err(|e| match e {
                    LutError::Cancelled => Failure::Cancelled,
                    LutError::Model(m) => Failure::Problem(Problem::field("/roughness", m)),
                })?;
            encode_lut(table, format, ms_since(t0))
        },
    )
    .await
}

/// The most bytes the answer holds: the f32 table, its copy in the file's form, the text of
/// JSON, the per-row metadata.
fn answer_bytes(req: &LutRequest, format: Format) -> u64 {
    let side = |n: u64| n.min(brdf::lut::MAX_SIZE);
    let (w, h) = match req.size.as_deref() {
        Some([n]) => (side(*n), side(*n)),
        Some([w, h]) => (side(*w), side(*h)),
        _ => (128, 128),
    };
    let values = w * h * 3;
    let per_value = match format {
        Format::Json => 4 + JSON_BYTES_PER_NUMBER,
        _ => 12,
    };
    values * per_value + h * 256 + METADATA_BYTES
}

#[derive(Serialize)]
struct Timing {
    eval_ms: f64,
    encode_ms: f64,
}

#[derive(Serialize)]
struct LutJson<'a> {
    #[serde(flatten)]
    meta: &'a LutTable,
    values: JsonValues<'a, f32>,
    timing: Timing,
}

/// The metadata of a table as JSON (everything but the values).
pub fn lut_metadata(table: &LutTable) -> serde_json::Value {
    serde_json::to_value(table).unwrap_or_default()
}

fn encode_lut(mut table: LutTable, format: Format, eval_ms: f64) -> Result<Encoded, Failure> {
    let t1 = Instant::now();
    if !table.values.iter().all(|v| v.is_finite()) {
        return Err(encode::non_finite(
            table.model,
            &lut_metadata(&table)["params"],
        ));
    }
    table
        .check_dtype()
        .map_err(|detail| Failure::Problem(Problem::field("/dtype", detail)))?;
    let values = table.values.len() as u64;
    let stem = format!("{}_{}", table.model, table.kind.name());
    let mut headers = lut_headers(&table);
    let body = match format {
        Format::Json => {
            if table.dtype == Dtype::F16 {
                // JSON carries the values the f16 file would hold.
                for v in &mut table.values {
                    *v = half::f16::from_f32(*v).to_f32();
                }
            }
            let answer = LutJson {
                meta: &table,
                values: JsonValues(&table.values),
                timing: Timing {
                    eval_ms,
                    encode_ms: ms_since(t1),
                },
            };
            serde_json::to_vec(&answer).map_err(|e| encode::failed(&e.to_string()))?
        }
        Format::Exr => {
            let body =
                exr::encode(&table, &lut_metadata(&table)).map_err(|e| encode::failed(&e))?;
            headers.push((
                header_name!("content-disposition"),
                format!("attachment; filename=\"{stem}.exr\"").into(),
            ));
            body
        }
        _ => {
            let npy = format == Format::Npy;
            if npy {
                headers.push((
                    header_name!("content-disposition"),
                    format!("attachment; filename=\"{stem}.npy\"").into(),
                ));
            }
            npy::encode(&table.values, &table.shape, table.dtype, npy)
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

/// The most bytes of `x-lut-metadata`: with the other headers the head stays under the
/// 16 KiB that common HTTP clients accept (h11, behind httpx, stops there).
pub const METADATA_HEADER_BYTES: usize = 8 * 1024;

/// The table's metadata as `x-lut-metadata` carries it: all of the JSON answer's when it fits
/// in [`METADATA_HEADER_BYTES`]; else without `row_info` (per-row rules and errors), then
/// without the per-row parameter values, each omission named in `omitted` (the JSON answer,
/// or a band of rows with `rows`, has them).
fn header_metadata(table: &LutTable) -> serde_json::Value {
    let mut meta = lut_metadata(table);
    let mut omitted = Vec::new();
    let fits = |m: &serde_json::Value| m.to_string().len() <= METADATA_HEADER_BYTES;
    if !fits(&meta) {
        if let Some(o) = meta.as_object_mut() {
            o.remove("row_info");
            omitted.push("row_info");
        }
    }
    if !fits(&meta) {
        if let Some(axes) = meta.get_mut("axes").and_then(|a| a.as_array_mut()) {
            for a in axes {
                if let Some(o) = a.as_object_mut() {
                    o.remove("values");
                }
            }
            omitted.push("axes/values");
        }
    }
    if !omitted.is_empty() {
        meta["omitted"] = serde_json::json!({
            "fields": omitted,
            "reason": format!(
                "the per-row lists of {} rows exceed the {} bytes of this header; the JSON answer, or bands of fewer rows (`rows`), carry them",
                table.row_info.len(),
                METADATA_HEADER_BYTES
            ),
        });
    }
    meta
}

/// The metadata of binary table answers, as headers (all of it, per-row lists as far as they
/// fit, in `x-lut-metadata`).
fn lut_headers(table: &LutTable) -> Vec<(HeaderName, HeaderText)> {
    let rough = table.axes.iter().find(|a| a.name == "roughness");
    let meta = header_metadata(table);
    let text = |v: &serde_json::Value| match v {
        serde_json::Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    let mut h = vec![
        (header_name!("x-lut-kind"), table.kind.name().into()),
        (header_name!("x-model"), table.model.into()),
        (
            header_name!("x-shape"),
            encode::join_counts(&table.shape).into(),
        ),
        (header_name!("x-dtype"), table.dtype.descr().into()),
        (header_name!("x-channels"), table.channels.join(",").into()),
        (
            header_name!("x-texel"),
            text(&meta["axes"][0]["texel"]).into(),
        ),
        (
            header_name!("x-row-order"),
            "row 0 = smallest roughness, first in memory"
                .to_string()
                .into(),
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
    ];
    if let Some(r) = rough {
        h.push((
            header_name!("x-roughness-param"),
            r.param.unwrap_or("").into(),
        ));
        let mapping = meta["axes"]
            .as_array()
            .and_then(|a| a.iter().find(|x| x["name"] == "roughness"))
            .map(|axis| text(&axis["mapping"]))
            .unwrap_or_else(|| "null".to_string());
        h.push((header_name!("x-roughness-mapping"), mapping.into()));
        if let Some(range) = r.param_range {
            h.push((
                header_name!("x-roughness-range"),
                encode::join(&range).into(),
            ));
        }
    }
    if table.layout.is_some() {
        h.push((header_name!("x-layout"), text(&meta["layout"]).into()));
    }
    h.push((header_name!("x-lut-metadata"), meta.to_string().into()));
    h
}
