//! The state every handler shares: settings, metrics, the evaluation slots and the
//! draining flag.

use crate::config::Config;
use crate::metrics::Metrics;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::Semaphore;

pub struct AppState {
    pub config: Config,
    pub metrics: Metrics,
    /// One permit per evaluation allowed to run at once.
    pub slots: Arc<Semaphore>,
    /// Set on SIGTERM/Ctrl-C: `/readyz` answers 503 from then on.
    pub draining: AtomicBool,
    next_id: AtomicU64,
}

pub type SharedState = Arc<AppState>;

impl AppState {
    pub fn new(config: Config) -> SharedState {
        let slots = Arc::new(Semaphore::new(config.concurrency()));
        Arc::new(AppState {
            config,
            metrics: Metrics::default(),
            slots,
            draining: AtomicBool::new(false),
            next_id: AtomicU64::new(1),
        })
    }

    pub fn deadline(&self) -> Duration {
        Duration::from_millis(self.config.deadline_ms)
    }

    /// A fresh request id for requests that bring none.
    pub fn next_request_id(&self) -> String {
        format!("{:016x}", self.next_id.fetch_add(1, Ordering::Relaxed))
    }
}
