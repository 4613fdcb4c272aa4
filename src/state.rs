//! The state every handler shares: settings, metrics, the evaluation slots and the
//! draining flag.

use crate::buffers::BufferPool;
use crate::cache::AnswerCache;
use crate::config::Config;
use crate::connections::Connections;
use crate::metrics::Metrics;
use axum::http::HeaderValue;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::Semaphore;

/// The memory budget is counted in units of this many bytes (a semaphore's permits).
pub const MEMORY_UNIT: u64 = 1024;

pub struct AppState {
    pub config: Config,
    pub metrics: Metrics,
    /// One permit per evaluation allowed to run at once.
    pub slots: Arc<Semaphore>,
    /// The memory budget of answers in flight, in [`MEMORY_UNIT`]s.
    pub memory: Arc<Semaphore>,
    /// Answers of `/v1/lut` and `/v1/albedo` kept for repeated requests.
    pub cache: AnswerCache,
    /// Table buffers kept for reuse ([`crate::buffers`]).
    pub buffers: Arc<BufferPool>,
    /// Set on SIGTERM/Ctrl-C: `/readyz` answers 503 from then on.
    pub draining: AtomicBool,
    /// The open connections (the listener admits them).
    pub connections: Arc<Connections>,
    next_id: AtomicU64,
}

/// The state lives as long as the process, so handlers share it by reference: copying a
/// `&'static` costs nothing, where each clone and drop of an `Arc` is an atomic update of a
/// counter that both runtime threads write (several per request).
pub type SharedState = &'static AppState;

impl AppState {
    /// Made once per process (the server, a command of the CLI; a test makes one per app)
    /// and never freed: it lives until the process ends.
    pub fn new(config: Config) -> SharedState {
        let slots = Arc::new(Semaphore::new(config.concurrency()));
        let units = (config.memory_budget_bytes / MEMORY_UNIT).min(Semaphore::MAX_PERMITS as u64);
        Box::leak(Box::new(AppState {
            memory: Arc::new(Semaphore::new(units as usize)),
            metrics: Metrics::new(
                crate::app::ROUTES
                    .iter()
                    .map(|r| r.path)
                    .chain([crate::observe::UNMATCHED]),
            ),
            cache: AnswerCache::new(config.cache_bytes),
            buffers: Arc::new(BufferPool::new(config.buffer_pool_bytes)),
            slots,
            draining: AtomicBool::new(false),
            connections: Connections::new(config.max_connections),
            next_id: AtomicU64::new(1),
            config,
        }))
    }

    pub fn deadline(&self) -> Duration {
        Duration::from_millis(self.config.deadline_ms)
    }

    /// A fresh request id for requests that bring none: 16 lower-case hex digits.
    pub fn next_request_id(&self) -> HeaderValue {
        let n = self.next_id.fetch_add(1, Ordering::Relaxed);
        let mut hex = [0u8; 16];
        for (i, digit) in hex.iter_mut().enumerate() {
            *digit = b"0123456789abcdef"[(n >> (60 - 4 * i)) as usize & 0xf];
        }
        // Hex digits are always a valid header value.
        HeaderValue::from_bytes(&hex).unwrap_or_else(|_| HeaderValue::from_static("invalid"))
    }
}
