//! The one way a table request comes in: [`TableRequest`] refuses a declared length over
//! the body limit, checks the content type, picks the answer format among those the endpoint offers
//! (`?format=`, then `Accept`), reads the body under the limit and the stall timeout, and parses the JSON into the endpoint's typed request. Syntax
//! errors are 400, shape errors 422 with a JSON Pointer at the field.

use crate::format::{self, Format};
use crate::problem::Problem;
use crate::state::SharedState;
use axum::body::Body;
use axum::extract::{FromRequest, Request};
use axum::http::{header, HeaderMap};
use brdf::request::escape_token;
use http_body_util::BodyExt;
use serde::de::DeserializeOwned;
use std::time::Duration;

/// A request body type and the endpoint that takes it.
pub trait Endpoint: DeserializeOwned {
    /// The route, for messages.
    const PATH: &'static str;
    /// The answer formats offered, the default first.
    const FORMATS: &'static [Format];
}

/// A parsed table request: the answer format and the typed body.
pub struct TableRequest<T> {
    pub format: Format,
    pub body: T,
}

impl<T: Endpoint> FromRequest<SharedState> for TableRequest<T> {
    type Rejection = Problem;

    async fn from_request(req: Request, st: &SharedState) -> Result<Self, Problem> {
        // Every table answer carries Server-Timing, refusals included (no evaluation yet).
        extract(req, st).await.map_err(|p| p.timed(0.0))
    }
}

async fn extract<T: Endpoint>(req: Request, st: &SharedState) -> Result<TableRequest<T>, Problem> {
    // Everything the head tells is checked before the body is read, so a body that will be
    // refused is never waited for (and `Expect: 100-continue` gets no 100 Continue).
    let limit = st.config.max_body_bytes;
    if content_length(req.headers()).is_some_and(|n| n > limit as u64) {
        return Err(too_large(limit));
    }
    check_content_type(req.headers())?;
    let format = format::choose(T::PATH, T::FORMATS, req.uri().query(), req.headers())?;
    let stall = Duration::from_millis(st.config.body_timeout_ms.max(1));
    let body = read_body(req.into_body(), limit, stall).await?;
    let body = parse_json_body(&body)?;
    Ok(TableRequest { format, body })
}

fn content_length(headers: &HeaderMap) -> Option<u64> {
    headers
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.trim().parse().ok())
}

fn too_large(limit: usize) -> Problem {
    Problem::new(
        "payload-too-large",
        format!(
            "the request body is larger than the limit of {limit} bytes (--max-body-bytes / REFLECTANCE_MAX_BODY_BYTES)"
        ),
    )
}

/// The whole body, at most `limit` bytes (413 beyond), each read within `stall` (408 past
/// it: a client that stops sending loses its request, not the server its memory).
async fn read_body(mut body: Body, limit: usize, stall: Duration) -> Result<Vec<u8>, Problem> {
    let mut out = Vec::new();
    loop {
        let frame = match tokio::time::timeout(stall, body.frame()).await {
            Err(_) => {
                return Err(Problem::new(
                    "request-timeout",
                    format!(
                        "the request body stalled for {} ms (--body-timeout-ms / REFLECTANCE_BODY_TIMEOUT_MS)",
                        stall.as_millis()
                    ),
                ))
            }
            Ok(None) => return Ok(out),
            Ok(Some(Err(e))) => {
                return Err(Problem::new(
                    "bad-request",
                    format!("the request body could not be read: {e}"),
                ))
            }
            Ok(Some(Ok(frame))) => frame,
        };
        if let Ok(data) = frame.into_data() {
            if out.len() + data.len() > limit {
                return Err(too_large(limit));
            }
            out.extend_from_slice(&data);
        }
    }
}

fn check_content_type(headers: &HeaderMap) -> Result<(), Problem> {
    let ct = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("");
    let essence = ct
        .split(';')
        .next()
        .unwrap_or("")
        .trim()
        .to_ascii_lowercase();
    if essence == "application/json"
        || (essence.starts_with("application/") && essence.ends_with("+json"))
    {
        Ok(())
    } else if ct.is_empty() {
        Err(Problem::new(
            "unsupported-media-type",
            "the request needs `Content-Type: application/json`",
        ))
    } else {
        Err(Problem::new(
            "unsupported-media-type",
            format!("`{ct}` is not accepted; send `Content-Type: application/json`"),
        ))
    }
}

/// Parses a request body; syntax errors are 400, shape errors 422 with a pointer.
pub fn parse_json_body<T: DeserializeOwned>(body: &[u8]) -> Result<T, Problem> {
    let mut de = serde_json::Deserializer::from_slice(body);
    let parsed: Result<T, _> = serde_path_to_error::deserialize(&mut de);
    let value = match parsed {
        Ok(v) => v,
        Err(err) => {
            let pointer = path_to_pointer(err.path());
            let inner = err.into_inner();
            use serde_json::error::Category;
            let msg = inner.to_string();
            return Err(match inner.classify() {
                // Valid JSON syntax, but beyond the range of a double (e.g. 1e400).
                Category::Syntax if msg.starts_with("number out of range") => Problem::field(
                    pointer,
                    "number out of range: must be a finite double-precision number",
                ),
                Category::Syntax | Category::Eof | Category::Io => Problem::new(
                    "malformed-json",
                    format!("the body is not valid JSON: {inner}"),
                ),
                Category::Data => {
                    let (pointer, detail) = explain(pointer, &msg);
                    Problem::field(pointer, detail)
                }
            });
        }
    };
    // Trailing data after the object is malformed too.
    de.end()
        .map_err(|e| Problem::new("malformed-json", format!("the body is not valid JSON: {e}")))?;
    Ok(value)
}

fn path_to_pointer(path: &serde_path_to_error::Path) -> String {
    use serde_path_to_error::Segment;
    let mut out = String::new();
    for seg in path.iter() {
        match seg {
            Segment::Seq { index } => out.push_str(&format!("/{index}")),
            Segment::Map { key } => out.push_str(&format!("/{}", escape_token(key))),
            Segment::Enum { variant } => out.push_str(&format!("/{}", escape_token(variant))),
            Segment::Unknown => {}
        }
    }
    out
}

/// Turns serde's messages into a pointer at the field and a plainer sentence.
fn explain(mut pointer: String, msg: &str) -> (String, String) {
    // serde appends " at line L column C"; the pointer says where.
    let msg = msg.split(" at line ").next().unwrap_or(msg).to_string();
    if let Some(rest) = msg.strip_prefix("missing field `") {
        if let Some(name) = rest.split('`').next() {
            pointer.push('/');
            pointer.push_str(&escape_token(name));
            return (pointer, "required field is missing".to_string());
        }
    }
    if msg.contains("untagged enum Axis") {
        return (
            pointer,
            "must be {\"start\": number, \"stop\": number, \"count\": integer ≥ 1} or {\"values\": [numbers]}"
                .to_string(),
        );
    }
    if pointer == "/directions" || pointer.is_empty() && msg.contains("variant") {
        return (
            "/directions".to_string(),
            format!(
                "must hold exactly one of: pairs, angle_pairs, grid, isotropic_grid, rusinkiewicz, merl ({msg})"
            ),
        );
    }
    (pointer, msg)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;
    use std::collections::BTreeMap;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Body {
        #[allow(dead_code)]
        params: BTreeMap<String, u32>,
    }

    #[test]
    fn pointers_escape_tilde_and_slash() {
        let p = parse_json_body::<Body>(br#"{"params": {"a/b~c": "x"}}"#).unwrap_err();
        assert_eq!(p.status, 422);
        assert_eq!(p.errors[0].pointer, "/params/a~1b~0c");
    }

    #[test]
    fn syntax_range_and_trailing_data() {
        assert_eq!(parse_json_body::<Body>(b"{").unwrap_err().status, 400);
        assert_eq!(
            parse_json_body::<Body>(br#"{"params": {}} x"#)
                .unwrap_err()
                .status,
            400
        );
        let p = parse_json_body::<Body>(br#"{"params": {"a": 1e400}}"#).unwrap_err();
        assert_eq!((p.status, p.errors[0].pointer.as_str()), (422, "/params/a"));
        let p = parse_json_body::<Body>(br#"{}"#).unwrap_err();
        assert_eq!(p.errors[0].pointer, "/params");
        assert_eq!(p.errors[0].detail, "required field is missing");
    }
}
