//! The engine's error type. Each variant says whose fault it is, so the CLI can map input errors
//! to exit code 2 and everything else to 1.

use std::path::PathBuf;

pub type Result<T, E = Error> = std::result::Result<T, E>;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A parameter or input value the caller gave is out of its domain.
    #[error("{what}: {message}")]
    Invalid { what: String, message: String },
    /// The request is well-formed but would not fit (disk, memory, index range).
    #[error("{0}")]
    TooLarge(String),
    /// No usable GPU adapter.
    #[error("{0}")]
    NoAdapter(String),
    /// The GPU reported an error (validation, out of memory, device lost).
    #[error("GPU error: {0}")]
    Gpu(String),
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
}

impl Error {
    pub fn invalid(what: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Invalid { what: what.into(), message: message.into() }
    }

    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io { path: path.into(), source }
    }

    /// Whether the caller's input is at fault (exit code 2 in the CLI).
    pub fn is_input_error(&self) -> bool {
        matches!(self, Error::Invalid { .. } | Error::TooLarge(_))
    }
}
