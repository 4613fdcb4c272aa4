//! `"model": "measured"` on `/v1/evaluate`: a MERL material, sent as the `data` part of a
//! multipart request, looked up at the request's directions (`brdf::measured`: the MERL
//! reference code's nearest bin, or trilinear). Directions in unmeasured bins get no value:
//! JSON lists them in `unmeasured` (row-major pair indices) and carries 0 there, binary
//! answers carry −1.0 (MERL's own mark) and count them in `X-Unmeasured`.

use crate::answer::{ms_since, Encoded, JSON_BYTES_PER_NUMBER, METADATA_BYTES};
use crate::encode::{self, npy, JsonValues};
use crate::extract::Upload;
use crate::format::Format;
use crate::pool::{self, Failure, Lane, Placement};
use crate::problem::{FieldError, Problem};
use crate::state::SharedState;
use axum::body::Bytes;
use brdf::measured::{measured_options, Interpolation, NEEDS_MATERIAL};
use brdf::{Dtype, EvaluateRequest};
use serde::Serialize;
use std::time::Instant;

pub use brdf::measured::MEASURED;

pub async fn evaluate(
    st: &SharedState,
    format: Format,
    req: EvaluateRequest,
    data: Option<Upload>,
) -> Result<Encoded, Problem> {
    let pairs = req.pairs();
    super::evaluate::admit_pairs(st, pairs).map_err(|p| p.timed(0.0))?;
    let memory = pool::reserve_memory(
        st,
        pairs
            .saturating_mul(3 * (8 + JSON_BYTES_PER_NUMBER))
            .saturating_add(METADATA_BYTES),
        "/directions",
    )
    .map_err(|p| p.timed(0.0))?;
    let mut errors = Vec::new();
    let Some(data) = data else {
        return Err(Problem::field("/model", NEEDS_MATERIAL).timed(0.0));
    };
    let interpolation = measured_options("", &req.params, req.components.is_some(), &mut errors);
    if req.precision.as_deref().is_some_and(|p| p != "reference") {
        errors.push(FieldError::new(
            "/precision",
            "a measured material is looked up, in f64: only \"reference\"",
        ));
    }
    if format == Format::Merl {
        errors.push(FieldError::new(
            "/directions",
            "a measured material is already a MERL file; ask for json, npy or raw",
        ));
    }
    let dtype = match req.dtype.as_deref().map(|s| (s, Dtype::parse(s))) {
        None => None,
        Some((_, Some(d))) => Some(d),
        Some((s, None)) => {
            errors.push(FieldError::new("/dtype", Dtype::unknown(s)));
            None
        }
    };
    let kind = req.directions.kind();
    let directions = match req.directions.validate_in_request() {
        Ok(d) => Some(d),
        Err(es) => {
            errors.extend(es);
            None
        }
    };
    let (Some(directions), true) = (directions, errors.is_empty()) else {
        return Err(Problem::from(errors).timed(0.0));
    };
    let cosine_weighted = req.cosine_weighted;
    let started = Instant::now();
    pool::run(
        st,
        "/v1/evaluate (measured)",
        Placement::Pool(Lane::Interactive),
        move |_cancel| {
            let material = data.read_merl()?;
            drop(data);
            let t0 = Instant::now();
            let mut values = vec![0.0f64; 3 * directions.len()];
            let mut unmeasured = Vec::new();
            material.evaluate(
                &directions,
                interpolation,
                cosine_weighted,
                &mut values,
                &mut unmeasured,
            );
            let eval_ms = ms_since(t0);
            if !values.iter().all(|v| v.is_finite()) {
                return Err(encode::non_finite(MEASURED, &"(a measured material)"));
            }
            let mut shape = directions.shape();
            shape.push(3);
            encode_answer(
                Answer {
                    values,
                    unmeasured,
                    shape,
                    kind,
                    interpolation,
                    cosine_weighted,
                },
                format,
                dtype,
                eval_ms,
            )
        },
    )
    .await
    .map(|encoded| encoded.holding(memory))
    .map_err(|p| p.timed(ms_since(started)))
}

struct Answer {
    values: Vec<f64>,
    unmeasured: Vec<usize>,
    shape: Vec<usize>,
    kind: &'static str,
    interpolation: Interpolation,
    cosine_weighted: bool,
}

#[derive(Serialize)]
struct Timing {
    eval_ms: f64,
    encode_ms: f64,
}

#[derive(Serialize)]
struct JsonAnswer<'a> {
    model: &'a str,
    precision: &'a str,
    cosine_weighted: bool,
    params: serde_json::Value,
    directions: &'a str,
    shape: &'a [usize],
    channels: [&'a str; 3],
    dtype: &'a str,
    values: JsonValues<'a, f64>,
    unmeasured: &'a [usize],
    timing: Timing,
}

fn encode_answer(
    a: Answer,
    format: Format,
    dtype: Option<Dtype>,
    eval_ms: f64,
) -> Result<Encoded, Failure> {
    let t1 = Instant::now();
    let mut headers = vec![
        (header_name!("x-model"), MEASURED.into()),
        (header_name!("x-precision"), "reference".into()),
        (
            header_name!("x-cosine-weighted"),
            a.cosine_weighted.to_string().into(),
        ),
        (header_name!("x-directions"), a.kind.into()),
        (header_name!("x-shape"), encode::join(&a.shape).into()),
        (header_name!("x-channels"), "r,g,b".into()),
        (
            header_name!("x-interpolation"),
            a.interpolation.name().into(),
        ),
        (
            header_name!("x-unmeasured"),
            a.unmeasured.len().to_string().into(),
        ),
    ];
    let values = a.values.len() as u64;
    let body = match format {
        Format::Json => {
            let rounded: Vec<f64> = match dtype {
                Some(Dtype::F32) => a.values.iter().map(|v| f64::from(*v as f32)).collect(),
                Some(Dtype::F16) => a
                    .values
                    .iter()
                    .map(|v| half::f16::from_f64(*v).to_f64())
                    .collect(),
                _ => a.values.clone(),
            };
            let answer = JsonAnswer {
                model: MEASURED,
                precision: "reference",
                cosine_weighted: a.cosine_weighted,
                params: serde_json::json!({"interpolation": a.interpolation.name()}),
                directions: a.kind,
                shape: &a.shape,
                channels: ["r", "g", "b"],
                dtype: dtype.unwrap_or(Dtype::F64).name(),
                values: JsonValues(&rounded),
                unmeasured: &a.unmeasured,
                timing: Timing {
                    eval_ms,
                    encode_ms: ms_since(t1),
                },
            };
            headers.push((
                header_name!("x-dtype"),
                dtype.unwrap_or(Dtype::F64).descr().into(),
            ));
            serde_json::to_vec(&answer).map_err(|e| encode::failed(&e.to_string()))?
        }
        _ => {
            let dtype = dtype.unwrap_or(Dtype::F32);
            let mut v: Vec<f64> = a.values;
            for &i in &a.unmeasured {
                v[3 * i..3 * i + 3].fill(-1.0);
            }
            headers.push((header_name!("x-dtype"), dtype.descr().into()));
            let npy_file = format == Format::Npy;
            if npy_file {
                headers.push((
                    header_name!("content-disposition"),
                    "attachment; filename=\"measured.npy\"".into(),
                ));
            }
            if dtype == Dtype::F64 {
                let mut out = if npy_file {
                    npy::preamble(dtype, &a.shape)
                } else {
                    Vec::new()
                };
                for x in &v {
                    out.extend_from_slice(&x.to_le_bytes());
                }
                out
            } else {
                let v32: Vec<f32> = v.iter().map(|x| *x as f32).collect();
                npy::encode(&v32, &a.shape, dtype, npy_file)
            }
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
