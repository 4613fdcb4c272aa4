//! The service around the router, in one piece: the request id, the panic catcher, problem
//! bodies for bare error statuses, the metrics and the log line of every request. Written
//! as one tower service rather than stacked `from_fn` / `map_response` / catch-panic layers,
//! and wrapped around the whole router rather than given to each route (`Router::layer`),
//! because each layer axum stacks costs every request a boxed clone of the service inside it
//! and a boxed future; this one costs one boxed future. Outside the router there is no
//! `MatchedPath`, so the route label comes from the route templates ([`RouteLabels`]).

use crate::access_log::Line;
use crate::problem::{Problem, PROBLEM_JSON};
use crate::state::SharedState;
use axum::body::{Body, HttpBody};
use axum::extract::Request;
use axum::http::{header, HeaderName, HeaderValue};
use axum::response::{IntoResponse, Response};
use futures_util::FutureExt;
use std::any::Any;
use std::convert::Infallible;
use std::future::Future;
use std::panic::AssertUnwindSafe;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::Instant;
use tower::{Layer, Service};

pub const REQUEST_ID: HeaderName = HeaderName::from_static("x-request-id");

/// The label of a path no route matches.
pub const UNMATCHED: &str = "unmatched";

/// The route templates a request's path is labelled with in the metrics and the log
/// (`/v1/models/{name}`, not the path itself, so unknown paths cannot grow the registry). A
/// `{…}` segment matches one non-empty segment, as in the router.
#[derive(Clone)]
pub struct RouteLabels(Arc<[&'static str]>);

impl RouteLabels {
    pub fn new(templates: impl IntoIterator<Item = &'static str>) -> RouteLabels {
        RouteLabels(templates.into_iter().collect())
    }

    /// The template `path` matches, or `unmatched`.
    pub fn of(&self, path: &str) -> &'static str {
        self.0
            .iter()
            .copied()
            .find(|t| template_matches(t, path))
            .unwrap_or(UNMATCHED)
    }
}

/// Byte by byte, without splitting (every request is matched against every template until
/// one fits).
fn template_matches(template: &str, path: &str) -> bool {
    let (t, p) = (template.as_bytes(), path.as_bytes());
    let (mut i, mut j) = (0, 0);
    while i < t.len() {
        if t[i] == b'{' {
            let Some(close) = t[i..].iter().position(|&b| b == b'}') else {
                return false;
            };
            i += close + 1;
            let segment = p[j..]
                .iter()
                .position(|&b| b == b'/')
                .unwrap_or(p.len() - j);
            if segment == 0 {
                return false;
            }
            j += segment;
        } else {
            if p.get(j) != Some(&t[i]) {
                return false;
            }
            i += 1;
            j += 1;
        }
    }
    j == p.len()
}

/// Wraps the router in [`Observe`]. Bodies are read only by the table extractor
/// ([`crate::extract`]), under `--max-body-bytes` and `--max-upload-bytes`, so there is no
/// `DefaultBodyLimit` here (it would cost every request an extension for extractors that no
/// route uses; a route that took axum's `Bytes` or `Json` would get axum's 2 MB default).
#[derive(Clone)]
pub struct ObserveLayer {
    st: SharedState,
    labels: RouteLabels,
}

impl ObserveLayer {
    pub fn new(st: SharedState, labels: RouteLabels) -> ObserveLayer {
        ObserveLayer { st, labels }
    }
}

impl<S> Layer<S> for ObserveLayer {
    type Service = Observe<S>;

    fn layer(&self, inner: S) -> Self::Service {
        Observe {
            st: self.st,
            labels: self.labels.clone(),
            inner,
        }
    }
}

#[derive(Clone)]
pub struct Observe<S> {
    st: SharedState,
    labels: RouteLabels,
    inner: S,
}

impl<S> Service<Request> for Observe<S>
where
    S: Service<Request, Response = Response, Error = Infallible>,
    S::Future: Send + 'static,
{
    type Response = Response;
    type Error = Infallible;
    type Future = Pin<Box<dyn Future<Output = Result<Response, Infallible>> + Send>>;

    fn poll_ready(&mut self, cx: &mut Context<'_>) -> Poll<Result<(), Infallible>> {
        self.inner.poll_ready(cx)
    }

    /// The id is given to the answer only: nothing inside reads it from the request, and
    /// adding a header there regrows the request's header map.
    fn call(&mut self, req: Request) -> Self::Future {
        let start = Instant::now();
        let st = self.st;
        let client_id = req
            .headers()
            .get(REQUEST_ID)
            .filter(|v| v.to_str().is_ok_and(is_clean_request_id))
            .cloned();
        let id = client_id.unwrap_or_else(|| st.next_request_id());
        let route = self.labels.of(req.uri().path());
        let method = req.method().clone();
        let uri = req.uri().clone();
        // A panic while the route makes its future is caught as well as one in the future.
        let answer = std::panic::catch_unwind(AssertUnwindSafe(|| self.inner.call(req)));
        Box::pin(async move {
            let resp = match answer {
                Ok(future) => match AssertUnwindSafe(future).catch_unwind().await {
                    Ok(Ok(resp)) => resp,
                    Ok(Err(never)) => match never {},
                    Err(panic) => panic_to_problem(panic),
                },
                Err(panic) => panic_to_problem(panic),
            };
            let mut resp = problem_for_bare_errors(resp).await;
            let status = resp.status().as_u16();
            let latency = start.elapsed().as_secs_f64();
            let bytes = resp.body().size_hint().exact().unwrap_or(0);
            // A streamed body counts its bytes as it hands them out (it may end early).
            let streamed = resp.headers().contains_key("x-streamed");
            st.metrics
                .observe(route, status, latency, if streamed { 0 } else { bytes });
            Line {
                request_id: id.to_str().unwrap_or(""),
                method: method.as_str(),
                route,
                path: uri.path(),
                status,
                latency_ms: latency * 1e3,
                bytes,
            }
            .emit();
            resp.headers_mut().insert(REQUEST_ID, id);
            Ok(resp)
        })
    }
}

fn panic_to_problem(err: Box<dyn Any + Send + 'static>) -> Response {
    let msg = err
        .downcast_ref::<String>()
        .map(String::as_str)
        .or_else(|| err.downcast_ref::<&str>().copied())
        .unwrap_or("panic");
    tracing::error!(target: "reflectance::app", panic = msg, "handler panicked");
    Problem::new("internal", "internal error; the incident was logged").into_response()
}

/// Gives a problem body to any error status that a layer or axum itself produced bare
/// (405 from the method router, ...), keeping its headers.
async fn problem_for_bare_errors(resp: Response) -> Response {
    let status = resp.status();
    if !(status.is_client_error() || status.is_server_error()) {
        return resp;
    }
    let is_problem = resp
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with(PROBLEM_JSON));
    if is_problem {
        return resp;
    }
    let (mut parts, body) = resp.into_parts();
    let mut problem = Problem::for_status(status);
    // axum's rejections explain themselves in a short plain-text body; keep that as detail.
    if let Ok(text) = axum::body::to_bytes(body, 2048).await {
        let text = String::from_utf8_lossy(&text).trim().to_string();
        if !text.is_empty() {
            problem.detail = text;
        }
    }
    let body = serde_json::to_vec(&problem).unwrap_or_default();
    parts
        .headers
        .insert(header::CONTENT_TYPE, HeaderValue::from_static(PROBLEM_JSON));
    parts.headers.remove(header::CONTENT_LENGTH);
    Response::from_parts(parts, Body::from(body))
}

/// A client's request id is kept only when it cannot forge log fields: 1 to 128 characters
/// of letters, digits and `-_.:`; otherwise the server makes its own.
fn is_clean_request_id(id: &str) -> bool {
    (1..=128).contains(&id.len())
        && id
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"-_.:".contains(&b))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Paths get the template the router would match them with, and nothing else.
    #[test]
    fn paths_are_labelled_with_their_route_template() {
        let labels = RouteLabels::new(["/v1/models", "/v1/models/{name}", "/v1/evaluate", "/"]);
        for (path, label) in [
            ("/v1/models", "/v1/models"),
            ("/v1/models/lambert", "/v1/models/{name}"),
            ("/v1/models/no%20such", "/v1/models/{name}"),
            ("/v1/evaluate", "/v1/evaluate"),
            ("/", "/"),
            ("/v1/models/", "unmatched"),
            ("/v1/models/a/b", "unmatched"),
            ("/v1/evaluate/", "unmatched"),
            ("/v1/evaluatex", "unmatched"),
            ("//v1/evaluate", "unmatched"),
            ("/v2/evaluate", "unmatched"),
            ("", "unmatched"),
        ] {
            assert_eq!(labels.of(path), label, "{path:?}");
        }
    }
}
