//! A finished table answer of `/v1/evaluate`, `/v1/albedo` or `/v1/lut`, and the
//! `Server-Timing` header every such answer carries.

use axum::body::{Body, Bytes};
use axum::http::{header, HeaderName, HeaderValue};
use axum::response::{IntoResponse, Response};
use std::time::Instant;
use tokio::sync::OwnedSemaphorePermit;

pub const SERVER_TIMING: HeaderName = HeaderName::from_static("server-timing");

/// An encoded table with its metadata headers and timings.
pub struct Encoded {
    pub body: Bytes,
    pub content_type: &'static str,
    pub headers: Vec<(&'static str, String)>,
    pub eval_ms: f64,
    pub encode_ms: f64,
    /// Values in the table, for the metrics.
    pub values: u64,
}

/// An answer's share of the memory budget, held until its body has been sent (or dropped).
pub struct Held {
    body: Bytes,
    _memory: OwnedSemaphorePermit,
}

impl AsRef<[u8]> for Held {
    fn as_ref(&self) -> &[u8] {
        &self.body
    }
}

impl Encoded {
    /// Ties the body to `memory`, which is released when the body is gone.
    pub fn holding(mut self, memory: OwnedSemaphorePermit) -> Encoded {
        self.body = Bytes::from_owner(Held {
            body: self.body,
            _memory: memory,
        });
        self
    }
}

/// Bytes of answer text per JSON number, at most (`-1.2345678901234567e-308,`).
pub const JSON_BYTES_PER_NUMBER: u64 = 25;
/// Room for an answer's metadata.
pub const METADATA_BYTES: u64 = 64 * 1024;

impl IntoResponse for Encoded {
    fn into_response(self) -> Response {
        let mut resp = Response::new(Body::from(self.body));
        let h = resp.headers_mut();
        // Room for these and the request id, so the map is never regrown.
        h.reserve(self.headers.len() + 3);
        h.insert(
            header::CONTENT_TYPE,
            HeaderValue::from_static(self.content_type),
        );
        h.insert(SERVER_TIMING, server_timing(self.eval_ms, self.encode_ms));
        for (name, value) in self.headers {
            // The text becomes the value as it is (checked, not copied).
            let value = HeaderValue::try_from(value)
                .unwrap_or_else(|_| HeaderValue::from_static("invalid"));
            h.insert(HeaderName::from_static(name), value);
        }
        resp
    }
}

/// `eval;dur=…, encode;dur=…` in milliseconds (W3C Server Timing).
pub fn server_timing(eval_ms: f64, encode_ms: f64) -> HeaderValue {
    header_value(&format!("eval;dur={eval_ms:.3}, encode;dur={encode_ms:.3}"))
}

/// A header value from text the server wrote (never from raw client input).
pub fn header_value(s: &str) -> HeaderValue {
    HeaderValue::from_str(s).unwrap_or_else(|_| HeaderValue::from_static("invalid"))
}

/// Milliseconds since `since`.
pub fn ms_since(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}
