//! Table buffers kept for reuse (`src/buffers.rs`), in process through the router: an answer
//! written into a buffer that held another table is byte for byte the answer written into
//! fresh memory, and the pool stays within its cap.

mod common;

use common::*;
use serde_json::{json, Value};

fn merl(model: &str, dtype: &str) -> Value {
    json!({"model": model, "directions": {"merl": {}}, "precision": "fast", "dtype": dtype})
}

/// 80 × 2 × 25 × 40 pairs: 1.9 MB of f32, smaller than a MERL table's buffer.
fn grid(model: &str, dtype: &str) -> Value {
    json!({"model": model, "precision": "fast", "dtype": dtype, "directions": {"grid": {
        "theta_i": {"start": 0.0, "stop": 1.5, "count": 80},
        "phi_i": {"values": [0.0, 1.0]},
        "theta_o": {"start": 0.0, "stop": 1.6, "count": 25},
        "phi_o": {"start": 0.0, "stop": 6.2, "count": 40}
    }}})
}

fn answer(app: &App, format: &str, body: &Value) -> Vec<u8> {
    let text = serde_json::to_vec(body).expect("json");
    let r = app.post(
        &format!("/v1/evaluate?format={format}"),
        &[("content-type", "application/json")],
        &text,
    );
    assert_eq!(
        r.status,
        200,
        "{body}: {}",
        String::from_utf8_lossy(&r.body)
    );
    r.body
}

#[test]
fn answers_in_reused_buffers_are_the_answers_in_fresh_ones() {
    let pooled = App::start(&[]);
    let fresh = App::start(&["--buffer-pool-bytes", "0"]);
    // Each table after the first of its element type is written into the buffer of the one
    // before: another model, a smaller table in a larger buffer, the JSON answer's values.
    // (A MERL table of f64 as `.npy` would be streamed in pieces; the `.binary` file is not.)
    let requests = [
        ("npy", merl("cook_torrance", "f32")),
        ("npy", merl("ward", "f32")),
        ("npy", grid("guo_retro", "f32")),
        ("raw", merl("bagher_sgd", "f32")),
        ("merl", merl("lambert", "f64")),
        ("npy", grid("phong", "f64")),
        ("json", grid("ashikhmin_shirley", "f32")),
        ("npy", merl("cook_torrance", "f32")),
    ];
    for (format, body) in &requests {
        let (a, b) = (answer(&pooled, format, body), answer(&fresh, format, body));
        assert!(a.len() > 1 << 20, "{body}: a table of the pool's sizes");
        if *format == "json" {
            // Up to the measured times, which differ.
            let cut = |v: &[u8]| {
                let text = String::from_utf8(v.to_vec()).expect("UTF-8");
                text[..text.find("\"timing\"").expect("timing")].to_string()
            };
            assert_eq!(cut(&a), cut(&b), "{format} {body}");
        } else {
            assert!(a == b, "{format} {body}: the answers differ");
        }
    }
    let reused = metric(&pooled, "reflectance_buffer_pool_reused_total");
    let allocated = metric(&pooled, "reflectance_buffer_pool_allocated_total");
    // f32: the first allocated, five reused (the raw and the JSON answers' included); f64:
    // the MERL file's allocated, the grid's reused.
    assert_eq!((allocated, reused), (2.0, 6.0));
    let idle = metric(&pooled, "reflectance_buffer_pool_idle_bytes");
    assert!(idle > 0.0 && idle <= 64.0 * 1024.0 * 1024.0, "{idle}");
    assert_eq!(metric(&fresh, "reflectance_buffer_pool_reused_total"), 0.0);
    assert_eq!(metric(&fresh, "reflectance_buffer_pool_idle_bytes"), 0.0);
}
