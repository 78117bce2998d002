//! The error type of every public entry point. Each message is one line that names the file or
//! object and the problem.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The scene's content is invalid (names the object).
    #[error("{0}")]
    Scene(String),
    /// A settings key or value is invalid (lists the valid ones).
    #[error("{0}")]
    Settings(String),
    /// A scene file could not be read or parsed.
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
    /// Writing an output failed.
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    /// The bake would need more memory than allowed.
    #[error("{0}")]
    Memory(String),
    /// The progress callback asked to stop.
    #[error("bake cancelled")]
    Cancelled,
    /// A bug: a panic caught at the API boundary (see [`crate::pool`]).
    #[error("internal error: {0}")]
    Internal(String),
}

pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io { path: path.into(), source }
    }
    pub fn file(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::File { path: path.into(), message: message.into() }
    }
}
