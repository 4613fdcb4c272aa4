//! Process life: logging, the listener, graceful shutdown, and the healthcheck client.

use crate::app::router;
use crate::config::{Config, LogFormat};
use crate::listener::Ended;
use crate::state::AppState;
use std::io::{IsTerminal, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::process::ExitCode;
use std::sync::atomic::Ordering;
use std::time::Duration;
use tracing_subscriber::EnvFilter;

/// Logs go to stdout in batches ([`crate::log_writer`]): a request appends its line to a
/// buffer that a background thread writes every few milliseconds (one `write` per batch, not
/// one per line, and no wake-up per line). Not lossy: a full buffer is written by the request
/// that filled it. The returned guard flushes what is left when dropped, so it must live
/// until the process ends.
fn init_logging(format: LogFormat) -> crate::log_writer::FlushGuard {
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    let (writer, guard) = crate::log_writer::batch_writer(Box::new(std::io::stdout()));
    let ansi = std::io::stdout().is_terminal();
    if !ansi {
        // The request lines are written by hand, in the same format (not coloured).
        crate::access_log::install(writer.clone(), format);
    }
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(ansi)
        .with_writer(writer);
    let _ = match format {
        LogFormat::Json => builder
            .json()
            .flatten_event(true)
            .with_current_span(false)
            .try_init(),
        LogFormat::Text => builder.try_init(),
    };
    guard
}

/// Serves until SIGTERM or Ctrl-C, then drains; exit 0 after a clean drain.
pub fn run(config: Config) -> ExitCode {
    let _log_guard = init_logging(config.log_format);
    let rt = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            tracing::error!(error = %e, "cannot start the runtime");
            return ExitCode::FAILURE;
        }
    };
    let code = rt.block_on(serve(config));
    // Whatever is still running (only after the grace period ran out) is dropped: its
    // handlers' cancel flags stop the core's work, and the process does not wait for it.
    rt.shutdown_timeout(Duration::from_millis(200));
    code
}

async fn serve(mut config: Config) -> ExitCode {
    if let Err(e) = config.load_auth_tokens() {
        tracing::error!(error = %e, "cannot start");
        return ExitCode::FAILURE;
    }
    let listener = match tokio::net::TcpListener::bind(config.addr).await {
        Ok(l) => l,
        Err(e) => {
            tracing::error!(addr = %config.addr, error = %e, "cannot listen");
            return ExitCode::FAILURE;
        }
    };
    let bound = listener.local_addr().unwrap_or(config.addr);
    let state = AppState::new(config.clone());
    tracing::info!(
        addr = %bound,
        max_body_bytes = config.max_body_bytes,
        max_evaluations = config.max_evaluations,
        deadline_ms = config.deadline_ms,
        max_concurrent = config.concurrency(),
        max_connections = config.max_connections,
        memory_budget_bytes = config.memory_budget_bytes,
        stream_bytes = config.stream_bytes,
        auth = !config.auth_tokens.is_empty(),
        models = brdf::models::MODELS.len(),
        "listening on http://{bound}"
    );
    if let Some(path) = &config.addr_file {
        // Written whole then renamed, so a reader never sees half an address.
        let tmp = path.with_extension("tmp");
        if std::fs::write(&tmp, bound.to_string())
            .and_then(|_| std::fs::rename(&tmp, path))
            .is_err()
        {
            tracing::error!(path = %path.display(), "cannot write the address file");
            return ExitCode::FAILURE;
        }
    }
    let app = router(state);
    let drain_delay = Duration::from_millis(config.drain_delay_ms);
    let st = state;
    let shutdown = async move {
        shutdown_signal().await;
        st.draining.store(true, Ordering::Relaxed);
        tracing::info!(
            drain_delay_ms = drain_delay.as_millis() as u64,
            "shutdown requested: not ready; finishing requests in flight"
        );
        tokio::time::sleep(drain_delay).await;
    };
    let grace = Duration::from_millis(config.shutdown_grace_ms);
    match crate::listener::serve(listener, app, state, shutdown, grace).await {
        Ended::Drained => tracing::info!("drained; exiting"),
        Ended::GraceElapsed { open } => tracing::warn!(
            open_connections = open,
            grace_ms = config.shutdown_grace_ms,
            "grace period over: work in flight cancelled; exiting"
        ),
    }
    ExitCode::SUCCESS
}

async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {},
        _ = term => {},
    }
}

/// `reflectance healthcheck`: GET /healthz on the configured address (an unspecified
/// listen address such as 0.0.0.0 is reached through loopback).
pub fn healthcheck(mut addr: SocketAddr, timeout_ms: u64) -> ExitCode {
    if addr.ip().is_unspecified() {
        addr = match addr {
            SocketAddr::V4(a) => SocketAddr::from(([127, 0, 0, 1], a.port())),
            SocketAddr::V6(a) => SocketAddr::from((std::net::Ipv6Addr::LOCALHOST, a.port())),
        };
    }
    let timeout = Duration::from_millis(timeout_ms.max(1));
    match probe(addr, timeout) {
        Ok(200) => ExitCode::SUCCESS,
        Ok(status) => {
            eprintln!("healthcheck: http://{addr}/healthz answered {status}");
            ExitCode::FAILURE
        }
        Err(e) => {
            eprintln!("healthcheck: http://{addr}/healthz: {e}");
            ExitCode::FAILURE
        }
    }
}

fn probe(addr: SocketAddr, timeout: Duration) -> std::io::Result<u16> {
    let mut s = TcpStream::connect_timeout(&addr, timeout)?;
    s.set_read_timeout(Some(timeout))?;
    s.set_write_timeout(Some(timeout))?;
    write!(
        s,
        "GET /healthz HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nUser-Agent: reflectance-healthcheck\r\n\r\n"
    )?;
    let mut head = [0u8; 64];
    let mut n = 0;
    while n < 12 {
        let k = s.read(&mut head[n..])?;
        if k == 0 {
            break;
        }
        n += k;
    }
    let text = String::from_utf8_lossy(&head[..n]);
    text.split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .ok_or_else(|| std::io::Error::other(format!("not an HTTP answer: {text:?}")))
}
