//! `/v1/evaluate` answers larger than `--stream-bytes`, streamed ([`crate::stream`]) in
//! pieces of whole direction pairs: JSON, `.npy` and raw, the same bytes as the whole answer
//! would be (but for the JSON `timing` figures, summed over the pieces and written after the
//! values as always). The first piece is computed before the head is sent, under the same
//! admission as a whole answer (slot or 503, deadline); the others only as the client reads,
//! each waiting for a slot if need be, all together within the deadline (time spent
//! computing and waiting for slots; the client's reading is bounded by the write timeout).
//! Of the memory budget, a streamed answer holds only its pieces in flight, so it may be
//! larger than the budget (the work limit still bounds it).

use super::evaluate::{admit, describe, eval_buffer, push_timing, table_shape, JsonMeta};
use crate::answer::{header_value, METADATA_BYTES, SERVER_TIMING};
use crate::buffers::{BufferPool, PooledBytes};
use crate::encode::{self, npy, JsonValues, TableElement};
use crate::format::Format;
use crate::pool::{self, Failure, Lane, SlotWait};
use crate::problem::Problem;
use crate::state::SharedState;
use crate::stream::{Piece, Pieces, StreamBody};
use axum::body::{Body, Bytes};
use axum::http::{header, HeaderName, HeaderValue};
use axum::response::Response;
use brdf::evaluate::CHUNK;
use brdf::{Dtype, EvaluateJob, EvaluateRequest};
use serde::Serialize;
use std::marker::PhantomData;
use std::ops::Range;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::sync::OwnedSemaphorePermit;

/// Most pairs in one piece. 64 Ki pairs are 1.5 MiB of f64 values and at most 4.9 MiB of
/// JSON text: large enough that the hand-off to the pool and the write to the socket cost
/// little against the work, small enough that the pieces in flight are a small part of the
/// memory budget and that a client's read is answered within milliseconds.
const MAX_PIECE_PAIRS: usize = 64 * 1024;
/// A piece is at most this fraction of `--stream-bytes`, so that even at a small threshold
/// an answer streams in several pieces and the pieces in flight hold well under it.
const PIECES_PER_THRESHOLD: u64 = 8;
/// Pieces a streamed answer holds at once, at most: the one being computed, the one hyper
/// is writing, and hyper's write buffer (about 400 KiB) of the one before.
const PIECES_IN_FLIGHT: u64 = 3;

/// `X-Streamed: true` on a streamed answer.
const X_STREAMED: HeaderName = HeaderName::from_static("x-streamed");

/// Pairs per piece: a whole number of the core's work units (so that the pieces are the
/// whole table's bit for bit, see [`brdf::evaluate_range_uninit`]), a fraction of the
/// threshold, at most [`MAX_PIECE_PAIRS`].
fn piece_pairs(stream_bytes: u64, bytes_per_pair: u64) -> usize {
    let fit = stream_bytes / PIECES_PER_THRESHOLD / bytes_per_pair.max(1);
    let fit = usize::try_from(fit).unwrap_or(usize::MAX);
    (fit / CHUNK * CHUNK).clamp(CHUNK, MAX_PIECE_PAIRS)
}

/// A streamed answer: the pieces in flight's share of the budget (503 if it does not fit
/// now), validation as for a whole answer, then the first piece and the head.
pub async fn evaluate(
    st: &SharedState,
    format: Format,
    req: EvaluateRequest,
    bytes_per_pair: u64,
) -> Result<Response, Problem> {
    let piece_pairs = piece_pairs(st.config.stream_bytes, bytes_per_pair);
    let in_flight = (piece_pairs as u64 * bytes_per_pair)
        .saturating_mul(PIECES_IN_FLIGHT)
        .saturating_add(METADATA_BYTES);
    let memory = pool::reserve_memory(st, in_flight, "/directions").map_err(|p| p.timed(0.0))?;
    let job = Arc::new(admit(st, format, req).map_err(|p| p.timed(0.0))?);
    let start = Start {
        st,
        job,
        format,
        piece_pairs,
        memory,
    };
    // JSON defaults to f64, the binary formats to f32 (as for whole answers).
    match (format, start.job.dtype) {
        (Format::Json, None) | (_, Some(Dtype::F64)) => start.run::<f64>().await,
        (_, None | Some(Dtype::F32)) => start.run::<f32>().await,
        (_, Some(Dtype::F16)) => start.run::<half::f16>().await,
    }
}

struct Start {
    st: SharedState,
    job: Arc<EvaluateJob>,
    format: Format,
    piece_pairs: usize,
    memory: OwnedSemaphorePermit,
}

impl Start {
    async fn run<E>(self) -> Result<Response, Problem>
    where
        E: TableElement,
        for<'a> JsonValues<'a, E>: Serialize,
    {
        let Start {
            st,
            job,
            format,
            piece_pairs,
            memory,
        } = self;
        let started = Instant::now();
        let lead = match format {
            Format::Json => json_head(&job, E::DTYPE),
            Format::Npy => npy::preamble(E::DTYPE, &table_shape(&job)),
            _ => Vec::new(),
        };
        // The binary lengths are known exactly: they become `Content-Length`.
        let length = (format != Format::Json).then(|| {
            lead.len() as u64 + (3 * job.directions.len() * std::mem::size_of::<E>()) as u64
        });
        let mut pieces = TablePieces::<E> {
            st,
            job: job.clone(),
            format,
            piece_pairs,
            next_pair: 0,
            tail_sent: format != Format::Json,
            totals: Arc::default(),
            element: PhantomData,
        };
        let first = pieces
            .piece(lead, SlotWait::Shed)
            .await
            .map_err(|p| p.timed(crate::answer::ms_since(started)))?;
        let mut headers = describe(&job, &table_shape(&job), E::DTYPE.descr());
        if format == Format::Npy {
            headers.push((
                header_name!("content-disposition"),
                format!("attachment; filename=\"{}.npy\"", job.model).into(),
            ));
        }
        let body = StreamBody::new(st, first, pieces, length, memory);
        let mut resp = Response::new(Body::new(body));
        let h = resp.headers_mut();
        h.insert(
            header::CONTENT_TYPE,
            HeaderValue::from_static(format.media_type()),
        );
        // The figures are not known when the head is sent (JSON has them in `timing`).
        h.insert(SERVER_TIMING, HeaderValue::from_static("stream"));
        h.insert(X_STREAMED, HeaderValue::from_static("true"));
        for (name, value) in headers {
            h.insert(name, header_value(&value));
        }
        Ok(resp)
    }
}

/// Time spent on a streamed answer, over its pieces.
#[derive(Default)]
struct Totals {
    eval_ns: AtomicU64,
    encode_ns: AtomicU64,
    /// Computing and waiting for slots: what the deadline bounds.
    busy_ns: AtomicU64,
}

fn add(counter: &AtomicU64, d: Duration) {
    counter.fetch_add(d.as_nanos() as u64, Ordering::Relaxed);
}

fn ms(counter: &AtomicU64) -> f64 {
    counter.load(Ordering::Relaxed) as f64 / 1e6
}

/// The pieces of one streamed table, in order; for JSON, the tail (`],"timing":…}`) last.
struct TablePieces<E> {
    st: SharedState,
    job: Arc<EvaluateJob>,
    format: Format,
    piece_pairs: usize,
    next_pair: usize,
    tail_sent: bool,
    totals: Arc<Totals>,
    element: PhantomData<fn() -> E>,
}

impl<E> TablePieces<E>
where
    E: TableElement,
    for<'a> JsonValues<'a, E>: Serialize,
{
    /// The next pairs' piece, with `lead` (the JSON head, the `.npy` preamble) before them.
    fn piece(&mut self, lead: Vec<u8>, slot: SlotWait) -> Piece {
        let end = (self.next_pair + self.piece_pairs).min(self.job.directions.len());
        let pairs = self.next_pair..end;
        self.next_pair = end;
        let (st, job, format, totals) =
            (self.st, self.job.clone(), self.format, self.totals.clone());
        let left = st
            .deadline()
            .saturating_sub(Duration::from_nanos(totals.busy_ns.load(Ordering::Relaxed)));
        let buffers = st.buffers.clone();
        Box::pin(async move {
            let t0 = Instant::now();
            let out = pool::run_in(
                &st,
                "streamed evaluation",
                Lane::Interactive,
                slot,
                left,
                move |cancel| encode_piece::<E>(&job, format, pairs, lead, &buffers, cancel),
            )
            .await;
            add(&totals.busy_ns, t0.elapsed());
            let piece = out?;
            add(&totals.eval_ns, piece.eval);
            add(&totals.encode_ns, piece.encode);
            st.metrics
                .evaluations
                .fetch_add(piece.values, Ordering::Relaxed);
            Ok(piece.bytes)
        })
    }
}

impl<E> Pieces for TablePieces<E>
where
    E: TableElement,
    for<'a> JsonValues<'a, E>: Serialize,
{
    fn next(&mut self) -> Option<Piece> {
        if self.next_pair < self.job.directions.len() {
            return Some(self.piece(Vec::new(), SlotWait::Queue));
        }
        if !self.tail_sent {
            // Asked for only once the last piece is sent, so the totals are complete.
            self.tail_sent = true;
            return Some(Box::pin(std::future::ready(Ok(json_tail(&self.totals)))));
        }
        None
    }

    fn done(&self) -> bool {
        self.next_pair >= self.job.directions.len() && self.tail_sent
    }
}

/// A piece's bytes, its times and its values (for the metrics).
struct Encoded {
    bytes: Bytes,
    eval: Duration,
    encode: Duration,
    values: u64,
}

/// Evaluates `pairs` and encodes them after `lead`: binary values as they are stored (the
/// preamble in the buffer's first elements, as in a whole answer); JSON as the whole
/// answer's `values` text would have them at that place.
fn encode_piece<E>(
    job: &EvaluateJob,
    format: Format,
    pairs: Range<usize>,
    lead: Vec<u8>,
    buffers: &Arc<BufferPool>,
    cancel: &AtomicBool,
) -> Result<Encoded, Failure>
where
    E: TableElement,
    for<'a> JsonValues<'a, E>: Serialize,
{
    let first = pairs.start == 0;
    let t0 = Instant::now();
    if format != Format::Json {
        let pre = lead.len() / std::mem::size_of::<E>();
        let mut buf = eval_buffer::<E>(job, pairs, pre, buffers, cancel)?;
        let eval = t0.elapsed();
        npy::write_preamble(&mut buf, &lead);
        let values = (buf.len() - pre) as u64;
        return Ok(Encoded {
            bytes: PooledBytes::into_bytes(buf, buffers.clone()),
            eval,
            encode: Duration::ZERO,
            values,
        });
    }
    let buf = eval_buffer::<E>(job, pairs, 0, buffers, cancel)?;
    let eval = t0.elapsed();
    let t1 = Instant::now();
    // About 20 bytes per value.
    let mut out = Vec::with_capacity(lead.len() + 20 * buf.len() + 2);
    out.extend_from_slice(&lead);
    let at = out.len();
    serde_json::to_writer(&mut out, &JsonValues(&buf))
        .map_err(|e| encode::failed(&e.to_string()))?;
    // `[v,…,v]`: the bracket opens `values` in the first piece and is the comma between two
    // pieces in the others; the closing one comes with the tail.
    if !first {
        out[at] = b',';
    }
    out.pop();
    let values = buf.len() as u64;
    buffers.give(buf);
    Ok(Encoded {
        bytes: Bytes::from(out),
        eval,
        encode: t1.elapsed(),
        values,
    })
}

/// The JSON answer up to its `values`: the metadata object without its closing brace, then
/// `,"values":` (the pieces bring the array).
fn json_head(job: &EvaluateJob, dtype: Dtype) -> Vec<u8> {
    let mut head = Vec::with_capacity(512);
    JsonMeta::of(job, dtype).write_open(&mut head);
    head.extend_from_slice(b",\"values\":");
    head
}

/// The end of the JSON answer: the array closed, and `timing` over all the pieces.
fn json_tail(totals: &Totals) -> Bytes {
    let mut out = b"],\"timing\":".to_vec();
    push_timing(&mut out, ms(&totals.eval_ns), ms(&totals.encode_ns));
    out.push(b'}');
    Bytes::from(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pieces are whole work units of the core, at most an eighth of the threshold where
    /// a unit fits in it, and never more than the cap.
    #[test]
    fn pieces_are_whole_units_under_the_threshold() {
        for (stream_bytes, per_pair) in [
            (100_000, 99),
            (32 << 20, 99),
            (32 << 20, 12),
            (32 << 20, 48),
            (1, 6),
            (u64::MAX, 6),
        ] {
            let n = piece_pairs(stream_bytes, per_pair);
            assert_eq!(n % CHUNK, 0, "{stream_bytes} {per_pair}: {n}");
            assert!((CHUNK..=MAX_PIECE_PAIRS).contains(&n), "{n}");
            if n > CHUNK {
                assert!(n as u64 * per_pair <= stream_bytes / PIECES_PER_THRESHOLD);
            }
        }
        // The default threshold: 40,960 pairs of f64 JSON (99 bytes a pair at most).
        assert_eq!(piece_pairs(32 << 20, 99), 40_960);
    }
}
