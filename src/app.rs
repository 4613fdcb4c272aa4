//! The router and the layers every request passes through (request id, log line, metrics,
//! problem bodies for bare error statuses, panic catcher).

use crate::problem::{Problem, PROBLEM_JSON};
use crate::routes::{albedo, evaluate, fit, lut, meta, plot};
use crate::state::SharedState;
use axum::body::{Body, HttpBody};
use axum::extract::{DefaultBodyLimit, MatchedPath, Request, State};
use axum::http::{header, HeaderName, HeaderValue, StatusCode};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post, MethodRouter};
use axum::Router;
use std::any::Any;
use std::time::Instant;

/// A route: method (lower case, as OpenAPI writes it), path template, handler.
pub struct Route {
    pub method: &'static str,
    pub path: &'static str,
    pub handler: fn() -> MethodRouter<SharedState>,
}

/// Every route of the service; the router is built from this list, and
/// `openapi/openapi.json` documents exactly these (a test checks both ways).
pub const ROUTES: &[Route] = &[
    Route {
        method: "get",
        path: "/v1/models",
        handler: || get(meta::list_models),
    },
    Route {
        method: "get",
        path: "/v1/models/{name}",
        handler: || get(meta::one_model),
    },
    Route {
        method: "post",
        path: "/v1/evaluate",
        handler: || post(evaluate::evaluate),
    },
    Route {
        method: "post",
        path: "/v1/albedo",
        handler: || post(albedo::albedo),
    },
    Route {
        method: "post",
        path: "/v1/lut",
        handler: || post(lut::lut),
    },
    Route {
        method: "post",
        path: "/v1/fit",
        handler: || post(fit::fit),
    },
    Route {
        method: "post",
        path: "/v1/plot",
        handler: || post(plot::plot),
    },
    Route {
        method: "get",
        path: "/healthz",
        handler: || get(meta::healthz),
    },
    Route {
        method: "get",
        path: "/readyz",
        handler: || get(meta::readyz),
    },
    Route {
        method: "get",
        path: "/metrics",
        handler: || get(meta::metrics),
    },
    Route {
        method: "get",
        path: "/version",
        handler: || get(meta::version),
    },
    Route {
        method: "get",
        path: "/openapi.json",
        handler: || get(meta::openapi),
    },
];

pub fn router(state: SharedState) -> Router {
    let routes = ROUTES.iter().fold(Router::new(), |r, route| {
        r.route(route.path, (route.handler)())
    });
    with_layers(routes, state)
}

/// The fallback and the layers every route gets (separate so that tests can wrap routes of
/// their own, e.g. one that panics).
///
/// Each layer costs every request a boxed clone of the service inside it and a boxed future,
/// so there are few: the token check only when tokens are configured (they are fixed before
/// the router is built), and the problem bodies for bare errors inside [`observe`].
fn with_layers(routes: Router<SharedState>, state: SharedState) -> Router {
    let body_limit = state.config.max_body_bytes;
    let routes = routes
        .fallback(not_found)
        .layer(DefaultBodyLimit::max(body_limit))
        .layer(tower_http::catch_panic::CatchPanicLayer::custom(
            panic_to_problem,
        ));
    let routes = if state.config.auth_tokens.is_empty() {
        routes
    } else {
        routes.layer(middleware::from_fn_with_state(
            state.clone(),
            crate::auth::require_token,
        ))
    };
    routes
        .layer(middleware::from_fn_with_state(state.clone(), observe))
        .with_state(state)
}

async fn not_found() -> Response {
    Problem::for_status(StatusCode::NOT_FOUND).into_response()
}

fn panic_to_problem(err: Box<dyn Any + Send + 'static>) -> Response {
    let msg = err
        .downcast_ref::<String>()
        .map(String::as_str)
        .or_else(|| err.downcast_ref::<&str>().copied())
        .unwrap_or("panic");
    tracing::error!(panic = msg, "handler panicked");
    Problem::new("internal", "internal error; the incident was logged").into_response()
}

/// Gives a problem body to any error status that a layer or axum itself produced bare
/// (405 from the method router, 413 from the body limit, ...), keeping its headers.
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

/// Request id, problem bodies for bare error statuses ([`problem_for_bare_errors`]), one log
/// line and the metrics of every request. Nothing here is allocated
/// per request but the id the server makes (route, path and id are shared, not copied).
async fn observe(State(st): State<SharedState>, mut req: Request, next: Next) -> Response {
    let start = Instant::now();
    let client_id = req
        .headers()
        .get(REQUEST_ID)
        .filter(|v| v.to_str().is_ok_and(is_clean_request_id))
        .cloned();
    let id = client_id.unwrap_or_else(|| {
        HeaderValue::try_from(st.next_request_id())
            .unwrap_or_else(|_| HeaderValue::from_static("invalid"))
    });
    // Only matched route templates become labels, so unknown paths cannot grow the registry.
    let matched = req.extensions().get::<MatchedPath>().cloned();
    let route = matched.as_ref().map_or("unmatched", MatchedPath::as_str);
    let method = req.method().clone();
    let uri = req.uri().clone();
    req.headers_mut().insert(REQUEST_ID, id.clone());
    let mut resp = problem_for_bare_errors(next.run(req).await).await;
    let status = resp.status().as_u16();
    let latency = start.elapsed().as_secs_f64();
    let bytes = resp.body().size_hint().exact().unwrap_or(0);
    // A streamed body counts its bytes as it hands them out (it may end early).
    let streamed = resp.headers().contains_key("x-streamed");
    st.metrics
        .observe(route, status, latency, if streamed { 0 } else { bytes });
    resp.headers_mut().insert(REQUEST_ID, id.clone());
    tracing::info!(
        request_id = %id.to_str().unwrap_or(""),
        method = %method,
        route = %route,
        path = %uri.path(),
        status,
        latency_ms = latency * 1e3,
        bytes,
        "request"
    );
    resp
}

const REQUEST_ID: HeaderName = HeaderName::from_static("x-request-id");

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::state::AppState;
    use tower::ServiceExt;

    #[test]
    fn a_panicking_handler_gives_a_problem_500() {
        async fn boom() -> Response {
            panic!("deliberate")
        }
        let state = AppState::new(Config::default());
        let app = with_layers(Router::new().route("/boom", get(boom)), state.clone());
        let rt = tokio::runtime::Builder::new_current_thread()
            .build()
            .unwrap();
        let resp = rt
            .block_on(app.oneshot(Request::builder().uri("/boom").body(Body::empty()).unwrap()))
            .unwrap();
        assert_eq!(resp.status(), StatusCode::INTERNAL_SERVER_ERROR);
        assert_eq!(
            resp.headers().get(header::CONTENT_TYPE).unwrap(),
            PROBLEM_JSON
        );
        assert!(resp.headers().get("x-request-id").is_some());
        assert!(state
            .metrics
            .render()
            .contains("reflectance_http_requests_total{route=\"/boom\",status=\"500\"} 1"));
    }
}
