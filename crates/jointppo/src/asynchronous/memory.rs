//! The in-process experience store: a bounded queue between sampler threads and the trainer
//! (bounded, so samplers cannot run arbitrarily far ahead of training), and the latest
//! parameters behind a lock.

use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use super::store::{Entry, ExperienceStore};
use crate::error::Result;
use crate::experience::segment::Segment;

/// The in-process store: a bounded queue of segments and the latest parameters.
pub struct MemoryStore {
    queue: Mutex<VecDeque<(String, Segment)>>,
    changed: Condvar,
    capacity: usize,
    params: Mutex<Option<(u64, Arc<Vec<u8>>)>>,
    stop: AtomicBool,
    produced: AtomicU64,
    samplers: Mutex<HashMap<String, Instant>>,
    run: Mutex<Option<String>>,
}

/// Locks `m`, recovering the data if a thread panicked while holding it.
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

impl MemoryStore {
    /// A store holding at most `capacity` segments not yet pulled.
    pub fn new(capacity: usize) -> Self {
        MemoryStore {
            queue: Mutex::new(VecDeque::new()),
            changed: Condvar::new(),
            capacity: capacity.max(1),
            params: Mutex::new(None),
            stop: AtomicBool::new(false),
            produced: AtomicU64::new(0),
            samplers: Mutex::new(HashMap::new()),
            run: Mutex::new(None),
        }
    }
}

impl ExperienceStore for MemoryStore {
    fn push(&self, segment: &Segment) -> Result<()> {
        let mut queue = lock(&self.queue);
        while queue.len() >= self.capacity && !self.stop.load(Ordering::SeqCst) {
            queue = self
                .changed
                .wait_timeout(queue, Duration::from_millis(50))
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
        let n = self.produced.fetch_add(1, Ordering::SeqCst);
        queue.push_back((format!("mem-{n}"), segment.clone()));
        self.changed.notify_all();
        Ok(())
    }

    fn pull(&self, max: usize, timeout: Duration) -> Result<Vec<Entry>> {
        let deadline = Instant::now() + timeout;
        let mut queue = lock(&self.queue);
        while queue.is_empty() {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(Vec::new());
            }
            queue = self
                .changed
                .wait_timeout(queue, left)
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
        let n = max.min(queue.len());
        let entries = queue
            .drain(..n)
            .map(|(id, segment)| Entry {
                id,
                segment: Ok(segment),
            })
            .collect();
        self.changed.notify_all();
        Ok(entries)
    }

    fn ack(&self, _ids: &[String]) -> Result<()> {
        // A pulled segment has left the queue already; nothing outlives the process anyway.
        Ok(())
    }

    fn publish(&self, version: u64, params: Vec<u8>) -> Result<()> {
        *lock(&self.params) = Some((version, Arc::new(params)));
        Ok(())
    }

    fn latest(&self, current: Option<(&str, u64)>) -> Result<Option<(u64, Arc<Vec<u8>>)>> {
        // Run and parameters under both locks (run first, as in `holds_state`), so they are
        // read as one, as the Redis store's single MGET does.
        let run = lock(&self.run);
        let params = lock(&self.params);
        Ok(params
            .as_ref()
            .filter(|(v, _)| current != run.as_deref().map(|r| (r, *v)))
            .map(|(v, p)| (*v, Arc::clone(p))))
    }

    fn request_stop(&self) -> Result<()> {
        self.stop.store(true, Ordering::SeqCst);
        self.changed.notify_all();
        Ok(())
    }

    fn clear_stop(&self) -> Result<()> {
        self.stop.store(false, Ordering::SeqCst);
        Ok(())
    }

    fn stop_requested(&self) -> Result<bool> {
        Ok(self.stop.load(Ordering::SeqCst))
    }

    fn backlog(&self) -> Result<usize> {
        Ok(lock(&self.queue).len())
    }

    fn produced(&self) -> Result<u64> {
        Ok(self.produced.load(Ordering::SeqCst))
    }

    fn heartbeat(&self, sampler: &str, alive_for: Duration) -> Result<()> {
        lock(&self.samplers).insert(sampler.to_string(), Instant::now() + alive_for);
        Ok(())
    }

    fn leave(&self, sampler: &str) -> Result<()> {
        lock(&self.samplers).remove(sampler);
        Ok(())
    }

    fn live_samplers(&self) -> Result<usize> {
        let now = Instant::now();
        Ok(lock(&self.samplers)
            .values()
            .filter(|&&until| until > now)
            .count())
    }

    fn run_id(&self) -> Result<Option<String>> {
        Ok(lock(&self.run).clone())
    }

    fn set_run_id(&self, run: &str) -> Result<()> {
        *lock(&self.run) = Some(run.to_string());
        Ok(())
    }

    fn holds_state(&self) -> Result<bool> {
        Ok(lock(&self.run).is_some()
            || lock(&self.params).is_some()
            || !lock(&self.queue).is_empty())
    }

    fn clear(&self) -> Result<()> {
        lock(&self.queue).clear();
        *lock(&self.params) = None;
        *lock(&self.run) = None;
        lock(&self.samplers).clear();
        self.stop.store(false, Ordering::SeqCst);
        self.changed.notify_all();
        Ok(())
    }

    fn describe(&self) -> String {
        "the in-process store".into()
    }
}
