//! RFC 9457 problem details: the body of every 4xx and 5xx answer.

use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use serde::Serialize;

/// The media type of every error body.
pub const PROBLEM_JSON: &str = "application/problem+json";

/// One offending field, located by a JSON Pointer into the request body (the core's type:
/// the core validates, the server only reports).
pub use brdf::FieldError;

/// A problem document and the status it is sent with.
#[derive(Clone, Debug, Serialize)]
pub struct Problem {
    #[serde(rename = "type")]
    pub kind: String,
    pub title: &'static str,
    pub status: u16,
    pub detail: String,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub errors: Vec<FieldError>,
    /// Seconds a client should wait before retrying (503 only); also sent as `Retry-After`.
    #[serde(skip)]
    pub retry_after: Option<u32>,
    /// Milliseconds spent evaluating before the request failed, for the `Server-Timing`
    /// header of the table endpoints (`None`: no such header).
    #[serde(skip)]
    pub eval_ms: Option<f64>,
}

/// The most field errors one problem lists.
pub const MAX_ERRORS: usize = 100;

/// The problem types this service uses: `(slug, status, title)`. The `type` member is
/// `urn:reflectance:problem:<slug>`; `openapi/openapi.json` lists the same slugs.
pub const KINDS: &[(&str, u16, &str)] = &[
    ("malformed-json", 400, "Malformed JSON"),
    ("bad-request", 400, "Bad request"),
    ("unauthorized", 401, "Unauthorized"),
    ("not-found", 404, "Not found"),
    ("method-not-allowed", 405, "Method not allowed"),
    ("not-acceptable", 406, "Not acceptable"),
    ("request-timeout", 408, "Request timeout"),
    ("payload-too-large", 413, "Payload too large"),
    ("unsupported-media-type", 415, "Unsupported media type"),
    ("validation", 422, "Invalid request"),
    ("work-limit", 422, "Too much work for one request"),
    ("internal", 500, "Internal error"),
    ("overloaded", 503, "Overloaded"),
    ("deadline-exceeded", 503, "Deadline exceeded"),
    ("draining", 503, "Shutting down"),
];

impl Problem {
    /// A problem of one of the [`KINDS`].
    pub fn new(slug: &'static str, detail: impl Into<String>) -> Problem {
        let (status, title) = KINDS
            .iter()
            .find(|(s, _, _)| *s == slug)
            .map(|(_, st, t)| (*st, *t))
            .unwrap_or((500, "Internal error"));
        Problem {
            kind: format!("urn:reflectance:problem:{slug}"),
            title,
            status,
            detail: detail.into(),
            errors: Vec::new(),
            retry_after: None,
            eval_ms: None,
        }
    }

    /// A 422 listing the offending fields (at most [`MAX_ERRORS`] of them, so that no
    /// request can make its own answer large).
    pub fn validation(mut errors: Vec<FieldError>) -> Problem {
        let detail = match errors.as_slice() {
            [one] => format!("{}: {}", one.pointer, one.detail),
            many if many.len() > MAX_ERRORS => format!(
                "{} fields are invalid; the first {MAX_ERRORS} are listed in `errors`",
                many.len()
            ),
            many => format!("{} fields are invalid; see `errors`", many.len()),
        };
        errors.truncate(MAX_ERRORS);
        Problem {
            errors,
            ..Problem::new("validation", detail)
        }
    }

    /// A 422 for a single field.
    pub fn field(pointer: impl Into<String>, detail: impl Into<String>) -> Problem {
        Problem::validation(vec![FieldError::new(pointer, detail)])
    }

    pub fn with_errors(mut self, errors: Vec<FieldError>) -> Problem {
        self.errors = errors;
        self
    }

    /// Records the evaluation time this failure cost (sent as `Server-Timing`).
    pub fn timed(mut self, eval_ms: f64) -> Problem {
        self.eval_ms = Some(eval_ms);
        self
    }

    /// The 500 answer of a bug; `what` goes to the log, not to the client.
    pub fn internal(what: &str) -> Problem {
        tracing::error!(error = what, "internal error");
        Problem::new("internal", "internal error; the incident was logged")
    }

    pub fn retry_after(mut self, seconds: u32) -> Problem {
        self.retry_after = Some(seconds);
        self
    }

    /// The generic problem for a status that some layer produced without a body (404, 405,
    /// 413, ...), so that every error answer has the same shape.
    pub fn for_status(status: StatusCode) -> Problem {
        let code = status.as_u16();
        let slug = match code {
            400 => "bad-request",
            401 => "unauthorized",
            404 => "not-found",
            405 => "method-not-allowed",
            406 => "not-acceptable",
            408 => "request-timeout",
            413 => "payload-too-large",
            415 => "unsupported-media-type",
            422 => "validation",
            503 => "overloaded",
            _ => "",
        };
        if !slug.is_empty() {
            let detail = match code {
                404 => "no such resource; GET /openapi.json lists every endpoint".to_string(),
                405 => {
                    "this method is not allowed on this resource; see the Allow header".to_string()
                }
                413 => "the request body is larger than the configured limit".to_string(),
                _ => status
                    .canonical_reason()
                    .unwrap_or("request refused")
                    .to_string(),
            };
            return Problem::new(slug, detail);
        }
        let title = if status.is_server_error() {
            "Internal error"
        } else {
            "Request refused"
        };
        Problem {
            kind: "about:blank".to_string(),
            title,
            status: code,
            detail: status.canonical_reason().unwrap_or("").to_string(),
            errors: Vec::new(),
            retry_after: None,
            eval_ms: None,
        }
    }

    pub fn status_code(&self) -> StatusCode {
        StatusCode::from_u16(self.status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR)
    }
}

impl IntoResponse for Problem {
    fn into_response(self) -> Response {
        let body = serde_json::to_vec(&self).unwrap_or_else(|_| b"{}".to_vec());
        let mut resp = (self.status_code(), body).into_response();
        resp.headers_mut()
            .insert(header::CONTENT_TYPE, HeaderValue::from_static(PROBLEM_JSON));
        if let Some(s) = self.retry_after {
            resp.headers_mut()
                .insert(header::RETRY_AFTER, HeaderValue::from(s));
        }
        if let Some(eval_ms) = self.eval_ms {
            resp.headers_mut().insert(
                crate::answer::SERVER_TIMING,
                crate::answer::server_timing(eval_ms, 0.0),
            );
        }
        resp
    }
}

impl From<Vec<FieldError>> for Problem {
    fn from(errors: Vec<FieldError>) -> Problem {
        Problem::validation(errors)
    }
}
