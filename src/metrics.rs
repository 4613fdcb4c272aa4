//! A small Prometheus registry: a handful of counters and one histogram, rendered in the
//! text exposition format (version 0.0.4). Hand-rolled because the set is fixed and tiny.

use std::collections::BTreeMap;
use std::fmt::Write;
use std::sync::atomic::{AtomicI64, AtomicU64, Ordering};
use std::sync::Mutex;

/// Upper bounds (seconds) of the request latency histogram.
pub const LATENCY_BUCKETS: [f64; 14] = [
    0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 10.0, 30.0,
];

#[derive(Default)]
struct Histogram {
    counts: [u64; LATENCY_BUCKETS.len()],
    count: u64,
    sum: f64,
}

/// One route's figures: answers by status, and the latency histogram.
#[derive(Default)]
struct RouteStats {
    by_status: BTreeMap<u16, u64>,
    latency: Histogram,
}

#[derive(Default)]
pub struct Metrics {
    /// By route template; looked up by `&str`, so a known route costs no allocation.
    routes: Mutex<BTreeMap<String, RouteStats>>,
    /// Values computed (pairs × 3 channels).
    pub evaluations: AtomicU64,
    /// Values of `/v1/albedo` and `/v1/lut` answers (table entries).
    pub table_values: AtomicU64,
    /// Response body bytes sent.
    pub bytes_sent: AtomicU64,
    /// Requests refused with 503 because every evaluation slot was busy.
    pub shed: AtomicU64,
    /// Requests that ran past their deadline.
    pub deadline_exceeded: AtomicU64,
    /// Jobs whose work was cancelled (deadline, client gone, shutdown).
    pub cancelled: AtomicU64,
    /// Streamed answers that ended before their last byte (deadline, client gone, a failed
    /// piece).
    pub streams_aborted: AtomicU64,
    /// Evaluations running now.
    pub in_flight: AtomicI64,
}

impl Metrics {
    /// Records one finished request.
    pub fn observe(&self, route: &str, status: u16, seconds: f64, bytes: u64) {
        if let Ok(mut m) = self.routes.lock() {
            if !m.contains_key(route) {
                m.insert(route.to_string(), RouteStats::default());
            }
            let Some(stats) = m.get_mut(route) else {
                return;
            };
            *stats.by_status.entry(status).or_insert(0) += 1;
            let h = &mut stats.latency;
            for (i, le) in LATENCY_BUCKETS.iter().enumerate() {
                if seconds <= *le {
                    h.counts[i] += 1;
                }
            }
            h.count += 1;
            h.sum += seconds;
        }
        self.bytes_sent.fetch_add(bytes, Ordering::Relaxed);
    }

    /// The text exposition format.
    pub fn render(&self) -> String {
        let mut out = String::new();
        out.push_str(
            "# HELP reflectance_http_requests_total HTTP requests answered, by route and status.\n\
             # TYPE reflectance_http_requests_total counter\n",
        );
        if let Ok(m) = self.routes.lock() {
            for (route, stats) in m.iter() {
                for (status, n) in &stats.by_status {
                    let _ = writeln!(
                        out,
                        "reflectance_http_requests_total{{route=\"{}\",status=\"{status}\"}} {n}",
                        label(route)
                    );
                }
            }
        }
        out.push_str(
            "# HELP reflectance_http_request_duration_seconds Time from request to response head.\n\
             # TYPE reflectance_http_request_duration_seconds histogram\n",
        );
        if let Ok(m) = self.routes.lock() {
            for (route, stats) in m.iter() {
                let (r, h) = (label(route), &stats.latency);
                for (i, le) in LATENCY_BUCKETS.iter().enumerate() {
                    let _ = writeln!(
                        out,
                        "reflectance_http_request_duration_seconds_bucket{{route=\"{r}\",le=\"{le}\"}} {}",
                        h.counts[i]
                    );
                }
                let _ = writeln!(
                    out,
                    "reflectance_http_request_duration_seconds_bucket{{route=\"{r}\",le=\"+Inf\"}} {}\n\
                     reflectance_http_request_duration_seconds_sum{{route=\"{r}\"}} {}\n\
                     reflectance_http_request_duration_seconds_count{{route=\"{r}\"}} {}",
                    h.count, h.sum, h.count
                );
            }
        }
        let counters = [
            (
                "reflectance_evaluations_total",
                "BRDF values computed (direction pairs times 3 channels).",
                self.evaluations.load(Ordering::Relaxed),
            ),
            (
                "reflectance_table_values_total",
                "Entries of albedo and lookup tables computed (/v1/albedo, /v1/lut).",
                self.table_values.load(Ordering::Relaxed),
            ),
            (
                "reflectance_response_bytes_total",
                "Response body bytes sent.",
                self.bytes_sent.load(Ordering::Relaxed),
            ),
            (
                "reflectance_requests_shed_total",
                "Requests refused with 503 because all evaluation slots were busy.",
                self.shed.load(Ordering::Relaxed),
            ),
            (
                "reflectance_deadline_exceeded_total",
                "Requests that ran past their deadline (503).",
                self.deadline_exceeded.load(Ordering::Relaxed),
            ),
            (
                "reflectance_jobs_cancelled_total",
                "Jobs whose work was stopped before it finished (deadline, client gone, shutdown).",
                self.cancelled.load(Ordering::Relaxed),
            ),
            (
                "reflectance_streams_aborted_total",
                "Streamed answers ended before their last byte (deadline, client gone, a failed piece); their connections were closed.",
                self.streams_aborted.load(Ordering::Relaxed),
            ),
        ];
        for (name, help, v) in counters {
            let _ = writeln!(
                out,
                "# HELP {name} {help}\n# TYPE {name} counter\n{name} {v}"
            );
        }
        let _ = writeln!(
            out,
            "# HELP reflectance_evaluations_in_flight Evaluations running now.\n\
             # TYPE reflectance_evaluations_in_flight gauge\n\
             reflectance_evaluations_in_flight {}",
            self.in_flight.load(Ordering::Relaxed)
        );
        out
    }
}

fn label(s: &str) -> String {
    s.replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}
