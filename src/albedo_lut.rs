//! `POST /v1/albedo` and `POST /v1/lut`: the request types, validation and numbers are the
//! core's (`brdf::albedo`, `brdf::lut`); here are the HTTP conventions shared with
//! `/v1/evaluate` (problem bodies with pointers, the work limit before anything runs, slots
//! and shedding, the deadline with the core's cancel flag, `Server-Timing`) and the formats:
//! JSON (values and metadata), `.npy`, raw bytes (metadata in headers) and, for tables,
//! OpenEXR (metadata as attributes).

use crate::app::SharedState;
use crate::encode::JsonValues;
use crate::evaluate::{check_content_type, parse_json_body, run_on_pool, Encoded, Failure};
use crate::problem::{FieldIssue, Problem};
use crate::table_encode;
use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::{RawQuery, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Extension;
use brdf::albedo::{AlbedoRequest, AlbedoTable};
use brdf::lut::{self, LutError, LutKind, LutRequest, LutTable};
use brdf::FieldError;
use serde::Serialize;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// A progress counter a caller may attach to a request as an extension (the command line
/// does, for its progress bar): `total` is set once the job is validated (rows of a table,
/// points of an albedo), `done` counts finished ones.
#[derive(Clone, Debug, Default)]
pub struct Progress {
    pub done: Arc<AtomicUsize>,
    pub total: Arc<AtomicUsize>,
}

/// Answer formats of these endpoints.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TableFormat {
    Json,
    Npy,
    Raw,
    Exr,
}

impl TableFormat {
    pub const NAMES: [&'static str; 4] = ["json", "npy", "raw", "exr"];

    pub fn parse(s: &str) -> Option<TableFormat> {
        match s {
            "json" => Some(TableFormat::Json),
            "npy" => Some(TableFormat::Npy),
            "raw" => Some(TableFormat::Raw),
            "exr" => Some(TableFormat::Exr),
            _ => None,
        }
    }

    pub fn media_type(self) -> &'static str {
        match self {
            TableFormat::Json => "application/json",
            TableFormat::Npy => "application/x-npy",
            TableFormat::Raw => "application/octet-stream",
            TableFormat::Exr => "image/x-exr",
        }
    }

    fn from_media_type(m: &str) -> Option<TableFormat> {
        match m {
            "*/*" | "application/*" | "application/json" => Some(TableFormat::Json),
            "application/x-npy" => Some(TableFormat::Npy),
            "application/octet-stream" => Some(TableFormat::Raw),
            "image/x-exr" | "image/aces" => Some(TableFormat::Exr),
            _ => None,
        }
    }

    /// The listed type with the highest q that `allowed` holds (first among equals); a
    /// missing or empty header means JSON; `None` → 406.
    pub fn negotiate(accept: Option<&str>, allowed: &[TableFormat]) -> Option<TableFormat> {
        let accept = match accept {
            None => return Some(TableFormat::Json),
            Some(a) if a.trim().is_empty() => return Some(TableFormat::Json),
            Some(a) => a,
        };
        crate::encode::best_accepted(accept, |media| {
            Self::from_media_type(media).filter(|f| allowed.contains(f))
        })
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Endpoint {
    Albedo,
    Lut,
}

impl Endpoint {
    fn formats(self) -> &'static [TableFormat] {
        match self {
            Endpoint::Albedo => &[TableFormat::Json, TableFormat::Npy, TableFormat::Raw],
            Endpoint::Lut => &[
                TableFormat::Json,
                TableFormat::Npy,
                TableFormat::Raw,
                TableFormat::Exr,
            ],
        }
    }

    fn path(self) -> &'static str {
        match self {
            Endpoint::Albedo => "/v1/albedo",
            Endpoint::Lut => "/v1/lut",
        }
    }
}

pub async fn albedo(
    State(st): State<SharedState>,
    RawQuery(query): RawQuery,
    progress: Option<Extension<Progress>>,
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
) -> Response {
    let progress = progress.map(|Extension(p)| p).unwrap_or_default();
    respond(run(st, Endpoint::Albedo, query, headers, body, progress).await)
}

pub async fn lut(
    State(st): State<SharedState>,
    RawQuery(query): RawQuery,
    progress: Option<Extension<Progress>>,
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
) -> Response {
    let progress = progress.map(|Extension(p)| p).unwrap_or_default();
    respond(run(st, Endpoint::Lut, query, headers, body, progress).await)
}

fn respond(r: Result<Response, Problem>) -> Response {
    match r {
        Ok(r) => r,
        Err(p) => p.into_response(),
    }
}

/// A validated job of either endpoint.
enum Job {
    Albedo(brdf::albedo::AlbedoJob, lut::Dtype),
    Lut(brdf::lut::LutJob),
}

fn issues(errors: Vec<FieldError>) -> Problem {
    Problem::validation(
        errors
            .into_iter()
            .map(|e| FieldIssue::new(e.pointer, e.detail))
            .collect(),
    )
}

async fn run(
    st: SharedState,
    endpoint: Endpoint,
    query: Option<String>,
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
    progress: Progress,
) -> Result<Response, Problem> {
    let body = body.map_err(|rej| {
        if rej.status() == StatusCode::PAYLOAD_TOO_LARGE {
            Problem::new(
                "payload-too-large",
                format!(
                    "the request body is larger than the limit of {} bytes (--max-body-bytes / REFLECTANCE_MAX_BODY_BYTES)",
                    st.config.max_body_bytes
                ),
            )
        } else {
            Problem::new("bad-request", rej.body_text())
        }
    })?;
    check_content_type(&headers)?;
    let format = choose_format(endpoint, query.as_deref(), &headers)?;
    let limit = st.config.max_table_work;
    let limit_problem = |work: u64, pointer: &str, what: &str| {
        let detail = format!(
            "{what} need up to {work} integrand evaluations, over the limit of {limit} per request (--max-table-work / REFLECTANCE_MAX_TABLE_WORK)"
        );
        Problem::new("work-limit", detail.clone())
            .with_errors(vec![FieldIssue::new(pointer, detail)])
    };
    // The work limit comes first: nothing is validated or allocated for a refused request.
    let job = match endpoint {
        Endpoint::Albedo => {
            let req: AlbedoRequest = parse_json_body(&body)?;
            let work = req.max_work();
            if work > limit {
                return Err(limit_problem(
                    work,
                    "/accuracy",
                    "these points at this accuracy",
                ));
            }
            Job::Albedo(req.validate().map_err(issues)?, req.dtype)
        }
        Endpoint::Lut => {
            let req: LutRequest = parse_json_body(&body)?;
            let work = req.max_work();
            if work > limit {
                return Err(limit_problem(
                    work,
                    "/size",
                    "a table of this size and accuracy",
                ));
            }
            Job::Lut(req.validate().map_err(issues)?)
        }
    };
    progress.total.store(
        match &job {
            Job::Albedo(j, _) => j.points(),
            Job::Lut(j) => j.rows(),
        },
        Ordering::Relaxed,
    );

    let encoded = run_on_pool(&st, endpoint.path(), move |cancel| {
        compute(job, format, cancel, &progress.done)
    })
    .await?;
    st.metrics
        .table_values
        .fetch_add(encoded.values, Ordering::Relaxed);
    Ok(encoded.into_response())
}

/// `?format=` wins over `Accept`.
fn choose_format(
    endpoint: Endpoint,
    query: Option<&str>,
    headers: &HeaderMap,
) -> Result<TableFormat, Problem> {
    let allowed = endpoint.formats();
    let names: Vec<&str> = TableFormat::NAMES
        .iter()
        .copied()
        .filter(|n| TableFormat::parse(n).is_some_and(|f| allowed.contains(&f)))
        .collect();
    if let Some(q) = query {
        for pair in q.split('&') {
            let (k, v) = pair.split_once('=').unwrap_or((pair, ""));
            if k == "format" {
                return TableFormat::parse(v)
                    .filter(|f| allowed.contains(f))
                    .ok_or_else(|| {
                        Problem::new(
                            "bad-request",
                            format!(
                                "query parameter `format` of {} must be one of: {}",
                                endpoint.path(),
                                names.join(", ")
                            ),
                        )
                    });
            }
        }
    }
    let accept = headers
        .get(header::ACCEPT)
        .map(|v| v.to_str().unwrap_or("\u{0}"));
    TableFormat::negotiate(accept, allowed).ok_or_else(|| {
        let types: Vec<&str> = allowed.iter().map(|f| f.media_type()).collect();
        Problem::new(
            "not-acceptable",
            format!(
                "the Accept header names no format {} produces: {} (or use ?format=)",
                endpoint.path(),
                types.join(", ")
            ),
        )
    })
}

fn ms(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}

fn internal(what: &str) -> Failure {
    tracing::error!(error = what, "table encoding failed");
    Failure::Problem(Problem::new(
        "internal",
        "internal error; the incident was logged",
    ))
}

fn non_finite(model: &str) -> Failure {
    tracing::error!(
        model,
        "core bug: non-finite value in a table; refusing to send it"
    );
    Failure::Problem(Problem::new(
        "internal",
        "the computation produced a non-finite value (a bug in the model, logged); nothing was sent",
    ))
}

fn compute(
    job: Job,
    format: TableFormat,
    cancel: &AtomicBool,
    done: &AtomicUsize,
) -> Result<Encoded, Failure> {
    match job {
        Job::Lut(job) => {
            let t0 = Instant::now();
            let table = job.run_with_progress(cancel, done).map_err(|e| match e {
                LutError::Cancelled => Failure::Cancelled,
                LutError::Model(m) => Failure::Problem(Problem::field("/roughness", m)),
            })?;
            let eval_ms = ms(t0);
            encode_lut(table, format, eval_ms)
        }
        Job::Albedo(job, dtype) => {
            let t0 = Instant::now();
            let table = job.run_with_progress(cancel, done).map_err(|e| match e {
                brdf::EvalError::Cancelled => Failure::Cancelled,
                other => internal(&other.to_string()),
            })?;
            let eval_ms = ms(t0);
            encode_albedo(table, dtype, format, eval_ms)
        }
    }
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

#[derive(Serialize)]
struct AlbedoJson<'a> {
    #[serde(flatten)]
    meta: &'a AlbedoTable,
    timing: Timing,
}

/// The metadata of a table as JSON (everything but the values).
pub fn lut_metadata(table: &LutTable) -> serde_json::Value {
    serde_json::to_value(table).unwrap_or_default()
}

fn f16_problem(detail: String) -> Failure {
    Failure::Problem(Problem::field("/dtype", detail))
}

fn encode_lut(mut table: LutTable, format: TableFormat, eval_ms: f64) -> Result<Encoded, Failure> {
    let t1 = Instant::now();
    if !table.values.iter().all(|v| v.is_finite()) {
        return Err(non_finite(table.model));
    }
    table.check_dtype().map_err(f16_problem)?;
    let values = table.values.len() as u64;
    let stem = format!("{}_{}", table.model, kind_slug(table.kind));
    let (body, headers) = match format {
        TableFormat::Json => {
            if table.dtype == lut::Dtype::F16 {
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
                    encode_ms: ms(t1),
                },
            };
            let body = serde_json::to_vec(&answer).map_err(|e| internal(&e.to_string()))?;
            (body, lut_headers(&table))
        }
        TableFormat::Npy | TableFormat::Raw => {
            let npy = format == TableFormat::Npy;
            let body = table_encode::binary(&table.values, &table.shape, table.dtype, npy);
            let mut h = lut_headers(&table);
            if npy {
                h.push((
                    "content-disposition",
                    format!("attachment; filename=\"{stem}.npy\""),
                ));
            }
            (body, h)
        }
        TableFormat::Exr => {
            let meta = lut_metadata(&table);
            let body = table_encode::exr(&table, &meta).map_err(|e| internal(&e))?;
            let mut h = lut_headers(&table);
            h.push((
                "content-disposition",
                format!("attachment; filename=\"{stem}.exr\""),
            ));
            (body, h)
        }
    };
    Ok(Encoded {
        body: Bytes::from(body),
        content_type: format.media_type(),
        headers,
        eval_ms,
        encode_ms: ms(t1),
        values,
    })
}

fn kind_slug(kind: LutKind) -> &'static str {
    match kind {
        LutKind::Dfg => "dfg",
        LutKind::Albedo => "albedo",
        LutKind::AlbedoAverage => "albedo_average",
    }
}

fn join<T: ToString>(v: &[T]) -> String {
    v.iter()
        .map(|x| x.to_string())
        .collect::<Vec<_>>()
        .join(",")
}

/// The metadata of binary table answers, as headers (the full JSON without per-row values
/// in `x-lut-metadata`).
fn lut_headers(table: &LutTable) -> Vec<(&'static str, String)> {
    let rough = table.axes.iter().find(|a| a.name == "roughness");
    let mut meta = lut_metadata(table);
    if let Some(axes) = meta.get_mut("axes").and_then(|a| a.as_array_mut()) {
        for a in axes {
            if let Some(o) = a.as_object_mut() {
                o.remove("values");
            }
        }
    }
    let s = |v: &serde_json::Value| match v {
        serde_json::Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    let mut h = vec![
        ("x-lut-kind", kind_slug(table.kind).to_string()),
        ("x-model", table.model.to_string()),
        ("x-shape", join(&table.shape)),
        (
            "x-dtype",
            table_encode::dtype(table.dtype).descr().to_string(),
        ),
        ("x-channels", table.channels.join(",")),
        ("x-texel", s(&meta["axes"][0]["texel"])),
        (
            "x-row-order",
            "row 0 = smallest roughness, first in memory".to_string(),
        ),
        ("x-precision", table.precision.to_string()),
        (
            "x-rule",
            format!("{}x{}", table.rule.radial, table.rule.azimuthal),
        ),
        ("x-max-error", format!("{:e}", table.max_error)),
    ];
    if let Some(r) = rough {
        h.push(("x-roughness-param", r.param.unwrap_or("").to_string()));
        h.push((
            "x-roughness-mapping",
            s(&meta_axis(&meta, "roughness")["mapping"]),
        ));
        if let Some(range) = r.param_range {
            h.push(("x-roughness-range", join(&range)));
        }
    }
    if table.layout.is_some() {
        h.push(("x-layout", s(&meta["layout"])));
    }
    h.push(("x-lut-metadata", meta.to_string()));
    h
}

fn meta_axis<'a>(meta: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    static NULL: serde_json::Value = serde_json::Value::Null;
    meta["axes"]
        .as_array()
        .and_then(|a| a.iter().find(|x| x["name"] == name))
        .unwrap_or(&NULL)
}

fn encode_albedo(
    table: AlbedoTable,
    dtype: lut::Dtype,
    format: TableFormat,
    eval_ms: f64,
) -> Result<Encoded, Failure> {
    let t1 = Instant::now();
    if !table
        .values
        .iter()
        .chain(&table.errors)
        .all(|v| v.is_finite())
    {
        return Err(non_finite(table.model));
    }
    let values = table.values.len() as u64;
    let descr = match format {
        TableFormat::Json => "<f8",
        _ => table_encode::dtype(dtype).descr(),
    };
    let mut headers = albedo_headers(&table, descr);
    let body = match format {
        TableFormat::Json => {
            let answer = AlbedoJson {
                meta: &table,
                timing: Timing {
                    eval_ms,
                    encode_ms: ms(t1),
                },
            };
            serde_json::to_vec(&answer).map_err(|e| internal(&e.to_string()))?
        }
        _ => {
            let v32: Vec<f32> = table.values.iter().map(|v| *v as f32).collect();
            if dtype == lut::Dtype::F16 {
                if let Some(v) = v32.iter().find(|v| v.abs() > 65504.0) {
                    return Err(f16_problem(format!(
                        "a value ({v}) exceeds the largest f16 (65504); use dtype f32"
                    )));
                }
            }
            let npy = format == TableFormat::Npy;
            if npy {
                headers.push((
                    "content-disposition",
                    format!("attachment; filename=\"{}_albedo.npy\"", table.model),
                ));
            }
            table_encode::binary(&v32, &table.shape, dtype, npy)
        }
    };
    Ok(Encoded {
        body: Bytes::from(body),
        content_type: format.media_type(),
        headers,
        eval_ms,
        encode_ms: ms(t1),
        values,
    })
}

/// The metadata of albedo answers as headers (the per-point lists stay out: clients limit
/// header line lengths).
fn albedo_headers(table: &AlbedoTable, descr: &str) -> Vec<(&'static str, String)> {
    let mut meta = serde_json::to_value(table).unwrap_or_default();
    if let Some(o) = meta.as_object_mut() {
        for k in ["values", "errors", "theta_o", "phi_o"] {
            o.remove(k);
        }
    }
    vec![
        ("x-model", table.model.to_string()),
        ("x-shape", join(&table.shape)),
        ("x-dtype", descr.to_string()),
        ("x-channels", "r,g,b".to_string()),
        ("x-components", table.components.join(",")),
        ("x-precision", table.precision.to_string()),
        (
            "x-rule",
            format!("{}x{}", table.rule.radial, table.rule.azimuthal),
        ),
        ("x-max-error", format!("{:e}", table.max_error)),
        ("x-converged", table.converged.to_string()),
        ("x-albedo-metadata", meta.to_string()),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accept_negotiation_per_endpoint() {
        let lut = Endpoint::Lut.formats();
        let albedo = Endpoint::Albedo.formats();
        assert_eq!(TableFormat::negotiate(None, lut), Some(TableFormat::Json));
        assert_eq!(
            TableFormat::negotiate(Some("image/x-exr"), lut),
            Some(TableFormat::Exr)
        );
        assert_eq!(TableFormat::negotiate(Some("image/x-exr"), albedo), None);
        assert_eq!(
            TableFormat::negotiate(Some("image/x-exr, application/x-npy;q=0.5"), albedo),
            Some(TableFormat::Npy)
        );
        assert_eq!(
            TableFormat::negotiate(Some("application/json;q=0.2, image/x-exr"), lut),
            Some(TableFormat::Exr)
        );
        assert_eq!(TableFormat::negotiate(Some("text/html"), lut), None);
    }
}
