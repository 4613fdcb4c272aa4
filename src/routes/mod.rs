//! One module per endpoint; [`meta`] holds the small operational ones.

pub mod albedo;
pub mod evaluate;
pub mod fit;
pub mod lut;
pub mod measured;
pub mod measured_albedo;
pub mod meta;
pub mod plot;

use crate::answer::Encoded;
use crate::problem::{FieldError, Problem};
use crate::state::SharedState;
use std::sync::atomic::Ordering;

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
