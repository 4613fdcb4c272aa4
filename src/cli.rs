//! The command line: `serve` (the default) and the offline pipeline steps
//! `reflectance lut|table|albedo` (a request built from flags, or `--request FILE|-`;
//! `--out PATH`, `--format ...`), which need no running server. The request goes through the service's own router in
//! process (same validation, same problem bodies, same encoders), so the file holds exactly
//! the bytes the endpoint would answer with. Work limit and deadline are lifted: a build step
//! decides for itself how long it may take. A progress bar goes to stderr for jobs that take
//! more than a moment (when stderr is a terminal).

use crate::app::router;
use crate::config::Config;
use crate::progress::Progress;
use crate::state::AppState;
use axum::body::{to_bytes, Body};
use axum::http::{header, Request};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde_json::{json, Map, Value};
use std::io::{Read, Write};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tower::ServiceExt;

/// reflectance: a headless HTTP service that evaluates BRDFs and returns them as tables.
///
/// Without a subcommand it serves, taking `serve`'s flags.
#[derive(Clone, Debug, Parser)]
#[command(version, about, args_conflicts_with_subcommands = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    #[command(flatten)]
    pub config: Config,
}

#[derive(Clone, Debug, Subcommand)]
pub enum Command {
    /// Serve HTTP (the default when no subcommand is given).
    Serve(ServeArgs),
    /// GET /healthz; exit 0 when it answers 200, 1 otherwise.
    ///
    /// Used as the container's HEALTHCHECK (no shell or curl needed).
    Healthcheck {
        /// The server's address (an unspecified address such as 0.0.0.0 means loopback).
        #[arg(long, env = "REFLECTANCE_ADDR", default_value = "127.0.0.1:8080")]
        addr: SocketAddr,
        /// Give up after this many milliseconds.
        #[arg(long, default_value_t = 2000)]
        timeout_ms: u64,
    },
    /// Compute a lookup table (POST /v1/lut) without a server.
    ///
    /// The file holds the same bytes as the endpoint's answer. E.g. `reflectance lut dfg --model cook_torrance
    /// --param distribution=ggx --param geometry=smith --mapping perceptual --size 128
    /// --dtype f16 --out dfg.exr`, or `reflectance lut --request lut.json`.
    Lut(LutArgs),
    /// Compute a BRDF table (POST /v1/evaluate) without a server.
    ///
    /// E.g. `reflectance table --model ward --merl --out ward.binary`.
    Table(TableCmdArgs),
    /// Compute directional albedos (POST /v1/albedo) without a server.
    ///
    /// E.g. `reflectance albedo --model cook_torrance --points 32 --out albedo.npy`.
    Albedo(AlbedoArgs),
    /// Fit models to a measured material (POST /v1/fit) without a server.
    ///
    /// E.g. `reflectance fit gold-paint.binary --models all --tolerance 0.02 --out fit.json`;
    /// no deadline and no work limit, a progress bar on stderr.
    Fit(FitArgs),
    /// Regenerate (or check) the model-derived parts of openapi/openapi.json.
    ///
    /// The model-name enum and the per-model parameter schemas come from the registry.
    Openapi {
        /// The document to update.
        #[arg(long, default_value = "openapi/openapi.json")]
        path: PathBuf,
        /// Only check; exit 1 when the file is out of date.
        #[arg(long)]
        check: bool,
    },
}

#[derive(Clone, Debug, clap::Args)]
pub struct ServeArgs {
    #[command(flatten)]
    pub config: Config,
}

/// Where the request comes from and where the answer goes.
#[derive(Clone, Debug, clap::Args)]
pub struct TableArgs {
    /// The whole request body (JSON, as for the endpoint): a file, or `-` for standard
    /// input; instead of the flags that build one.
    #[arg(long)]
    pub request: Option<String>,
    /// Where to write the answer; standard output when absent or `-`.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Answer format: npy, raw, json, and exr (lut) or merl (table). Default: from the
    /// extension of --out (.npy, .exr, .json, .raw/.bin, .binary), else npy.
    #[arg(long)]
    pub format: Option<String>,
    /// No progress bar, no summary line.
    #[arg(long)]
    pub quiet: bool,
}

/// The model and its parameters, for requests built from flags.
#[derive(Clone, Debug, clap::Args)]
pub struct ModelArgs {
    /// The model (GET /v1/models lists them).
    #[arg(long)]
    pub model: Option<String>,
    /// A parameter, NAME=VALUE; VALUE is a number, a JSON array such as [0.1,0.2,0.3], or a
    /// name. Repeat for several.
    #[arg(long = "param", value_name = "NAME=VALUE")]
    pub params: Vec<String>,
    /// Storage type: f32 (default), f16 (f64 too for `table`).
    #[arg(long)]
    pub dtype: Option<String>,
}

#[derive(Clone, Debug, clap::Args)]
pub struct LutArgs {
    /// Table kind: dfg, albedo or albedo_average.
    pub kind: Option<String>,
    #[command(flatten)]
    pub model: ModelArgs,
    /// Mapping of the roughness axis: direct, perceptual or log.
    #[arg(long)]
    pub mapping: Option<String>,
    /// Table size: N (N × N) or WxH.
    #[arg(long)]
    pub size: Option<String>,
    /// Add the diffuse albedo as a third DFG channel.
    #[arg(long)]
    pub diffuse: bool,
    #[command(flatten)]
    pub io: TableArgs,
}

#[derive(Clone, Debug, clap::Args)]
pub struct TableCmdArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// The MERL layout (90 × 90 × 180 bins).
    #[arg(long)]
    pub merl: bool,
    /// Any `directions` object of /v1/evaluate, as JSON.
    #[arg(long, conflicts_with = "merl")]
    pub directions: Option<String>,
    /// Components to sum (comma-separated; default all).
    #[arg(long, value_delimiter = ',')]
    pub components: Vec<String>,
    /// reference (default) or fast.
    #[arg(long)]
    pub precision: Option<String>,
    #[command(flatten)]
    pub io: TableArgs,
}

#[derive(Clone, Debug, clap::Args)]
pub struct AlbedoArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// θo points evenly spaced over [0, π/2], both ends included.
    #[arg(long)]
    pub points: Option<u64>,
    /// Radial Gauss–Legendre nodes per point.
    #[arg(long)]
    pub nodes: Option<u64>,
    #[command(flatten)]
    pub io: TableArgs,
}

#[derive(Clone, Debug, clap::Args)]
pub struct FitArgs {
    /// The measured material: a MERL `.binary` file.
    pub material: Option<PathBuf>,
    /// The models to fit: `all` (default) or names, comma-separated.
    #[arg(long, default_value = "all")]
    pub models: String,
    /// What is minimised: e2 (default), e1 or rel_rms.
    #[arg(long)]
    pub metric: Option<String>,
    /// Measurements the optimiser sees (a stratified subsample), or `all`.
    #[arg(long)]
    pub samples: Option<String>,
    /// The largest acceptable error: the answer recommends the cheapest model within it.
    #[arg(long)]
    pub tolerance: Option<f64>,
    /// The arithmetic while fitting: reference (default) or fast.
    #[arg(long)]
    pub precision: Option<String>,
    #[command(flatten)]
    pub io: TableArgs,
}

/// `reflectance fit`: the request is `--request` (JSON with inline data) or built from the
/// flags, with the material as the `data` part of a multipart body.
pub fn fit(args: &FitArgs) -> ExitCode {
    const BOUNDARY: &str = "reflectance-cli-7f3a9c1e";
    let Some(path) = &args.material else {
        return match &args.io.request {
            Some(request) => match read_request(request) {
                Ok(body) => run_with_type("/v1/fit", body, "application/json", "json", &args.io),
                Err(e) => {
                    eprintln!("reflectance: cannot read the request {request}: {e}");
                    ExitCode::FAILURE
                }
            },
            None => {
                eprintln!("reflectance: give the material (a MERL .binary) or --request FILE");
                ExitCode::from(EXIT_BAD_REQUEST)
            }
        };
    };
    let material = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("reflectance: cannot read {}: {e}", path.display());
            return ExitCode::FAILURE;
        }
    };
    let mut request = Map::new();
    request.insert("data".into(), json!({"format": "merl"}));
    let models: Value = if args.models == "all" {
        json!("all")
    } else {
        json!(args.models.split(',').map(str::trim).collect::<Vec<_>>())
    };
    request.insert("models".into(), models);
    if let Some(m) = &args.metric {
        request.insert("metric".into(), json!(m));
    }
    if let Some(n) = &args.samples {
        let samples = n
            .parse::<u64>()
            .map(|n| json!(n))
            .unwrap_or_else(|_| json!(n));
        request.insert("samples".into(), samples);
    }
    if let Some(t) = args.tolerance {
        request.insert("tolerance".into(), json!(t));
    }
    if let Some(p) = &args.precision {
        request.insert("precision".into(), json!(p));
    }
    let mut body = Vec::with_capacity(material.len() + 1024);
    let mut part = |name: &str, ct: &str, bytes: &[u8]| {
        body.extend_from_slice(
            format!("--{BOUNDARY}\r\nContent-Disposition: form-data; name=\"{name}\"\r\nContent-Type: {ct}\r\n\r\n")
                .as_bytes(),
        );
        body.extend_from_slice(bytes);
        body.extend_from_slice(b"\r\n");
    };
    part(
        "request",
        "application/json",
        &serde_json::to_vec(&Value::Object(request)).unwrap_or_default(),
    );
    part("data", "application/octet-stream", &material);
    body.extend_from_slice(format!("--{BOUNDARY}--\r\n").as_bytes());
    let content_type = format!("multipart/form-data; boundary={BOUNDARY}");
    run_with_type("/v1/fit", body, &content_type, "json", &args.io)
}

/// A request built from flags (`None` when `--request` gives it whole).
trait RequestFlags {
    fn io(&self) -> &TableArgs;
    fn body(&self) -> Result<Option<Value>, String>;
}

fn model_body(m: &ModelArgs) -> Result<Map<String, Value>, String> {
    let mut body = Map::new();
    let model = m
        .model
        .as_ref()
        .ok_or("give --model (or the whole request with --request)")?;
    body.insert("model".into(), json!(model));
    let mut params = Map::new();
    for p in &m.params {
        let (name, value) = p
            .split_once('=')
            .ok_or_else(|| format!("--param {p}: expected NAME=VALUE"))?;
        // A number or an array as JSON, anything else as a name.
        let value = serde_json::from_str::<Value>(value)
            .ok()
            .filter(|v| v.is_number() || v.is_array())
            .unwrap_or_else(|| json!(value));
        params.insert(name.to_string(), value);
    }
    if !params.is_empty() {
        body.insert("params".into(), Value::Object(params));
    }
    if let Some(d) = &m.dtype {
        body.insert("dtype".into(), json!(d));
    }
    Ok(body)
}

impl RequestFlags for LutArgs {
    fn io(&self) -> &TableArgs {
        &self.io
    }
    fn body(&self) -> Result<Option<Value>, String> {
        let Some(kind) = &self.kind else {
            return Ok(None);
        };
        let mut body = model_body(&self.model)?;
        body.insert("kind".into(), json!(kind));
        if let Some(size) = &self.size {
            let dims: Result<Vec<u64>, _> = size.split(['x', 'X']).map(str::parse).collect();
            let dims = dims.map_err(|_| format!("--size {size}: expected N or WxH"))?;
            body.insert("size".into(), json!(dims));
        }
        if let Some(m) = &self.mapping {
            body.insert("roughness".into(), json!({"mapping": m}));
        }
        if self.diffuse {
            body.insert("diffuse".into(), json!(true));
        }
        Ok(Some(Value::Object(body)))
    }
}

impl RequestFlags for TableCmdArgs {
    fn io(&self) -> &TableArgs {
        &self.io
    }
    fn body(&self) -> Result<Option<Value>, String> {
        if self.model.model.is_none() && self.io.request.is_some() {
            return Ok(None);
        }
        let mut body = model_body(&self.model)?;
        let directions = match (&self.directions, self.merl) {
            (Some(d), _) => serde_json::from_str::<Value>(d)
                .map_err(|e| format!("--directions is not JSON: {e}"))?,
            (None, true) => json!({"merl": {}}),
            (None, false) => return Err("give --merl or --directions".into()),
        };
        body.insert("directions".into(), directions);
        if !self.components.is_empty() {
            body.insert("components".into(), json!(self.components));
        }
        if let Some(p) = &self.precision {
            body.insert("precision".into(), json!(p));
        }
        Ok(Some(Value::Object(body)))
    }
}

impl RequestFlags for AlbedoArgs {
    fn io(&self) -> &TableArgs {
        &self.io
    }
    fn body(&self) -> Result<Option<Value>, String> {
        if self.model.model.is_none() && self.io.request.is_some() {
            return Ok(None);
        }
        let mut body = model_body(&self.model)?;
        let points = self.points.unwrap_or(32);
        body.insert(
            "theta_o".into(),
            json!({"start": 0.0, "stop": std::f64::consts::FRAC_PI_2, "count": points}),
        );
        if let Some(n) = self.nodes {
            body.insert("accuracy".into(), json!({"nodes": n}));
        }
        Ok(Some(Value::Object(body)))
    }
}

/// `reflectance lut`.
pub fn lut(args: &LutArgs) -> ExitCode {
    run_flags("/v1/lut", args)
}

/// `reflectance table`.
pub fn table(args: &TableCmdArgs) -> ExitCode {
    run_flags("/v1/evaluate", args)
}

/// `reflectance albedo`.
pub fn albedo(args: &AlbedoArgs) -> ExitCode {
    run_flags("/v1/albedo", args)
}

/// Exit status of a request the service refused (a pipeline can tell it from a failure).
pub const EXIT_BAD_REQUEST: u8 = 2;

fn run_flags(route: &str, args: &impl RequestFlags) -> ExitCode {
    let io = args.io();
    let body = match (args.body(), &io.request) {
        (Err(e), _) => {
            eprintln!("reflectance: {e}");
            return ExitCode::from(EXIT_BAD_REQUEST);
        }
        (Ok(Some(_)), Some(_)) => {
            eprintln!("reflectance: give either --request or the flags that build one, not both");
            return ExitCode::from(EXIT_BAD_REQUEST);
        }
        (Ok(Some(b)), None) => serde_json::to_vec(&b).unwrap_or_default(),
        (Ok(None), Some(path)) => match read_request(path) {
            Ok(b) => b,
            Err(e) => {
                eprintln!("reflectance: cannot read the request {path}: {e}");
                return ExitCode::FAILURE;
            }
        },
        (Ok(None), None) => {
            eprintln!(
                "reflectance: give --request FILE (or the flags that build a request; see --help)"
            );
            return ExitCode::from(EXIT_BAD_REQUEST);
        }
    };
    run(route, body, io)
}

/// The format named by the flag, or by the output file's extension.
pub fn format_for(args: &TableArgs) -> String {
    if let Some(f) = &args.format {
        return f.clone();
    }
    let ext = args
        .out
        .as_ref()
        .and_then(|p| p.extension())
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("exr") => "exr",
        Some("json") => "json",
        Some("raw") | Some("bin") => "raw",
        Some("binary") => "merl",
        _ => "npy",
    }
    .to_string()
}

fn read_request(path: &str) -> std::io::Result<Vec<u8>> {
    if path == "-" {
        let mut buf = Vec::new();
        std::io::stdin().read_to_end(&mut buf)?;
        Ok(buf)
    } else {
        std::fs::read(path)
    }
}

/// Runs `route` on the request and writes the answer; a refused request exits 2 with the
/// problem body on stderr, any other failure 1.
fn run(route: &str, body: Vec<u8>, args: &TableArgs) -> ExitCode {
    run_with_type(route, body, "application/json", &format_for(args), args)
}

fn run_with_type(
    route: &str,
    body: Vec<u8>,
    content_type: &str,
    format: &str,
    args: &TableArgs,
) -> ExitCode {
    // A build step decides for itself how much work it may do and how long it may take.
    let config = Config {
        max_body_bytes: usize::MAX,
        max_upload_bytes: usize::MAX,
        max_evaluations: u64::MAX,
        max_evaluate_cost: f64::INFINITY,
        max_table_work: u64::MAX,
        max_fit_work: u64::MAX,
        memory_budget_bytes: u64::MAX / 2,
        // The answer is collected whole for the file anyway.
        stream_bytes: u64::MAX,
        deadline_ms: 30 * 24 * 3600 * 1000,
        max_concurrent: Some(1),
        ..Config::default()
    };
    let uri = format!("{route}?format={format}");
    let progress = Progress::default();
    let request = Request::builder()
        .method("POST")
        .uri(&uri)
        .header(header::CONTENT_TYPE, content_type)
        .header(header::CONTENT_LENGTH, body.len())
        .extension(progress.clone())
        .body(Body::from(body));
    let request = match request {
        Ok(r) => r,
        Err(e) => {
            eprintln!("reflectance: bad format `{format}`: {e}");
            return ExitCode::FAILURE;
        }
    };
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("reflectance: cannot start the runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    let finished = Arc::new(AtomicBool::new(false));
    let bar = (!args.quiet).then(|| {
        let p = progress.clone();
        let f = finished.clone();
        std::thread::spawn(move || show_progress(&p, &f))
    });
    let app = router(AppState::new(config));
    let answer = runtime.block_on(async move {
        let resp = app.oneshot(request).await.map_err(|e| e.to_string())?;
        let status = resp.status();
        let bytes = to_bytes(resp.into_body(), usize::MAX)
            .await
            .map_err(|e| e.to_string())?;
        Ok::<_, String>((status, bytes))
    });
    finished.store(true, Ordering::Relaxed);
    if let Some(b) = bar {
        let _ = b.join();
    }
    let (status, bytes) = match answer {
        Ok(a) => a,
        Err(e) => {
            eprintln!("reflectance: {e}");
            return ExitCode::FAILURE;
        }
    };
    if !status.is_success() {
        eprintln!(
            "reflectance: refused ({status}): {}",
            String::from_utf8_lossy(&bytes)
        );
        return if status.is_client_error() {
            ExitCode::from(EXIT_BAD_REQUEST)
        } else {
            ExitCode::FAILURE
        };
    }
    let written = match args.out.as_ref().filter(|p| p.as_os_str() != "-") {
        Some(path) => std::fs::write(path, &bytes).map(|_| path.display().to_string()),
        None => {
            let mut out = std::io::stdout().lock();
            out.write_all(&bytes)
                .and_then(|_| out.flush())
                .map(|_| "standard output".to_string())
        }
    };
    match written {
        Ok(to) => {
            if !args.quiet {
                eprintln!(
                    "reflectance: wrote {} bytes ({format}) to {to}",
                    bytes.len()
                );
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("reflectance: cannot write the answer: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Draws the bar once a job has run for half a second: rows (or points) done of the total
/// when the endpoint reports them, a spinner with the elapsed time otherwise.
fn show_progress(p: &Progress, finished: &AtomicBool) {
    let start = Instant::now();
    let mut bar: Option<ProgressBar> = None;
    while !finished.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(100));
        if start.elapsed() < Duration::from_millis(500) {
            continue;
        }
        let total = p.total.load(Ordering::Relaxed) as u64;
        let b = bar.get_or_insert_with(|| {
            let b = if total > 0 {
                ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr()).with_style(
                    ProgressStyle::with_template(
                        "{elapsed_precise} [{bar:40}] {pos}/{len} done, eta {eta}",
                    )
                    .unwrap_or_else(|_| ProgressStyle::default_bar())
                    .progress_chars("=> "),
                )
            } else {
                ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr()).with_style(
                    ProgressStyle::with_template("{spinner} {elapsed_precise} computing")
                        .unwrap_or_else(|_| ProgressStyle::default_spinner()),
                )
            };
            b.with_elapsed(start.elapsed())
        });
        if total > 0 {
            b.set_position(p.done.load(Ordering::Relaxed) as u64);
        } else {
            b.tick();
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
}
