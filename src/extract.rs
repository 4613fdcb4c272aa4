//! The one way a table request comes in: [`TableRequest`] refuses a declared length over
//! the body limit, checks the content type, picks the answer format among those the endpoint offers
//! (`?format=`, then `Accept`), reads the body under the limit and the stall timeout, and parses the JSON into the endpoint's typed request. Syntax
//! errors are 400, shape errors 422 with a JSON Pointer at the field.

use crate::cache::AnswerKey;
use crate::format::{self, Format};
use crate::pool;
use crate::problem::Problem;
use crate::state::SharedState;
use axum::body::{Body, HttpBody as _};
use axum::extract::{FromRequest, Request};
use axum::http::{header, HeaderMap};
use brdf::request::escape_token;
use http_body_util::BodyExt;
use serde::de::DeserializeOwned;
use std::time::Duration;
use tokio::sync::OwnedSemaphorePermit;

/// A request body type and the endpoint that takes it.
pub trait Endpoint: DeserializeOwned {
    /// The route, for messages.
    const PATH: &'static str;
    /// The answer formats offered, the default first.
    const FORMATS: &'static [Format];
    /// Whether the endpoint also takes `multipart/form-data` (a `request` part holding the
    /// JSON and a `data` part holding a measurement), under the upload limit.
    const UPLOADS: bool = false;
    /// Whether even its JSON bodies are uploads (inline measurements), under the upload limit.
    const JSON_IS_UPLOAD: bool = false;
    /// Whether its answers are named by the request ([`AnswerKey`]: ETag, 304, the cache).
    const CACHED: bool = false;
}

/// A parsed table request: the answer format, the typed body and, for a multipart request,
/// the `data` part.
pub struct TableRequest<T> {
    pub format: Format,
    pub body: T,
    pub data: Option<Upload>,
    /// The name of the answer, for endpoints whose answers are cached (JSON bodies only: an
    /// upload is not named).
    pub key: Option<AnswerKey>,
}

/// The `data` part of a multipart request, with its share of the memory budget.
pub struct Upload {
    pub bytes: Vec<u8>,
    pub _memory: OwnedSemaphorePermit,
}

impl Upload {
    /// The upload as a MERL `.binary` material (a bad file is refused at `/data`). Runs on
    /// the pool: the reader checks and converts every value.
    pub fn read_merl(&self) -> Result<brdf::measured::MeasuredMaterial, Problem> {
        brdf::measured::read_merl(&self.bytes).map_err(|e| Problem::field("/data", e.to_string()))
    }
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
    let boundary = if T::UPLOADS {
        multipart_boundary(req.headers())
    } else {
        None
    };
    let (limit, flag) = if boundary.is_some() || T::JSON_IS_UPLOAD {
        (
            st.config.max_upload_bytes,
            "--max-upload-bytes / REFLECTANCE_MAX_UPLOAD_BYTES",
        )
    } else {
        (
            st.config.max_body_bytes,
            "--max-body-bytes / REFLECTANCE_MAX_BODY_BYTES",
        )
    };
    let declared = content_length(req.headers());
    if declared.is_some_and(|n| n > limit as u64) {
        return Err(too_large(limit, flag));
    }
    if boundary.is_none() {
        check_content_type(req.headers(), T::UPLOADS)?;
    }
    let format = format::choose(T::PATH, T::FORMATS, req.uri().query(), req.headers())?;
    // An upload holds its share of the memory budget from before it is read until the
    // request is answered.
    let memory = match &boundary {
        Some(_) => Some(pool::reserve_memory(
            st,
            declared.unwrap_or(limit as u64).saturating_mul(2),
            "",
        )?),
        None => None,
    };
    let stall = Duration::from_millis(st.config.body_timeout_ms.max(1));
    let raw = read_body(req.into_body(), limit, flag, stall).await?;
    let Some(boundary) = boundary else {
        let body = parse_json_body(&raw)?;
        let key = if T::CACHED {
            AnswerKey::of(T::PATH, format, &raw)
        } else {
            None
        };
        return Ok(TableRequest {
            format,
            body,
            data: None,
            key,
        });
    };
    let (request, data) = split_multipart(raw, boundary).await?;
    let body = parse_json_body(&request)?;
    Ok(TableRequest {
        format,
        body,
        data: data.zip(memory).map(|(bytes, memory)| Upload {
            bytes,
            _memory: memory,
        }),
        key: None,
    })
}

/// The boundary of a `multipart/form-data` request.
fn multipart_boundary(headers: &HeaderMap) -> Option<String> {
    let ct = headers.get(header::CONTENT_TYPE)?.to_str().ok()?;
    // Most bodies are JSON: no media-type parse for them.
    let multipart = ct
        .trim_start()
        .get(..10)
        .is_some_and(|p| p.eq_ignore_ascii_case("multipart/"));
    if !multipart {
        return None;
    }
    multer::parse_boundary(ct).ok()
}

/// The `request` part (JSON) and the `data` part of a multipart body; any other part is
/// refused, so nothing a client sent is silently ignored.
async fn split_multipart(
    raw: Vec<u8>,
    boundary: String,
) -> Result<(Vec<u8>, Option<Vec<u8>>), Problem> {
    let bad = |detail: String| Problem::new("bad-request", detail);
    let stream = futures_util::stream::once(async move {
        Ok::<_, std::convert::Infallible>(axum::body::Bytes::from(raw))
    });
    let mut parts = multer::Multipart::new(stream, boundary);
    let (mut request, mut data) = (None, None);
    while let Some(field) = parts
        .next_field()
        .await
        .map_err(|e| bad(format!("the multipart body is malformed: {e}")))?
    {
        let name = field.name().unwrap_or("").to_string();
        let bytes = field
            .bytes()
            .await
            .map_err(|e| bad(format!("the multipart part `{name}` is malformed: {e}")))?
            .to_vec();
        let slot = match name.as_str() {
            "request" => &mut request,
            "data" => &mut data,
            other => {
                return Err(bad(format!(
                    "unknown multipart part `{other}`; the parts are `request` (JSON) and `data`"
                )))
            }
        };
        if slot.replace(bytes).is_some() {
            return Err(bad(format!("the multipart part `{name}` is given twice")));
        }
    }
    let request = request.ok_or_else(|| {
        bad("the multipart body has no `request` part (the JSON request)".to_string())
    })?;
    Ok((request, data))
}

fn content_length(headers: &HeaderMap) -> Option<u64> {
    headers
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.trim().parse().ok())
}

fn too_large(limit: usize, flag: &str) -> Problem {
    Problem::new(
        "payload-too-large",
        format!("the request body is larger than the limit of {limit} bytes ({flag})"),
    )
}

/// The whole body, at most `limit` bytes (413 beyond), each read within `stall` (408 past
/// it: a client that stops sending loses its request, not the server its memory).
async fn read_body(
    mut body: Body,
    limit: usize,
    flag: &str,
    stall: Duration,
) -> Result<Vec<u8>, Problem> {
    // A declared length (already checked against the limit) sizes the buffer once.
    let hint = body.size_hint().exact().unwrap_or(0).min(limit as u64) as usize;
    let mut out = Vec::with_capacity(hint);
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
                return Err(too_large(limit, flag));
            }
            out.extend_from_slice(&data);
        }
    }
}

fn check_content_type(headers: &HeaderMap, uploads: bool) -> Result<(), Problem> {
    let wanted = if uploads {
        "`Content-Type: application/json` (or multipart/form-data with `request` and `data` parts)"
    } else {
        "`Content-Type: application/json`"
    };
    let ct = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("");
    let essence = ct.split(';').next().unwrap_or("").trim();
    let has_prefix = |p: &str| {
        essence
            .get(..p.len())
            .is_some_and(|e| e.eq_ignore_ascii_case(p))
    };
    let has_suffix = |p: &str| {
        essence
            .len()
            .checked_sub(p.len())
            .and_then(|i| essence.get(i..))
            .is_some_and(|e| e.eq_ignore_ascii_case(p))
    };
    if essence.eq_ignore_ascii_case("application/json")
        || (has_prefix("application/") && has_suffix("+json"))
    {
        Ok(())
    } else if ct.is_empty() {
        Err(Problem::new(
            "unsupported-media-type",
            format!("the request needs {wanted}"),
        ))
    } else {
        Err(Problem::new(
            "unsupported-media-type",
            format!("`{ct}` is not accepted; send {wanted}"),
        ))
    }
}

/// Parses a request body; syntax errors are 400, shape errors 422 with a pointer.
pub fn parse_json_body<T: DeserializeOwned>(body: &[u8]) -> Result<T, Problem> {
    // A body that parses needs no path tracking: only a refused one is parsed again, with
    // the tracker, for the pointer of its error (the same deserializer, so the same verdict).
    // Text checked as UTF-8 once is parsed as a `str`, which spares serde_json checking
    // every string of it again; any other body is parsed (and refused) as bytes.
    let parsed = match std::str::from_utf8(body) {
        Ok(text) => serde_json::from_str(text),
        Err(_) => serde_json::from_slice(body),
    };
    if let Ok(value) = parsed {
        return Ok(value);
    }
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
                // serde_json reports some shape errors (an empty object where an enum is
                // expected) as syntax errors: valid JSON makes them field errors.
                Category::Syntax | Category::Eof
                    if serde_json::from_slice::<serde::de::IgnoredAny>(body).is_ok() =>
                {
                    let (pointer, detail) = explain(pointer, &msg);
                    Problem::field(pointer, detail)
                }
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

    #[derive(Debug, Deserialize)]
    #[allow(dead_code)]
    enum Shape {
        Pairs(u32),
        Grid(u32),
    }

    #[derive(Debug, Deserialize)]
    struct WithShape {
        #[allow(dead_code)]
        shape: Shape,
    }

    #[test]
    fn an_empty_object_for_an_enum_is_a_field_error() {
        let p = parse_json_body::<WithShape>(br#"{"shape": {}}"#).unwrap_err();
        assert_eq!(p.status, 422, "{p:?}");
        assert_eq!(p.errors[0].pointer, "/shape");
        // Truly malformed JSON stays a 400.
        assert_eq!(
            parse_json_body::<WithShape>(br#"{"shape": {"#)
                .unwrap_err()
                .status,
            400
        );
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
