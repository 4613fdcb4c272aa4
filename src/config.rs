//! Command line and environment: every setting is a flag and a `REFLECTANCE_*` variable.

use clap::ValueEnum;
use std::net::SocketAddr;
use std::path::PathBuf;

/// Default body limit: 8 MiB, room for about 200,000 explicit direction pairs.
pub const DEFAULT_MAX_BODY_BYTES: usize = 8 * 1024 * 1024;
/// Default work limit in direction pairs per request (each pair gives 3 channel values).
/// It admits the whole MERL layout (1,458,000 pairs).
pub const DEFAULT_MAX_EVALUATIONS: u64 = 2_000_000;
pub const DEFAULT_DEADLINE_MS: u64 = 30_000;
/// Default work limit of `/v1/albedo` and `/v1/lut`, in integrand evaluations (the core's
/// upper bound): a 1024 × 1024 DFG table with the diffuse channel at the default rule.
pub const DEFAULT_MAX_TABLE_WORK: u64 = 6_000_000_000;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum LogFormat {
    Text,
    Json,
}

/// The server's settings.
#[derive(Clone, Debug, clap::Args)]
pub struct Config {
    /// Address to listen on (port 0 picks a free port).
    #[arg(
        long,
        env = "REFLECTANCE_ADDR",
        default_value = "127.0.0.1:8080",
        global = true
    )]
    pub addr: SocketAddr,

    /// Largest accepted request body, in bytes (413 beyond).
    #[arg(long, env = "REFLECTANCE_MAX_BODY_BYTES", default_value_t = DEFAULT_MAX_BODY_BYTES, global = true)]
    pub max_body_bytes: usize,

    /// Largest number of direction pairs one request may evaluate (422 beyond). Each pair
    /// gives three channel values.
    #[arg(long, env = "REFLECTANCE_MAX_EVALUATIONS", default_value_t = DEFAULT_MAX_EVALUATIONS, global = true)]
    pub max_evaluations: u64,

    /// Largest number of integrand evaluations one `/v1/albedo` or `/v1/lut` request may
    /// need, as the core bounds it before starting (422 beyond).
    #[arg(long, env = "REFLECTANCE_MAX_TABLE_WORK", default_value_t = DEFAULT_MAX_TABLE_WORK, global = true)]
    pub max_table_work: u64,

    /// Time allowed for one evaluation, in milliseconds; past it the work is cancelled and
    /// the answer is 503.
    #[arg(long, env = "REFLECTANCE_DEADLINE_MS", default_value_t = DEFAULT_DEADLINE_MS, global = true)]
    pub deadline_ms: u64,

    /// Evaluations that may run at once; more are refused at once with 503 and
    /// Retry-After. Default: twice the number of cores.
    #[arg(long, env = "REFLECTANCE_MAX_CONCURRENT", global = true)]
    pub max_concurrent: Option<usize>,

    /// Milliseconds to keep serving (with /readyz answering 503) after SIGTERM before the
    /// listener closes, so that a load balancer notices; in-flight requests always finish.
    #[arg(
        long,
        env = "REFLECTANCE_DRAIN_DELAY_MS",
        default_value_t = 0,
        global = true
    )]
    pub drain_delay_ms: u64,

    /// Log format.
    #[arg(long, env = "REFLECTANCE_LOG_FORMAT", value_enum, default_value_t = LogFormat::Text, global = true)]
    pub log_format: LogFormat,

    /// Write the bound address to this file once listening (for tests and scripts that
    /// start the server on port 0).
    #[arg(long, env = "REFLECTANCE_ADDR_FILE", global = true)]
    pub addr_file: Option<PathBuf>,
}

impl Config {
    pub fn concurrency(&self) -> usize {
        self.max_concurrent
            .unwrap_or_else(|| {
                2 * std::thread::available_parallelism()
                    .map(|n| n.get())
                    .unwrap_or(1)
            })
            .max(1)
    }
}

impl Default for Config {
    fn default() -> Self {
        Config {
            addr: SocketAddr::from(([127, 0, 0, 1], 8080)),
            max_body_bytes: DEFAULT_MAX_BODY_BYTES,
            max_evaluations: DEFAULT_MAX_EVALUATIONS,
            max_table_work: DEFAULT_MAX_TABLE_WORK,
            deadline_ms: DEFAULT_DEADLINE_MS,
            max_concurrent: None,
            drain_delay_ms: 0,
            log_format: LogFormat::Text,
            addr_file: None,
        }
    }
}
