//! A line-oriented serial port: commands written whole, replies read line by line (CR, LF or
//! CR LF), every read bounded by a timeout. Reconnects by reopening the same path.

use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio_serial::{FlowControl, SerialPortBuilderExt, SerialStream};

use crate::error::{DriverError, Result};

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
}

impl LinePort {
    pub fn new(settings: PortSettings) -> LinePort {
        LinePort { settings, stream: None, buffer: Vec::new() }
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
        if let Some(stream) = self.stream.as_mut() {
            let mut scratch = [0u8; 256];
            while let Ok(Ok(n)) = tokio::time::timeout(Duration::from_millis(20), stream.read(&mut scratch)).await {
                if n == 0 {
                    break;
                }
            }
        }
    }

    pub async fn write(&mut self, bytes: &[u8]) -> Result<()> {
        self.connect()?;
        let stream = self.stream.as_mut().expect("connected");
        let written = stream.write_all(bytes).await;
        let flushed = match written {
            Ok(()) => stream.flush().await,
            Err(e) => Err(e),
        };
        flushed.map_err(|e| self.lost(e))
    }

    /// The next non-empty line (without its terminator), waiting at most `timeout`.
    pub async fn read_line(&mut self, command: &str, timeout: Duration) -> Result<String> {
        self.connect()?;
        let deadline = tokio::time::Instant::now() + timeout;
        loop {
            if let Some(end) = self.buffer.iter().position(|&b| b == b'\n' || b == b'\r') {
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
                        received: String::from_utf8_lossy(&self.buffer).to_string(),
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
        DriverError::Garbled {
            device: self.settings.device.clone(),
            command: command.into(),
            received: received.into(),
            why: why.into(),
        }
    }
}
