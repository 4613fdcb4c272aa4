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
    let mut text = st.metrics.render();
    let conns = &st.connections;
    let (cache_entries, cache_bytes) = st.cache.size();
    let budget_units = st.config.memory_budget_bytes / crate::state::MEMORY_UNIT;
    let held = budget_units.saturating_sub(st.memory.available_permits() as u64)
        * crate::state::MEMORY_UNIT;
    for (name, kind, help, value) in [
        (
            "reflectance_connections_open",
            "gauge",
            "Connections open now.",
            conns.len() as u64,
        ),
        (
            "reflectance_connections_displaced_total",
            "counter",
            "Idle or slow connections closed to make room at the connection cap.",
            conns.displaced.load(Ordering::Relaxed),
        ),
        (
            "reflectance_connections_refused_total",
            "counter",
            "Connections refused (503) because every open one was busy.",
            conns.refused.load(Ordering::Relaxed),
        ),
        (
            "reflectance_cache_hits_total",
            "counter",
            "/v1/lut and /v1/albedo answers served from the answer cache.",
            st.cache.hits.load(Ordering::Relaxed),
        ),
        (
            "reflectance_cache_misses_total",
            "counter",
            "/v1/lut and /v1/albedo answers computed because the cache did not hold them.",
            st.cache.misses.load(Ordering::Relaxed),
        ),
        (
            "reflectance_cache_not_modified_total",
            "counter",
            "304 answers to If-None-Match naming the answer the client holds.",
            st.cache.not_modified.load(Ordering::Relaxed),
        ),
        (
            "reflectance_cache_entries",
            "gauge",
            "Answers in the answer cache now.",
            cache_entries,
        ),
        (
            "reflectance_cache_bytes",
            "gauge",
            "Bytes the answer cache holds now (at most --cache-bytes).",
            cache_bytes,
        ),
        (
            "reflectance_buffer_pool_reused_total",
            "counter",
            "Table buffers taken from the buffer pool instead of fresh memory.",
            st.buffers.reused.load(Ordering::Relaxed),
        ),
        (
            "reflectance_buffer_pool_allocated_total",
            "counter",
            "Table buffers of the pool's sizes allocated fresh because it held none that fit.",
            st.buffers.allocated.load(Ordering::Relaxed),
        ),
        (
            "reflectance_buffer_pool_idle_bytes",
            "gauge",
            "Bytes of idle table buffers the pool holds now (at most --buffer-pool-bytes).",
            st.buffers.idle_bytes(),
        ),
        (
            "reflectance_answer_memory_bytes",
            "gauge",
            "Bytes of the memory budget held by answers in flight.",
            held,
        ),
    ] {
        text.push_str(&format!(
            "# HELP {name} {help}\n# TYPE {name} {kind}\n{name} {value}\n"
        ));
    }
    (
        [(
            header::CONTENT_TYPE,
            "text/plain; version=0.0.4; charset=utf-8",
        )],
        text,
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
