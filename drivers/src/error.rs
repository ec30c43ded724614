//! Driver errors: each names the device, the command and what came back, so that a garbled or
//! missing reply is never read as a zero.

use std::time::Duration;

pub type Result<T, E = DriverError> = std::result::Result<T, E>;

#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    #[error("{device}: cannot open {port}: {why}")]
    Open { device: String, port: String, why: String },
    #[error("{device}: no reply to `{command}` within {timeout:?} (received so far: {received:?})")]
    Timeout { device: String, command: String, timeout: Duration, received: String },
    #[error("{device}: unexpected reply to `{command}`: {received:?} ({why})")]
    Garbled { device: String, command: String, received: String, why: String },
    #[error("{device}: `{command}` failed with code {code}: {meaning}")]
    Device { device: String, command: String, code: String, meaning: String },
    #[error("{device}: {message}")]
    State { device: String, message: String },
    #[error("{device}: the connection was lost ({why})")]
    Disconnected { device: String, why: String },
    #[error("{0}")]
    Config(String),
    #[error("{path}: {why}")]
    File { path: String, why: String },
    #[error("interrupted: motion stopped")]
    Interrupted,
}

impl DriverError {
    /// Worth another try after reconnecting: a lost reply, a garbled line, a vanished port.
    pub fn is_transient(&self) -> bool {
        matches!(
            self,
            DriverError::Timeout { .. }
                | DriverError::Garbled { .. }
                | DriverError::Disconnected { .. }
                | DriverError::Open { .. }
        )
    }

    /// Bad configuration or usage (exit code 2 in the CLI).
    pub fn is_input_error(&self) -> bool {
        matches!(self, DriverError::Config(_))
    }
}
