//! A small Prometheus registry: a handful of counters and one histogram, rendered in the
//! text exposition format (version 0.0.4). Hand-rolled because the set is fixed and tiny.

use std::collections::BTreeMap;
use std::fmt::Write;
use std::sync::atomic::{AtomicI64, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// Upper bounds (seconds) of the request latency histogram.
pub const LATENCY_BUCKETS: [f64; 14] = [
    0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 10.0, 30.0,
];

/// Statuses counted per route: every code a status line can carry (100–999, as the `http`
/// crate allows).
const STATUSES: std::ops::Range<u16> = 100..1000;

/// One route's figures, updated without a lock: answers by status, and the latency
/// histogram with each request counted in its own bucket only (the cumulative counts of
/// the exposition format are summed when rendered).
struct RouteStats {
    by_status: Box<[AtomicU64]>,
    /// The last bucket is past every bound.
    buckets: [AtomicU64; LATENCY_BUCKETS.len() + 1],
    sum_nanos: AtomicU64,
}

impl Default for RouteStats {
    fn default() -> Self {
        RouteStats {
            by_status: STATUSES.map(|_| AtomicU64::new(0)).collect(),
            buckets: Default::default(),
            sum_nanos: AtomicU64::new(0),
        }
    }
}

impl RouteStats {
    fn record(&self, status: u16, seconds: f64) {
        let k = status.clamp(STATUSES.start, STATUSES.end - 1) - STATUSES.start;
        self.by_status[k as usize].fetch_add(1, Ordering::Relaxed);
        let bucket = LATENCY_BUCKETS
            .iter()
            .position(|le| seconds <= *le)
            .unwrap_or(LATENCY_BUCKETS.len());
        self.buckets[bucket].fetch_add(1, Ordering::Relaxed);
        self.sum_nanos
            .fetch_add((seconds * 1e9) as u64, Ordering::Relaxed);
    }

    fn count(&self) -> u64 {
        self.buckets.iter().map(|b| b.load(Ordering::Relaxed)).sum()
    }
}

/// The request figures are kept by route template. The routes the server knows are given
/// up front and updated without a lock (every request records one, from both runtime
/// threads); any other label (a test's own route) is added on first use, under a lock.
#[derive(Default)]
pub struct Metrics {
    known: Vec<(&'static str, Arc<RouteStats>)>,
    others: Mutex<BTreeMap<String, Arc<RouteStats>>>,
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
    /// A registry whose `routes` need no lock.
    pub fn new(routes: impl IntoIterator<Item = &'static str>) -> Metrics {
        Metrics {
            known: routes.into_iter().map(|r| (r, Arc::default())).collect(),
            ..Metrics::default()
        }
    }

    /// Records one finished request.
    pub fn observe(&self, route: &str, status: u16, seconds: f64, bytes: u64) {
        match self.known.iter().find(|(r, _)| *r == route) {
            Some((_, stats)) => stats.record(status, seconds),
            None => {
                let stats = self.others.lock().ok().map(|mut m| {
                    m.entry(route.to_string())
                        .or_insert_with(Default::default)
                        .clone()
                });
                if let Some(stats) = stats {
                    stats.record(status, seconds);
                }
            }
        }
        self.bytes_sent.fetch_add(bytes, Ordering::Relaxed);
    }

    /// Every route that has answered, by name.
    fn routes(&self) -> Vec<(String, Arc<RouteStats>)> {
        let mut all: BTreeMap<String, Arc<RouteStats>> =
            self.others.lock().map(|m| m.clone()).unwrap_or_default();
        for (route, stats) in &self.known {
            if stats.count() > 0 {
                all.insert(route.to_string(), stats.clone());
            }
        }
        all.into_iter().collect()
    }

    /// The text exposition format.
    pub fn render(&self) -> String {
        let mut out = String::new();
        out.push_str(
            "# HELP reflectance_http_requests_total HTTP requests answered, by route and status.\n\
             # TYPE reflectance_http_requests_total counter\n",
        );
        let routes = self.routes();
        for (route, stats) in &routes {
            for (status, n) in STATUSES.zip(stats.by_status.iter()) {
                let n = n.load(Ordering::Relaxed);
                if n > 0 {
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
        for (route, stats) in &routes {
            let r = label(route);
            let mut cumulative = 0;
            for (le, n) in LATENCY_BUCKETS.iter().zip(&stats.buckets) {
                cumulative += n.load(Ordering::Relaxed);
                let _ = writeln!(
                    out,
                    "reflectance_http_request_duration_seconds_bucket{{route=\"{r}\",le=\"{le}\"}} {cumulative}"
                );
            }
            let count = stats.count();
            let sum = stats.sum_nanos.load(Ordering::Relaxed) as f64 / 1e9;
            let _ = writeln!(
                out,
                "reflectance_http_request_duration_seconds_bucket{{route=\"{r}\",le=\"+Inf\"}} {count}\n\
                 reflectance_http_request_duration_seconds_sum{{route=\"{r}\"}} {sum}\n\
                 reflectance_http_request_duration_seconds_count{{route=\"{r}\"}} {count}"
            );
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A known route (no lock) and an unknown one render the same way: counts by status,
    /// cumulative buckets, sum and count; routes that never answered are left out.
    #[test]
    fn known_and_other_routes_render_their_figures() {
        let m = Metrics::new(["/v1/evaluate", "/v1/lut"]);
        m.observe("/v1/evaluate", 200, 0.0003, 10);
        m.observe("/v1/evaluate", 200, 0.02, 10);
        m.observe("/v1/evaluate", 422, 40.0, 5);
        m.observe("/boom", 500, 0.001, 0);
        let text = m.render();
        for line in [
            r#"reflectance_http_requests_total{route="/boom",status="500"} 1"#,
            r#"reflectance_http_requests_total{route="/v1/evaluate",status="200"} 2"#,
            r#"reflectance_http_requests_total{route="/v1/evaluate",status="422"} 1"#,
            r#"reflectance_http_request_duration_seconds_bucket{route="/v1/evaluate",le="0.0005"} 1"#,
            r#"reflectance_http_request_duration_seconds_bucket{route="/v1/evaluate",le="0.01"} 1"#,
            r#"reflectance_http_request_duration_seconds_bucket{route="/v1/evaluate",le="0.025"} 2"#,
            r#"reflectance_http_request_duration_seconds_bucket{route="/v1/evaluate",le="30"} 2"#,
            r#"reflectance_http_request_duration_seconds_bucket{route="/v1/evaluate",le="+Inf"} 3"#,
            r#"reflectance_http_request_duration_seconds_sum{route="/v1/evaluate"} 40.0203"#,
            r#"reflectance_http_request_duration_seconds_count{route="/v1/evaluate"} 3"#,
            r#"reflectance_http_request_duration_seconds_bucket{route="/boom",le="0.001"} 1"#,
            "reflectance_response_bytes_total 25",
        ] {
            assert!(
                text.lines().any(|l| l == line),
                "missing {line:?} in\n{text}"
            );
        }
        assert!(!text.contains("route=\"/v1/lut\""), "{text}");
        // Sorted by route, as the registry always listed them.
        assert!(text.find("route=\"/boom\"") < text.find("route=\"/v1/evaluate\""));
    }
}
