//! A recording of the rays final gathers cast, for the ray benchmark (`benches/kdtree.rs
//! --export-bundles`): the bundles a real bake traces, rather than rays made up to look like
//! them. Off unless [`start`] is called; a bake then pays one relaxed load per gather batch.

use glam::Vec3;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

/// One gather batch: its shared origin and the directions above the horizon, in stratum order.
#[derive(Clone, Debug)]
pub struct RecordedBatch {
    pub origin: Vec3,
    pub dirs: Vec<Vec3>,
}

struct Recording {
    batches: Vec<RecordedBatch>,
    rays: usize,
    limit: usize,
}

static RECORDING: AtomicBool = AtomicBool::new(false);
static LOG: Mutex<Option<Recording>> = Mutex::new(None);

/// Starts recording gather batches until they hold `limit_rays` rays.
pub fn start(limit_rays: usize) {
    *LOG.lock().unwrap_or_else(|e| e.into_inner()) = Some(Recording { batches: Vec::new(), rays: 0, limit: limit_rays });
    RECORDING.store(true, Ordering::Relaxed);
}

/// Whether batches are being recorded (false again once the limit is reached).
#[inline]
pub fn is_recording() -> bool {
    RECORDING.load(Ordering::Relaxed)
}

/// Stops recording and returns the batches, in the order the gathers cast them.
pub fn finish() -> Vec<RecordedBatch> {
    RECORDING.store(false, Ordering::Relaxed);
    LOG.lock().unwrap_or_else(|e| e.into_inner()).take().map_or_else(Vec::new, |r| r.batches)
}

pub(crate) fn batch(origin: Vec3, dirs: impl Iterator<Item = Vec3>) {
    let mut log = LOG.lock().unwrap_or_else(|e| e.into_inner());
    let Some(rec) = log.as_mut() else { return };
    if rec.rays >= rec.limit {
        RECORDING.store(false, Ordering::Relaxed);
        return;
    }
    let dirs: Vec<Vec3> = dirs.collect();
    rec.rays += dirs.len();
    rec.batches.push(RecordedBatch { origin, dirs });
}
