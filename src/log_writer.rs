//! The server's log sink. A request appends its formatted line to a shared buffer (a lock
//! and a copy: no system call, no thread to wake), and a background thread writes whatever
//! has accumulated every [`FLUSH_INTERVAL`], one `write` per batch. A channel to a writer
//! thread (tracing-appender's) costs a wake-up per line, which under load was a fifth of the
//! server's CPU on a one-pair request. Not lossy: a buffer past [`CAP`] is written by the
//! request that filled it, so a flood of logs slows requests rather than dropping lines. The
//! guard writes what is left when dropped.

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;
use tracing_subscriber::fmt::MakeWriter;

/// How long a line may wait in the buffer.
pub const FLUSH_INTERVAL: Duration = Duration::from_millis(20);
/// Bytes after which the appending request writes the batch itself.
pub const CAP: usize = 1 << 20;

struct Shared {
    pending: Mutex<Vec<u8>>,
    /// Held while a batch is taken and written, so batches reach the output in order.
    out: Mutex<Box<dyn Write + Send>>,
    stop: AtomicBool,
}

impl Shared {
    fn append(&self, line: &[u8]) {
        let full = match self.pending.lock() {
            Ok(mut p) => {
                p.extend_from_slice(line);
                p.len() >= CAP
            }
            Err(_) => false,
        };
        if full {
            self.flush();
        }
    }

    fn flush(&self) {
        let Ok(mut out) = self.out.lock() else {
            return;
        };
        let batch = match self.pending.lock() {
            Ok(mut p) if !p.is_empty() => std::mem::take(&mut *p),
            _ => return,
        };
        // A log that cannot be written has nowhere to report it.
        let _ = out.write_all(&batch).and_then(|_| out.flush());
    }
}

/// The writer handed to `tracing_subscriber` (cheap to clone: one `Arc`).
#[derive(Clone)]
pub struct BatchWriter(Arc<Shared>);

/// Stops the flushing thread and writes what is left, when dropped.
pub struct FlushGuard {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl Drop for FlushGuard {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            t.thread().unpark();
            let _ = t.join();
        }
        self.shared.flush();
    }
}

/// A writer to `out` and the guard of its flushing thread.
pub fn batch_writer(out: Box<dyn Write + Send>) -> (BatchWriter, FlushGuard) {
    let shared = Arc::new(Shared {
        pending: Mutex::new(Vec::with_capacity(64 * 1024)),
        out: Mutex::new(out),
        stop: AtomicBool::new(false),
    });
    let flusher = shared.clone();
    let thread = std::thread::Builder::new()
        .name("log-writer".to_string())
        .spawn(move || {
            while !flusher.stop.load(Ordering::Relaxed) {
                std::thread::park_timeout(FLUSH_INTERVAL);
                flusher.flush();
            }
        })
        .ok();
    let writer = BatchWriter(shared.clone());
    (writer, FlushGuard { shared, thread })
}

impl BatchWriter {
    /// Appends whole lines to the next batch (the access log writes here directly).
    pub fn append(&self, lines: &[u8]) {
        self.0.append(lines);
    }
}

impl Write for BatchWriter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.append(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl<'a> MakeWriter<'a> for BatchWriter {
    type Writer = BatchWriter;

    fn make_writer(&'a self) -> Self::Writer {
        self.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An output that records what reached it, in order.
    #[derive(Clone, Default)]
    struct Sink(Arc<Mutex<Vec<u8>>>);

    impl Write for Sink {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(buf);
            Ok(buf.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn every_line_arrives_in_order_and_the_guard_flushes_the_rest() {
        let sink = Sink::default();
        let (writer, guard) = batch_writer(Box::new(sink.clone()));
        let mut expected = Vec::new();
        for i in 0..5000 {
            let line = format!("line {i}\n");
            writer.make_writer().write_all(line.as_bytes()).unwrap();
            expected.extend_from_slice(line.as_bytes());
        }
        // A batch past CAP is written by the appender itself.
        let big = vec![b'x'; CAP];
        writer.make_writer().write_all(&big).unwrap();
        expected.extend_from_slice(&big);
        assert_eq!(*sink.0.lock().unwrap(), expected);
        writer.make_writer().write_all(b"last\n").unwrap();
        expected.extend_from_slice(b"last\n");
        drop(guard);
        assert_eq!(*sink.0.lock().unwrap(), expected);
    }

    #[test]
    fn the_thread_writes_without_being_asked() {
        let sink = Sink::default();
        let (writer, _guard) = batch_writer(Box::new(sink.clone()));
        writer.make_writer().write_all(b"hello\n").unwrap();
        let start = std::time::Instant::now();
        while sink.0.lock().unwrap().is_empty() {
            assert!(start.elapsed() < Duration::from_secs(5), "never flushed");
            std::thread::sleep(Duration::from_millis(5));
        }
        assert_eq!(*sink.0.lock().unwrap(), b"hello\n");
    }
}
