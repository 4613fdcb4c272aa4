//! Answers named by their request. A `/v1/lut` or `/v1/albedo` answer is a function of the
//! request body, the answer format and the service version (the measured `timing` figures
//! aside), so it gets a strong `ETag` computed from those before any work: a client that
//! already holds it gets 304 at once, and repeated requests are served from an in-process
//! cache bounded in bytes (`--cache-bytes`; 0 turns it off).

use crate::answer::{header_value, Encoded, HeaderText, SERVER_TIMING};
use crate::format::Format;
use axum::body::Bytes;
use axum::http::{header, HeaderMap, HeaderName, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use quick_cache::sync::Cache;
use quick_cache::{OptionsBuilder, Weighter};
use sha2::{Digest, Sha256};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use tokio::sync::OwnedSemaphorePermit;

/// How long clients and shared caches may keep an answer. The same request to the same
/// build always gives the same table, and another build changes every ETag ([`BUILD`]).
const CACHE_CONTROL: &str = "public, max-age=86400";

/// What names the build in every ETag: the service version, the git commit if the build was
/// given one, and the hash of the sources and `Cargo.lock` (`build.rs`), so that code that
/// computes different tables never shares an ETag with the code before it, even at the same
/// version and without a commit.
const BUILD: [&str; 3] = [
    env!("CARGO_PKG_VERSION"),
    match option_env!("REFLECTANCE_GIT_COMMIT") {
        Some(commit) => commit,
        None => "",
    },
    env!("REFLECTANCE_SOURCE_HASH"),
];

/// The name of an answer: 128 bits of SHA-256 over the build ([`BUILD`]), the route, the
/// answer format and the request body in canonical form (object keys sorted, no whitespace).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct AnswerKey([u8; 16]);

impl AnswerKey {
    /// The key of a parsed JSON body (None if it is not JSON, which never reaches a handler).
    pub fn of(path: &str, format: Format, body: &[u8]) -> Option<AnswerKey> {
        AnswerKey::of_build(&BUILD, path, format, body)
    }

    /// [`AnswerKey::of`] for the build named by `build`.
    fn of_build(build: &[&str], path: &str, format: Format, body: &[u8]) -> Option<AnswerKey> {
        let value: serde_json::Value = serde_json::from_slice(body).ok()?;
        let mut canonical = String::with_capacity(body.len());
        write_canonical(&value, &mut canonical);
        let mut h = Sha256::new();
        for part in build
            .iter()
            .copied()
            .chain([path, format.name(), canonical.as_str()])
        {
            h.update(part.as_bytes());
            h.update([0u8]);
        }
        let digest = h.finalize();
        let mut key = [0u8; 16];
        key.copy_from_slice(&digest[..16]);
        Some(AnswerKey(key))
    }

    /// The strong entity tag: the key in hex, quoted.
    pub fn etag(&self) -> String {
        let mut s = String::with_capacity(34);
        s.push('"');
        for b in self.0 {
            s.push_str(&format!("{b:02x}"));
        }
        s.push('"');
        s
    }

    /// Whether `If-None-Match` names this answer (`*`, or one of a comma-separated list; a
    /// weak `W/` tag matches too, as RFC 9110 §13.1.2 compares weakly for this header).
    pub fn matched_by(&self, headers: &HeaderMap) -> bool {
        let tag = self.etag();
        headers
            .get_all(header::IF_NONE_MATCH)
            .iter()
            .filter_map(|v| v.to_str().ok())
            .flat_map(|v| v.split(','))
            .map(str::trim)
            .any(|t| t == "*" || t.strip_prefix("W/").unwrap_or(t) == tag)
    }
}

/// JSON with object keys sorted at every level, so that key order and spacing do not change
/// the name of a request.
fn write_canonical(v: &serde_json::Value, out: &mut String) {
    use serde_json::Value;
    match v {
        Value::Object(map) => {
            let mut keys: Vec<&String> = map.keys().collect();
            keys.sort();
            out.push('{');
            for (i, k) in keys.into_iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                out.push_str(&Value::String(k.clone()).to_string());
                out.push(':');
                write_canonical(&map[k], out);
            }
            out.push('}');
        }
        Value::Array(items) => {
            out.push('[');
            for (i, item) in items.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                write_canonical(item, out);
            }
            out.push(']');
        }
        other => out.push_str(&other.to_string()),
    }
}

/// A finished answer as the cache keeps it (the body is shared, not copied).
#[derive(Clone)]
struct Stored {
    body: Bytes,
    content_type: &'static str,
    headers: Arc<Vec<(HeaderName, HeaderText)>>,
    values: u64,
}

#[derive(Clone)]
struct ByBytes;

impl Weighter<AnswerKey, Stored> for ByBytes {
    fn weight(&self, _key: &AnswerKey, v: &Stored) -> u64 {
        // The body, its headers and the entry itself.
        let headers: usize = v
            .headers
            .iter()
            .map(|(n, s)| n.as_str().len() + s.len() + 32)
            .sum();
        (v.body.len() + headers + 128) as u64
    }
}

/// The in-process answer cache and its counters.
pub struct AnswerCache {
    entries: Option<Cache<AnswerKey, Stored, ByBytes>>,
    pub hits: AtomicU64,
    pub misses: AtomicU64,
    pub not_modified: AtomicU64,
}

impl AnswerCache {
    /// A cache holding at most `bytes` of answers (none with 0). An answer larger than the
    /// whole cache is served but not kept.
    pub fn new(bytes: u64) -> AnswerCache {
        let entries = (bytes > 0)
            .then(|| {
                OptionsBuilder::new()
                    .shards(1)
                    .weight_capacity(bytes)
                    .estimated_items_capacity(1024)
                    .build()
                    .ok()
            })
            .flatten()
            .map(|options| {
                Cache::with_options(options, ByBytes, Default::default(), Default::default())
            });
        AnswerCache {
            entries,
            hits: AtomicU64::new(0),
            misses: AtomicU64::new(0),
            not_modified: AtomicU64::new(0),
        }
    }

    /// The answer to a request named `key` without computing it: 304 when the client holds
    /// it already, the kept answer when there is one; None when it must be computed.
    pub fn answer(&self, key: &AnswerKey, request: &HeaderMap) -> Option<Response> {
        if key.matched_by(request) {
            self.not_modified.fetch_add(1, Ordering::Relaxed);
            let mut resp = StatusCode::NOT_MODIFIED.into_response();
            name(resp.headers_mut(), key);
            resp.headers_mut().insert(
                SERVER_TIMING,
                HeaderValue::from_static("cache;desc=\"not-modified\""),
            );
            return Some(resp);
        }
        let stored = self.entries.as_ref()?.get(key);
        let Some(stored) = stored else {
            self.misses.fetch_add(1, Ordering::Relaxed);
            return None;
        };
        self.hits.fetch_add(1, Ordering::Relaxed);
        let encoded = Encoded {
            body: stored.body,
            content_type: stored.content_type,
            headers: stored.headers.as_ref().clone(),
            eval_ms: 0.0,
            encode_ms: 0.0,
            values: stored.values,
        };
        let mut resp = encoded.into_response();
        let h = resp.headers_mut();
        name(h, key);
        h.insert(header_name!("x-cache"), HeaderValue::from_static("hit"));
        h.insert(
            SERVER_TIMING,
            HeaderValue::from_static("eval;dur=0.000, encode;dur=0.000, cache;desc=\"hit\""),
        );
        Some(resp)
    }

    /// Keeps a computed answer (when it has a name) and returns it as a response naming it,
    /// its body holding `memory` until sent (the kept copy shares the bytes, not the permit).
    pub fn keep(
        &self,
        key: Option<AnswerKey>,
        encoded: Encoded,
        memory: OwnedSemaphorePermit,
    ) -> Response {
        let Some(key) = key else {
            return encoded.holding(memory).into_response();
        };
        if let Some(entries) = &self.entries {
            entries.insert(
                key,
                Stored {
                    body: encoded.body.clone(),
                    content_type: encoded.content_type,
                    headers: Arc::new(encoded.headers.clone()),
                    values: encoded.values,
                },
            );
        }
        let cached = self.entries.is_some();
        let mut resp = encoded.holding(memory).into_response();
        name(resp.headers_mut(), &key);
        if cached {
            resp.headers_mut()
                .insert(header_name!("x-cache"), HeaderValue::from_static("miss"));
        }
        resp
    }

    /// Answers kept now, and their weight in bytes.
    pub fn size(&self) -> (u64, u64) {
        self.entries
            .as_ref()
            .map_or((0, 0), |c| (c.len() as u64, c.weight()))
    }
}

/// The headers that name an answer: its ETag, how long it may be kept, and that it varies
/// with `Accept` (the format may come from there).
fn name(h: &mut HeaderMap, key: &AnswerKey) {
    h.insert(header::ETAG, header_value(&key.etag()));
    h.insert(
        header::CACHE_CONTROL,
        HeaderValue::from_static(CACHE_CONTROL),
    );
    h.insert(header::VARY, HeaderValue::from_static("accept"));
}

#[cfg(test)]
mod tests {
    use super::*;
    use tokio::sync::Semaphore;

    #[test]
    fn key_order_and_spacing_do_not_change_the_name() {
        let a = AnswerKey::of(
            "/v1/lut",
            Format::Json,
            br#"{"model":"ward","size":[8, 8]}"#,
        );
        let b = AnswerKey::of(
            "/v1/lut",
            Format::Json,
            br#"{ "size": [8,8], "model": "ward" }"#,
        );
        assert_eq!(a, b);
        // Another value, format or route is another answer.
        let c = AnswerKey::of("/v1/lut", Format::Json, br#"{"model":"ward","size":[8,9]}"#);
        let d = AnswerKey::of("/v1/lut", Format::Npy, br#"{"model":"ward","size":[8,8]}"#);
        let e = AnswerKey::of(
            "/v1/albedo",
            Format::Json,
            br#"{"model":"ward","size":[8,8]}"#,
        );
        assert!(a != c && a != d && a != e && d != e);
    }

    /// Another build of the same version (other sources, no commit given) names every answer
    /// differently; the source hash is there (16 hex digits from `build.rs`).
    #[test]
    fn another_build_is_another_answer() {
        let body = br#"{"kind":"dfg","model":"cook_torrance"}"#;
        let at = |hash: &str| {
            AnswerKey::of_build(&[BUILD[0], "", hash], "/v1/lut", Format::Json, body).unwrap()
        };
        assert_ne!(at("0123456789abcdef"), at("0123456789abcdee"));
        assert_eq!(BUILD[2].len(), 16);
        assert!(BUILD[2].bytes().all(|b| b.is_ascii_hexdigit()));
        assert_eq!(
            AnswerKey::of("/v1/lut", Format::Json, body),
            AnswerKey::of_build(&BUILD, "/v1/lut", Format::Json, body)
        );
    }

    #[test]
    fn if_none_match_lists_star_and_weak_tags() {
        let key = AnswerKey::of("/v1/lut", Format::Json, b"{}").unwrap();
        let mut h = HeaderMap::new();
        assert!(!key.matched_by(&h));
        h.insert(header::IF_NONE_MATCH, header_value("\"0123\", W/\"x\""));
        assert!(!key.matched_by(&h));
        h.insert(
            header::IF_NONE_MATCH,
            header_value(&format!("\"0123\", W/{}", key.etag())),
        );
        assert!(key.matched_by(&h));
        h.insert(header::IF_NONE_MATCH, header_value("*"));
        assert!(key.matched_by(&h));
    }

    fn permit() -> OwnedSemaphorePermit {
        Arc::new(Semaphore::new(1)).try_acquire_owned().unwrap()
    }

    #[test]
    fn the_cache_is_bounded_in_bytes() {
        let cache = AnswerCache::new(10_000);
        let answer = |n: usize| Encoded {
            body: Bytes::from(vec![0u8; n]),
            content_type: "application/octet-stream",
            headers: vec![],
            eval_ms: 1.0,
            encode_ms: 1.0,
            values: n as u64,
        };
        for i in 0..20u8 {
            let _ = cache.keep(Some(AnswerKey([i; 16])), answer(2_000), permit());
        }
        let (entries, bytes) = cache.size();
        assert!(
            bytes <= 10_000 && entries >= 1,
            "{entries} entries, {bytes} bytes"
        );
        // An answer larger than the cache is not kept.
        let big = AnswerCache::new(1_000);
        let _ = big.keep(Some(AnswerKey([1; 16])), answer(5_000), permit());
        assert_eq!(big.size(), (0, 0));
        // Off with 0: nothing kept, nothing counted as a miss.
        let off = AnswerCache::new(0);
        let _ = off.keep(Some(AnswerKey([1; 16])), answer(10), permit());
        assert!(off.answer(&AnswerKey([1; 16]), &HeaderMap::new()).is_none());
        assert_eq!(off.misses.load(Ordering::Relaxed), 0);
    }
}
