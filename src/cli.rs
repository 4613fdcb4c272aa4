//! `reflectance lut|table|albedo --request FILE|- [--out PATH] [--format ...]`: a pipeline
//! step that needs no running server. The request goes through the service's own router in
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
use std::io::{Read, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tower::ServiceExt;

/// reflectance: a headless HTTP service that evaluates BRDFs and returns them as tables.
#[derive(Clone, Debug, Parser)]
#[command(version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    #[command(flatten)]
    pub config: Config,
}

#[derive(Clone, Debug, Subcommand)]
pub enum Command {
    /// Serve HTTP (the default when no subcommand is given).
    Serve,
    /// GET /healthz on the configured address; exit 0 when it answers 200, 1 otherwise.
    /// Used as the container's HEALTHCHECK (no shell or curl needed).
    Healthcheck {
        /// Give up after this many milliseconds.
        #[arg(long, default_value_t = 2000)]
        timeout_ms: u64,
    },
    /// Compute a lookup table (the body of POST /v1/lut) and write it to a file, without a
    /// server: the same bytes as the endpoint's answer.
    Lut(TableArgs),
    /// Compute a BRDF table (the body of POST /v1/evaluate) and write it to a file.
    Table(TableArgs),
    /// Compute directional albedos (the body of POST /v1/albedo) and write them to a file.
    Albedo(TableArgs),
    /// Rewrite the model-derived parts of the OpenAPI document (the model-name enum and
    /// the per-model parameter schemas) from the registry, in place, or check them.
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
pub struct TableArgs {
    /// The request body (JSON, as for the endpoint): a file, or `-` for standard input.
    #[arg(long)]
    pub request: String,
    /// Where to write the answer; standard output when absent or `-`.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Answer format: npy, raw, json, and exr (lut) or merl (table). Default: from the
    /// extension of --out (.npy, .exr, .json, .raw/.bin, .binary), else npy.
    #[arg(long)]
    pub format: Option<String>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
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

/// Runs `route` on the request and writes the answer; exit 1 on any refusal (the problem
/// body goes to stderr).
pub fn run(route: &str, args: &TableArgs, config: &Config) -> ExitCode {
    let body = match read_request(&args.request) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("reflectance: cannot read the request {}: {e}", args.request);
            return ExitCode::FAILURE;
        }
    };
    let mut config = config.clone();
    config.max_body_bytes = usize::MAX;
    config.max_evaluations = u64::MAX;
    config.max_table_work = u64::MAX;
    config.deadline_ms = 30 * 24 * 3600 * 1000;
    config.max_concurrent = Some(1);
    let format = format_for(args);
    let uri = format!("{route}?format={format}");
    let progress = Progress::default();
    let request = Request::builder()
        .method("POST")
        .uri(&uri)
        .header(header::CONTENT_TYPE, "application/json")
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
        return ExitCode::FAILURE;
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
