//! `reflectance`: the HTTP service over the `brdf` core. No numerics here: request shapes,
//! validation of what the core does not validate, calls into `brdf`, and encoding.

pub mod albedo_lut;
pub mod app;
pub mod cli;
pub mod config;
pub mod encode;
pub mod evaluate;
pub mod metrics;
pub mod openapi;
pub mod problem;
pub mod serve;
pub mod table_encode;
