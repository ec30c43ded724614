//! Newport SMC100 single-axis controllers, several on one RS-485 daisy chain by address
//! (docs/drivers.md#instrument-protocols): 57600 8N1 with XON/XOFF, commands `nnAAxx` ending CR LF. `nOR` homes, `nPAx`
//! moves absolute, `nTP?` reports the position, `nTS?` the error bits and state, `nTE` the last
//! command error, `nST` stops. Moves are followed by polling the state until the axis is ready.

use std::time::Duration;

use crate::error::{DriverError, Result};
use crate::limits;
use crate::port::LinePort;

/// The controller states of `TS` (hex).
pub fn state_name(state: u8) -> &'static str {
    match state {
        0x0A..=0x10 => "not referenced",
        0x14 => "configuration",
        0x1E => "homing",
        0x28 => "moving",
        0x32..=0x35 => "ready",
        0x3C..=0x3E => "disabled",
        0x46 | 0x47 => "jogging",
        _ => "unknown",
    }
}

/// Whether `code` is a `TE` error code at all: `@` or an upper-case letter. Anything else is a
/// garbled reply, not an error of the controller.
pub fn is_error_code(code: char) -> bool {
    code == '@' || code.is_ascii_uppercase()
}

/// The meaning of a `TE` error code.
pub fn error_meaning(code: char) -> &'static str {
    match code {
        '@' => "no error",
        'A' => "unknown message code or floating point controller address",
        'B' => "controller address not correct",
        'C' => "parameter missing or out of range",
        'D' => "command not allowed",
        'G' => "displacement out of limits",
        'H' => "command not allowed in NOT REFERENCED state",
        'I' => "command not allowed in CONFIGURATION state",
        'J' => "command not allowed in DISABLE state",
        'K' => "command not allowed in READY state",
        'L' => "command not allowed in HOMING state",
        'M' => "command not allowed in MOVING state",
        'N' => "current position out of software limit",
        'S' => "communication time out",
        'U' => "error during EEPROM access",
        'V' => "error during command execution",
        _ => "an error code this driver does not know",
    }
}

pub struct Smc100Chain {
    pub port: LinePort,
    /// How often a moving axis is polled.
    pub poll: Duration,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AxisState {
    pub errors: u16,
    pub state: u8,
}

impl AxisState {
    pub fn is_ready(self) -> bool {
        (0x32..=0x35).contains(&self.state)
    }
    pub fn is_referenced(self) -> bool {
        !(0x0A..=0x10).contains(&self.state)
    }
}

impl Smc100Chain {
    pub fn new(port: LinePort) -> Smc100Chain {
        Smc100Chain { port, poll: Duration::from_millis(50) }
    }

    /// A query `nXX?` whose reply must be `nXX` followed by the value.
    async fn query(&mut self, address: u8, code: &str) -> Result<String> {
        let command = format!("{address}{code}?");
        let reply = self.port.exchange(&command, "\r\n").await?;
        let prefix = format!("{address}{code}");
        reply
            .strip_prefix(&prefix)
            .map(str::to_string)
            .ok_or_else(|| self.port.garbled(&command, &reply, format!("the reply starts with `{prefix}`")))
    }

    pub async fn state(&mut self, address: u8) -> Result<AxisState> {
        let value = self.query(address, "TS").await?;
        let command = format!("{address}TS?");
        if value.len() != 6 || !value.chars().all(|c| c.is_ascii_hexdigit()) {
            return Err(self.port.garbled(&command, &value, "expected 4 hex digits of error bits and 2 of state"));
        }
        let errors = u16::from_str_radix(&value[..4], 16).expect("hex");
        let state = u8::from_str_radix(&value[4..], 16).expect("hex");
        Ok(AxisState { errors, state })
    }

    pub async fn position(&mut self, address: u8) -> Result<f64> {
        let value = self.query(address, "TP").await?;
        value
            .trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| self.port.garbled(&format!("{address}TP?"), &value, "the position is not a number"))
    }

    /// The last command error; `@` is none.
    pub async fn last_error(&mut self, address: u8) -> Result<char> {
        let command = format!("{address}TE");
        let reply = self.port.exchange(&command, "\r\n").await?;
        let prefix = format!("{address}TE");
        match reply.strip_prefix(&prefix).map(|r| r.chars().collect::<Vec<_>>()) {
            Some(c) if c.len() == 1 && is_error_code(c[0]) => Ok(c[0]),
            _ => {
                Err(self.port.garbled(&command, &reply, format!("expected `{prefix}` and `@` or an error letter A–Z")))
            }
        }
    }

    async fn check_error(&mut self, address: u8, command: &str) -> Result<()> {
        let code = self.last_error(address).await?;
        if code != '@' {
            return Err(DriverError::Device {
                device: self.port.device().into(),
                command: command.into(),
                code: code.to_string(),
                meaning: error_meaning(code).into(),
                transient: false,
            });
        }
        Ok(())
    }

    /// Polls until the axis is ready, or fails on `timeout`.
    async fn wait_ready(&mut self, address: u8, command: &str, timeout: Duration) -> Result<AxisState> {
        let deadline = tokio::time::Instant::now() + timeout;
        loop {
            let s = self.state(address).await?;
            if s.is_ready() {
                return Ok(s);
            }
            if !matches!(s.state, 0x1E | 0x28) {
                return Err(DriverError::State {
                    device: self.port.device().into(),
                    message: format!(
                        "axis {address} after `{command}`: state {:02X} ({}), errors {:04X}",
                        s.state,
                        state_name(s.state),
                        s.errors
                    ),
                });
            }
            if tokio::time::Instant::now() > deadline {
                return Err(DriverError::Timeout {
                    device: self.port.device().into(),
                    command: command.into(),
                    timeout,
                    received: crate::error::quote(
                        format!("state {:02X} ({})", s.state, state_name(s.state)).as_bytes(),
                    ),
                });
            }
            tokio::time::sleep(self.poll).await;
        }
    }

    /// Homes the axis (`OR`) unless it is referenced already (or homing: a try after a lost
    /// reply), and waits for it.
    pub async fn home(&mut self, address: u8, timeout: Duration) -> Result<()> {
        let s = self.state(address).await?;
        if s.is_referenced() && s.is_ready() {
            return Ok(());
        }
        if s.state == 0x1E {
            self.wait_ready(address, &format!("{address}OR"), timeout).await?;
            return Ok(());
        }
        let command = format!("{address}OR");
        self.port.write(format!("{command}\r\n").as_bytes()).await?;
        self.wait_ready(address, &command, timeout).await?;
        self.check_error(address, &command).await
    }

    /// Moves to `degrees` (`PA`) and waits until the axis is ready; returns the position reached.
    /// A target that is not a number within ±`limits::MAX_DEGREES` is refused before anything is
    /// sent. An axis still moving (a try after a lost reply) is waited for first.
    pub async fn move_to(&mut self, address: u8, degrees: f64, timeout: Duration) -> Result<f64> {
        limits::angle(degrees)
            .map_err(|why| DriverError::Config(format!("{}: axis {address}: target {why}", self.port.device())))?;
        let mut s = self.state(address).await?;
        if matches!(s.state, 0x1E | 0x28) {
            s = self.wait_ready(address, &format!("{address}TS?"), timeout).await?;
        }
        if !s.is_referenced() {
            return Err(DriverError::State {
                device: self.port.device().into(),
                message: format!("axis {address} is not referenced (state {:02X}): home it first", s.state),
            });
        }
        let command = format!("{address}PA{degrees:.5}");
        self.port.write(format!("{command}\r\n").as_bytes()).await?;
        self.check_error(address, &command).await?;
        self.wait_ready(address, &command, timeout).await?;
        self.position(address).await
    }

    pub async fn stop(&mut self, address: u8) -> Result<()> {
        self.port.write(format!("{address}ST\r\n").as_bytes()).await
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::port::scripted;

    /// An axis that is ready, whose `TE` reply came garbled (`1TE#`, as the fault model makes it):
    /// a garbled reply, tried again, not the controller's error `#`.
    #[tokio::test]
    async fn a_garbled_error_letter_is_a_garbled_reply_not_an_error_code() {
        let port = scripted::device(|line| match line {
            "1TS?" => b"1TS000033\r\n".to_vec(),
            "1TE" => b"1TE#\r\n".to_vec(),
            "1TP?" => b"1TP49.90000\r\n".to_vec(),
            _ => Vec::new(),
        });
        let mut chain = Smc100Chain::new(port);
        let e = chain.move_to(1, 49.9, Duration::from_secs(5)).await.unwrap_err();
        assert!(matches!(e, DriverError::Garbled { .. }) && e.is_transient(), "{e}");
        assert!(e.to_string().contains("1TE#"), "{e}");
    }

    /// The controller's own letters are its errors, and stop.
    #[tokio::test]
    async fn an_error_letter_is_the_controllers_error() {
        let port = scripted::device(|line| match line {
            "1TS?" => b"1TS000033\r\n".to_vec(),
            "1TE" => b"1TEG\r\n".to_vec(),
            _ => Vec::new(),
        });
        let e = Smc100Chain::new(port).move_to(1, 49.9, Duration::from_secs(5)).await.unwrap_err();
        assert!(matches!(e, DriverError::Device { ref code, .. } if code == "G") && !e.is_transient(), "{e}");
    }

    /// NaN, infinities and targets past ±360° are refused before anything is sent: the port is
    /// never opened (its path does not exist).
    #[tokio::test]
    async fn a_target_that_is_no_position_is_refused_before_it_is_sent() {
        let port = LinePort::new(crate::port::PortSettings {
            device: "stage".into(),
            path: "/nonexistent/tty".into(),
            baud: 57600,
            xon_xoff: true,
            timeout: Duration::from_millis(100),
        });
        let mut chain = Smc100Chain::new(port);
        for target in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e308, 360.5] {
            let e = chain.move_to(1, target, Duration::from_secs(1)).await.unwrap_err();
            assert!(e.is_input_error() && e.to_string().contains("stage: axis 1: target"), "{target}: {e}");
        }
    }
}
