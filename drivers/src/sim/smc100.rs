//! A simulated Newport SMC100 daisy chain, as the `smc100` driver speaks to it: lines `nnAAxx`, the
//! controller's address, a two-letter command and its argument, for the axes of `rig.toml` on this
//! device by `address`. `nTS?` reports the state (0A not referenced, 1E homing, 28 moving, 32 ready
//! after homing, 33 ready after a move), `nTP?` the position, `nTE` the last command error and
//! clears it (A: an unknown command, C: a parameter that is not a finite number, G: a target beyond
//! the travel of ±360, H: a move while not referenced or still moving); `nOR` homes, `nPAx` moves absolute at a steady speed, `nST` stops,
//! all three without a reply. Axes start not referenced, and lose their reference after
//! `faults.unreference_after` moves.

use std::time::Duration;

use tokio::time::Instant;

use super::{Axis, Protocol, World};
use crate::limits::MAX_DEGREES;

/// How fast an axis turns, degrees per second.
const SPEED: f64 = 20.0;

/// The controllers of one chain.
pub(super) struct Chain {
    /// The device's name in `rig.toml`.
    device: String,
}

impl Chain {
    pub(super) fn new(device: &str) -> Chain {
        Chain { device: device.to_string() }
    }

    fn reply(&self, line: &str, w: &mut World) -> Option<String> {
        let digits: String = line.chars().take_while(|c| c.is_ascii_digit()).collect();
        let address: u8 = digits.parse().ok()?;
        let rest = &line[digits.len()..];
        let (code, arg) = (rest.get(..2)?, &rest[2.min(rest.len())..]);
        let role = w.role_of(&self.device, Some(address), None)?;
        let unreference = w.config.faults.unreference_after;
        let now = Instant::now();
        let home_time = w.scale(3.0);
        let axis = w.axes.get_mut(&role)?;
        if let Some(until) = axis.homing_until {
            if now >= until {
                axis.homing_until = None;
                axis.referenced = true;
            }
        }
        let state = |a: &Axis| -> u8 {
            if a.homing_until.is_some() {
                0x1E
            } else if !a.referenced {
                0x0A
            } else if a.moving(now) {
                0x28
            } else if a.moves == 0 {
                0x32
            } else {
                0x33
            }
        };
        let mut error = '@';
        let reply = match (code, arg) {
            ("TS", "?") => Some(format!("{address}TS0000{:02X}\r\n", state(axis))),
            ("TP", "?") => Some(format!("{address}TP{:.5}\r\n", axis.position(now))),
            ("TE", "") => {
                let e = std::mem::replace(&mut axis.last_error, '@');
                Some(format!("{address}TE{e}\r\n"))
            }
            ("OR", "") => {
                let p = axis.position(now);
                axis.from = p;
                axis.to = 0.0;
                axis.start = now;
                axis.end = now;
                axis.homing_until = Some(now + home_time);
                w.homed_at = w.moves;
                None
            }
            ("PA", value) => {
                match value.parse::<f64>().ok().filter(|v| v.is_finite()) {
                    Some(target) if !(target.abs() <= MAX_DEGREES) => error = 'G',
                    Some(target) if axis.referenced && !axis.moving(now) => {
                        let axis = w.start_move(&role, target, SPEED, now);
                        if unreference.is_some_and(|u| u > 0 && axis.moves % u == 0) {
                            // A power glitch after the move: the reference is lost.
                            axis.referenced = false;
                        }
                    }
                    Some(_) => error = 'H',
                    None => error = 'C',
                }
                None
            }
            ("ST", "") => {
                axis.stop(now);
                None
            }
            _ => {
                error = 'A';
                None
            }
        };
        if error != '@' {
            if let Some(a) = w.axes.get_mut(&role) {
                a.last_error = error;
            }
        }
        reply
    }
}

impl Protocol for Chain {
    fn line(&mut self, line: &str, w: &mut World) -> (Duration, Option<String>) {
        w.last_command = Instant::now();
        (Duration::ZERO, self.reply(line, w))
    }
}
