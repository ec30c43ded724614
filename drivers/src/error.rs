//! Driver errors: each names the device, the command and what came back, so that a garbled or
//! missing reply is never read as a zero.

use std::time::Duration;

pub type Result<T, E = DriverError> = std::result::Result<T, E>;

/// How many bytes of each end of a long reply an error quotes.
pub const QUOTED_BYTES: usize = 200;

/// Received bytes as an error quotes them: in quotes with escapes, and when longer than twice
/// `QUOTED_BYTES`, only the first and last `QUOTED_BYTES` with the count, so that a device
/// streaming without line ends cannot make a message of megabytes.
pub fn quote(bytes: &[u8]) -> String {
    let text = |b: &[u8]| format!("{:?}", String::from_utf8_lossy(b));
    if bytes.len() <= 2 * QUOTED_BYTES {
        return text(bytes);
    }
    format!(
        "{} … {} ({} bytes; the first and last {QUOTED_BYTES} shown)",
        text(&bytes[..QUOTED_BYTES]),
        text(&bytes[bytes.len() - QUOTED_BYTES..]),
        bytes.len()
    )
}

#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    #[error("{device}: cannot open {port}: {why}")]
    Open { device: String, port: String, why: String },
    /// `received` is a `quote` of the bytes.
    #[error("{device}: no reply to `{command}` within {timeout:?} (received so far: {received})")]
    Timeout { device: String, command: String, timeout: Duration, received: String },
    /// `received` is a `quote` of the bytes.
    #[error("{device}: unexpected reply to `{command}`: {received} ({why})")]
    Garbled { device: String, command: String, received: String, why: String },
    /// A device's own error code; `transient` where a second try may pass (a radiometer that could
    /// not sync to the lamp, or whose exposure did not settle).
    #[error("{device}: `{command}` failed with code {code}: {meaning}")]
    Device { device: String, command: String, code: String, meaning: String, transient: bool },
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
    /// Worth another try after reconnecting: a lost reply, a garbled line (also one that looks
    /// like an error code but is no code the device has), a vanished port, a device error that
    /// says a second try may pass.
    pub fn is_transient(&self) -> bool {
        matches!(
            self,
            DriverError::Timeout { .. }
                | DriverError::Garbled { .. }
                | DriverError::Disconnected { .. }
                | DriverError::Open { .. }
                | DriverError::Device { transient: true, .. }
        )
    }

    /// Bad configuration or usage (exit code 2 in the CLI).
    pub fn is_input_error(&self) -> bool {
        matches!(self, DriverError::Config(_))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_long_reply_is_quoted_by_its_ends_and_its_count() {
        assert_eq!(quote(b"1TE@"), "\"1TE@\"");
        let mut stream = vec![b'x'; 2_100_000];
        stream[..5].copy_from_slice(b"start");
        let n = stream.len();
        stream[n - 3..].copy_from_slice(b"end");
        let q = quote(&stream);
        assert!(q.len() < 2 * QUOTED_BYTES + 100, "{} bytes quoted", q.len());
        assert!(q.starts_with("\"start") && q.contains("end\" (2100000 bytes"), "{q}");
    }
}
