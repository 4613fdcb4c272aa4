//! Table buffers kept for reuse. A fresh buffer the size of a MERL table (17.5 MB of f32)
//! costs its page faults and the kernel's zeroing of every page on first touch: about 2–3 ms
//! on this machine's two cores, against a 5–6 ms evaluation (`bench/README.md`, "Fresh
//! buffers"). So a buffer whose answer has been sent (or encoded into another form) goes back
//! here, and the next table of its element type that fits takes it.
//!
//! Bounded: the idle buffers hold at most `--buffer-pool-bytes` (0 turns the pool off), counted
//! apart from the memory budget, which counts answers in flight whether their buffer came from
//! here or not. Only buffers of at least [`MIN_BYTES`] are kept; smaller ones come cheaply
//! from the allocator. A reused buffer's old values are never sent: it is handed out empty,
//! and a table's length covers only what the evaluation has written.

use bytemuck::Pod;
use half::f16;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

/// The smallest buffer the pool keeps, in bytes.
pub const MIN_BYTES: usize = 1 << 20;

/// An element type the pool keeps buffers of (one shelf each).
pub trait Shelved: Pod {
    fn shelf(idle: &mut Idle) -> &mut Vec<Vec<Self>>;
}

/// The idle buffers, by element type.
#[derive(Default)]
pub struct Idle {
    bytes: u64,
    f16: Vec<Vec<f16>>,
    f32: Vec<Vec<f32>>,
    f64: Vec<Vec<f64>>,
}

impl Shelved for f16 {
    fn shelf(idle: &mut Idle) -> &mut Vec<Vec<f16>> {
        &mut idle.f16
    }
}

impl Shelved for f32 {
    fn shelf(idle: &mut Idle) -> &mut Vec<Vec<f32>> {
        &mut idle.f32
    }
}

impl Shelved for f64 {
    fn shelf(idle: &mut Idle) -> &mut Vec<Vec<f64>> {
        &mut idle.f64
    }
}

fn bytes_of<E>(v: &Vec<E>) -> u64 {
    (v.capacity() * std::mem::size_of::<E>()) as u64
}

pub struct BufferPool {
    /// The most bytes the idle buffers may hold.
    cap: u64,
    idle: Mutex<Idle>,
    /// Buffers handed out from the pool, and buffers of the pool's sizes it had none for.
    pub reused: AtomicU64,
    pub allocated: AtomicU64,
}

impl BufferPool {
    pub fn new(cap: u64) -> BufferPool {
        BufferPool {
            cap,
            idle: Mutex::new(Idle::default()),
            reused: AtomicU64::new(0),
            allocated: AtomicU64::new(0),
        }
    }

    /// An empty buffer with room for `len` elements: the smallest idle one that holds them,
    /// or a new one.
    pub fn take<E: Shelved>(&self, len: usize) -> Vec<E> {
        if !self.keeps(len.saturating_mul(std::mem::size_of::<E>())) {
            return Vec::with_capacity(len);
        }
        if let Ok(mut idle) = self.idle.lock() {
            let shelf = E::shelf(&mut idle);
            let best = shelf
                .iter()
                .enumerate()
                .filter(|(_, v)| v.capacity() >= len)
                .min_by_key(|(_, v)| v.capacity())
                .map(|(k, _)| k);
            if let Some(k) = best {
                let v = shelf.swap_remove(k);
                idle.bytes -= bytes_of(&v);
                self.reused.fetch_add(1, Ordering::Relaxed);
                return v;
            }
        }
        self.allocated.fetch_add(1, Ordering::Relaxed);
        Vec::with_capacity(len)
    }

    /// Keeps `v` (emptied) for a later [`Self::take`] if it is large enough and fits under the
    /// cap; otherwise frees it.
    pub fn give<E: Shelved>(&self, mut v: Vec<E>) {
        let bytes = bytes_of(&v);
        if !self.keeps(bytes as usize) {
            return;
        }
        v.clear();
        if let Ok(mut idle) = self.idle.lock() {
            if idle.bytes + bytes <= self.cap {
                idle.bytes += bytes;
                E::shelf(&mut idle).push(v);
            }
        }
    }

    fn keeps(&self, bytes: usize) -> bool {
        self.cap > 0 && bytes >= MIN_BYTES && bytes as u64 <= self.cap
    }

    /// Bytes held by idle buffers now.
    pub fn idle_bytes(&self) -> u64 {
        self.idle.lock().map_or(0, |idle| idle.bytes)
    }
}

/// A table buffer as a response body's owner ([`bytes::Bytes::from_owner`]): its elements as
/// bytes, and back to its pool when the body is dropped (sent, or abandoned).
pub struct PooledBytes<E: Shelved + Send + Sync> {
    values: Vec<E>,
    home: std::sync::Arc<BufferPool>,
}

impl<E: Shelved + Send + Sync> PooledBytes<E> {
    pub fn into_bytes(values: Vec<E>, home: std::sync::Arc<BufferPool>) -> bytes::Bytes {
        bytes::Bytes::from_owner(PooledBytes { values, home })
    }
}

impl<E: Shelved + Send + Sync> AsRef<[u8]> for PooledBytes<E> {
    fn as_ref(&self) -> &[u8] {
        bytemuck::cast_slice(&self.values)
    }
}

impl<E: Shelved + Send + Sync> Drop for PooledBytes<E> {
    fn drop(&mut self) {
        self.home.give(std::mem::take(&mut self.values));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    const BIG: usize = MIN_BYTES / 4; // f32 elements in MIN_BYTES

    /// A returned buffer is handed out again (the smallest that fits, empty), per element
    /// type; small buffers and buffers over the cap are not kept; the idle bytes stay under
    /// the cap and are counted.
    #[test]
    fn keeps_what_fits_and_hands_out_the_smallest_fit() {
        let pool = BufferPool::new(6 * MIN_BYTES as u64);
        let mut a: Vec<f32> = pool.take(2 * BIG);
        a.resize(2 * BIG, 1.0);
        let a_ptr = a.as_ptr();
        let b: Vec<f32> = pool.take(4 * BIG);
        let b_ptr = b.as_ptr();
        assert_eq!(pool.allocated.load(Ordering::Relaxed), 2);
        pool.give(a);
        pool.give(b);
        assert_eq!(pool.idle_bytes(), 6 * MIN_BYTES as u64);
        // Full: a third buffer is freed, not kept.
        pool.give(Vec::<f32>::with_capacity(BIG));
        assert_eq!(pool.idle_bytes(), 6 * MIN_BYTES as u64);
        // Another element type has its own shelf.
        let d: Vec<f64> = pool.take(BIG);
        assert_eq!(pool.allocated.load(Ordering::Relaxed), 3);
        drop(d);
        // The smallest that fits, empty.
        let c: Vec<f32> = pool.take(BIG);
        assert_eq!((c.as_ptr(), c.len()), (a_ptr, 0));
        assert_eq!(pool.idle_bytes(), 4 * MIN_BYTES as u64);
        let e: Vec<f32> = pool.take(3 * BIG);
        assert_eq!(e.as_ptr(), b_ptr);
        assert_eq!(pool.reused.load(Ordering::Relaxed), 2);
        assert_eq!(pool.idle_bytes(), 0);
        // Too small to keep.
        pool.give(Vec::<f32>::with_capacity(BIG - 1));
        assert_eq!(pool.idle_bytes(), 0);
        // Off with a cap of 0.
        let off = BufferPool::new(0);
        off.give(Vec::<f32>::with_capacity(4 * BIG));
        assert_eq!(off.idle_bytes(), 0);
        let _: Vec<f32> = off.take(4 * BIG);
        assert_eq!(off.allocated.load(Ordering::Relaxed), 0);
    }

    /// A body made from a buffer holds its elements' bytes and returns the buffer when it is
    /// dropped.
    #[test]
    fn a_dropped_body_returns_its_buffer() {
        let pool = Arc::new(BufferPool::new(8 * MIN_BYTES as u64));
        let mut v: Vec<f32> = pool.take(BIG);
        v.extend((0..BIG).map(|k| k as f32));
        let body = PooledBytes::into_bytes(v, pool.clone());
        assert_eq!(body.len(), 4 * BIG);
        assert_eq!(&body[4..8], &1.0f32.to_ne_bytes());
        assert_eq!(pool.idle_bytes(), 0);
        let copy = body.clone();
        drop(body);
        assert_eq!(pool.idle_bytes(), 0, "a clone of the body still holds it");
        drop(copy);
        assert_eq!(pool.idle_bytes(), MIN_BYTES as u64);
    }
}
