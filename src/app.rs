//! The router, its shared state and the layers every request passes through (request id,
//! log line, metrics, problem bodies for bare error statuses, panic catcher).

use crate::config::Config;
use crate::metrics::Metrics;
use crate::problem::{Problem, PROBLEM_JSON};
use axum::body::{Body, HttpBody};
use axum::extract::{DefaultBodyLimit, MatchedPath, Path, Request, State};
use axum::http::{header, HeaderValue, StatusCode};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use brdf::models::MODELS;
use serde_json::json;
use std::any::Any;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::sync::Semaphore;
use tower_http::catch_panic::CatchPanicLayer;

/// The OpenAPI document, served as it is.
pub const OPENAPI: &str = include_str!("../openapi/openapi.json");

/// State shared by all handlers.
pub struct AppState {
    pub config: Config,
    pub metrics: Metrics,
    /// One permit per evaluation allowed to run at once.
    pub slots: Arc<Semaphore>,
    /// Set on SIGTERM/Ctrl-C: `/readyz` answers 503 from then on.
    pub draining: AtomicBool,
    next_id: AtomicU64,
}

pub type SharedState = Arc<AppState>;

impl AppState {
    pub fn new(config: Config) -> SharedState {
        let slots = Arc::new(Semaphore::new(config.concurrency()));
        Arc::new(AppState {
            config,
            metrics: Metrics::default(),
            slots,
            draining: AtomicBool::new(false),
            next_id: AtomicU64::new(1),
        })
    }

    pub fn deadline(&self) -> Duration {
        Duration::from_millis(self.config.deadline_ms)
    }
}

/// Every route of the service; `openapi/openapi.json` documents exactly these.
pub const ROUTES: &[(&str, &str)] = &[
    ("get", "/v1/models"),
    ("get", "/v1/models/{name}"),
    ("post", "/v1/evaluate"),
    ("post", "/v1/albedo"),
    ("post", "/v1/lut"),
    ("get", "/healthz"),
    ("get", "/readyz"),
    ("get", "/metrics"),
    ("get", "/version"),
    ("get", "/openapi.json"),
];

pub fn router(state: SharedState) -> Router {
    let routes = Router::new()
        .route("/v1/models", get(list_models))
        .route("/v1/models/{name}", get(one_model))
        .route("/v1/evaluate", post(crate::evaluate::evaluate))
        .route("/v1/albedo", post(crate::albedo_lut::albedo))
        .route("/v1/lut", post(crate::albedo_lut::lut))
        .route("/healthz", get(healthz))
        .route("/readyz", get(readyz))
        .route("/metrics", get(metrics))
        .route("/version", get(version))
        .route("/openapi.json", get(openapi));
    with_layers(routes, state)
}

/// The fallback and the layers every route gets (separate so that tests can wrap routes of
/// their own, e.g. one that panics).
fn with_layers(routes: Router<SharedState>, state: SharedState) -> Router {
    let body_limit = state.config.max_body_bytes;
    routes
        .fallback(not_found)
        .layer(DefaultBodyLimit::max(body_limit))
        .layer(CatchPanicLayer::custom(panic_to_problem))
        .layer(middleware::map_response(problem_for_bare_errors))
        .layer(middleware::from_fn_with_state(state.clone(), observe))
        .with_state(state)
}

async fn list_models() -> Response {
    let models: Vec<_> = MODELS.iter().map(|m| m.info()).collect();
    Json(json!({ "models": models })).into_response()
}

async fn one_model(Path(name): Path<String>) -> Response {
    match brdf::models::find(&name) {
        Some(m) => Json(m.info()).into_response(),
        None => Problem::new(
            "not-found",
            format!("no model named `{name}`; GET /v1/models lists them"),
        )
        .into_response(),
    }
}

async fn healthz() -> Response {
    Json(json!({"status": "ok"})).into_response()
}

async fn readyz(State(st): State<SharedState>) -> Response {
    if st.draining.load(Ordering::Relaxed) {
        Problem::new("draining", "the server is shutting down").into_response()
    } else {
        Json(json!({"status": "ready"})).into_response()
    }
}

async fn metrics(State(st): State<SharedState>) -> Response {
    (
        [(
            header::CONTENT_TYPE,
            "text/plain; version=0.0.4; charset=utf-8",
        )],
        st.metrics.render(),
    )
        .into_response()
}

async fn version() -> Response {
    let models: Vec<&str> = MODELS.iter().map(|m| m.info().name).collect();
    Json(json!({
        "name": env!("CARGO_PKG_NAME"),
        "version": env!("CARGO_PKG_VERSION"),
        "git_commit": option_env!("REFLECTANCE_GIT_COMMIT").unwrap_or("unknown"),
        "api": "v1",
        "models": models,
    }))
    .into_response()
}

async fn openapi() -> Response {
    ([(header::CONTENT_TYPE, "application/json")], OPENAPI).into_response()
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

/// Request id, one log line and the metrics of every request.
async fn observe(State(st): State<SharedState>, mut req: Request, next: Next) -> Response {
    let start = Instant::now();
    let id = req
        .headers()
        .get("x-request-id")
        .and_then(|v| v.to_str().ok())
        .filter(|v| !v.is_empty() && v.len() <= 128)
        .map(str::to_string)
        .unwrap_or_else(|| format!("{:016x}", st.next_id.fetch_add(1, Ordering::Relaxed)));
    // Only matched route templates become labels, so unknown paths cannot grow the registry.
    let route = req
        .extensions()
        .get::<MatchedPath>()
        .map(|p| p.as_str().to_string())
        .unwrap_or_else(|| "unmatched".to_string());
    let method = req.method().clone();
    let path = req.uri().path().to_string();
    if let Ok(v) = HeaderValue::from_str(&id) {
        req.headers_mut().insert("x-request-id", v);
    }
    let mut resp = next.run(req).await;
    let status = resp.status().as_u16();
    let latency = start.elapsed().as_secs_f64();
    let bytes = resp.body().size_hint().exact().unwrap_or(0);
    st.metrics.observe(&route, status, latency, bytes);
    if let Ok(v) = HeaderValue::from_str(&id) {
        resp.headers_mut().insert("x-request-id", v);
    }
    tracing::info!(
        request_id = %id,
        method = %method,
        route = %route,
        path = %path,
        status,
        latency_ms = latency * 1e3,
        bytes,
        "request"
    );
    resp
}

#[cfg(test)]
mod tests {
    use super::*;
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
