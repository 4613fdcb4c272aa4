//! The open connections, bounded. A connection counts as busy while one of its requests is
//! being answered; when the cap is reached, a new connection displaces the oldest one that
//! is not busy (a client trickling its headers, or idle between requests), so a flood of slow
//! connections cannot lock out new clients or exhaust the file descriptors. When every
//! connection is busy, the new one is refused.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use tokio::sync::Notify;

#[derive(Default)]
struct Entry {
    busy: Arc<AtomicUsize>,
    close: Arc<Notify>,
}

pub struct Connections {
    max: usize,
    open: Mutex<BTreeMap<u64, Entry>>,
    next_id: AtomicU64,
    /// Connections closed to make room for new ones.
    pub displaced: AtomicU64,
    /// Connections refused because every open one was busy.
    pub refused: AtomicU64,
}

/// One admitted connection; dropping it frees its place.
pub struct Admitted {
    id: u64,
    registry: Arc<Connections>,
    /// Requests of this connection in flight.
    pub busy: Arc<AtomicUsize>,
    /// Notified when the connection must close to make room.
    pub close: Arc<Notify>,
}

impl Drop for Admitted {
    fn drop(&mut self) {
        if let Ok(mut open) = self.registry.open.lock() {
            open.remove(&self.id);
        }
    }
}

impl Connections {
    pub fn new(max: usize) -> Arc<Connections> {
        Arc::new(Connections {
            max: max.max(1),
            open: Mutex::new(BTreeMap::new()),
            next_id: AtomicU64::new(0),
            displaced: AtomicU64::new(0),
            refused: AtomicU64::new(0),
        })
    }

    pub fn len(&self) -> usize {
        self.open.lock().map(|o| o.len()).unwrap_or(0)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// A place for a new connection, displacing the oldest idle one at the cap; `None` when
    /// every open connection is busy.
    pub fn admit(self: &Arc<Self>) -> Option<Admitted> {
        let mut open = self.open.lock().ok()?;
        if open.len() >= self.max {
            let oldest_idle = open
                .iter()
                .find(|(_, e)| e.busy.load(Ordering::Acquire) == 0)
                .map(|(id, _)| *id);
            let Some(id) = oldest_idle else {
                self.refused.fetch_add(1, Ordering::Relaxed);
                return None;
            };
            if let Some(e) = open.remove(&id) {
                // A stored permit: the connection closes at its next poll even if it is
                // not waiting on the notification yet.
                e.close.notify_one();
                self.displaced.fetch_add(1, Ordering::Relaxed);
            }
        }
        let id = self.next_id.fetch_add(1, Ordering::Relaxed);
        let entry = Entry::default();
        let admitted = Admitted {
            id,
            registry: self.clone(),
            busy: entry.busy.clone(),
            close: entry.close.clone(),
        };
        open.insert(id, entry);
        Some(admitted)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_oldest_idle_connection_makes_room() {
        let reg = Connections::new(2);
        let a = reg.admit().unwrap();
        let b = reg.admit().unwrap();
        a.busy.fetch_add(1, Ordering::Relaxed);
        // a is busy, so b (the oldest idle one) is displaced.
        let c = reg.admit().unwrap();
        assert_eq!(reg.displaced.load(Ordering::Relaxed), 1);
        assert_eq!(reg.len(), 2);
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap();
        rt.block_on(async {
            tokio::time::timeout(std::time::Duration::from_secs(1), b.close.notified())
                .await
                .expect("b was told to close");
        });
        // Both open ones busy: refused.
        c.busy.fetch_add(1, Ordering::Relaxed);
        assert!(reg.admit().is_none());
        assert_eq!(reg.refused.load(Ordering::Relaxed), 1);
        // Dropping frees the place.
        drop(a);
        assert_eq!(reg.len(), 1);
        assert!(reg.admit().is_some());
    }
}
