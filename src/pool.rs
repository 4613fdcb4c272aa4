//! Where CPU work runs: on the blocking pool under the request deadline, one evaluation slot
//! per job, or inline on the request's task for jobs too small to be worth the hand-off.

use crate::problem::Problem;
use crate::state::SharedState;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Why CPU work produced no answer.
pub enum Failure {
    Cancelled,
    Problem(Problem),
}

impl From<Problem> for Failure {
    fn from(p: Problem) -> Failure {
        Failure::Problem(p)
    }
}

/// Where a job runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Placement {
    /// On the request's own task, without a slot: a table of a few pairs costs
    /// microseconds, less than the hand-off to the pool, so small requests are never shed
    /// behind large ones.
    Inline,
    /// On the blocking pool, holding a slot.
    Pool,
}

/// Runs `work` where `placement` says. On the pool: takes an evaluation slot (or sheds with
/// 503 + `Retry-After`), runs under the request deadline, and raises the cancel flag when the
/// deadline passes so that the core stops. The slot is held until the work really stops,
/// even after a deadline answer, so the concurrency limit bounds CPU work, not answers.
pub async fn run<T, F>(
    st: &SharedState,
    what: &'static str,
    placement: Placement,
    work: F,
) -> Result<T, Problem>
where
    T: Send + 'static,
    F: FnOnce(&AtomicBool) -> Result<T, Failure> + Send + 'static,
{
    if placement == Placement::Inline {
        return work(&AtomicBool::new(false)).map_err(|f| failure_problem(st, f));
    }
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
        Ok(Err(join)) => Err(Problem::internal(&format!(
            "{what}: CPU task failed: {join}"
        ))),
        Ok(Ok(out)) => out.map_err(|f| failure_problem(st, f)),
    }
}

fn failure_problem(st: &SharedState, f: Failure) -> Problem {
    match f {
        Failure::Cancelled => deadline_problem(st),
        Failure::Problem(p) => p,
    }
}

fn deadline_problem(st: &SharedState) -> Problem {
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
