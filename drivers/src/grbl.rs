//! GRBL 1.1 motion controllers (common in home-built gonioreflectometers, docs/drivers.md#instrument-protocols), 115200 baud:
//! each line is answered `ok` or `error:N`, alarms print `ALARM:N`; `?` (real-time, no newline)
//! reports `<State|MPos:…|…>`; `$H` homes; `!` holds, 0x18 resets, 0x85 cancels a jog.

use std::time::Duration;

use serde::Serialize;

use crate::error::{DriverError, Result};
use crate::limits;
use crate::port::LinePort;

pub fn error_meaning(code: u32) -> &'static str {
    match code {
        1 => "G-code words consist of a letter and a value; the letter was not found",
        2 => "a numeric value is missing or not a number",
        3 => "a `$` system command was not recognized",
        8 => "the command needs the Idle state",
        9 => "G-code is locked out during an alarm or jog: home or unlock first",
        15 => "the jog target exceeds the machine travel",
        20 => "an unsupported or invalid G-code command",
        22 => "the feed rate has not been set",
        33 => "the motion command has an invalid target",
        _ => "an error code this driver does not know (see GRBL's error table)",
    }
}

pub fn alarm_meaning(code: u32) -> &'static str {
    match code {
        1 => "hard limit triggered",
        2 => "the target exceeds the machine travel (soft limit)",
        3 => "reset while in motion: position may be lost, home again",
        6 => "homing failed: reset during the cycle",
        8 => "homing failed: could not clear the limit switch",
        9 => "homing failed: the limit switch was not found",
        _ => "an alarm this driver does not know",
    }
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GrblStatus {
    /// Idle, Run, Hold, Jog, Alarm, Door, Check, Home, Sleep.
    pub state: String,
    /// Machine position per axis (X, Y, Z, A, …).
    pub position: Vec<f64>,
}

pub struct Grbl {
    pub port: LinePort,
    pub poll: Duration,
}

impl Grbl {
    pub fn new(port: LinePort) -> Grbl {
        Grbl { port, poll: Duration::from_millis(50) }
    }

    /// Sends a line and waits for its `ok`, skipping `[MSG:…]`-style information lines, for at most
    /// `timeout` in all.
    pub async fn command(&mut self, line: &str, timeout: Duration) -> Result<()> {
        self.port.write(format!("{line}\n").as_bytes()).await?;
        let deadline = tokio::time::Instant::now() + timeout;
        loop {
            let reply = self.port.read_line_by(line, deadline, timeout).await?;
            if reply == "ok" {
                return Ok(());
            }
            if let Some(code) = reply.strip_prefix("error:") {
                let code: u32 = code.parse().map_err(|_| self.port.garbled(line, &reply, "`error:` and a number"))?;
                return Err(DriverError::Device {
                    device: self.port.device().into(),
                    command: line.into(),
                    code: format!("error:{code}"),
                    meaning: error_meaning(code).into(),
                    transient: false,
                });
            }
            if let Some(code) = reply.strip_prefix("ALARM:") {
                let code: u32 = code.parse().map_err(|_| self.port.garbled(line, &reply, "`ALARM:` and a number"))?;
                return Err(DriverError::Device {
                    device: self.port.device().into(),
                    command: line.into(),
                    code: format!("ALARM:{code}"),
                    meaning: alarm_meaning(code).into(),
                    transient: false,
                });
            }
            if reply.starts_with('[') || reply.starts_with("Grbl ") || reply.starts_with('<') {
                continue;
            }
            return Err(self.port.garbled(line, &reply, "expected `ok`, `error:N` or `ALARM:N`"));
        }
    }

    pub fn parse_status(&self, reply: &str) -> Result<GrblStatus> {
        let inner = reply
            .strip_prefix('<')
            .and_then(|r| r.strip_suffix('>'))
            .ok_or_else(|| self.port.garbled("?", reply, "a status report is `<…>`"))?;
        let mut parts = inner.split('|');
        let state = parts.next().unwrap_or("").split(':').next().unwrap_or("").to_string();
        const STATES: [&str; 9] = ["Idle", "Run", "Hold", "Jog", "Alarm", "Door", "Check", "Home", "Sleep"];
        if !STATES.contains(&state.as_str()) {
            return Err(self.port.garbled("?", reply, format!("unknown state `{state}`")));
        }
        let mpos = parts
            .find_map(|p| p.strip_prefix("MPos:"))
            .ok_or_else(|| self.port.garbled("?", reply, "no MPos field"))?;
        let position = mpos
            .split(',')
            .map(|v| v.parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect::<Option<Vec<_>>>()
            .ok_or_else(|| self.port.garbled("?", reply, "MPos holds numbers"))?;
        Ok(GrblStatus { state, position })
    }

    pub async fn status(&mut self) -> Result<GrblStatus> {
        self.port.write(b"?").await?;
        let timeout = self.port.settings.timeout;
        let deadline = tokio::time::Instant::now() + timeout;
        loop {
            let reply = self.port.read_line_by("?", deadline, timeout).await?;
            if reply.starts_with('<') {
                return self.parse_status(&reply);
            }
            if reply == "ok" || reply.starts_with('[') {
                continue;
            }
            return Err(self.port.garbled("?", &reply, "expected a status report `<…>`"));
        }
    }

    pub async fn home(&mut self, timeout: Duration) -> Result<()> {
        self.command("$H", timeout).await
    }

    /// Rapid move to absolute `targets` (axis letter, value), then waits until Idle; returns the
    /// machine position reached. A target that is not a number within ±`limits::MAX_DEGREES`, or
    /// a letter other than X Y Z A B C, is refused before anything is sent.
    pub async fn move_to(&mut self, targets: &[(char, f64)], timeout: Duration) -> Result<Vec<f64>> {
        for &(axis, value) in targets {
            if !"XYZABC".contains(axis) {
                return Err(DriverError::Config(format!(
                    "{}: `{axis}` is not an axis (X Y Z A B C)",
                    self.port.device()
                )));
            }
            limits::angle(value)
                .map_err(|why| DriverError::Config(format!("{}: axis {axis}: target {why}", self.port.device())))?;
        }
        let words: Vec<String> = targets.iter().map(|(a, v)| format!("{a}{v:.4}")).collect();
        let line = format!("G90 G0 {}", words.join(" "));
        self.command(&line, self.port.settings.timeout).await?;
        let deadline = tokio::time::Instant::now() + timeout;
        loop {
            let s = self.status().await?;
            match s.state.as_str() {
                "Idle" => return Ok(s.position),
                "Run" | "Jog" | "Home" => {}
                other => {
                    return Err(DriverError::State {
                        device: self.port.device().into(),
                        message: format!("`{line}`: the controller went to {other}"),
                    })
                }
            }
            if tokio::time::Instant::now() > deadline {
                return Err(DriverError::Timeout {
                    device: self.port.device().into(),
                    command: line,
                    timeout,
                    received: crate::error::quote(format!("state {}", s.state).as_bytes()),
                });
            }
            tokio::time::sleep(self.poll).await;
        }
    }

    /// Feed hold, then soft reset: motion stops at once.
    pub async fn stop(&mut self) -> Result<()> {
        self.port.write(b"!").await?;
        self.port.write(&[0x18]).await
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::port::{scripted, PortSettings};

    #[tokio::test]
    async fn a_target_that_is_no_position_is_refused_before_it_is_sent() {
        let mut grbl = Grbl::new(LinePort::new(PortSettings {
            device: "lamp".into(),
            path: "/nonexistent/tty".into(),
            baud: 115_200,
            xon_xoff: false,
            timeout: Duration::from_millis(100),
        }));
        for target in [f64::NAN, f64::INFINITY, 1e308, -361.0] {
            let e = grbl.move_to(&[('X', 10.0), ('Y', target)], Duration::from_secs(1)).await.unwrap_err();
            assert!(e.is_input_error() && e.to_string().contains("lamp: axis Y: target"), "{target}: {e}");
        }
    }

    /// A controller that keeps sending information lines and never `ok`: the command fails at its
    /// timeout, which the skipped lines do not extend (else it would wait for ever: the outer
    /// limit, twenty times the timeout, only keeps the test from hanging).
    #[tokio::test]
    async fn information_lines_do_not_extend_the_timeout() {
        let port = scripted::chatty(b"[MSG:Caution: Unlocked]\r\n", Duration::from_millis(20));
        let mut grbl = Grbl::new(port);
        let homing = grbl.command("$H", Duration::from_millis(500));
        let e = tokio::time::timeout(Duration::from_secs(10), homing).await.expect("a timeout error").unwrap_err();
        assert!(matches!(e, DriverError::Timeout { .. }) && e.to_string().contains("`$H` within 500ms"), "{e}");
    }
}
