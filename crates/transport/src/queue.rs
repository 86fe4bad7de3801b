//! A bounded queue between a transport's receive thread and a node: when it is full the oldest
//! item goes and is counted, so a flood on one key never blocks the session that carries the
//! others, never grows memory, and never passes unnoticed.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Condvar, Mutex};
use std::time::{Duration, Instant};

/// A bounded multi-producer queue with drop-oldest overflow.
#[derive(Debug)]
pub struct BoundedQueue<T> {
    items: Mutex<VecDeque<T>>,
    ready: Condvar,
    capacity: usize,
    overflowed: AtomicU64,
}

impl<T> BoundedQueue<T> {
    /// A queue of at most `capacity` items (at least 1).
    pub fn new(capacity: usize) -> Self {
        let capacity = capacity.max(1);
        Self {
            items: Mutex::new(VecDeque::with_capacity(capacity)),
            ready: Condvar::new(),
            capacity,
            overflowed: AtomicU64::new(0),
        }
    }

    /// Appends `item`; when the queue is full the oldest item is dropped and counted.
    pub fn push(&self, item: T) {
        let Ok(mut q) = self.items.lock() else {
            return;
        };
        if q.len() >= self.capacity {
            q.pop_front();
            self.overflowed.fetch_add(1, Ordering::Relaxed);
        }
        q.push_back(item);
        drop(q);
        self.ready.notify_one();
    }

    /// The oldest item, waiting at most `timeout` for one.
    pub fn pop_timeout(&self, timeout: Duration) -> Option<T> {
        let deadline = Instant::now() + timeout;
        let mut q = self.items.lock().ok()?;
        loop {
            if let Some(item) = q.pop_front() {
                return Some(item);
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return None;
            }
            q = self.ready.wait_timeout(q, left).ok()?.0;
        }
    }

    /// Items waiting.
    pub fn len(&self) -> usize {
        self.items.lock().map(|q| q.len()).unwrap_or(0)
    }

    /// Whether nothing is waiting.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The most items it holds.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Items dropped because the queue was full.
    pub fn overflowed(&self) -> u64 {
        self.overflowed.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use std::sync::Arc;

    #[test]
    fn keeps_the_newest_and_counts_the_dropped() {
        let q = BoundedQueue::new(3);
        for i in 0..10 {
            q.push(i);
        }
        assert_eq!(q.len(), 3);
        assert_eq!(q.overflowed(), 7);
        let got: Vec<i32> = std::iter::from_fn(|| q.pop_timeout(Duration::ZERO)).collect();
        assert_eq!(got, [7, 8, 9]);
        assert!(q.is_empty());
        assert_eq!(BoundedQueue::<u8>::new(0).capacity(), 1);
    }

    #[test]
    fn a_waiting_receiver_wakes_for_a_push_and_times_out_without_one() {
        let q = Arc::new(BoundedQueue::new(4));
        let t0 = Instant::now();
        assert_eq!(q.pop_timeout(Duration::from_millis(30)), None);
        assert!(t0.elapsed() >= Duration::from_millis(30));
        let p = Arc::clone(&q);
        let sender = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(20));
            p.push(5u32);
        });
        assert_eq!(q.pop_timeout(Duration::from_secs(10)), Some(5));
        sender.join().unwrap();
    }
}
