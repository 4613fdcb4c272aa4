//! `"model": "measured"` on `/v1/albedo`: the directional albedo of a MERL material sent as
//! the `data` part of a multipart request (`brdf::measured`: a fixed dense rule over the
//! measured bins only). Each point reports the share of the integration weight that fell in
//! unmeasured bins, so a value is never silently made of invented data.

use crate::answer::{ms_since, Encoded, JSON_BYTES_PER_NUMBER, METADATA_BYTES};
use crate::encode::{self, npy};
use crate::extract::Upload;
use crate::format::Format;
use crate::pool::{self, Failure, Lane, Placement};
use crate::problem::{FieldError, Problem};
use crate::state::SharedState;
use axum::body::Bytes;
use brdf::albedo::{AlbedoRequest, Over};
use brdf::measured::albedo::{ALBEDO_NODES_COS, ALBEDO_NODES_PHI};
use brdf::measured::{measured_options, Integrate, MeasuredAlbedo, MEASURED, NEEDS_MATERIAL};
use brdf::Dtype;
use rayon::prelude::*;
use serde::Serialize;
use std::sync::atomic::Ordering;
use std::time::Instant;

/// Lookups per point: the rule and its check with half the nodes per axis.
const LOOKUPS_PER_POINT: u64 =
    (ALBEDO_NODES_COS * ALBEDO_NODES_PHI + (ALBEDO_NODES_COS / 2) * (ALBEDO_NODES_PHI / 2)) as u64;

const INTEGRATION: &str = "Gauss-Legendre in cos(theta) (128 nodes) times the periodic \
    trapezoid rule in phi (360 nodes) over the hemisphere of the integrated direction, each \
    node looked up in the table; nodes in unmeasured bins are left out and their weight \
    reported as unmeasured_share";
const ERROR_ESTIMATE: &str = "per point and channel, |E - E with half the nodes per axis| (the \
    table is piecewise constant or linear, so this measures how well the rule resolves its bins)";

pub async fn albedo(
    st: &SharedState,
    format: Format,
    req: AlbedoRequest,
    data: Option<Upload>,
) -> Result<Encoded, Problem> {
    let points = req
        .theta_o
        .len()
        .max(1)
        .saturating_mul(req.phi_o.as_ref().map_or(1, |a| a.len().max(1)));
    super::admit_table_work(
        st,
        points.saturating_mul(LOOKUPS_PER_POINT),
        "/theta_o",
        "these points",
    )?;
    let memory = pool::reserve_memory(
        st,
        points
            .saturating_mul(8 * (8 + JSON_BYTES_PER_NUMBER))
            .saturating_add(METADATA_BYTES),
        "/theta_o",
    )
    .map_err(|p| p.timed(0.0))?;
    let Some(data) = data else {
        return Err(Problem::field("/model", NEEDS_MATERIAL).timed(0.0));
    };
    let mut errors = Vec::new();
    let interpolation = measured_options("", &req.params, req.components.is_some(), &mut errors);
    if req.accuracy.is_some() {
        errors.push(FieldError::new(
            "/accuracy",
            "a measured material is integrated with one fixed rule (128 x 360 nodes); leave it out",
        ));
    }
    req.theta_o.validate("/theta_o", &mut errors);
    if let Some(phi) = &req.phi_o {
        phi.validate("/phi_o", &mut errors);
    }
    req.dtype.check_f32_table("/dtype", &mut errors);
    if !errors.is_empty() {
        return Err(Problem::from(errors).timed(0.0));
    }
    let axis = |a: &brdf::directions::Axis| (0..a.len() as usize).map(|i| a.at(i)).collect();
    let theta_o: Vec<f64> = axis(&req.theta_o);
    let phi_o: Vec<f64> = req.phi_o.as_ref().map_or(vec![0.0], axis);
    let over = match req.integrate_over {
        Over::Incident => Integrate::OverWi,
        Over::Outgoing => Integrate::OverWo,
    };
    let answer = Meta {
        model: MEASURED,
        params: serde_json::json!({"interpolation": interpolation.name()}),
        integrate_over: req.integrate_over,
        shape: if req.phi_o.is_some() {
            vec![theta_o.len(), phi_o.len(), 3]
        } else {
            vec![theta_o.len(), 3]
        },
        phi_o: req.phi_o.is_some().then(|| phi_o.clone()),
        theta_o,
        channels: ["r", "g", "b"],
        rule: [ALBEDO_NODES_COS, ALBEDO_NODES_PHI],
        precision: "reference",
        integration: INTEGRATION,
        error_estimate: ERROR_ESTIMATE,
    };
    let dtype = req.dtype;
    let started = Instant::now();
    pool::run(
        st,
        "/v1/albedo (measured)",
        Placement::Pool(Lane::Batch),
        move |cancel| {
            let material = data.read_merl()?;
            drop(data);
            let t0 = Instant::now();
            let fixed: Vec<(f64, f64)> = answer
                .theta_o
                .iter()
                .flat_map(|&t| phi_o.iter().map(move |&p| (t, p)))
                .collect();
            // One point costs milliseconds: the cancel flag is polled between points.
            let results: Option<Vec<MeasuredAlbedo>> = fixed
                .par_iter()
                .map(|&point| {
                    if cancel.load(Ordering::Relaxed) {
                        return None;
                    }
                    material.albedo(&[point], over, interpolation).pop()
                })
                .collect();
            let results = results.ok_or(Failure::Cancelled)?;
            encode_answer(answer, &results, format, dtype, ms_since(t0))
        },
    )
    .await
    .map(|encoded| encoded.holding(memory))
    .map_err(|p| p.timed(ms_since(started)))
}

/// The answer's metadata (the JSON answer adds the per-point lists and the timing).
#[derive(Serialize)]
struct Meta {
    model: &'static str,
    params: serde_json::Value,
    integrate_over: Over,
    theta_o: Vec<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    phi_o: Option<Vec<f64>>,
    shape: Vec<usize>,
    channels: [&'static str; 3],
    /// Nodes in cos θ and in φ.
    rule: [usize; 2],
    precision: &'static str,
    integration: &'static str,
    error_estimate: &'static str,
}

#[derive(Serialize)]
struct Timing {
    eval_ms: f64,
    encode_ms: f64,
}

#[derive(Serialize)]
struct JsonAnswer<'a> {
    #[serde(flatten)]
    meta: &'a Meta,
    values: Vec<f64>,
    errors: Vec<f64>,
    max_error: f64,
    /// Per point, the share (0..1) of the rule's weight that fell in unmeasured bins.
    unmeasured_share: Vec<f64>,
    max_unmeasured_share: f64,
    timing: Timing,
}

fn encode_answer(
    meta: Meta,
    results: &[MeasuredAlbedo],
    format: Format,
    dtype: Dtype,
    eval_ms: f64,
) -> Result<Encoded, Failure> {
    let t1 = Instant::now();
    let values: Vec<f64> = results.iter().flat_map(|r| r.value).collect();
    let errors: Vec<f64> = results.iter().flat_map(|r| r.error).collect();
    if !values.iter().chain(&errors).all(|v| v.is_finite()) {
        return Err(encode::non_finite(MEASURED, &"(a measured material)"));
    }
    let shares: Vec<f64> = results.iter().map(|r| r.unmeasured_share).collect();
    let max_error = errors.iter().fold(0.0f64, |m, e| m.max(*e));
    let max_share = shares.iter().fold(0.0f64, |m, e| m.max(*e));
    let mut headers = vec![
        (header_name!("x-model"), MEASURED.into()),
        (header_name!("x-shape"), encode::join(&meta.shape).into()),
        (header_name!("x-channels"), "r,g,b".into()),
        (header_name!("x-precision"), "reference".into()),
        (header_name!("x-max-error"), format!("{max_error:e}").into()),
        (
            header_name!("x-max-unmeasured-share"),
            format!("{max_share}").into(),
        ),
    ];
    let count = values.len() as u64;
    let body = match format {
        Format::Json => {
            headers.push((header_name!("x-dtype"), Dtype::F64.descr().into()));
            let answer = JsonAnswer {
                meta: &meta,
                values,
                errors,
                max_error,
                unmeasured_share: shares,
                max_unmeasured_share: max_share,
                timing: Timing {
                    eval_ms,
                    encode_ms: ms_since(t1),
                },
            };
            serde_json::to_vec(&answer).map_err(|e| encode::failed(&e.to_string()))?
        }
        _ => {
            headers.push((header_name!("x-dtype"), dtype.descr().into()));
            let npy_file = format == Format::Npy;
            if npy_file {
                headers.push((
                    header_name!("content-disposition"),
                    "attachment; filename=\"measured_albedo.npy\""
                        .to_string()
                        .into(),
                ));
            }
            npy::encode_f64(&values, &meta.shape, dtype, npy_file)?
        }
    };
    Ok(Encoded {
        body: Bytes::from(body),
        content_type: format.media_type(),
        headers,
        eval_ms,
        encode_ms: ms_since(t1),
        values: count,
    })
}
