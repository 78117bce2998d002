//! Progress reporting and cancellation. Stages call [`Progress::update`] between chunks of
//! parallel work (from any thread: sinks are `Sync`, and updates are serialised); a sink
//! returning `false` cancels.

use crate::error::{Error, Result};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

/// Receives `(phase, fraction in [0, 1])`; returning `false` asks the bake to stop.
pub trait ProgressSink: Send + Sync {
    fn report(&self, phase: &str, fraction: f32) -> bool;
}

impl<F: Fn(&str, f32) -> bool + Send + Sync> ProgressSink for F {
    fn report(&self, phase: &str, fraction: f32) -> bool {
        self(phase, fraction)
    }
}

pub struct Progress<'a> {
    sink: Option<&'a dyn ProgressSink>,
    cancelled: AtomicBool,
    last: Mutex<(String, f32)>,
}

impl<'a> Progress<'a> {
    pub fn new(sink: Option<&'a dyn ProgressSink>) -> Self {
        Self { sink, cancelled: AtomicBool::new(false), last: Mutex::new((String::new(), -1.0)) }
    }

    pub fn none() -> Progress<'static> {
        Progress { sink: None, cancelled: AtomicBool::new(false), last: Mutex::new((String::new(), -1.0)) }
    }

    /// Reports progress; `Err(Cancelled)` once the sink has asked to stop.
    pub fn update(&self, phase: &str, fraction: f32) -> Result<()> {
        if self.cancelled.load(Ordering::Relaxed) {
            return Err(Error::Cancelled);
        }
        if let Some(sink) = self.sink {
            let f = fraction.clamp(0.0, 1.0);
            // Held while the sink runs: one report at a time, in order.
            let mut last = self.last.lock().unwrap_or_else(|e| e.into_inner());
            // Skip repeats of the same figure (a sink may be slow, e.g. a GUI), and figures a
            // thread that finished earlier would take back.
            if last.0 == phase && (f - last.1 < 1e-3 && f < 1.0) {
                return Ok(());
            }
            *last = (phase.to_string(), f);
            if !sink.report(phase, f) {
                self.cancelled.store(true, Ordering::Relaxed);
                return Err(Error::Cancelled);
            }
        }
        Ok(())
    }

    pub fn is_cancelled(&self) -> bool {
        self.cancelled.load(Ordering::Relaxed)
    }
}
