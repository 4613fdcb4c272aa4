//! One module per endpoint; [`meta`] holds the small operational ones.

pub mod albedo;
pub mod evaluate;
pub mod evaluate_stream;
pub mod fit;
pub mod lut;
pub mod measured;
pub mod measured_albedo;
pub mod meta;
pub mod plot;

use crate::answer::{ms_since, Encoded};
use crate::cache::AnswerKey;
use crate::pool::{self, Failure, Lane, Placement};
use crate::problem::{FieldError, Problem};
use crate::state::SharedState;
use axum::http::HeaderMap;
use axum::response::Response;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// The course of a validated `/v1/albedo` or `/v1/lut` request: the answer the client or the
/// cache already holds; else `work` on the batch pool, its answer holding `answer_bytes` of
/// the memory budget (refused with a problem at `pointer` when they do not fit), counted and
/// kept under its name.
async fn cached_table<F>(
    st: &SharedState,
    path: &'static str,
    key: Option<AnswerKey>,
    headers: &HeaderMap,
    answer_bytes: u64,
    pointer: &str,
    work: F,
) -> Result<Response, Problem>
where
    F: FnOnce(&AtomicBool) -> Result<Encoded, Failure> + Send + 'static,
{
    if let Some(answer) = key.and_then(|k| st.cache.answer(&k, headers)) {
        return Ok(answer);
    }
    let memory = pool::reserve_memory(st, answer_bytes, pointer).map_err(|p| p.timed(0.0))?;
    let started = Instant::now();
    let encoded = pool::run(st, path, Placement::Pool(Lane::Batch), work)
        .await
        .map_err(|p| p.timed(ms_since(started)))?;
    count_table_values(st, &encoded);
    Ok(st.cache.keep(key, encoded, memory))
}

/// The work limit of `/v1/albedo` and `/v1/lut`, checked before anything is validated or
/// allocated: `work` is the core's upper bound of integrand evaluations.
fn admit_table_work(st: &SharedState, work: u64, pointer: &str, what: &str) -> Result<(), Problem> {
    let limit = st.config.max_table_work;
    if work <= limit {
        return Ok(());
    }
    let detail = format!(
        "{what} need up to {work} integrand evaluations, over the limit of {limit} per request (--max-table-work / REFLECTANCE_MAX_TABLE_WORK)"
    );
    Err(Problem::new("work-limit", detail.clone())
        .with_errors(vec![FieldError::new(pointer, detail)])
        .timed(0.0))
}

fn count_table_values(st: &SharedState, encoded: &Encoded) {
    st.metrics
        .table_values
        .fetch_add(encoded.values, Ordering::Relaxed);
}
