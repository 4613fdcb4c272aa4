//! The comparison server of `bench/one_pair.py` (issue 12): a bare axum handler that parses
//! the JSON body of `POST /v1/evaluate` (into a generic `serde_json::Value`, so any body is
//! accepted) and answers a fixed JSON body of a given size, with nothing else in between
//! (no validation, evaluation, logging, metrics or request ids). The floor a real handler is
//! measured against.
//!
//!     cargo build --release --example bare_axum
//!     target/release/examples/bare_axum --addr 127.0.0.1:18500 --body-bytes 480

use axum::body::Bytes;
use axum::http::{header, StatusCode};
use axum::response::IntoResponse;
use axum::routing::post;
use axum::Router;

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

/// A JSON object of exactly `size` bytes (at least 12): `{"pad":"xxx…"}`.
fn padded_body(size: usize) -> Bytes {
    let pad = size.saturating_sub(r#"{"pad":""}"#.len());
    Bytes::from(format!(r#"{{"pad":"{}"}}"#, "x".repeat(pad)))
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let addr = arg(&args, "--addr").unwrap_or_else(|| "127.0.0.1:18500".to_string());
    let size: usize = arg(&args, "--body-bytes")
        .and_then(|s| s.parse().ok())
        .unwrap_or(480);
    let answer = padded_body(size);
    let app = Router::new().route(
        "/v1/evaluate",
        post(move |body: Bytes| {
            let answer = answer.clone();
            async move {
                match serde_json::from_slice::<serde_json::Value>(&body) {
                    Ok(_) => (
                        StatusCode::OK,
                        [(header::CONTENT_TYPE, "application/json")],
                        answer,
                    )
                        .into_response(),
                    Err(_) => StatusCode::BAD_REQUEST.into_response(),
                }
            }
        }),
    );
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .expect("a tokio runtime");
    rt.block_on(async move {
        let listener = tokio::net::TcpListener::bind(&addr)
            .await
            .unwrap_or_else(|e| panic!("cannot listen on {addr}: {e}"));
        println!("listening on http://{}", addr);
        axum::serve(listener, app).await.expect("serve");
    });
}
