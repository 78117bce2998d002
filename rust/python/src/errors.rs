//! One place that maps engine errors to Python exceptions: invalid input → `ValueError`, a
//! cancelled bake → `photonbake.Cancelled`, file problems → `OSError`, anything else (a bug) →
//! `RuntimeError`.

use photonbake::Error;
use pyo3::exceptions::{PyMemoryError, PyOSError, PyRuntimeError, PyValueError};
use pyo3::PyErr;

pyo3::create_exception!(photonbake, Cancelled, pyo3::exceptions::PyException, "The progress callback returned False: the bake stopped and nothing was produced.");

pub fn to_py(e: Error) -> PyErr {
    match e {
        Error::Scene(m) | Error::Settings(m) => PyValueError::new_err(m),
        Error::File { .. } => PyValueError::new_err(e.to_string()),
        Error::Io { .. } => PyOSError::new_err(e.to_string()),
        Error::Memory(m) => PyMemoryError::new_err(m),
        Error::Cancelled => Cancelled::new_err("bake cancelled"),
        Error::Internal(m) => internal(m),
    }
}

pub fn internal(msg: impl std::fmt::Display) -> PyErr {
    PyRuntimeError::new_err(format!("photonbake internal error: {msg}"))
}
