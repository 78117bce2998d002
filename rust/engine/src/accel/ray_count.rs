//! Rays cast through the kd-tree, counted per thread and summed where a bake's phase ends
//! (`report.json`'s `phase_rays`). Each thread adds to its own counter, so counting costs a
//! load and a store per ray, never a shared cache line.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

static COUNTERS: Mutex<Vec<Arc<AtomicU64>>> = Mutex::new(Vec::new());

thread_local! {
    static THIS_THREAD: Arc<AtomicU64> = {
        let c = Arc::new(AtomicU64::new(0));
        COUNTERS.lock().unwrap_or_else(|e| e.into_inner()).push(c.clone());
        c
    };
}

/// Counts `n` rays on this thread.
#[inline]
pub(crate) fn add(n: u64) {
    // Only this thread writes its counter: a plain load and store, no locked add.
    THIS_THREAD.with(|c| c.store(c.load(Ordering::Relaxed) + n, Ordering::Relaxed));
}

/// Rays counted so far by this thread.
#[cfg(test)]
pub(crate) fn this_thread() -> u64 {
    THIS_THREAD.with(|c| c.load(Ordering::Relaxed))
}

/// Rays counted so far by every thread of the process (a bake reads it at phase boundaries:
/// the difference is the phase's rays, when no other bake runs in the same process).
pub fn total() -> u64 {
    COUNTERS.lock().unwrap_or_else(|e| e.into_inner()).iter().map(|c| c.load(Ordering::Relaxed)).sum()
}
