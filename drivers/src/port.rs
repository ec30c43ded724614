//! A line-oriented serial port: commands written whole, replies read line by line (CR, LF or
//! CR LF), every read bounded by a timeout and every line by `MAX_LINE` bytes. Reconnects by
//! reopening the same path.

use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio_serial::{FlowControl, SerialPortBuilderExt, SerialStream};

use crate::error::{quote, DriverError, Result};

/// The longest reply line read, in bytes: more without a line end is a garbled reply (a device
/// streaming without newlines), not a buffer that grows for as long as it streams.
pub const MAX_LINE: usize = 4096;

/// How long `drain` discards bytes at most (a device that never stops sending is read as such by
/// the next exchange).
const DRAIN_LIMIT: Duration = Duration::from_secs(1);

/// How a device's port is opened.
#[derive(Clone, Debug)]
pub struct PortSettings {
    pub device: String,
    pub path: String,
    pub baud: u32,
    pub xon_xoff: bool,
    pub timeout: Duration,
}

pub struct LinePort {
    pub settings: PortSettings,
    stream: Option<SerialStream>,
    buffer: Vec<u8>,
    /// Opened and not yet written to: what the device sent before (replies to a connection given
    /// up on, as after a garbled reply) is discarded before the first command.
    fresh: bool,
}

impl LinePort {
    pub fn new(settings: PortSettings) -> LinePort {
        LinePort { settings, stream: None, buffer: Vec::new(), fresh: false }
    }

    pub fn device(&self) -> &str {
        &self.settings.device
    }

    /// Opens the port if it is not open (8N1, the settings' baud rate and flow control).
    pub fn connect(&mut self) -> Result<()> {
        if self.stream.is_some() {
            return Ok(());
        }
        let s = &self.settings;
        let stream = tokio_serial::new(&s.path, s.baud)
            .flow_control(if s.xon_xoff { FlowControl::Software } else { FlowControl::None })
            .timeout(s.timeout)
            .open_native_async()
            .map_err(|e| DriverError::Open { device: s.device.clone(), port: s.path.clone(), why: e.to_string() })?;
        self.stream = Some(stream);
        self.buffer.clear();
        self.fresh = true;
        Ok(())
    }

    /// Drops the connection (the next exchange reopens it).
    pub fn disconnect(&mut self) {
        self.stream = None;
        self.buffer.clear();
    }

    fn lost(&mut self, why: impl std::fmt::Display) -> DriverError {
        self.disconnect();
        DriverError::Disconnected { device: self.settings.device.clone(), why: why.to_string() }
    }

    /// Discards whatever the device sent and we have not read.
    pub async fn drain(&mut self) {
        self.buffer.clear();
        self.fresh = false;
        if let Some(stream) = self.stream.as_mut() {
            let mut scratch = [0u8; 256];
            let deadline = tokio::time::Instant::now() + DRAIN_LIMIT;
            while let Ok(Ok(n)) = tokio::time::timeout(Duration::from_millis(20), stream.read(&mut scratch)).await {
                if n == 0 || tokio::time::Instant::now() > deadline {
                    break;
                }
            }
        }
    }

    /// Writes `bytes` whole; on a connection just opened, after discarding what was pending.
    pub async fn write(&mut self, bytes: &[u8]) -> Result<()> {
        self.connect()?;
        if self.fresh {
            self.drain().await;
        }
        let stream = self.stream.as_mut().expect("connected");
        let written = stream.write_all(bytes).await;
        let flushed = match written {
            Ok(()) => stream.flush().await,
            Err(e) => Err(e),
        };
        flushed.map_err(|e| self.lost(e))
    }

    /// The next non-empty line (without its terminator), waiting at most `timeout`. A line longer
    /// than `MAX_LINE` bytes is a garbled reply (the connection is dropped with what it buffered).
    pub async fn read_line(&mut self, command: &str, timeout: Duration) -> Result<String> {
        self.read_line_by(command, tokio::time::Instant::now() + timeout, timeout).await
    }

    /// `read_line` with a deadline shared by several reads (lines skipped while waiting for a reply
    /// do not extend it); `timeout` is what a timeout error reports.
    pub async fn read_line_by(
        &mut self,
        command: &str,
        deadline: tokio::time::Instant,
        timeout: Duration,
    ) -> Result<String> {
        self.connect()?;
        loop {
            let end = self.buffer.iter().position(|&b| b == b'\n' || b == b'\r');
            if end.unwrap_or(self.buffer.len()) > MAX_LINE {
                let e = self.garbled_bytes(command, &self.buffer, format!("no line end within {MAX_LINE} bytes"));
                self.disconnect();
                return Err(e);
            }
            if let Some(end) = end {
                let line: Vec<u8> = self.buffer.drain(..=end).collect();
                let text = String::from_utf8_lossy(&line[..line.len() - 1]).trim().to_string();
                if text.is_empty() {
                    continue;
                }
                return Ok(text);
            }
            let mut chunk = [0u8; 512];
            let stream = self.stream.as_mut().expect("connected");
            match tokio::time::timeout_at(deadline, stream.read(&mut chunk)).await {
                Err(_) => {
                    return Err(DriverError::Timeout {
                        device: self.settings.device.clone(),
                        command: command.to_string(),
                        timeout,
                        received: quote(&self.buffer),
                    })
                }
                Ok(Ok(0)) => return Err(self.lost("end of file")),
                Ok(Ok(n)) => self.buffer.extend_from_slice(&chunk[..n]),
                Ok(Err(e))
                    if e.kind() == std::io::ErrorKind::TimedOut || e.kind() == std::io::ErrorKind::WouldBlock => {}
                Ok(Err(e)) => return Err(self.lost(e)),
            }
        }
    }

    /// Writes `command` + `terminator` and reads one reply line.
    pub async fn exchange(&mut self, command: &str, terminator: &str) -> Result<String> {
        self.write(format!("{command}{terminator}").as_bytes()).await?;
        self.read_line(command, self.settings.timeout).await
    }

    pub fn garbled(&self, command: &str, received: &str, why: impl Into<String>) -> DriverError {
        self.garbled_bytes(command, received.as_bytes(), why)
    }

    fn garbled_bytes(&self, command: &str, received: &[u8], why: impl Into<String>) -> DriverError {
        DriverError::Garbled {
            device: self.settings.device.clone(),
            command: command.into(),
            received: quote(received),
            why: why.into(),
        }
    }
}

/// A scripted device on a pseudo-terminal, for the drivers' tests.
#[cfg(test)]
pub(crate) mod scripted {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    use tokio_serial::{SerialPort, SerialStream};

    use super::{LinePort, PortSettings};

    /// A device that answers each line it is sent (ended by CR or LF) with `answer(line)`, and a
    /// port open to it (300 ms reply timeout).
    pub(crate) fn device(answer: impl FnMut(&str) -> Vec<u8> + Send + 'static) -> LinePort {
        let (mut master, slave) = SerialStream::pair().expect("a pseudo-terminal");
        let path = slave.name().expect("its name");
        let mut answer = answer;
        tokio::spawn(async move {
            let _slave = slave;
            let (mut line, mut chunk) = (Vec::new(), [0u8; 256]);
            loop {
                let n = match master.read(&mut chunk).await {
                    Ok(0) | Err(_) => {
                        tokio::time::sleep(std::time::Duration::from_millis(10)).await;
                        continue;
                    }
                    Ok(n) => n,
                };
                for &b in &chunk[..n] {
                    if b == b'\r' || b == b'\n' {
                        let text = String::from_utf8_lossy(&line).trim().to_string();
                        line.clear();
                        if !text.is_empty() {
                            let reply = answer(&text);
                            let _ = master.write_all(&reply).await;
                        }
                    } else {
                        line.push(b);
                    }
                }
            }
        });
        port(path)
    }

    /// A device that, once sent anything, sends `line` every `every`, for ever.
    pub(crate) fn chatty(line: &'static [u8], every: std::time::Duration) -> LinePort {
        let (mut master, slave) = SerialStream::pair().expect("a pseudo-terminal");
        let path = slave.name().expect("its name");
        tokio::spawn(async move {
            let _slave = slave;
            let mut chunk = [0u8; 256];
            while !matches!(master.read(&mut chunk).await, Ok(n) if n > 0) {
                tokio::time::sleep(std::time::Duration::from_millis(10)).await;
            }
            loop {
                let _ = master.write_all(line).await;
                tokio::time::sleep(every).await;
            }
        });
        port(path)
    }

    fn port(path: String) -> LinePort {
        LinePort::new(PortSettings {
            device: "scripted".into(),
            path,
            baud: 9600,
            xon_xoff: false,
            timeout: std::time::Duration::from_millis(300),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A device that streams without line ends: the read stops at `MAX_LINE` bytes with a garbled
    /// reply whose message quotes the ends of what came, not megabytes of it.
    #[tokio::test]
    async fn a_stream_without_line_ends_is_a_short_garbled_error() {
        let mut port = scripted::device(|_| vec![b'x'; 2_100_000]);
        port.write(b"GO\r").await.unwrap();
        let e = port.read_line("GO", Duration::from_secs(30)).await.unwrap_err();
        assert!(matches!(e, DriverError::Garbled { .. }) && e.is_transient(), "{e}");
        let message = e.to_string();
        assert!(message.len() < 1000, "a message of {} bytes", message.len());
        assert!(
            message.contains("no line end within 4096 bytes") && message.contains("bytes; the first and last"),
            "{message}"
        );
    }

    /// What a timeout quotes of a partial reply is bounded as well.
    #[tokio::test]
    async fn a_timeout_quotes_a_partial_reply_briefly() {
        let mut port = scripted::device(|_| vec![b'y'; 3000]);
        port.write(b"GO\r").await.unwrap();
        let e = port.read_line("GO", Duration::from_millis(500)).await.unwrap_err();
        let message = e.to_string();
        assert!(matches!(e, DriverError::Timeout { .. }), "{message}");
        assert!(message.len() < 1000 && message.contains("3000 bytes"), "{message}");
    }
}
