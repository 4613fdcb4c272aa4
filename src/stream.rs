//! A response body made piece by piece as the client takes it: a piece is computed only
//! when hyper polls the body for more (it does once the last one is mostly written), so a
//! client that stops reading stops the work and holds at most the pieces in flight; the
//! write timeout then closes its connection.
//!
//! A piece that fails (deadline, a non-finite value) ends the body with an error: hyper then
//! closes the connection without finishing it (no last chunk of a chunked body, fewer bytes
//! than its `Content-Length`), so a client sees a broken answer, never a short one that
//! looks whole. Dropping the body before its end (the client went away) drops the piece being
//! computed, whose cancel flag stops the core. Either way the answer is logged and counted
//! in `reflectance_streams_aborted_total`.

use crate::problem::Problem;
use crate::state::SharedState;
use axum::body::{Bytes, HttpBody};
use hyper::body::{Frame, SizeHint};
use std::future::Future;
use std::pin::Pin;
use std::sync::atomic::Ordering;
use std::task::{Context, Poll};
use std::time::Instant;
use tokio::sync::OwnedSemaphorePermit;

/// The work of one piece.
pub type Piece = Pin<Box<dyn Future<Output = Result<Bytes, Problem>> + Send>>;

/// What makes the pieces of a streamed body, in order.
pub trait Pieces: Send + Unpin + 'static {
    /// The next piece's work; `None` once every piece has been handed out.
    fn next(&mut self) -> Option<Piece>;
    /// Every piece has been handed out.
    fn done(&self) -> bool;
}

/// A streamed body: `first` (made before the head was sent), then the pieces of `pieces`,
/// holding `memory` (the pieces in flight's share of the budget) until it is dropped.
pub struct StreamBody<P: Pieces> {
    st: SharedState,
    first: Option<Bytes>,
    pieces: P,
    pending: Option<Piece>,
    /// Bytes still to come, when the whole length is known (it becomes `Content-Length`).
    remaining: Option<u64>,
    sent: u64,
    /// Every byte handed to hyper.
    finished: bool,
    failure: Option<String>,
    started: Instant,
    _memory: OwnedSemaphorePermit,
}

impl<P: Pieces> StreamBody<P> {
    pub fn new(
        st: SharedState,
        first: Bytes,
        pieces: P,
        length: Option<u64>,
        memory: OwnedSemaphorePermit,
    ) -> StreamBody<P> {
        StreamBody {
            st,
            first: Some(first),
            finished: false,
            pieces,
            pending: None,
            remaining: length,
            sent: 0,
            failure: None,
            started: Instant::now(),
            _memory: memory,
        }
    }

    fn hand_out(&mut self, bytes: Bytes) -> Poll<Option<Result<Frame<Bytes>, std::io::Error>>> {
        let n = bytes.len() as u64;
        self.sent += n;
        if let Some(r) = &mut self.remaining {
            *r = r.saturating_sub(n);
        }
        self.st.metrics.bytes_sent.fetch_add(n, Ordering::Relaxed);
        self.finished = self.pieces.done() && self.pending.is_none();
        Poll::Ready(Some(Ok(Frame::data(bytes))))
    }
}

impl<P: Pieces> HttpBody for StreamBody<P> {
    type Data = Bytes;
    type Error = std::io::Error;

    fn poll_frame(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Bytes>, std::io::Error>>> {
        let this = self.get_mut();
        if let Some(first) = this.first.take() {
            return this.hand_out(first);
        }
        if this.failure.is_some() {
            return Poll::Ready(None);
        }
        loop {
            let piece = match &mut this.pending {
                Some(p) => p,
                None => match this.pieces.next() {
                    Some(p) => this.pending.insert(p),
                    None => {
                        this.finished = true;
                        return Poll::Ready(None);
                    }
                },
            };
            match piece.as_mut().poll(cx) {
                Poll::Pending => return Poll::Pending,
                Poll::Ready(Ok(bytes)) => {
                    this.pending = None;
                    if !bytes.is_empty() {
                        return this.hand_out(bytes);
                    }
                }
                Poll::Ready(Err(problem)) => {
                    this.pending = None;
                    let why = format!("{}: {}", problem.kind, problem.detail);
                    this.failure = Some(why.clone());
                    return Poll::Ready(Some(Err(std::io::Error::other(why))));
                }
            }
        }
    }

    fn is_end_stream(&self) -> bool {
        self.finished && self.first.is_none()
    }

    fn size_hint(&self) -> SizeHint {
        match self.remaining {
            Some(n) => SizeHint::with_exact(n),
            None => SizeHint::default(),
        }
    }
}

impl<P: Pieces> Drop for StreamBody<P> {
    fn drop(&mut self) {
        if self.finished {
            return;
        }
        self.st
            .metrics
            .streams_aborted
            .fetch_add(1, Ordering::Relaxed);
        let reason = self
            .failure
            .as_deref()
            .unwrap_or("the client went away (the connection closed or timed out)");
        tracing::warn!(
            reason,
            sent_bytes = self.sent,
            ran_ms = self.started.elapsed().as_secs_f64() * 1e3,
            "streamed answer aborted; its connection is closed without a valid end"
        );
    }
}
