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
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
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

/// The world, also after a device's task panicked holding it: one device's fault must not take
/// the others down (no input is meant to make any panic).
fn lock(world: &Mutex<World>) -> MutexGuard<'_, World> {
    world.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The longest simulated delay (a move or measurement), whatever it is computed from.
const MAX_DELAY: Duration = Duration::from_secs(24 * 3600);

impl World {
    /// `seconds` of simulated time in real time, at most `MAX_DELAY` (NaN or less than 0 counts as
    /// none).
    fn scale(&self, seconds: f64) -> Duration {
        let real = seconds / self.config.faults.speed;
        if !(real > 0.0) {
            return Duration::ZERO;
        }
        Duration::try_from_secs_f64(real).map_or(MAX_DELAY, |d| d.min(MAX_DELAY))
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
    /// For each simulated camera with exposure control (an `exposure_command` in the rig), the
    /// command that sets the simulated one's exposure.
    pub exposure_commands: BTreeMap<String, Vec<String>>,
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
        let mut exposure_commands = BTreeMap::new();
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
                    // The simulated tethering software takes its exposure from a file the rig's
                    // command writes.
                    let exposure = d.exposure_command.is_some().then(|| dir.join(format!("{name}.exposure")));
                    if let Some(file) = &exposure {
                        let file = std::fs::canonicalize(dir)
                            .unwrap_or(dir.to_path_buf())
                            .join(file.file_name().expect("name"));
                        let command = ["sh", "-c", "printf '%s' \"$1\" > \"$2\"", "sh", "{exposure}"];
                        let mut command: Vec<String> = command.map(String::from).to_vec();
                        command.push(file.display().to_string());
                        exposure_commands.insert(name.clone(), command);
                    }
                    tasks.push(tokio::spawn(camera::tethered_camera(world, folder, exposure)));
                    continue;
                }
                DeviceKind::Gphoto2 => continue,
            };
            links.insert(name.clone(), link);
            tasks.push(task);
        }
        Ok(Simulator { links, exposure_commands, tasks })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::port::{LinePort, PortSettings};

    const RIG: &str = r#"
[kinematics]
mode = "direct"
fixed = { light_phi = 180.0 }
[devices.lamp]
kind = "grbl"
port = "lamp"
[devices.stage]
kind = "smc100"
port = "stage"
[devices.spectro]
kind = "pr"
port = "spectro"
[axes.light_theta]
device = "lamp"
axis = "X"
[axes.view_theta]
device = "stage"
address = 1
[axes.view_phi]
device = "grbl2"
axis = "Y"
[devices.grbl2]
kind = "grbl"
port = "grbl2"
[faults]
speed = 1000
"#;

    fn config() -> RigConfig {
        RigConfig::parse(RIG, Path::new("rig.toml")).unwrap()
    }

    fn world() -> World {
        let config = config();
        World {
            axes: config.axes.keys().map(|r| (r.clone(), Axis::new())).collect(),
            rng: rand::rngs::StdRng::seed_from_u64(1),
            config,
            moves: 0,
            homed_at: 0,
            last_command: Instant::now(),
        }
    }

    /// Every simulated device, fed lines of random bytes and the ones a user once found (targets
    /// that are no numbers or far out, a word led by a non-ASCII letter), answers without a panic.
    #[test]
    fn no_input_makes_a_simulated_device_panic() {
        let mut w = world();
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let mut lines: Vec<String> = [
            "$H",
            "1OR",
            "PHOTO",
            "1PAnan",
            "1PAinf",
            "1PA-inf",
            "1PA1e308",
            "1PA-1e308",
            "1PA1e-320",
            "1PA",
            "G90 G0 \u{e9}X10",
            "G90 G0 X\u{e9}",
            "G90 G0 Xnan",
            "G90 G0 Xinf",
            "G90 G0 X1e308",
            "G90 G0 X",
            "G90 G0 X10 Y",
            "255PA10",
            "999PA10",
            "1PA\u{1F600}",
            "M5",
            "D120",
            "\u{0}\u{ff}",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        lines.push(format!("G90 G0 X{}", "9".repeat(400)));
        lines.push(format!("1PA{}", "9".repeat(400)));
        for _ in 0..3000 {
            let n = rng.random_range(0..24);
            let bytes: Vec<u8> = (0..n)
                .map(|_| match rng.random_range(0..4) {
                    0 => rng.random::<u8>(),
                    _ => b"0123456789.-+eE GXYPATSOR?HM$naif"[rng.random_range(0..33)],
                })
                .collect();
            lines.push(String::from_utf8_lossy(&bytes).to_string());
        }
        let mut pr = pr::Pr670::default();
        let mut chain = smc100::Chain::new("stage");
        let mut grbl = grbl::Controller::new("lamp");
        for line in &lines {
            for p in [&mut pr as &mut dyn Protocol, &mut chain, &mut grbl] {
                p.line(line, &mut w);
                for &b in line.as_bytes() {
                    if p.is_realtime(b) {
                        p.realtime(b, &mut w);
                    }
                }
            }
            for axis in w.axes.values() {
                assert!(axis.to.is_finite() && axis.to.abs() <= 360.0, "`{line}` sent an axis to {}", axis.to);
            }
        }
    }

    /// A G0 line with a bad word partway through is refused whole: no axis moves.
    #[test]
    fn a_g0_line_with_a_bad_word_moves_nothing() {
        let mut w = world();
        let mut grbl = grbl::Controller::new("lamp");
        assert_eq!(grbl.line("$H", &mut w).1.as_deref(), Some("ok\r\n"));
        for (line, code) in
            [("G90 G0 X10 Ynope", "error:2"), ("G90 G0 X10 \u{e9}5", "error:1"), ("G90 G0 X10 Y1e308", "error:2")]
        {
            assert_eq!(grbl.line(line, &mut w).1.as_deref(), Some(format!("{code}\r\n").as_str()), "{line}");
            assert_eq!(w.axes["light_theta"].to, 0.0, "`{line}` moved X");
        }
        assert_eq!(grbl.line(&format!("G90 G0 X10 Y{}", "9".repeat(5)), &mut w).1.as_deref(), Some("error:33\r\n"));
        assert_eq!(w.axes["light_theta"].to, 0.0);
        assert_eq!(grbl.line("G90 G0 X10 Y5", &mut w).1.as_deref(), Some("ok\r\n"));
        assert_eq!(w.axes["light_theta"].to, 10.0);
    }

    /// Over real pseudo-terminals: targets that are no positions are refused by the simulated
    /// devices with their error codes, and every device goes on answering.
    #[tokio::test]
    async fn simulated_devices_refuse_nonsense_targets_and_keep_answering() {
        let dir = tempfile::tempdir().unwrap();
        let sim = Simulator::start(config(), dir.path()).unwrap();
        let port = |name: &str| {
            LinePort::new(PortSettings {
                device: name.into(),
                path: sim.links[name].display().to_string(),
                baud: 9600,
                xon_xoff: false,
                timeout: Duration::from_secs(2),
            })
        };
        let mut stage = port("stage");
        stage.write(b"1OR\r\n").await.unwrap();
        for (target, code) in [("nan", "C"), ("inf", "C"), ("-inf", "C"), ("1e308", "G"), ("", "C")] {
            stage.write(format!("1PA{target}\r\n").as_bytes()).await.unwrap();
            assert_eq!(stage.exchange("1TE", "\r\n").await.unwrap(), format!("1TE{code}"), "1PA{target}");
        }
        assert_eq!(stage.exchange("1TP?", "\r\n").await.unwrap(), "1TP0.00000");
        let mut lamp = port("lamp");
        assert_eq!(lamp.exchange("$H", "\n").await.unwrap(), "ok");
        for (line, code) in
            [("G90 G0 \u{e9}10", "error:1"), ("G90 G0 X10 Ynan", "error:2"), ("G90 G0 X10 Y1e308", "error:2")]
        {
            assert_eq!(lamp.exchange(line, "\n").await.unwrap(), code, "{line}");
        }
        lamp.write(b"?").await.unwrap();
        assert_eq!(
            lamp.read_line("?", Duration::from_secs(2)).await.unwrap(),
            "<Idle|MPos:0.000,0.000,0.000,0.000|FS:0,0>"
        );
        let mut spectro = port("spectro");
        assert_eq!(spectro.exchange("PHOTO", "\r").await.unwrap(), "REMOTE MODE");
        assert_eq!(spectro.exchange("D111", "\r").await.unwrap(), "00000,PR-670");
    }
}
