//! A single-slot, overwrite-on-put box: how workers hand their latest state to whoever watches
//! without ever blocking on it or queueing stale values.

use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

pub struct Mailbox<T> {
    slot: Mutex<Option<T>>,
    pub puts: AtomicU64,
}

impl<T> Default for Mailbox<T> {
    fn default() -> Self {
        Self { slot: Mutex::new(None), puts: AtomicU64::new(0) }
    }
}

impl<T> Mailbox<T> {
    pub fn put(&self, v: T) {
        *self.slot.lock().unwrap_or_else(|e| e.into_inner()) = Some(v);
        self.puts.fetch_add(1, Ordering::Relaxed);
    }
    pub fn take(&self) -> Option<T> {
        self.slot.lock().unwrap_or_else(|e| e.into_inner()).take()
    }
}
