//! `POST /v1/evaluate`: a BRDF table over a direction set (JSON, `.npy`, raw or MERL
//! `.binary`). The core validates the request (`brdf::EvaluateRequest`) and computes; here
//! are the work limit, the format's own conditions and the encoders.
//!
//! Order of work: parse (400/415/406/422, in the extractor), refuse too much work before
//! anything is validated or allocated, validate everything else (one 422 listing every
//! field), take an evaluation slot or shed (503), then evaluate and encode under the
//! deadline (503 past it, with the core's work cancelled). Answers larger than
//! `--stream-bytes` (but MERL files) are streamed in pieces instead ([`super::evaluate_stream`]).

use crate::answer::{ms_since, Encoded, HeaderText, JSON_BYTES_PER_NUMBER, METADATA_BYTES};
use crate::buffers::{BufferPool, PooledBytes};
use crate::encode::json::{self, json_key};
use crate::encode::{self, merl, npy, JsonValues, TableElement};
use crate::extract::{Endpoint, TableRequest};
use crate::format::Format;
use crate::pool::{self, Failure, Lane, Placement};
use crate::problem::{FieldError, Problem};
use crate::state::SharedState;
use axum::body::Bytes;
use axum::extract::State;
use axum::http::HeaderName;
use axum::response::{IntoResponse, Response};
use brdf::EvaluateRequest;
use brdf::{Components, Directions, DirectionsInput, Dtype, EvalError, EvaluateJob, ParamValue};
use serde::Serialize;
use std::ops::Range;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

impl Endpoint for EvaluateRequest {
    const PATH: &'static str = "/v1/evaluate";
    const FORMATS: &'static [Format] = &[Format::Json, Format::Npy, Format::Raw, Format::Merl];
    /// `"model": "measured"` comes with its material as a `data` part.
    const UPLOADS: bool = true;
}

/// The most pairs a request may have to be computed inline (see [`Placement::Inline`]).
const INLINE_PAIRS: usize = 64;

pub async fn evaluate(
    State(st): State<SharedState>,
    TableRequest {
        format, body, data, ..
    }: TableRequest<EvaluateRequest>,
) -> Result<Response, Problem> {
    if body.model == super::measured::MEASURED {
        return super::measured::evaluate(&st, format, body, data)
            .await
            .map(IntoResponse::into_response);
    }
    if data.is_some() {
        return Err(Problem::field("/model", brdf::measured::DATA_WITHOUT_MEASURED).timed(0.0));
    }
    admit_pairs(&st, body.pairs()).map_err(|p| p.timed(0.0))?;
    let per_pair = bytes_per_pair(&body, format);
    let answer_bytes = body
        .pairs()
        .saturating_mul(per_pair)
        .saturating_add(METADATA_BYTES);
    if format != Format::Merl && answer_bytes > st.config.stream_bytes {
        return super::evaluate_stream::evaluate(&st, format, body, per_pair).await;
    }
    let memory =
        pool::reserve_memory(&st, answer_bytes, "/directions").map_err(|p| p.timed(0.0))?;
    let job = admit(&st, format, body).map_err(|p| p.timed(0.0))?;
    let placement = if job.directions.len() <= INLINE_PAIRS {
        Placement::Inline
    } else {
        Placement::Pool(Lane::Interactive)
    };
    let started = Instant::now();
    let buffers = st.buffers.clone();
    let encoded = pool::run(&st, "evaluation", placement, move |cancel| {
        compute(job, format, &buffers, cancel)
    })
    .await
    .map_err(|p| p.timed(ms_since(started)))?;
    st.metrics
        .evaluations
        .fetch_add(encoded.values, Ordering::Relaxed);
    Ok(encoded.holding(memory).into_response())
}

/// The work limit of a table: direction pairs, before anything is validated or allocated.
pub(super) fn admit_pairs(st: &SharedState, pairs: u64) -> Result<(), Problem> {
    let limit = st.config.max_evaluations;
    if pairs <= limit {
        return Ok(());
    }
    let detail = format!(
        "{pairs} direction pairs exceed the limit of {limit} per request (--max-evaluations / REFLECTANCE_MAX_EVALUATIONS)"
    );
    Err(Problem::new("work-limit", detail.clone())
        .with_errors(vec![FieldError::new("/directions", detail)]))
}

/// The most bytes the answer holds per direction pair: its three values in the table and,
/// for JSON, their text.
fn bytes_per_pair(req: &EvaluateRequest, format: Format) -> u64 {
    // Without a `dtype`: JSON writes f64, the binary formats f32.
    let default = if format == Format::Json { 8 } else { 4 };
    let element = req
        .dtype
        .as_deref()
        .and_then(Dtype::parse)
        .map_or(default, |d| d.size() as u64);
    let per_value = match format {
        Format::Json => element + JSON_BYTES_PER_NUMBER,
        Format::Merl => 16,
        _ => element,
    };
    3 * per_value
}

/// The core's validation and the format's own conditions, in one list (the work limit and
/// the memory budget were checked before: nothing is validated or allocated for a refused
/// request), then the cost limit, which needs the model and its parameters.
pub(super) fn admit(
    st: &SharedState,
    format: Format,
    req: EvaluateRequest,
) -> Result<EvaluateJob, Problem> {
    let mut errors = Vec::new();
    if format == Format::Merl {
        if !matches!(req.directions, DirectionsInput::Merl(_)) {
            errors.push(FieldError::new(
                "/directions",
                "the MERL .binary format needs the MERL layout: \"directions\": {\"merl\": {}}",
            ));
        }
        if req
            .dtype
            .as_deref()
            .and_then(Dtype::parse)
            .is_some_and(|d| d != Dtype::F64)
        {
            errors.push(FieldError::new(
                "/dtype",
                "the MERL .binary file always holds float64",
            ));
        }
    }
    let job = match req.validate() {
        Ok(job) if errors.is_empty() => job,
        Ok(_) => return Err(errors.into()),
        Err(mut es) => {
            es.extend(errors);
            return Err(es.into());
        }
    };
    admit_cost(st, &job)?;
    Ok(job)
}

/// The cost limit of a table, before any evaluation: its pairs weighted by the model's
/// measured cost at its parameters ([`EvaluateJob::max_cost`]).
fn admit_cost(st: &SharedState, job: &EvaluateJob) -> Result<(), Problem> {
    let (cost, limit) = (job.max_cost(), st.config.max_evaluate_cost);
    if cost <= limit {
        return Ok(());
    }
    let detail = format!(
        "{} direction pairs of {} cost {cost:.0} units (one unit: a reference cook_torrance evaluation at its defaults), over the limit of {limit:.0} per request (--max-evaluate-cost / REFLECTANCE_MAX_EVALUATE_COST)",
        job.directions.len(),
        job.model
    );
    Err(Problem::new("work-limit", detail.clone())
        .with_errors(vec![FieldError::new("/directions", detail)]))
}

fn compute(
    job: EvaluateJob,
    format: Format,
    buffers: &Arc<BufferPool>,
    cancel: &AtomicBool,
) -> Result<Encoded, Failure> {
    match (format, job.dtype) {
        (Format::Json, None | Some(Dtype::F64)) => json_answer::<f64>(job, buffers, cancel),
        (Format::Json, Some(Dtype::F32)) => json_answer::<f32>(job, buffers, cancel),
        (Format::Json, Some(Dtype::F16)) => json_answer::<half::f16>(job, buffers, cancel),
        (Format::Merl, _) => merl_answer(job, buffers, cancel),
        (_, Some(Dtype::F64)) => binary_answer::<f64>(job, format, buffers, cancel),
        (_, None | Some(Dtype::F32)) => binary_answer::<f32>(job, format, buffers, cancel),
        (_, Some(Dtype::F16)) => binary_answer::<half::f16>(job, format, buffers, cancel),
    }
}

fn eval_error(e: EvalError) -> Failure {
    match e {
        EvalError::Cancelled => Failure::Cancelled,
        EvalError::FastUnsupported => Failure::Problem(Problem::field(
            "/precision",
            "precision \"fast\" is not available for this model; use \"reference\"",
        )),
        other => Failure::Problem(Problem::internal(&format!(
            "core refused a validated job: {other}"
        ))),
    }
}

/// Evaluates the pairs `pairs` (all of them for a whole answer, a piece of a streamed one)
/// into a buffer from `buffers` with `pre` leading elements left for a preamble. The table is
/// written into the buffer's spare capacity (no zeroing pass first), and its values are
/// checked for finiteness as the driver stores them.
pub(super) fn eval_buffer<E: TableElement>(
    job: &EvaluateJob,
    pairs: Range<usize>,
    pre: usize,
    buffers: &BufferPool,
    cancel: &AtomicBool,
) -> Result<Vec<E>, Failure> {
    let n = 3 * pairs.len();
    let mut buf = buffers.take(pre + n);
    buf.resize(pre, E::default());
    let written = brdf::evaluate_range_uninit(
        job.brdf.as_ref(),
        &job.directions,
        &job.options,
        pairs,
        &mut buf.spare_capacity_mut()[..n],
        cancel,
    )
    .map_err(eval_error)?;
    // SAFETY: on `Ok`, `evaluate_uninit` has written all `n` elements after the first `pre`.
    unsafe { buf.set_len(pre + n) };
    if !written.all_finite {
        return Err(encode::non_finite(job.model, &params_json(job)));
    }
    Ok(buf)
}

/// The resolved parameters as a `Value`, for the log line of a refused table.
fn params_json(job: &EvaluateJob) -> serde_json::Value {
    serde_json::Value::Object(
        job.params
            .iter()
            .map(|(k, v)| {
                (
                    k.to_string(),
                    serde_json::to_value(v).unwrap_or(serde_json::Value::Null),
                )
            })
            .collect(),
    )
}

pub(super) fn table_shape(job: &EvaluateJob) -> Vec<usize> {
    let mut shape = job.directions.shape();
    shape.push(3);
    shape
}

/// The components' names joined by commas (one name is not copied).
fn components_text(c: Components) -> HeaderText {
    let mut names = c.iter().map(|c| c.name());
    match (names.next(), names.next()) {
        (Some(one), None) => one.into(),
        _ => c
            .iter()
            .map(|c| c.name())
            .collect::<Vec<_>>()
            .join(",")
            .into(),
    }
}

fn bool_text(b: bool) -> HeaderText {
    if b { "true" } else { "false" }.into()
}

fn is_merl(job: &EvaluateJob) -> bool {
    matches!(job.directions, Directions::Merl)
}

/// Headers every binary answer carries (JSON carries the same in its body); `shape` is the
/// table's ([`table_shape`]).
pub(super) fn describe(
    job: &EvaluateJob,
    shape: &[usize],
    dtype: &'static str,
) -> Vec<(HeaderName, HeaderText)> {
    // Room for the pushes of every format, so the list is never regrown.
    let mut h = Vec::with_capacity(12);
    h.extend([
        (header_name!("x-model"), job.model.into()),
        (
            header_name!("x-precision"),
            job.options.precision.name().into(),
        ),
        (
            header_name!("x-components"),
            components_text(job.components),
        ),
        (
            header_name!("x-cosine-weighted"),
            bool_text(job.options.cosine_weighted),
        ),
        (
            header_name!("x-reciprocal"),
            bool_text(job.brdf.reciprocal()),
        ),
        (header_name!("x-directions"), job.kind.into()),
        (header_name!("x-shape"), encode::join_counts(shape).into()),
        (header_name!("x-channels"), "r,g,b".into()),
        (header_name!("x-dtype"), dtype.into()),
    ]);
    if is_merl(job) {
        h.push((header_name!("x-sampling"), "bin_lower_edge".into()));
    }
    h
}

fn binary_answer<E: TableElement>(
    job: EvaluateJob,
    format: Format,
    buffers: &Arc<BufferPool>,
    cancel: &AtomicBool,
) -> Result<Encoded, Failure> {
    let dtype = E::DTYPE;
    let shape = table_shape(&job);
    let preamble = match format {
        Format::Npy => npy::preamble(dtype, &shape),
        _ => Vec::new(),
    };
    let pre = preamble.len() / std::mem::size_of::<E>();
    let t0 = Instant::now();
    let mut buf = eval_buffer::<E>(&job, 0..job.directions.len(), pre, buffers, cancel)?;
    let eval_ms = ms_since(t0);
    let t1 = Instant::now();
    npy::write_preamble(&mut buf, &preamble);
    let values = (buf.len() - pre) as u64;
    let body = PooledBytes::into_bytes(buf, buffers.clone());
    let mut headers = describe(&job, &shape, dtype.descr());
    if format == Format::Npy {
        headers.push((
            header_name!("content-disposition"),
            format!("attachment; filename=\"{}.npy\"", job.model).into(),
        ));
    }
    Ok(Encoded {
        body,
        content_type: format.media_type(),
        headers,
        eval_ms,
        encode_ms: ms_since(t1),
        values,
    })
}

fn merl_answer(
    job: EvaluateJob,
    buffers: &BufferPool,
    cancel: &AtomicBool,
) -> Result<Encoded, Failure> {
    let t0 = Instant::now();
    let buf = eval_buffer::<f64>(&job, 0..job.directions.len(), 0, buffers, cancel)?;
    let eval_ms = ms_since(t0);
    let t1 = Instant::now();
    let bytes = merl::encode(&buf);
    let values = buf.len() as u64;
    buffers.give(buf);
    let mut headers = describe(&job, &table_shape(&job), Dtype::F64.descr());
    headers.push((header_name!("x-merl-scale"), merl::SCALE_HEADER.into()));
    headers.push((
        header_name!("content-disposition"),
        format!("attachment; filename=\"{}.binary\"", job.model).into(),
    ));
    Ok(Encoded {
        body: Bytes::from(bytes),
        content_type: Format::Merl.media_type(),
        headers,
        eval_ms,
        encode_ms: ms_since(t1),
        values,
    })
}

/// The JSON answer's `timing`, `{"eval_ms":…,"encode_ms":…}`.
pub(super) fn push_timing(out: &mut Vec<u8>, eval_ms: f64, encode_ms: f64) {
    json_key!(out, "{", "eval_ms");
    json::push_f64(out, eval_ms);
    json_key!(out, ",", "encode_ms");
    json::push_f64(out, encode_ms);
    out.push(b'}');
}

/// Everything of a JSON answer before `values`.
pub(super) struct JsonMeta<'a> {
    job: &'a EvaluateJob,
    shape: Vec<usize>,
    dtype: &'static str,
}

impl JsonMeta<'_> {
    pub(super) fn of(job: &EvaluateJob, dtype: Dtype) -> JsonMeta<'_> {
        JsonMeta {
            job,
            shape: table_shape(job),
            dtype: dtype.name(),
        }
    }

    /// Writes the answer's object up to its metadata, without the closing brace:
    /// `{"model":…,"dtype":…` (then come `values` and `timing`).
    pub(super) fn write_open(&self, out: &mut Vec<u8>) {
        let job = self.job;
        json_key!(out, "{", "model");
        json::push_str(out, job.model);
        json_key!(out, ",", "precision");
        json::push_str(out, job.options.precision.name());
        json_key!(out, ",", "components");
        json::push_array(out, job.components.iter(), |o, c| {
            json::push_str(o, c.name())
        });
        json_key!(out, ",", "cosine_weighted");
        json::push_bool(out, job.options.cosine_weighted);
        json_key!(out, ",", "reciprocal");
        json::push_bool(out, job.brdf.reciprocal());
        json_key!(out, ",", "params");
        out.push(b'{');
        for (k, (name, value)) in job.params.iter().enumerate() {
            json::push_key(out, name, k == 0);
            match value {
                ParamValue::Scalar(x) => json::push_f64(out, *x),
                ParamValue::Rgb(rgb) => json::push_array(out, rgb.iter().copied(), json::push_f64),
                ParamValue::Enum(name) => json::push_str(out, name),
            }
        }
        out.push(b'}');
        json_key!(out, ",", "directions");
        json::push_str(out, job.kind);
        if is_merl(job) {
            json_key!(out, ",", "sampling");
            json::push_str(out, "bin_lower_edge");
        }
        json_key!(out, ",", "shape");
        json::push_array(out, self.shape.iter(), |o, &n| json::push_u64(o, n as u64));
        json_key!(out, ",", "channels");
        out.extend_from_slice(br#"["r","g","b"]"#);
        json_key!(out, ",", "dtype");
        json::push_str(out, self.dtype);
    }
}

fn json_answer<E>(
    job: EvaluateJob,
    buffers: &BufferPool,
    cancel: &AtomicBool,
) -> Result<Encoded, Failure>
where
    E: TableElement,
    for<'a> JsonValues<'a, E>: Serialize,
{
    let t0 = Instant::now();
    let buf = eval_buffer::<E>(&job, 0..job.directions.len(), 0, buffers, cancel)?;
    let eval_ms = ms_since(t0);
    let encode_start = Instant::now();
    let meta = JsonMeta::of(&job, E::DTYPE);
    let headers = describe(&job, &meta.shape, E::DTYPE.descr());
    // About 20 bytes per value.
    let mut out = Vec::with_capacity(512 + 20 * buf.len());
    meta.write_open(&mut out);
    out.extend_from_slice(b",\"values\":");
    serde_json::to_writer(&mut out, &JsonValues(&buf))
        .map_err(|e| encode::failed(&e.to_string()))?;
    out.extend_from_slice(b",\"timing\":");
    // Measured as it is written, after the values.
    let encode_ms = ms_since(encode_start);
    push_timing(&mut out, eval_ms, encode_ms);
    out.push(b'}');
    let values = buf.len() as u64;
    buffers.give(buf);
    Ok(Encoded {
        body: Bytes::from(out),
        content_type: Format::Json.media_type(),
        headers,
        eval_ms,
        encode_ms,
        values,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn job(body: serde_json::Value) -> EvaluateJob {
        let req: EvaluateRequest = serde_json::from_value(body).unwrap();
        req.validate().map_err(|e| format!("{e:?}")).unwrap()
    }

    /// The metadata written directly is the text serde_json writes for the same fields, in
    /// the same order (`preserve_order`): scalar, colour and named parameters, one or more
    /// components, the MERL layout's `sampling`, each dtype.
    #[test]
    fn metadata_is_what_serde_json_writes() {
        let cases = [
            (
                serde_json::json!({"model": "lambert", "params": {"albedo": [0.2, 0.4, 0.6]},
                    "directions": {"pairs": {"wi": [[0, 0, 1]], "wo": [[0.6, 0, 0.8]]}}}),
                Dtype::F64,
            ),
            (
                serde_json::json!({"model": "cook_torrance",
                    "params": {"distribution": "beckmann", "roughness": 0.25},
                    "directions": {"merl": {}}, "precision": "fast",
                    "cosine_weighted": true, "components": ["specular"]}),
                Dtype::F32,
            ),
            (
                serde_json::json!({"model": "guo_retro",
                    "directions": {"rusinkiewicz": {"theta_h": {"values": [0.1]},
                        "theta_d": {"values": [0.2]}, "phi_d": {"start": 0, "stop": 1, "count": 3}}}}),
                Dtype::F16,
            ),
        ];
        for (body, dtype) in cases {
            let job = job(body);
            let mut text = Vec::new();
            JsonMeta::of(&job, dtype).write_open(&mut text);
            text.push(b'}');
            let mut expected = serde_json::json!({
                "model": job.model,
                "precision": job.options.precision.name(),
                "components": job.components.iter().map(|c| c.name()).collect::<Vec<_>>(),
                "cosine_weighted": job.options.cosine_weighted,
                "reciprocal": job.brdf.reciprocal(),
                "params": params_json(&job),
                "directions": job.kind,
            });
            let fields = expected.as_object_mut().unwrap();
            if is_merl(&job) {
                fields.insert("sampling".into(), "bin_lower_edge".into());
            }
            fields.insert("shape".into(), serde_json::json!(table_shape(&job)));
            fields.insert("channels".into(), serde_json::json!(["r", "g", "b"]));
            fields.insert("dtype".into(), dtype.name().into());
            assert_eq!(String::from_utf8(text).unwrap(), expected.to_string());
        }
    }

    /// `timing` as serde_json writes the pair.
    #[test]
    fn timing_is_what_serde_json_writes() {
        let mut text = Vec::new();
        push_timing(&mut text, 0.009678, 12.5);
        assert_eq!(
            String::from_utf8(text).unwrap(),
            serde_json::json!({"eval_ms": 0.009678, "encode_ms": 12.5}).to_string()
        );
    }
}
