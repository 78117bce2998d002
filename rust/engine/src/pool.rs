//! The one way a bake gets its worker threads: a rayon pool of the requested size, and any
//! panic inside turned into [`Error::Internal`] instead of unwinding into the caller (a CLI, a
//! Python interpreter, Blender).

use crate::error::{Error, Result};

/// The message of a caught panic.
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Runs `work` on a pool of `threads` workers (`None` or 0: one per core).
pub fn run_in_pool<T: Send>(threads: Option<usize>, work: impl FnOnce() -> Result<T> + Send) -> Result<T> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| Error::Settings(format!("threads: {e}")))?;
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| pool.install(work))) {
        Ok(r) => r,
        Err(payload) => Err(Error::Internal(panic_message(payload.as_ref()))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_becomes_an_internal_error_and_threads_are_honoured() {
        let e = run_in_pool(Some(2), || -> Result<()> { panic!("boom {}", 7) }).unwrap_err();
        assert!(matches!(&e, Error::Internal(m) if m == "boom 7"), "{e}");
        assert_eq!(run_in_pool(Some(3), || Ok(rayon::current_num_threads())).unwrap(), 3);
    }
}
