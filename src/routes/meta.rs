//! The operational and descriptive endpoints: models, health, readiness, metrics, version
//! and the served contract.

use crate::problem::Problem;
use crate::state::SharedState;
use axum::extract::{Path, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::Json;
use brdf::models::MODELS;
use serde_json::json;
use std::sync::atomic::Ordering;

/// The OpenAPI document, served as it is.
pub const OPENAPI: &str = include_str!("../../openapi/openapi.json");

pub async fn list_models() -> Response {
    let models: Vec<_> = MODELS.iter().map(|m| m.info()).collect();
    Json(json!({ "models": models })).into_response()
}

pub async fn one_model(Path(name): Path<String>) -> Response {
    match brdf::models::find(&name) {
        Some(m) => Json(m.info()).into_response(),
        None => Problem::new(
            "not-found",
            format!("no model named `{name}`; GET /v1/models lists them"),
        )
        .into_response(),
    }
}

pub async fn healthz() -> Response {
    Json(json!({"status": "ok"})).into_response()
}

pub async fn readyz(State(st): State<SharedState>) -> Response {
    if st.draining.load(Ordering::Relaxed) {
        Problem::new("draining", "the server is shutting down").into_response()
    } else {
        Json(json!({"status": "ready"})).into_response()
    }
}

pub async fn metrics(State(st): State<SharedState>) -> Response {
    (
        [(
            header::CONTENT_TYPE,
            "text/plain; version=0.0.4; charset=utf-8",
        )],
        st.metrics.render(),
    )
        .into_response()
}

pub async fn version() -> Response {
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

pub async fn openapi() -> Response {
    ([(header::CONTENT_TYPE, "application/json")], OPENAPI).into_response()
}
