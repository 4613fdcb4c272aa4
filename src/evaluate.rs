//! `POST /v1/evaluate`: the request's shape is checked here, the numbers come from `brdf`.
//!
//! Order of work: parse (400/415/422), find the model, refuse too much work before anything
//! is validated or allocated, validate everything else (one 422 listing every field), take
//! an evaluation slot or shed (503), then evaluate and encode on a blocking thread under the
//! deadline (503 past it, with the core's work cancelled).

use crate::app::SharedState;
use crate::encode::{self, all_finite, Dtype, Format, JsonValues, PodBytes, TableElement};
use crate::problem::{escape_token, FieldIssue, Problem};
use axum::body::{Body, Bytes};
use axum::extract::rejection::BytesRejection;
use axum::extract::{RawQuery, State};
use axum::http::{header, HeaderMap, HeaderName, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use brdf::geometry::merl;
use brdf::{Brdf, Component, Components, Directions, DirectionsInput, EvalError, EvalOptions};
use brdf::{ParamInput, Params, Precision};
use serde::{Deserialize, Serialize};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::Instant;

/// The request body.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvaluateRequest {
    pub model: String,
    #[serde(default)]
    pub params: serde_json::Map<String, serde_json::Value>,
    pub directions: DirectionsInput,
    #[serde(default, deserialize_with = "present")]
    pub components: Option<Vec<String>>,
    #[serde(default)]
    pub cosine_weighted: bool,
    #[serde(default, deserialize_with = "present")]
    pub precision: Option<String>,
    #[serde(default, deserialize_with = "present")]
    pub dtype: Option<String>,
}

/// An optional field that, when present, must not be `null` (the contract has no nulls).
fn present<'de, D, T>(d: D) -> Result<Option<T>, D::Error>
where
    D: serde::Deserializer<'de>,
    T: Deserialize<'de>,
{
    T::deserialize(d).map(Some)
}

/// Everything the blocking part needs, validated.
struct Job {
    model: &'static str,
    brdf: Box<dyn Brdf>,
    params: serde_json::Map<String, serde_json::Value>,
    directions: Directions,
    kind: &'static str,
    components: Components,
    options: EvalOptions,
    format: Format,
    /// `None`: not asked for (JSON then uses f64, binary formats f32).
    dtype: Option<Dtype>,
}

/// A finished table answer (of `/v1/evaluate`, `/v1/albedo` or `/v1/lut`).
pub(crate) struct Encoded {
    pub body: Bytes,
    pub content_type: &'static str,
    pub headers: Vec<(&'static str, String)>,
    pub eval_ms: f64,
    pub encode_ms: f64,
    /// Values in the table, for the metrics.
    pub values: u64,
}

impl Encoded {
    /// The response: body, content type, `Server-Timing` and the answer's own headers.
    pub(crate) fn into_response(self) -> Response {
        let mut resp = Response::new(Body::from(self.body));
        let h = resp.headers_mut();
        h.insert(
            header::CONTENT_TYPE,
            HeaderValue::from_static(self.content_type),
        );
        h.insert(
            HeaderName::from_static("server-timing"),
            header_value(&format!(
                "eval;dur={:.3}, encode;dur={:.3}",
                self.eval_ms, self.encode_ms
            )),
        );
        for (name, value) in self.headers {
            h.insert(HeaderName::from_static(name), header_value(&value));
        }
        resp
    }
}

/// Why CPU work produced no answer.
pub(crate) enum Failure {
    Cancelled,
    Problem(Problem),
}

pub async fn evaluate(
    State(st): State<SharedState>,
    RawQuery(query): RawQuery,
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
) -> Response {
    let mut eval_started = None;
    match run(st, query, headers, body, &mut eval_started).await {
        Ok(r) => r,
        Err(p) => {
            // Error answers carry Server-Timing too: the time spent evaluating (0 when the
            // request was refused before), no encoding.
            let eval_ms = eval_started.map(ms).unwrap_or(0.0);
            let mut resp = p.into_response();
            resp.headers_mut().insert(
                HeaderName::from_static("server-timing"),
                header_value(&format!("eval;dur={eval_ms:.3}, encode;dur=0.000")),
            );
            resp
        }
    }
}

async fn run(
    st: SharedState,
    query: Option<String>,
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
    eval_started: &mut Option<Instant>,
) -> Result<Response, Problem> {
    let body = body.map_err(|rej| {
        let status = rej.status();
        if status == StatusCode::PAYLOAD_TOO_LARGE {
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
    let format = choose_format(query.as_deref(), &headers)?;
    let req: EvaluateRequest = parse_json_body(&body)?;
    let job = validate(&st, req, format)?;

    // A table of a few pairs costs microseconds, less than the hand-off to the blocking pool:
    // it is computed on the request's own task and takes no evaluation slot, so small
    // requests are never shed behind large ones.
    if job.directions.len() <= INLINE_PAIRS {
        *eval_started = Some(Instant::now());
        let encoded = compute(job, &AtomicBool::new(false)).map_err(|f| match f {
            Failure::Cancelled => deadline_problem(&st),
            Failure::Problem(p) => p,
        })?;
        return Ok(answer(&st, encoded));
    }
    *eval_started = Some(Instant::now());
    let encoded = run_on_pool(&st, "evaluation", move |cancel| compute(job, cancel)).await?;
    Ok(answer(&st, encoded))
}

/// Takes an evaluation slot (or sheds with 503 + `Retry-After`), runs `work` on the blocking
/// pool under the request deadline, and raises its cancel flag when the deadline passes so
/// that the core stops. The slot is held until the work really stops, even after a deadline
/// answer, so the concurrency limit bounds CPU work, not answers.
pub(crate) async fn run_on_pool<T, F>(
    st: &SharedState,
    what: &'static str,
    work: F,
) -> Result<T, Problem>
where
    T: Send + 'static,
    F: FnOnce(&AtomicBool) -> Result<T, Failure> + Send + 'static,
{
    let Ok(permit) = st.slots.clone().try_acquire_owned() else {
        st.metrics.shed.fetch_add(1, Ordering::Relaxed);
        return Err(Problem::new(
            "overloaded",
            format!(
                "all {} evaluation slots are busy; retry shortly",
                st.config.concurrency()
            ),
        )
        .retry_after(1));
    };
    let cancel = Arc::new(AtomicBool::new(false));
    let cancel_task = cancel.clone();
    let st_task = st.clone();
    let handle = tokio::task::spawn_blocking(move || {
        let _permit = permit;
        st_task.metrics.in_flight.fetch_add(1, Ordering::Relaxed);
        let out = work(&cancel_task);
        st_task.metrics.in_flight.fetch_sub(1, Ordering::Relaxed);
        out
    });
    match tokio::time::timeout(st.deadline(), handle).await {
        Err(_elapsed) => {
            cancel.store(true, Ordering::Relaxed);
            Err(deadline_problem(st))
        }
        Ok(Err(join)) => {
            tracing::error!(error = %join, what, "CPU task failed");
            Err(Problem::new(
                "internal",
                "internal error; the incident was logged",
            ))
        }
        Ok(Ok(Err(Failure::Cancelled))) => Err(deadline_problem(st)),
        Ok(Ok(Err(Failure::Problem(p)))) => Err(p),
        Ok(Ok(Ok(v))) => Ok(v),
    }
}

/// The most pairs a request may have to be computed inline (see `run`).
const INLINE_PAIRS: usize = 64;

fn answer(st: &SharedState, encoded: Encoded) -> Response {
    st.metrics
        .evaluations
        .fetch_add(encoded.values, Ordering::Relaxed);
    encoded.into_response()
}

pub(crate) fn deadline_problem(st: &SharedState) -> Problem {
    st.metrics.deadline_exceeded.fetch_add(1, Ordering::Relaxed);
    Problem::new(
        "deadline-exceeded",
        format!(
            "the evaluation did not finish within the deadline of {} ms (--deadline-ms / REFLECTANCE_DEADLINE_MS) and was cancelled",
            st.config.deadline_ms
        ),
    )
    .retry_after(1)
}

pub(crate) fn header_value(s: &str) -> HeaderValue {
    HeaderValue::from_str(s).unwrap_or_else(|_| HeaderValue::from_static("invalid"))
}

pub(crate) fn check_content_type(headers: &HeaderMap) -> Result<(), Problem> {
    let ct = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("");
    let essence = ct
        .split(';')
        .next()
        .unwrap_or("")
        .trim()
        .to_ascii_lowercase();
    if essence == "application/json"
        || (essence.starts_with("application/") && essence.ends_with("+json"))
    {
        Ok(())
    } else if ct.is_empty() {
        Err(Problem::new(
            "unsupported-media-type",
            "the request needs `Content-Type: application/json`",
        ))
    } else {
        Err(Problem::new(
            "unsupported-media-type",
            format!("`{ct}` is not accepted; send `Content-Type: application/json`"),
        ))
    }
}

/// `?format=` wins over `Accept`.
fn choose_format(query: Option<&str>, headers: &HeaderMap) -> Result<Format, Problem> {
    if let Some(q) = query {
        for pair in q.split('&') {
            let (k, v) = pair.split_once('=').unwrap_or((pair, ""));
            if k == "format" {
                return Format::parse(v).ok_or_else(|| {
                    Problem::new(
                        "bad-request",
                        format!(
                            "query parameter `format` must be one of: {}",
                            Format::NAMES.join(", ")
                        ),
                    )
                });
            }
        }
    }
    let accept = headers
        .get(header::ACCEPT)
        .map(|v| v.to_str().unwrap_or("\u{0}"));
    Format::negotiate(accept).ok_or_else(|| {
        Problem::new(
            "not-acceptable",
            "the Accept header names no format this endpoint produces: application/json, application/x-npy, application/octet-stream, application/x-merl-binary (or use ?format=)",
        )
    })
}

/// Parses a request body of any of the endpoints; syntax errors are 400, shape errors 422
/// with a pointer.
pub(crate) fn parse_json_body<T: serde::de::DeserializeOwned>(body: &[u8]) -> Result<T, Problem> {
    let mut de = serde_json::Deserializer::from_slice(body);
    let parsed: Result<T, _> = serde_path_to_error::deserialize(&mut de);
    let value = match parsed {
        Ok(v) => v,
        Err(err) => {
            let pointer = path_to_pointer(err.path());
            let inner = err.into_inner();
            use serde_json::error::Category;
            let msg = inner.to_string();
            return Err(match inner.classify() {
                // Valid JSON syntax, but beyond the range of a double (e.g. 1e400).
                Category::Syntax if msg.starts_with("number out of range") => Problem::field(
                    pointer,
                    "number out of range: must be a finite double-precision number",
                ),
                Category::Syntax | Category::Eof | Category::Io => Problem::new(
                    "malformed-json",
                    format!("the body is not valid JSON: {inner}"),
                ),
                Category::Data => {
                    let (pointer, detail) = explain(pointer, &inner.to_string());
                    Problem::field(pointer, detail)
                }
            });
        }
    };
    // Trailing data after the object is malformed too.
    de.end()
        .map_err(|e| Problem::new("malformed-json", format!("the body is not valid JSON: {e}")))?;
    Ok(value)
}

pub(crate) fn path_to_pointer(path: &serde_path_to_error::Path) -> String {
    use serde_path_to_error::Segment;
    let mut out = String::new();
    for seg in path.iter() {
        match seg {
            Segment::Seq { index } => out.push_str(&format!("/{index}")),
            Segment::Map { key } => out.push_str(&format!("/{}", escape_token(key))),
            Segment::Enum { variant } => out.push_str(&format!("/{}", escape_token(variant))),
            Segment::Unknown => {}
        }
    }
    out
}

/// Turns serde's messages into a pointer at the field and a plainer sentence.
pub(crate) fn explain(mut pointer: String, msg: &str) -> (String, String) {
    // serde appends " at line L column C"; the pointer says where.
    let msg = msg.split(" at line ").next().unwrap_or(msg).to_string();
    if let Some(rest) = msg.strip_prefix("missing field `") {
        if let Some(name) = rest.split('`').next() {
            pointer.push('/');
            pointer.push_str(&escape_token(name));
            return (pointer, "required field is missing".to_string());
        }
    }
    if msg.contains("untagged enum Axis") {
        return (
            pointer,
            "must be {\"start\": number, \"stop\": number, \"count\": integer ≥ 1} or {\"values\": [numbers]}"
                .to_string(),
        );
    }
    if pointer == "/directions" || pointer.is_empty() && msg.contains("variant") {
        return (
            "/directions".to_string(),
            format!(
                "must hold exactly one of: pairs, angle_pairs, grid, isotropic_grid, rusinkiewicz, merl ({msg})"
            ),
        );
    }
    (pointer, msg)
}

fn parse_param(v: &serde_json::Value) -> Option<ParamInput> {
    match v {
        serde_json::Value::Number(n) => n.as_f64().map(ParamInput::Number),
        serde_json::Value::String(s) => Some(ParamInput::Name(s.clone())),
        serde_json::Value::Array(a) => a
            .iter()
            .map(|x| x.as_f64())
            .collect::<Option<Vec<f64>>>()
            .map(ParamInput::Array),
        _ => None,
    }
}

fn validate(st: &SharedState, req: EvaluateRequest, format: Format) -> Result<Job, Problem> {
    let Some(model) = brdf::models::find(&req.model) else {
        let names: Vec<&str> = brdf::models::MODELS.iter().map(|m| m.info().name).collect();
        return Err(Problem::field(
            "/model",
            format!(
                "unknown model `{}`; one of: {}",
                req.model,
                names.join(", ")
            ),
        ));
    };
    let info = model.info();

    // The work limit comes first: nothing is validated or allocated for a refused request.
    let count = req.directions.count();
    let limit = st.config.max_evaluations;
    if count > limit {
        let detail = format!(
            "{count} direction pairs exceed the limit of {limit} per request (--max-evaluations / REFLECTANCE_MAX_EVALUATIONS)"
        );
        return Err(Problem::new("work-limit", detail.clone())
            .with_errors(vec![FieldIssue::new("/directions", detail)]));
    }

    let mut errors: Vec<FieldIssue> = Vec::new();
    let kind = req.directions.kind();
    let is_merl = matches!(req.directions, DirectionsInput::Merl(_));
    let directions = match req.directions.validate() {
        Ok(d) => Some(d),
        Err(es) => {
            errors.extend(
                es.into_iter()
                    .map(|e| FieldIssue::new(format!("/directions{}", e.pointer), e.detail)),
            );
            None
        }
    };
    if format == Format::Merl && !is_merl {
        errors.push(FieldIssue::new(
            "/directions",
            "the MERL .binary format needs the MERL layout: \"directions\": {\"merl\": {}}",
        ));
    }

    // Parameters: shape first (number, [r, g, b] or name), then the model's catalogue.
    let mut inputs: Vec<(String, ParamInput)> = Vec::new();
    for (name, v) in &req.params {
        match parse_param(v) {
            Some(p) => inputs.push((name.clone(), p)),
            None => errors.push(FieldIssue::new(
                format!("/params/{}", escape_token(name)),
                "must be a number, an array [r, g, b] of numbers, or a name",
            )),
        }
    }
    let resolved =
        match Params::resolve(info.parameters, inputs.iter().map(|(k, v)| (k.as_str(), v))) {
            Ok(p) => Some(p),
            Err(es) => {
                errors.extend(es.into_iter().map(|e| {
                    FieldIssue::new(format!("/params/{}", escape_token(&e.param)), e.detail)
                }));
                None
            }
        };

    let all = info.all_components();
    let components = match &req.components {
        None => all,
        Some(list) if list.is_empty() => {
            errors.push(FieldIssue::new(
                "/components",
                "must name at least one component (leave it out for all)",
            ));
            all
        }
        Some(list) => {
            let mut set = Components::NONE;
            let names: Vec<&str> = info.components.iter().map(|c| c.name()).collect();
            for (i, name) in list.iter().enumerate() {
                match Component::from_name(name).filter(|c| all.has(*c)) {
                    Some(c) => set = set.with(c),
                    None => errors.push(FieldIssue::new(
                        format!("/components/{i}"),
                        format!(
                            "`{name}` is not a component of {}; it has: {}",
                            info.name,
                            names.join(", ")
                        ),
                    )),
                }
            }
            set
        }
    };

    let precision = match req.precision.as_deref() {
        None | Some("reference") => Precision::Reference,
        Some("fast") => Precision::Fast,
        Some(other) => {
            errors.push(FieldIssue::new(
                "/precision",
                format!("`{other}` is not one of: reference, fast"),
            ));
            Precision::Reference
        }
    };
    let dtype = match req.dtype.as_deref() {
        None => None,
        Some(s) => match Dtype::parse(s) {
            Some(d) => Some(d),
            None => {
                errors.push(FieldIssue::new(
                    "/dtype",
                    format!("`{s}` is not one of: {}", Dtype::NAMES.join(", ")),
                ));
                None
            }
        },
    };
    if format == Format::Merl && dtype.is_some_and(|d| d != Dtype::F64) {
        errors.push(FieldIssue::new(
            "/dtype",
            "the MERL .binary file always holds float64",
        ));
    }

    let brdf = match &resolved {
        Some(p) => match model.prepare(p) {
            Ok(b) => Some(b),
            Err(e) => {
                errors.push(FieldIssue::new(
                    format!("/params/{}", escape_token(&e.param)),
                    e.detail,
                ));
                None
            }
        },
        None => None,
    };
    if let Some(b) = &brdf {
        if precision == Precision::Fast && b.fast().is_none() {
            errors.push(FieldIssue::new(
                "/precision",
                format!(
                    "precision \"fast\" is not available for model {}; use \"reference\"",
                    info.name
                ),
            ));
        }
    }

    match (errors.is_empty(), brdf, directions, resolved) {
        (true, Some(brdf), Some(directions), Some(resolved)) => {
            let params = resolved
                .iter()
                .map(|(k, v)| {
                    (
                        k.to_string(),
                        serde_json::to_value(v).unwrap_or(serde_json::Value::Null),
                    )
                })
                .collect();
            Ok(Job {
                model: info.name,
                brdf,
                params,
                directions,
                kind,
                components,
                options: EvalOptions {
                    components,
                    cosine_weighted: req.cosine_weighted,
                    precision,
                },
                format,
                dtype,
            })
        }
        _ => Err(Problem::validation(errors)),
    }
}

/// Which MERL bins are valid, computed once per process.
fn merl_valid() -> &'static [bool] {
    static VALID: OnceLock<Vec<bool>> = OnceLock::new();
    VALID.get_or_init(|| {
        (0..merl::LEN)
            .map(|i| merl::bin_directions(i).is_some())
            .collect()
    })
}

fn eval_error(e: EvalError) -> Failure {
    match e {
        EvalError::Cancelled => Failure::Cancelled,
        EvalError::FastUnsupported => Failure::Problem(Problem::field(
            "/precision",
            "precision \"fast\" is not available for this model; use \"reference\"",
        )),
        other => {
            tracing::error!(error = %other, "core refused a validated job");
            Failure::Problem(Problem::new(
                "internal",
                "internal error; the incident was logged",
            ))
        }
    }
}

fn non_finite(job: &Job) -> Failure {
    tracing::error!(
        model = job.model,
        params = %serde_json::Value::Object(job.params.clone()),
        "core bug: non-finite value in a table; refusing to send it"
    );
    Failure::Problem(Problem::new(
        "internal",
        "the evaluation produced a non-finite value (a bug in the model, logged); nothing was sent",
    ))
}

/// Evaluates into a fresh buffer with `pre` leading elements left for a preamble.
fn eval_buffer<E: TableElement>(
    job: &Job,
    pre: usize,
    cancel: &AtomicBool,
) -> Result<Vec<E>, Failure> {
    let n = 3 * job.directions.len();
    let mut buf = vec![E::default(); pre + n];
    brdf::evaluate_into(
        job.brdf.as_ref(),
        &job.directions,
        &job.options,
        &mut buf[pre..],
        cancel,
    )
    .map_err(eval_error)?;
    Ok(buf)
}

fn compute(job: Job, cancel: &AtomicBool) -> Result<Encoded, Failure> {
    match (job.format, job.dtype) {
        (Format::Json, None | Some(Dtype::F64)) => json_answer::<f64>(job, cancel),
        (Format::Json, Some(Dtype::F32)) => json_answer::<f32>(job, cancel),
        (Format::Json, Some(Dtype::F16)) => json_answer::<half::f16>(job, cancel),
        (Format::Npy | Format::Raw, Some(Dtype::F64)) => binary_answer::<f64>(job, cancel),
        (Format::Npy | Format::Raw, None | Some(Dtype::F32)) => binary_answer::<f32>(job, cancel),
        (Format::Npy | Format::Raw, Some(Dtype::F16)) => binary_answer::<half::f16>(job, cancel),
        (Format::Merl, _) => merl_answer(job, cancel),
    }
}

fn table_shape(job: &Job) -> Vec<usize> {
    let mut shape = job.directions.shape();
    shape.push(3);
    shape
}

fn component_names(c: Components) -> Vec<&'static str> {
    c.list().into_iter().map(|c| c.name()).collect()
}

/// Headers every binary answer carries (JSON carries the same in its body).
fn describe(job: &Job, dtype: &str) -> Vec<(&'static str, String)> {
    let shape: Vec<String> = table_shape(job).iter().map(|d| d.to_string()).collect();
    let mut h = vec![
        ("x-model", job.model.to_string()),
        ("x-precision", job.options.precision.name().to_string()),
        ("x-components", component_names(job.components).join(",")),
        ("x-cosine-weighted", job.options.cosine_weighted.to_string()),
        ("x-reciprocal", job.brdf.reciprocal().to_string()),
        ("x-directions", job.kind.to_string()),
        ("x-shape", shape.join(",")),
        ("x-channels", "r,g,b".to_string()),
        ("x-dtype", dtype.to_string()),
    ];
    if matches!(job.directions, Directions::Merl) {
        h.push(("x-sampling", "bin_lower_edge".to_string()));
    }
    h
}

fn ms(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}

fn binary_answer<E>(job: Job, cancel: &AtomicBool) -> Result<Encoded, Failure>
where
    E: TableElement,
{
    let dtype = E::DTYPE;
    let shape = table_shape(&job);
    let preamble = match job.format {
        Format::Npy => encode::npy_preamble(dtype, &shape),
        _ => Vec::new(),
    };
    let pre = preamble.len() / std::mem::size_of::<E>();
    let t0 = Instant::now();
    let mut buf = eval_buffer::<E>(&job, pre, cancel)?;
    let eval_ms = ms(t0);
    let t1 = Instant::now();
    if !all_finite(&buf[pre..]) {
        return Err(non_finite(&job));
    }
    encode::write_preamble(&mut buf, &preamble);
    let values = (buf.len() - pre) as u64;
    let body = PodBytes(buf).into_bytes();
    let mut headers = describe(&job, dtype.descr());
    if job.format == Format::Npy {
        headers.push((
            "content-disposition",
            format!("attachment; filename=\"{}.npy\"", job.model),
        ));
    }
    Ok(Encoded {
        body,
        content_type: job.format.media_type(),
        headers,
        eval_ms,
        encode_ms: ms(t1),
        values,
    })
}

fn merl_answer(job: Job, cancel: &AtomicBool) -> Result<Encoded, Failure> {
    let t0 = Instant::now();
    let buf = eval_buffer::<f64>(&job, 0, cancel)?;
    let eval_ms = ms(t0);
    let t1 = Instant::now();
    if !all_finite(&buf) {
        return Err(non_finite(&job));
    }
    let valid = merl_valid();
    let bytes = encode::merl_binary(&buf, |i| valid[i]);
    let mut headers = describe(&job, "<f8");
    headers.push((
        "x-merl-scale",
        "1500,1304.3478260869565,903.6144578313254".to_string(),
    ));
    headers.push((
        "content-disposition",
        format!("attachment; filename=\"{}.binary\"", job.model),
    ));
    Ok(Encoded {
        body: Bytes::from(bytes),
        content_type: Format::Merl.media_type(),
        headers,
        eval_ms,
        encode_ms: ms(t1),
        values: buf.len() as u64,
    })
}

#[derive(Serialize)]
struct Timing<'a> {
    eval_ms: f64,
    #[serde(serialize_with = "encode_elapsed")]
    encode_ms: &'a EncodeClock,
}

/// Measures the encoding time at the moment it is written, after `values`.
struct EncodeClock {
    start: Instant,
    measured: Cell<f64>,
}

fn encode_elapsed<S: serde::Serializer>(c: &&EncodeClock, s: S) -> Result<S::Ok, S::Error> {
    let v = ms(c.start);
    c.measured.set(v);
    s.serialize_f64(v)
}

#[derive(Serialize)]
struct JsonAnswer<'a, V: Serialize> {
    model: &'a str,
    precision: &'a str,
    components: Vec<&'static str>,
    cosine_weighted: bool,
    reciprocal: bool,
    params: &'a serde_json::Map<String, serde_json::Value>,
    directions: &'a str,
    #[serde(skip_serializing_if = "Option::is_none")]
    sampling: Option<&'a str>,
    shape: Vec<usize>,
    channels: [&'a str; 3],
    dtype: &'a str,
    values: V,
    timing: Timing<'a>,
}

fn json_answer<E>(job: Job, cancel: &AtomicBool) -> Result<Encoded, Failure>
where
    E: TableElement,
    for<'a> JsonValues<'a, E>: Serialize,
{
    let t0 = Instant::now();
    let buf = eval_buffer::<E>(&job, 0, cancel)?;
    let eval_ms = ms(t0);
    let clock = EncodeClock {
        start: Instant::now(),
        measured: Cell::new(0.0),
    };
    if !all_finite(&buf) {
        return Err(non_finite(&job));
    }
    let answer = JsonAnswer {
        model: job.model,
        precision: job.options.precision.name(),
        components: component_names(job.components),
        cosine_weighted: job.options.cosine_weighted,
        reciprocal: job.brdf.reciprocal(),
        params: &job.params,
        directions: job.kind,
        sampling: matches!(job.directions, Directions::Merl).then_some("bin_lower_edge"),
        shape: table_shape(&job),
        channels: ["r", "g", "b"],
        dtype: E::DTYPE.name(),
        values: JsonValues(&buf),
        timing: Timing {
            eval_ms,
            encode_ms: &clock,
        },
    };
    // About 20 bytes per value.
    let mut out = Vec::with_capacity(512 + 20 * buf.len());
    if let Err(e) = serde_json::to_writer(&mut out, &answer) {
        tracing::error!(error = %e, "JSON encoding failed");
        return Err(Failure::Problem(Problem::new(
            "internal",
            "internal error; the incident was logged",
        )));
    }
    let headers = describe(&job, E::DTYPE.descr());
    Ok(Encoded {
        body: Bytes::from(out),
        content_type: "application/json",
        headers,
        eval_ms,
        encode_ms: clock.measured.get(),
        values: buf.len() as u64,
    })
}
