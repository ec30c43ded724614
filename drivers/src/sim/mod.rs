//! Simulators of the rig's devices on pseudo-terminals, byte for byte in each device's protocol,
//! with realistic timing (a spectroradiometer measurement takes seconds, an SMC100 reports its
//! moving state until the move is done; `faults.speed` runs time faster for tests), answering with
//! readings of a simulated TSON sample at the geometry the simulated axes are at.
//!
//! Each device's port is a symbolic link to its pseudo-terminal (`DIR/NAME`), so that a device that
//! "disappears" (`faults.vanish_after`: its terminal closes) comes back at the same path, as a USB
//! adapter does under a udev rule. Faults: dropped and garbled replies, radiometer error codes,
//! axes that lose their reference.
//!
//! What the devices share is here: the simulated axes and sample (`World`), the fault model every
//! reply goes through (`deliver`), and how a simulator is started. Each device's protocol is in its
//! own file, named as its driver is (`pr`, `smc100`, `grbl`, `camera`); the terminals in `pty`.

mod camera;
mod grbl;
mod pr;
mod pty;
mod smc100;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use rand::{Rng, SeedableRng};
use tokio::time::Instant;
use tson_engine::model::{self, EvalOptions, Model};

pub use camera::CAMERA_SIZE;

use crate::error::{DriverError, Result};
use crate::rig::{DeviceKind, RigConfig};

/// One simulated axis.
#[derive(Clone, Debug)]
struct Axis {
    from: f64,
    to: f64,
    start: Instant,
    end: Instant,
    referenced: bool,
    homing_until: Option<Instant>,
    moves: u64,
    /// SMC100: the error `TE` reports (and clears).
    last_error: char,
}

impl Axis {
    fn new() -> Axis {
        let now = Instant::now();
        Axis {
            from: 0.0,
            to: 0.0,
            start: now,
            end: now,
            referenced: false,
            homing_until: None,
            moves: 0,
            last_error: '@',
        }
    }

    fn position(&self, now: Instant) -> f64 {
        if now >= self.end {
            return self.to;
        }
        let f = (now - self.start).as_secs_f64() / (self.end - self.start).as_secs_f64().max(1e-9);
        self.from + f * (self.to - self.from)
    }

    fn moving(&self, now: Instant) -> bool {
        now < self.end
    }

    /// Stops where the axis is now.
    fn stop(&mut self, now: Instant) {
        let p = self.position(now);
        self.from = p;
        self.to = p;
        self.end = now;
    }
}

/// What every simulated device sees: the axes (by role) and the fault dice.
struct World {
    config: RigConfig,
    axes: BTreeMap<String, Axis>,
    rng: rand::rngs::StdRng,
    /// Moves commanded so far (a simulated camera shoots once after each that ends).
    moves: u64,
    /// `moves` when an axis was last sent home: homing is no capture, so the shot a move still
    /// owed is dropped (else, were the rig idle a moment after homing, as an acquirer resumed
    /// after a kill may be, the camera would shoot the home pose and the acquirer take that
    /// picture for its next capture).
    homed_at: u64,
    /// When a positioner last heard a command (the camera waits until the rig is quiet).
    last_command: Instant,
}

impl World {
    fn scale(&self, seconds: f64) -> Duration {
        Duration::from_secs_f64(seconds / self.config.faults.speed)
    }

    /// The sample's radiance (TSON, unit irradiance) at the geometry the axes are at now.
    fn radiance(&self) -> f64 {
        let now = Instant::now();
        let readings: BTreeMap<String, f64> = self.axes.iter().map(|(r, a)| (r.clone(), a.position(now))).collect();
        let (l, v) = self.config.forward(&readings);
        if l.z <= 0.0 || v.z <= 0.0 {
            return 0.0;
        }
        let s = &self.config.sample;
        s.albedo * model::value(Model::Tson, EvalOptions::default(), l, v, s.sigma, s.k)
    }

    /// Roles of the axes on a device, by SMC100 address or GRBL letter.
    fn role_of(&self, device: &str, address: Option<u8>, letter: Option<char>) -> Option<String> {
        self.config
            .axes
            .iter()
            .find(|(_, a)| {
                a.device == device
                    && (address.is_some() && a.address == address || letter.is_some() && a.axis == letter)
            })
            .map(|(r, _)| r.clone())
    }

    /// Sends the axis of `role` from where it is to `target` at `degrees_per_second` of simulated
    /// time, and counts the move on the axis and in all (a simulated camera shoots after it).
    fn start_move(&mut self, role: &str, target: f64, degrees_per_second: f64, now: Instant) -> &mut Axis {
        let from = self.axes[role].position(now);
        let duration = self.scale((target - from).abs() / degrees_per_second);
        self.moves += 1;
        let axis = self.axes.get_mut(role).expect("a simulated axis");
        axis.from = from;
        axis.to = target;
        axis.start = now;
        axis.end = now + duration;
        axis.moves += 1;
        axis
    }
}

/// A simulated serial device's side of its protocol: what it answers to what arrives on its
/// terminal. One value per connection: a device that vanishes comes back as after power-on.
trait Protocol: Send {
    /// Whether `byte` is a real-time command, acted on at once without a line end.
    fn is_realtime(&self, _byte: u8) -> bool {
        false
    }

    /// The answer to a real-time command, if any.
    fn realtime(&mut self, _byte: u8, _world: &mut World) -> Option<String> {
        None
    }

    /// The answer to a whole line (its end stripped), if any, and how long the device takes to
    /// give it.
    fn line(&mut self, line: &str, world: &mut World) -> (Duration, Option<String>);
}

/// How a reply leaves the simulator: as it is, not at all, or garbled.
fn deliver(world: &mut World, reply: String) -> Option<String> {
    let f = world.config.faults.clone();
    let roll: f64 = world.rng.random();
    if roll < f.drop {
        return None;
    }
    if roll < f.drop + f.garble {
        let mut bytes = reply.into_bytes();
        let n = bytes.len();
        if n > 2 {
            // Cut the line short (its end lost on the wire) or flip a character: the driver must
            // catch both, by its timeout or its parsing.
            if world.rng.random::<bool>() {
                bytes.truncate(n / 2);
            } else {
                let i = world.rng.random_range(0..n - 2);
                bytes[i] = b'#';
            }
        }
        return Some(String::from_utf8_lossy(&bytes).to_string());
    }
    Some(reply)
}

/// A running simulator: the links it serves and the tasks behind them.
pub struct Simulator {
    pub links: BTreeMap<String, PathBuf>,
    tasks: Vec<tokio::task::JoinHandle<()>>,
}

impl Drop for Simulator {
    fn drop(&mut self) {
        for t in &self.tasks {
            t.abort();
        }
    }
}

impl Simulator {
    /// Opens a pseudo-terminal per serial device of `config`, linked as `dir/NAME`.
    pub fn start(config: RigConfig, dir: &Path) -> Result<Simulator> {
        let seed = config.faults.seed;
        let world = Arc::new(Mutex::new(World {
            axes: config.axes.keys().map(|r| (r.clone(), Axis::new())).collect(),
            rng: rand::rngs::StdRng::seed_from_u64(seed),
            config: config.clone(),
            moves: 0,
            homed_at: 0,
            last_command: Instant::now(),
        }));
        let mut links = BTreeMap::new();
        let mut tasks = Vec::new();
        for (name, d) in &config.devices {
            let (link, world, device) = (dir.join(name), world.clone(), name.clone());
            let task = match d.kind {
                DeviceKind::Pr => pty::spawn(&link, world, pr::Pr670::default)?,
                DeviceKind::Smc100 => pty::spawn(&link, world, move || smc100::Chain::new(&device))?,
                DeviceKind::Grbl => pty::spawn(&link, world, move || grbl::Controller::new(&device))?,
                DeviceKind::FolderCamera => {
                    let folder = PathBuf::from(d.path.clone().unwrap_or_default());
                    std::fs::create_dir_all(&folder)
                        .map_err(|e| DriverError::File { path: folder.display().to_string(), why: e.to_string() })?;
                    tasks.push(tokio::spawn(camera::tethered_camera(world, folder)));
                    continue;
                }
                DeviceKind::Gphoto2 => continue,
            };
            links.insert(name.clone(), link);
            tasks.push(task);
        }
        Ok(Simulator { links, tasks })
    }
}
