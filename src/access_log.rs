//! The one log line of every request, formatted by hand straight into the batched log writer
//! ([`crate::log_writer`]): the same text as `tracing_subscriber`'s `fmt` (text, or JSON with
//! the event flattened) writes for the event, without its per-event field visitors, dynamic
//! dispatch and timestamp formatter, which cost a one-pair request about 5 µs. The filter
//! (`RUST_LOG`) still decides whether the line is written. Where the hand-written line is not
//! installed (coloured output on a terminal, tests that build the router without a server),
//! the line goes through `tracing` as before.

use crate::config::LogFormat;
use crate::encode::push_uint;
use crate::log_writer::BatchWriter;
use std::cell::Cell;
use std::io::Write;
use std::sync::OnceLock;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// Where the hand-written lines go, once the server's logging is set up.
struct Sink {
    writer: BatchWriter,
    format: LogFormat,
}

static SINK: OnceLock<Sink> = OnceLock::new();

/// Writes the request lines to `writer` from now on, in `format` (uncoloured).
pub fn install(writer: BatchWriter, format: LogFormat) {
    let _ = SINK.set(Sink { writer, format });
}

/// The fields of a request's line.
pub struct Line<'a> {
    pub request_id: &'a str,
    pub method: &'a str,
    pub route: &'a str,
    pub path: &'a str,
    pub status: u16,
    pub latency_ms: f64,
    pub bytes: u64,
}

impl Line<'_> {
    /// Writes the line where the log goes, if the filter lets `INFO` of this target through.
    pub fn emit(&self) {
        // The target is the module the line has always come from, so filters keep working.
        if !tracing::enabled!(target: "reflectance::app", tracing::Level::INFO) {
            return;
        }
        let Some(sink) = SINK.get() else {
            tracing::info!(
                target: "reflectance::app",
                request_id = %self.request_id,
                method = %self.method,
                route = %self.route,
                path = %self.path,
                status = self.status,
                latency_ms = self.latency_ms,
                bytes = self.bytes,
                "request"
            );
            return;
        };
        let mut out = Vec::with_capacity(256);
        let now = SystemTime::now();
        match sink.format {
            LogFormat::Text => self.text(&mut out, now),
            LogFormat::Json => self.json(&mut out, now),
        }
        sink.writer.append(&out);
    }

    /// `2026-12-21T00:07:37.710356Z  INFO reflectance::app: request request_id=… bytes=343`
    fn text(&self, out: &mut Vec<u8>, now: SystemTime) {
        write_timestamp(out, now);
        // Text pieces are copied as they are; only the numbers go through the formatter
        // (writing into a Vec cannot fail).
        for (name, value) in [
            (
                "  INFO reflectance::app: request request_id=",
                self.request_id,
            ),
            (" method=", self.method),
            (" route=", self.route),
            (" path=", self.path),
        ] {
            out.extend_from_slice(name.as_bytes());
            out.extend_from_slice(value.as_bytes());
        }
        out.extend_from_slice(b" status=");
        push_uint(out, self.status.into(), 1);
        let _ = write!(out, " latency_ms={:?} bytes=", self.latency_ms);
        push_uint(out, self.bytes, 1);
        out.push(b'\n');
    }

    /// `{"timestamp":"…","level":"INFO","message":"request","request_id":"…",…,"target":"reflectance::app"}`
    fn json(&self, out: &mut Vec<u8>, now: SystemTime) {
        out.extend_from_slice(b"{\"timestamp\":\"");
        write_timestamp(out, now);
        out.extend_from_slice(b"\",\"level\":\"INFO\",\"message\":\"request\",\"request_id\":");
        json_str(out, self.request_id);
        out.extend_from_slice(b",\"method\":");
        json_str(out, self.method);
        out.extend_from_slice(b",\"route\":");
        json_str(out, self.route);
        out.extend_from_slice(b",\"path\":");
        json_str(out, self.path);
        out.extend_from_slice(b",\"status\":");
        push_uint(out, self.status.into(), 1);
        out.extend_from_slice(b",\"latency_ms\":");
        // serde_json writes the number as the JSON formatter did (null if not finite).
        let _ = serde_json::to_writer(&mut *out, &self.latency_ms);
        out.extend_from_slice(b",\"bytes\":");
        push_uint(out, self.bytes, 1);
        out.extend_from_slice(b",\"target\":\"reflectance::app\"}\n");
    }
}

fn json_str(out: &mut Vec<u8>, s: &str) {
    let _ = serde_json::to_writer(&mut *out, s);
}

/// RFC 3339 in UTC with microseconds, as `tracing_subscriber`'s default timer writes it. The
/// text up to the second is formatted once per second per thread.
fn write_timestamp(out: &mut Vec<u8>, now: SystemTime) {
    /// `YYYY-MM-DDTHH:MM:SS.`
    const PREFIX: usize = 20;
    thread_local! {
        static SECOND: Cell<Option<(u64, [u8; PREFIX])>> = const { Cell::new(None) };
    }
    let Ok(since) = now.duration_since(UNIX_EPOCH) else {
        let _ = write!(out, "{}", humantime::format_rfc3339_micros(now));
        return;
    };
    let secs = since.as_secs();
    let prefix = SECOND.with(|second| match second.get() {
        Some((s, prefix)) if s == secs => Some(prefix),
        _ => {
            let text = humantime::format_rfc3339_micros(UNIX_EPOCH + Duration::from_secs(secs))
                .to_string();
            // Years past 9999 have no fixed width: written whole below.
            let prefix: [u8; PREFIX] = text.as_bytes().get(..PREFIX)?.try_into().ok()?;
            (text.len() == PREFIX + 7).then(|| {
                second.set(Some((secs, prefix)));
                prefix
            })
        }
    });
    match prefix {
        Some(prefix) => {
            out.extend_from_slice(&prefix);
            push_uint(out, since.subsec_micros().into(), 6);
            out.push(b'Z');
        }
        None => {
            let _ = write!(out, "{}", humantime::format_rfc3339_micros(now));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(secs: u64, micros: u32) -> SystemTime {
        UNIX_EPOCH + Duration::new(secs, micros * 1000)
    }

    fn line() -> Line<'static> {
        Line {
            request_id: "000000000002aac3",
            method: "POST",
            route: "/v1/evaluate",
            path: "/v1/mo\"dels\\x",
            status: 200,
            latency_ms: 0.029064000000000003,
            bytes: 343,
        }
    }

    #[test]
    fn dates_match_known_days() {
        // Day numbers from Python: (datetime.date(y, m, d) - datetime.date(1970, 1, 1)).days
        for (days, date) in [
            (0, "1970-01-01"),
            (11_016, "2000-02-29"),
            (20_808, "2026-12-21"),
            (47_541, "2100-03-01"),
        ] {
            let mut out = Vec::new();
            write_timestamp(&mut out, at(days * 86_400, 0));
            assert_eq!(
                String::from_utf8(out).unwrap(),
                format!("{date}T00:00:00.000000Z")
            );
        }
    }

    /// Within one second the cached text up to the second is reused; the microseconds and
    /// the next second are still written as the formatter writes them.
    #[test]
    fn timestamps_in_one_second_and_the_next() {
        // 1_797_811_557 s: 2026-12-21T00:05:57Z (Python: datetime.fromtimestamp(…, timezone.utc)).
        for (secs, micros, want) in [
            (1_797_811_557, 0, "2026-12-21T00:05:57.000000Z"),
            (1_797_811_557, 42, "2026-12-21T00:05:57.000042Z"),
            (1_797_811_557, 999_999, "2026-12-21T00:05:57.999999Z"),
            (1_797_811_558, 1_000, "2026-12-21T00:05:58.001000Z"),
        ] {
            let mut out = Vec::new();
            write_timestamp(&mut out, at(secs, micros));
            assert_eq!(String::from_utf8(out).unwrap(), want);
        }
    }

    #[test]
    fn integers_are_written_as_the_formatter_writes_them() {
        for n in [0, 7, 10, 200, 343, 65_535, u64::MAX] {
            let mut out = Vec::new();
            push_uint(&mut out, n, 1);
            assert_eq!(String::from_utf8(out).unwrap(), n.to_string());
        }
        let mut out = Vec::new();
        push_uint(&mut out, 42, 6);
        assert_eq!(out, b"000042");
    }

    #[test]
    fn the_text_line_is_the_fmt_line() {
        // 1_797_811_557 s: 2026-12-21T00:05:57Z (Python: datetime.fromtimestamp(…, timezone.utc)).
        let mut out = Vec::new();
        line().text(&mut out, at(1_797_811_557, 710_356));
        assert_eq!(
            String::from_utf8(out).unwrap(),
            "2026-12-21T00:05:57.710356Z  INFO reflectance::app: request request_id=000000000002aac3 \
             method=POST route=/v1/evaluate path=/v1/mo\"dels\\x status=200 \
             latency_ms=0.029064000000000003 bytes=343\n"
        );
    }

    #[test]
    fn the_json_line_parses_and_holds_every_field() {
        let mut out = Vec::new();
        line().json(&mut out, at(1_797_811_557, 5));
        assert_eq!(out.last(), Some(&b'\n'));
        let v: serde_json::Value = serde_json::from_slice(&out).unwrap();
        assert_eq!(v["timestamp"], "2026-12-21T00:05:57.000005Z");
        assert_eq!(v["level"], "INFO");
        assert_eq!(v["message"], "request");
        assert_eq!(v["request_id"], "000000000002aac3");
        assert_eq!(v["path"], "/v1/mo\"dels\\x");
        assert_eq!(v["status"], 200);
        assert_eq!(v["latency_ms"], 0.029064000000000003);
        assert_eq!(v["bytes"], 343);
        assert_eq!(v["target"], "reflectance::app");
        // The fields in the order tracing_subscriber's JSON writes them.
        let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
        assert_eq!(
            keys,
            [
                "timestamp",
                "level",
                "message",
                "request_id",
                "method",
                "route",
                "path",
                "status",
                "latency_ms",
                "bytes",
                "target"
            ]
        );
    }
}
