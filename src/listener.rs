//! The accept loop: every connection under the connection cap ([`Connections`]), with a
//! deadline on its request heads (hyper's own timer), a cap on their size (431 beyond), and a
//! write timeout (a client that stops reading loses the connection); on shutdown, connections
//! are told to close after their current request and get a bounded grace period.

use crate::app::App;
use crate::state::SharedState;
use axum::body::Body;
use hyper::body::Incoming;
use hyper::server::conn::http1;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::server::graceful::GracefulShutdown;
use std::future::Future;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tokio::io::AsyncWriteExt;
use tokio::net::{TcpListener, TcpStream};
use tokio_io_timeout::TimeoutStream;
use tower::ServiceExt;

/// How serving ended.
pub enum Ended {
    /// Every connection finished within the grace period.
    Drained,
    /// The grace period ran out; what was left was dropped (and its work cancelled).
    GraceElapsed { open: usize },
}

/// Serves `app` on `listener` until `shutdown` completes, then drains for at most `grace`.
pub async fn serve(
    listener: TcpListener,
    app: App,
    st: SharedState,
    shutdown: impl Future<Output = ()>,
    grace: Duration,
) -> Ended {
    let cfg = &st.config;
    let mut builder = http1::Builder::new();
    builder
        .timer(TokioTimer::new())
        .header_read_timeout(Duration::from_millis(cfg.header_timeout_ms.max(1)))
        .max_header_size(cfg.max_header_bytes);
    let write_timeout = Duration::from_millis(cfg.write_timeout_ms.max(1));
    let conns = st.connections.clone();
    let graceful = GracefulShutdown::new();
    tokio::pin!(shutdown);
    loop {
        let accepted = tokio::select! {
            a = listener.accept() => a,
            () = &mut shutdown => break,
        };
        let stream = match accepted {
            Ok((stream, _peer)) => stream,
            Err(e) => {
                // Out of file descriptors or similar: back off briefly instead of spinning.
                tracing::warn!(error = %e, "accept failed");
                tokio::time::sleep(Duration::from_millis(50)).await;
                continue;
            }
        };
        let _ = stream.set_nodelay(true);
        let Some(admitted) = conns.admit() else {
            tokio::spawn(refuse(stream));
            continue;
        };
        let mut timed = TimeoutStream::new(stream);
        timed.set_write_timeout(Some(write_timeout));
        let io = TokioIo::new(Box::pin(timed));
        let busy = admitted.busy.clone();
        let app = app.clone();
        let service = hyper::service::service_fn(move |req: hyper::Request<Incoming>| {
            let app = app.clone();
            let busy = Busy::enter(busy.clone());
            async move {
                let resp = app.oneshot(req.map(Body::new)).await;
                drop(busy);
                resp
            }
        });
        let conn = graceful.watch(builder.serve_connection(io, service));
        tokio::spawn(async move {
            tokio::pin!(conn);
            tokio::select! {
                r = &mut conn => {
                    if let Err(e) = r {
                        tracing::debug!(error = %e, "connection ended with an error");
                    }
                }
                () = admitted.close.notified() => {
                    tracing::debug!("connection displaced by a new one (cap reached)");
                }
            }
            drop(admitted);
        });
    }
    drop(listener);
    tokio::select! {
        () = graceful.shutdown() => Ended::Drained,
        () = tokio::time::sleep(grace) => Ended::GraceElapsed { open: conns.len() },
    }
}

/// Counts a request in flight on its connection for as long as it lives.
struct Busy(Arc<AtomicUsize>);

impl Busy {
    fn enter(count: Arc<AtomicUsize>) -> Busy {
        count.fetch_add(1, Ordering::AcqRel);
        Busy(count)
    }
}

impl Drop for Busy {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::AcqRel);
    }
}

/// The answer of a connection over the cap when every open one is busy: a problem 503 with
/// `Retry-After`, then close.
async fn refuse(mut stream: TcpStream) {
    let body = r#"{"type":"urn:reflectance:problem:overloaded","title":"Overloaded","status":503,"detail":"every connection slot is busy with a request; retry shortly"}"#;
    let head = format!(
        "HTTP/1.1 503 Service Unavailable\r\ncontent-type: application/problem+json\r\nretry-after: 1\r\nconnection: close\r\ncontent-length: {}\r\n\r\n",
        body.len()
    );
    let write = async {
        stream.write_all(head.as_bytes()).await?;
        stream.write_all(body.as_bytes()).await?;
        stream.shutdown().await
    };
    let _ = tokio::time::timeout(Duration::from_secs(1), write).await;
}
