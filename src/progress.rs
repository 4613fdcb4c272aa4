//! A progress counter a caller may attach to a request as an extension (the command line
//! does, for its progress bar).

use std::sync::atomic::AtomicUsize;
use std::sync::Arc;

/// `total` is set once the job is validated (rows of a table, points of an albedo), `done`
/// counts finished ones.
#[derive(Clone, Debug, Default)]
pub struct Progress {
    pub done: Arc<AtomicUsize>,
    pub total: Arc<AtomicUsize>,
}
