//! A simulated GRBL 1.1 controller, as the `grbl` driver speaks to it, driving the axes of
//! `rig.toml` on this device by letter (X, Y, Z, A). Lines are answered `ok` or `error:N`: `$H`
//! homes every axis, `G90 G0 X… Y…` moves absolute at a steady speed, all of the line's axes or
//! none (`error:9` in alarm, `error:1` for a word that does not start with a letter, `error:2` for
//! one whose value is not a number as GRBL writes them — digits, a point, a sign —, `error:33` for a
//! target beyond the travel of ±360), anything else is `error:20`. The real-time
//! commands act at once, without a line end: `?` reports `<State|MPos:x,y,z,a|FS:0,0>` (Home,
//! Alarm, Run or Idle), `!` (feed hold) and 0x85 (jog cancel) stop the axes, 0x18 (reset) stops
//! them and prints the welcome line. The controller starts in alarm, until homed.

use std::time::Duration;

use tokio::time::Instant;

use super::{Protocol, World};
use crate::limits::MAX_DEGREES;

/// How fast an axis turns, degrees per second.
const SPEED: f64 = 30.0;

/// The controller: its axes by letter.
pub(super) struct Controller {
    /// The device's name in `rig.toml`.
    device: String,
}

/// Each axis letter with the role it drives on this controller, if any.
type Roles = Vec<(char, Option<String>)>;

impl Controller {
    pub(super) fn new(device: &str) -> Controller {
        Controller { device: device.to_string() }
    }

    fn roles(&self, w: &World) -> Roles {
        "XYZA".chars().map(|c| (c, w.role_of(&self.device, None, Some(c)))).collect()
    }
}

/// The roles of the axes this controller drives.
fn driven(roles: &Roles) -> impl Iterator<Item = &String> {
    roles.iter().filter_map(|(_, r)| r.as_ref())
}

/// A G-code word's value and letter, or the GRBL error code that refuses it.
fn parse_word(word: &str) -> Result<(f64, char), u32> {
    let mut chars = word.chars();
    let letter = chars.next().filter(char::is_ascii_alphabetic).ok_or(1u32)?.to_ascii_uppercase();
    let value = chars.as_str();
    let digits = value.strip_prefix(['-', '+']).unwrap_or(value);
    let numeric = digits.chars().all(|c| c.is_ascii_digit() || c == '.')
        && digits.chars().filter(|&c| c == '.').count() <= 1
        && digits.chars().any(|c| c.is_ascii_digit());
    let target = value.parse::<f64>().ok().filter(|_| numeric).ok_or(2u32)?;
    if !(target.abs() <= MAX_DEGREES) {
        return Err(33);
    }
    Ok((target, letter))
}

impl Protocol for Controller {
    fn is_realtime(&self, byte: u8) -> bool {
        matches!(byte, b'?' | b'!' | 0x18 | 0x85)
    }

    fn realtime(&mut self, byte: u8, w: &mut World) -> Option<String> {
        let now = Instant::now();
        w.last_command = now;
        let roles = self.roles(w);
        match byte {
            b'?' => {
                let alarm = driven(&roles).any(|r| !w.axes[r].referenced);
                let moving = driven(&roles).any(|r| w.axes[r].moving(now));
                let homing = driven(&roles).any(|r| w.axes[r].homing_until.is_some_and(|u| now < u));
                let state = if homing {
                    "Home"
                } else if alarm {
                    "Alarm"
                } else if moving {
                    "Run"
                } else {
                    "Idle"
                };
                let pos: Vec<String> = roles
                    .iter()
                    .map(|(_, r)| r.as_ref().map_or(0.0, |r| w.axes[r].position(now)))
                    .map(|p| format!("{p:.3}"))
                    .collect();
                Some(format!("<{state}|MPos:{}|FS:0,0>\r\n", pos.join(",")))
            }
            b'!' | 0x85 | 0x18 => {
                for r in driven(&roles) {
                    if let Some(a) = w.axes.get_mut(r) {
                        a.stop(now);
                    }
                }
                (byte == 0x18).then(|| "\r\nGrbl 1.1h ['$' for help]\r\n".to_string())
            }
            _ => None,
        }
    }

    fn line(&mut self, line: &str, w: &mut World) -> (Duration, Option<String>) {
        let now = Instant::now();
        w.last_command = now;
        let roles = self.roles(w);
        if line == "$H" {
            let t = w.scale(2.0);
            for r in driven(&roles) {
                if let Some(a) = w.axes.get_mut(r) {
                    a.referenced = true;
                    a.from = 0.0;
                    a.to = 0.0;
                    a.end = now;
                }
            }
            w.homed_at = w.moves;
            return (t, Some("ok\r\n".into()));
        }
        let alarm = driven(&roles).any(|r| !w.axes[r].referenced);
        if let Some(words) = line.strip_prefix("G90 G0 ") {
            if alarm {
                return (Duration::ZERO, Some("error:9\r\n".into()));
            }
            // The whole line is checked before any axis moves.
            let mut moves = Vec::new();
            for word in words.split_whitespace() {
                let (target, letter) = match parse_word(word) {
                    Ok(w) => w,
                    Err(code) => return (Duration::ZERO, Some(format!("error:{code}\r\n"))),
                };
                if let Some(Some(role)) = roles.iter().find(|(l, _)| *l == letter).map(|(_, r)| r.clone()) {
                    moves.push((role, target));
                }
            }
            for (role, target) in moves {
                w.start_move(&role, target, SPEED, now);
            }
            return (Duration::ZERO, Some("ok\r\n".into()));
        }
        (Duration::ZERO, Some("error:20\r\n".into()))
    }
}
