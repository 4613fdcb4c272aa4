//! A finished table answer of `/v1/evaluate`, `/v1/albedo` or `/v1/lut`, and the
//! `Server-Timing` header every such answer carries.

use crate::encode::push_uint;
use axum::body::{Body, Bytes};
use axum::http::{header, HeaderName, HeaderValue};
use axum::response::{IntoResponse, Response};
use std::borrow::Cow;
use std::time::Instant;
use tokio::sync::OwnedSemaphorePermit;

pub const SERVER_TIMING: HeaderName = HeaderName::from_static("server-timing");

/// A metadata header's text: fixed text (a name, `true`) is not copied per answer.
pub type HeaderText = Cow<'static, str>;

/// An encoded table with its metadata headers and timings.
pub struct Encoded {
    pub body: Bytes,
    pub content_type: &'static str,
    pub headers: Vec<(HeaderName, HeaderText)>,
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
        // Room for these, `content-type`, `server-timing`, `content-length`, the request id
        // and the cache's names, so the map is never regrown.
        h.reserve(self.headers.len() + 6);
        h.insert(
            header::CONTENT_TYPE,
            HeaderValue::from_static(self.content_type),
        );
        h.insert(SERVER_TIMING, server_timing(self.eval_ms, self.encode_ms));
        for (name, value) in self.headers {
            // The text becomes the value as it is (checked, not copied).
            // Fixed text is referred to, not copied; either is checked as `from_str` checks.
            let value = match value {
                Cow::Borrowed(text) => {
                    HeaderValue::from_maybe_shared(Bytes::from_static(text.as_bytes()))
                }
                Cow::Owned(text) => HeaderValue::try_from(text),
            }
            .unwrap_or_else(|_| HeaderValue::from_static("invalid"));
            h.insert(name, value);
        }
        resp
    }
}

/// `eval;dur=…, encode;dur=…` in milliseconds with three decimals (W3C Server Timing).
pub fn server_timing(eval_ms: f64, encode_ms: f64) -> HeaderValue {
    let mut text = Vec::with_capacity(48);
    text.extend_from_slice(b"eval;dur=");
    push_millis(&mut text, eval_ms);
    text.extend_from_slice(b", encode;dur=");
    push_millis(&mut text, encode_ms);
    HeaderValue::from_maybe_shared(Bytes::from(text))
        .unwrap_or_else(|_| HeaderValue::from_static("invalid"))
}

/// `ms` with three decimals, as `{:.3}` writes it, from whole microseconds in integer
/// arithmetic (the float formatter's exact mode costs more than the rest of the header).
fn push_millis(out: &mut Vec<u8>, ms: f64) {
    let micros = (ms * 1e3).round();
    if (0.0..1e15).contains(&micros) {
        let micros = micros as u64;
        push_uint(out, micros / 1000, 1);
        out.push(b'.');
        push_uint(out, micros % 1000, 3);
    } else {
        out.extend_from_slice(format!("{ms:.3}").as_bytes());
    }
}

/// A header value from text the server wrote (never from raw client input).
pub fn header_value(s: &str) -> HeaderValue {
    HeaderValue::from_str(s).unwrap_or_else(|_| HeaderValue::from_static("invalid"))
}

/// Milliseconds since `since`.
pub fn ms_since(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The integer path writes what `{:.3}` writes (values away from a rounding tie, as
    /// measured times are).
    #[test]
    fn millis_are_written_as_the_formatter_writes_them() {
        for ms in [
            0.0, 0.000_4, 0.007_273, 0.023_003, 1.0, 9.999_6, 12.345_6, 999.999_7, 1234.5,
            30_000.0, 8.1e7,
        ] {
            let mut text = Vec::new();
            push_millis(&mut text, ms);
            assert_eq!(text, format!("{ms:.3}").as_bytes(), "{ms}");
        }
        let value = server_timing(0.007_273, 12.345_6);
        assert_eq!(value, "eval;dur=0.007, encode;dur=12.346");
    }
}
