//! Command line and environment: every setting is a flag and a `REFLECTANCE_*` variable.

use clap::ValueEnum;
use std::net::SocketAddr;
use std::path::PathBuf;

/// Default body limit: 8 MiB, room for about 200,000 explicit direction pairs.
pub const DEFAULT_MAX_BODY_BYTES: usize = 8 * 1024 * 1024;
/// Default body limit of the routes that take an uploaded measurement (`/v1/fit`, and
/// `/v1/evaluate`, `/v1/albedo` with `"model": "measured"`): a MERL file is 34,992,012 bytes.
pub const DEFAULT_MAX_UPLOAD_BYTES: usize = 64 * 1024 * 1024;
/// Default work limit of `/v1/fit`, in model evaluations (the core's estimate): a fit of
/// every model to a whole MERL material needs about a tenth of it.
pub const DEFAULT_MAX_FIT_WORK: u64 = 400_000_000;
/// Default work limit in direction pairs per request (each pair gives 3 channel values).
/// It admits the whole MERL layout (1,458,000 pairs).
pub const DEFAULT_MAX_EVALUATIONS: u64 = 2_000_000;
pub const DEFAULT_DEADLINE_MS: u64 = 30_000;
/// Default cost limit of `/v1/evaluate`, in units of one reference `cook_torrance` evaluation
/// at its defaults (about 90 ns on one core here): the pair limit times the costliest variant
/// (`bagher_sgd` smith, 7.8 units, `bench/results/eval_cost.md`) rounded up, so every request
/// the pair limit admits is admitted, about 1.4 s of one core at most.
pub const DEFAULT_MAX_EVALUATE_COST: f64 = 16_000_000.0;
/// Default work limit of `/v1/albedo` and `/v1/lut`, in integrand evaluations (the core's
/// upper bound): a 1024 × 1024 DFG table with the diffuse channel at the default rule.
pub const DEFAULT_MAX_TABLE_WORK: u64 = 6_000_000_000;
/// Default cap on open connections (below the common 20,000 file-descriptor limit, with room
/// for the process's own files).
pub const DEFAULT_MAX_CONNECTIONS: usize = 4096;
/// Default time a client has to send its whole request head, its next body bytes, or to take
/// the next bytes of an answer (nginx closes such connections after 60 s).
pub const DEFAULT_IO_TIMEOUT_MS: u64 = 30_000;
/// Default cap on a request head (nginx: 4 × 8 KB).
pub const DEFAULT_MAX_HEADER_BYTES: usize = 32 * 1024;
/// Default time in-flight work gets after SIGTERM before it is cancelled: below the
/// deployment's 45 s grace period, with room for the drain delay.
pub const DEFAULT_SHUTDOWN_GRACE_MS: u64 = 30_000;
/// Default memory the answers in flight may hold at once (their tables and encoded bodies,
/// until sent): 640 MiB, which with the process's own ~50 MB stays inside the deployment's
/// 1 GiB limit.
pub const DEFAULT_MEMORY_BUDGET_BYTES: u64 = 640 * 1024 * 1024;
/// Default size from which `/v1/evaluate` answers are streamed in pieces instead of built
/// whole: 32 MiB (about 330,000 pairs as f64 JSON), so that a handful of whole answers in
/// flight stay a small part of the memory budget while small answers keep their exact
/// `Content-Length` and `Server-Timing`.
pub const DEFAULT_STREAM_BYTES: u64 = 32 * 1024 * 1024;
/// 64 MiB: a few hundred default tables (a 128 × 128 DFG table in f16 is 64 KiB as `.npy`,
/// about 0.5 MB as JSON).
pub const DEFAULT_CACHE_BYTES: u64 = 64 * 1024 * 1024;
/// Default bytes of idle table buffers kept for reuse (`--buffer-pool-bytes`): two MERL
/// tables of f32, or one of f64 (the `.binary` format's).
pub const DEFAULT_BUFFER_POOL_BYTES: u64 = 64 * 1024 * 1024;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum LogFormat {
    Text,
    Json,
}

/// The server's settings.
#[derive(Clone, Debug, clap::Args)]
pub struct Config {
    /// Address to listen on (port 0 picks a free port).
    #[arg(long, env = "REFLECTANCE_ADDR", default_value = "127.0.0.1:8080")]
    pub addr: SocketAddr,

    /// Largest accepted request body, in bytes (413 beyond).
    #[arg(long, env = "REFLECTANCE_MAX_BODY_BYTES", default_value_t = DEFAULT_MAX_BODY_BYTES)]
    pub max_body_bytes: usize,

    /// Largest accepted upload (a multipart request with a measurement, or a `/v1/fit` body),
    /// in bytes (413 beyond).
    #[arg(long, env = "REFLECTANCE_MAX_UPLOAD_BYTES", default_value_t = DEFAULT_MAX_UPLOAD_BYTES)]
    pub max_upload_bytes: usize,

    /// Largest number of direction pairs one request may evaluate (422 beyond). Each pair
    /// gives three channel values.
    #[arg(long, env = "REFLECTANCE_MAX_EVALUATIONS", default_value_t = DEFAULT_MAX_EVALUATIONS)]
    pub max_evaluations: u64,

    /// Largest cost of one `/v1/evaluate` request: its pairs weighted by the model's measured
    /// cost per evaluation, in units of one reference `cook_torrance` evaluation at its
    /// defaults (422 beyond).
    #[arg(long, env = "REFLECTANCE_MAX_EVALUATE_COST", default_value_t = DEFAULT_MAX_EVALUATE_COST)]
    pub max_evaluate_cost: f64,

    /// Largest number of integrand evaluations one `/v1/albedo` or `/v1/lut` request may
    /// need, as the core bounds it before starting (422 beyond).
    #[arg(long, env = "REFLECTANCE_MAX_TABLE_WORK", default_value_t = DEFAULT_MAX_TABLE_WORK)]
    pub max_table_work: u64,

    /// Largest number of model evaluations one `/v1/fit` request may need, as the core
    /// estimates it before starting (422 beyond, saying how to ask for less).
    #[arg(long, env = "REFLECTANCE_MAX_FIT_WORK", default_value_t = DEFAULT_MAX_FIT_WORK)]
    pub max_fit_work: u64,

    /// Time allowed for one evaluation, in milliseconds; past it the work is cancelled and
    /// the answer is 503.
    #[arg(long, env = "REFLECTANCE_DEADLINE_MS", default_value_t = DEFAULT_DEADLINE_MS)]
    pub deadline_ms: u64,

    /// Evaluations that may run at once; more are refused at once with 503 and
    /// Retry-After. Default: twice the number of cores.
    #[arg(long, env = "REFLECTANCE_MAX_CONCURRENT")]
    pub max_concurrent: Option<usize>,

    /// Milliseconds to keep serving (with /readyz answering 503) after SIGTERM before the
    /// listener closes, so that a load balancer notices; in-flight requests always finish.
    #[arg(long, env = "REFLECTANCE_DRAIN_DELAY_MS", default_value_t = 0)]
    pub drain_delay_ms: u64,

    /// Open connections allowed at once. Beyond it a new connection displaces the oldest
    /// connection that has no request in flight (a slow or idle client); when every one is
    /// busy, the new one gets 503 and is closed.
    #[arg(long, env = "REFLECTANCE_MAX_CONNECTIONS", default_value_t = DEFAULT_MAX_CONNECTIONS)]
    pub max_connections: usize,

    /// Milliseconds a client has to send a whole request head (request line and headers);
    /// the connection is closed past it.
    #[arg(long, env = "REFLECTANCE_HEADER_TIMEOUT_MS", default_value_t = DEFAULT_IO_TIMEOUT_MS)]
    pub header_timeout_ms: u64,

    /// Milliseconds a request body may stall between two reads (408 past it).
    #[arg(long, env = "REFLECTANCE_BODY_TIMEOUT_MS", default_value_t = DEFAULT_IO_TIMEOUT_MS)]
    pub body_timeout_ms: u64,

    /// Milliseconds an answer may wait for the client to take its next bytes; the
    /// connection is closed past it (a client that never reads holds nothing for long).
    #[arg(long, env = "REFLECTANCE_WRITE_TIMEOUT_MS", default_value_t = DEFAULT_IO_TIMEOUT_MS)]
    pub write_timeout_ms: u64,

    /// Largest request head in bytes (431 beyond).
    #[arg(long, env = "REFLECTANCE_MAX_HEADER_BYTES", default_value_t = DEFAULT_MAX_HEADER_BYTES)]
    pub max_header_bytes: usize,

    /// Bytes the answers in flight may hold at once (tables and encoded bodies until sent).
    /// A request whose answer alone would exceed it gets 422; one that does not fit now, 503.
    #[arg(long, env = "REFLECTANCE_MEMORY_BUDGET_BYTES", default_value_t = DEFAULT_MEMORY_BUDGET_BYTES)]
    pub memory_budget_bytes: u64,

    /// `/v1/evaluate` answers estimated larger than this many bytes (JSON, `.npy`, raw; not
    /// MERL) are streamed in pieces computed as the client reads, holding only the pieces in
    /// flight of the memory budget, so they may be larger than the budget.
    #[arg(long, env = "REFLECTANCE_STREAM_BYTES", default_value_t = DEFAULT_STREAM_BYTES)]
    pub stream_bytes: u64,

    /// Bytes of `/v1/lut` and `/v1/albedo` answers kept in memory for repeated requests
    /// (least recently and least often used go first); 0 turns the cache off. Counted apart
    /// from the memory budget.
    #[arg(long, env = "REFLECTANCE_CACHE_BYTES", default_value_t = DEFAULT_CACHE_BYTES)]
    pub cache_bytes: u64,

    /// Bytes of table buffers (of 1 MiB and more) kept after their answers are sent, for the
    /// next tables to write into instead of fresh memory (whose page faults cost a MERL table
    /// a third of its evaluation time); 0 turns it off. Counted apart from the memory budget.
    #[arg(long, env = "REFLECTANCE_BUFFER_POOL_BYTES", default_value_t = DEFAULT_BUFFER_POOL_BYTES)]
    pub buffer_pool_bytes: u64,

    /// Milliseconds that in-flight requests get after SIGTERM (after the drain delay) before
    /// their work is cancelled and the process exits.
    #[arg(long, env = "REFLECTANCE_SHUTDOWN_GRACE_MS", default_value_t = DEFAULT_SHUTDOWN_GRACE_MS)]
    pub shutdown_grace_ms: u64,

    /// A file of bearer tokens, one per line (blank lines and `#` comments skipped). With
    /// tokens (from here or REFLECTANCE_AUTH_TOKENS), every route but /healthz, /readyz,
    /// /metrics and /version needs `Authorization: Bearer <token>` (401 otherwise).
    #[arg(long, env = "REFLECTANCE_AUTH_TOKENS_FILE")]
    pub auth_tokens_file: Option<PathBuf>,

    /// Bearer tokens, comma-separated (prefer the environment or the file: flags show in
    /// process lists).
    #[arg(
        long = "auth-token",
        env = "REFLECTANCE_AUTH_TOKENS",
        value_delimiter = ',',
        hide_env_values = true
    )]
    pub auth_tokens: Vec<String>,

    /// Log format.
    #[arg(long, env = "REFLECTANCE_LOG_FORMAT", value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,

    /// Write the bound address to this file once listening (for tests and scripts that
    /// start the server on port 0).
    #[arg(long, env = "REFLECTANCE_ADDR_FILE")]
    pub addr_file: Option<PathBuf>,
}

impl Config {
    /// Adds the tokens of `--auth-tokens-file` to `auth_tokens`.
    pub fn load_auth_tokens(&mut self) -> Result<(), String> {
        let Some(path) = &self.auth_tokens_file else {
            return Ok(());
        };
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read the token file {}: {e}", path.display()))?;
        self.auth_tokens.extend(
            text.lines()
                .map(str::trim)
                .filter(|l| !l.is_empty() && !l.starts_with('#'))
                .map(str::to_string),
        );
        if self.auth_tokens.iter().all(|t| t.trim().is_empty()) {
            return Err(format!("the token file {} holds no token", path.display()));
        }
        Ok(())
    }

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
            max_upload_bytes: DEFAULT_MAX_UPLOAD_BYTES,
            max_evaluations: DEFAULT_MAX_EVALUATIONS,
            max_evaluate_cost: DEFAULT_MAX_EVALUATE_COST,
            max_table_work: DEFAULT_MAX_TABLE_WORK,
            max_fit_work: DEFAULT_MAX_FIT_WORK,
            deadline_ms: DEFAULT_DEADLINE_MS,
            max_concurrent: None,
            drain_delay_ms: 0,
            max_connections: DEFAULT_MAX_CONNECTIONS,
            header_timeout_ms: DEFAULT_IO_TIMEOUT_MS,
            body_timeout_ms: DEFAULT_IO_TIMEOUT_MS,
            write_timeout_ms: DEFAULT_IO_TIMEOUT_MS,
            max_header_bytes: DEFAULT_MAX_HEADER_BYTES,
            memory_budget_bytes: DEFAULT_MEMORY_BUDGET_BYTES,
            stream_bytes: DEFAULT_STREAM_BYTES,
            cache_bytes: DEFAULT_CACHE_BYTES,
            buffer_pool_bytes: DEFAULT_BUFFER_POOL_BYTES,
            shutdown_grace_ms: DEFAULT_SHUTDOWN_GRACE_MS,
            auth_tokens_file: None,
            auth_tokens: Vec::new(),
            log_format: LogFormat::Text,
            addr_file: None,
        }
    }
}
