//! Where CPU work runs: on the blocking pool under the request deadline, one evaluation slot
//! and its share of the memory budget per job, in one of two thread pools ([`Lane`]) so that
//! small tables never queue behind a large lookup table; or inline on the request's task for
//! jobs too small to be worth the hand-off. The work stops (through its cancel flag) when the
//! deadline passes or when the request goes away (the client disconnected, or shutdown).

use crate::problem::{FieldError, Problem};
use crate::state::SharedState;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::Duration;
use tokio::sync::OwnedSemaphorePermit;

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

/// The thread pool a job's parallel work runs in. Each lane has a thread per core; the
/// operating system shares the cores between the lanes, so a table request starts at once
/// even while a lookup table keeps every batch thread busy.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lane {
    /// `/v1/evaluate`: tables that finish in milliseconds to seconds.
    Interactive,
    /// `/v1/albedo`, `/v1/lut`: quadrature that may take the whole deadline.
    Batch,
}

impl Lane {
    fn pool(self) -> Option<&'static rayon::ThreadPool> {
        static POOLS: OnceLock<[Option<rayon::ThreadPool>; 2]> = OnceLock::new();
        let pools = POOLS.get_or_init(|| {
            let make = |name: &'static str| {
                rayon::ThreadPoolBuilder::new()
                    .thread_name(move |i| format!("{name}-{i}"))
                    .build()
                    .map_err(|e| tracing::error!(error = %e, "cannot start a thread pool"))
                    .ok()
            };
            [make("interactive"), make("batch")]
        });
        pools[self as usize].as_ref()
    }
}

/// Raises the cancel flag when dropped: when the request's future goes away before its work
/// is done (the client disconnected, the process is shutting down), the work stops too.
struct CancelOnDrop(Arc<AtomicBool>);

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

/// The memory an answer may hold until it is sent, from the budget (`--memory-budget-bytes`).
pub fn reserve_memory(
    st: &SharedState,
    bytes: u64,
    pointer: &str,
) -> Result<OwnedSemaphorePermit, Problem> {
    let budget = st.config.memory_budget_bytes;
    let units = bytes.div_ceil(crate::state::MEMORY_UNIT);
    if bytes > budget || units > u32::MAX as u64 {
        let detail = format!(
            "the answer would hold about {bytes} bytes, more than the memory budget of {budget} bytes (--memory-budget-bytes / REFLECTANCE_MEMORY_BUDGET_BYTES); ask for fewer values"
        );
        return Err(Problem::new("work-limit", detail.clone())
            .with_errors(vec![FieldError::new(pointer, detail)]));
    }
    st.memory
        .clone()
        .try_acquire_many_owned(units as u32)
        .map_err(|_| {
            st.metrics.shed.fetch_add(1, Ordering::Relaxed);
            Problem::new(
                "overloaded",
                "the answers in flight hold the whole memory budget; retry shortly",
            )
            .retry_after(1)
        })
}

/// Where a job runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Placement {
    /// On the request's own task, without a slot: a table of a few pairs costs
    /// microseconds, less than the hand-off to the pool, so small requests are never shed
    /// behind large ones.
    Inline,
    /// On the blocking pool, holding a slot, in this lane.
    Pool(Lane),
}

/// How a job on the pool takes its evaluation slot.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SlotWait {
    /// At once or never: a new request is shed with 503 + `Retry-After` (no queue).
    Shed,
    /// Waits for a free slot, within the job's time: the later pieces of a streamed answer,
    /// whose request was admitted already (shedding them would break an answer half sent).
    Queue,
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
    match placement {
        Placement::Inline => work(&AtomicBool::new(false)).map_err(|f| failure_problem(st, f)),
        Placement::Pool(lane) => run_in(st, what, lane, SlotWait::Shed, st.deadline(), work).await,
    }
}

/// [`run`] on the pool in `lane`, taking the slot as `slot` says, within `within` (the
/// deadline, or what is left of it; waiting for a slot counts). Dropping the returned future
/// (the client went away) raises the cancel flag.
pub async fn run_in<T, F>(
    st: &SharedState,
    what: &'static str,
    lane: Lane,
    slot: SlotWait,
    within: Duration,
    work: F,
) -> Result<T, Problem>
where
    T: Send + 'static,
    F: FnOnce(&AtomicBool) -> Result<T, Failure> + Send + 'static,
{
    let deadline = tokio::time::Instant::now() + within;
    let permit = match slot {
        SlotWait::Shed => st.slots.clone().try_acquire_owned().ok(),
        SlotWait::Queue => {
            match tokio::time::timeout_at(deadline, st.slots.clone().acquire_owned()).await {
                Err(_elapsed) => return Err(deadline_problem(st)),
                Ok(permit) => permit.ok(),
            }
        }
    };
    let Some(permit) = permit else {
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
    let _cancel_on_drop = CancelOnDrop(cancel.clone());
    let cancel_task = cancel.clone();
    let st_task = *st;
    let handle = tokio::task::spawn_blocking(move || {
        let _permit = permit;
        st_task.metrics.in_flight.fetch_add(1, Ordering::Relaxed);
        let started = std::time::Instant::now();
        let out = match lane.pool() {
            Some(pool) => pool.install(|| work(&cancel_task)),
            None => work(&cancel_task),
        };
        st_task.metrics.in_flight.fetch_sub(1, Ordering::Relaxed);
        if matches!(out, Err(Failure::Cancelled)) {
            st_task.metrics.cancelled.fetch_add(1, Ordering::Relaxed);
            tracing::warn!(
                what,
                ran_ms = started.elapsed().as_secs_f64() * 1e3,
                "work cancelled (deadline, client gone or shutdown)"
            );
        }
        out
    });
    match tokio::time::timeout_at(deadline, handle).await {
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
