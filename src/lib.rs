//! `reflectance`: the HTTP service over the `brdf` core. No numerics here: requests come in
//! through one extractor ([`extract`]), the core validates and computes, the encoders
//! ([`encode`]) write the answer; one module per endpoint ([`routes`]).

/// A header name checked and made at compile time, so that an answer's metadata headers cost
/// no name parsing per request. Defined before the modules that use it.
macro_rules! header_name {
    ($name:literal) => {
        const { axum::http::HeaderName::from_static($name) }
    };
}

pub mod access_log;
pub mod answer;
pub mod app;
pub mod auth;
pub mod buffers;
pub mod cache;
pub mod cli;
pub mod config;
pub mod connections;
pub mod encode;
pub mod extract;
pub mod format;
pub mod listener;
pub mod log_writer;
pub mod metrics;
pub mod observe;
pub mod openapi;
pub mod pool;
pub mod problem;
pub mod progress;
pub mod routes;
pub mod serve;
pub mod state;
pub mod stream;
