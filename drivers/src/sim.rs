//! Simulators of the rig's devices on pseudo-terminals, byte for byte in each device's protocol,
//! with realistic timing (a spectroradiometer measurement takes seconds, an SMC100 reports its
//! moving state until the move is done; `faults.speed` runs time faster for tests), answering with
//! readings of a simulated TSON sample at the geometry the simulated axes are at.
//!
//! Each device's port is a symbolic link to its pseudo-terminal (`DIR/NAME`), so that a device that
//! "disappears" (`faults.vanish_after`: its terminal closes) comes back at the same path, as a USB
//! adapter does under a udev rule. Faults: dropped and garbled replies, radiometer error codes,
//! axes that lose their reference.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use rand::{Rng, SeedableRng};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::time::Instant;
use tokio_serial::{SerialPort, SerialStream};
use tson_engine::model::{self, EvalOptions, Model};

use crate::error::{DriverError, Result};
use crate::rig::{DeviceKind, RigConfig};

/// The lamp's relative spectral power: a blackbody at 2856 K (CIE illuminant A), 1 at 560 nm.
fn illuminant_a(nm: f64) -> f64 {
    let planck = |l: f64| 1.0 / (l.powi(5) * ((1.4388e7 / (l * 2856.0)).exp() - 1.0));
    planck(nm) / planck(560.0)
}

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

fn new_pty(link: &Path) -> Result<(SerialStream, SerialStream)> {
    let (master, slave) = SerialStream::pair().map_err(|e| DriverError::File {
        path: link.display().to_string(),
        why: format!("cannot open a pseudo-terminal: {e}"),
    })?;
    let name = slave.name().ok_or_else(|| DriverError::File {
        path: link.display().to_string(),
        why: "the pseudo-terminal has no name".into(),
    })?;
    let _ = std::fs::remove_file(link);
    std::os::unix::fs::symlink(&name, link)
        .map_err(|e| DriverError::File { path: link.display().to_string(), why: e.to_string() })?;
    Ok((master, slave))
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
            if d.kind == DeviceKind::FolderCamera {
                let folder = PathBuf::from(d.path.clone().unwrap_or_default());
                std::fs::create_dir_all(&folder)
                    .map_err(|e| DriverError::File { path: folder.display().to_string(), why: e.to_string() })?;
                tasks.push(tokio::spawn(tethered_camera(world.clone(), folder)));
                continue;
            }
            if !matches!(d.kind, DeviceKind::Smc100 | DeviceKind::Grbl | DeviceKind::Pr) {
                continue;
            }
            let link = dir.join(name);
            let first = new_pty(&link)?;
            links.insert(name.clone(), link.clone());
            let (world, name, kind) = (world.clone(), name.clone(), d.kind);
            tasks.push(tokio::spawn(async move {
                let mut pty = Some(first);
                let mut replies = 0u64;
                loop {
                    let (master, slave) = match pty.take() {
                        Some(p) => p,
                        None => match new_pty(&link) {
                            Ok(p) => p,
                            Err(_) => return,
                        },
                    };
                    let vanish = world.lock().expect("world").config.faults.vanish_after;
                    serve(master, kind, &name, &world, &mut replies, vanish).await;
                    drop(slave);
                    // Gone for a moment, then back at the same path.
                    tokio::time::sleep(Duration::from_millis(300)).await;
                }
            }));
        }
        Ok(Simulator { links, tasks })
    }
}

/// Serves one device until it "vanishes" (after `vanish` replies in all) or its terminal fails.
async fn serve(
    mut master: SerialStream,
    kind: DeviceKind,
    name: &str,
    world: &Arc<Mutex<World>>,
    replies: &mut u64,
    vanish: Option<u64>,
) {
    let mut buffer: Vec<u8> = Vec::new();
    let mut chunk = [0u8; 256];
    let mut remote = false;
    loop {
        let n = match master.read(&mut chunk).await {
            Ok(0) | Err(_) => {
                // No reader on the other side (EIO): wait for one.
                tokio::time::sleep(Duration::from_millis(20)).await;
                continue;
            }
            Ok(n) => n,
        };
        for &b in &chunk[..n] {
            // GRBL's real-time commands act at once, without a line end.
            if kind == DeviceKind::Grbl && matches!(b, b'?' | b'!' | 0x18 | 0x85) {
                let reply = grbl_realtime(b, name, world);
                let out = reply.and_then(|r| deliver(&mut world.lock().expect("world"), r));
                if let Some(r) = out {
                    let _ = master.write_all(r.as_bytes()).await;
                    *replies += 1;
                }
                continue;
            }
            if b == b'\r' || b == b'\n' {
                let line = String::from_utf8_lossy(&buffer).trim().to_string();
                buffer.clear();
                if line.is_empty() {
                    continue;
                }
                if kind != DeviceKind::Pr {
                    world.lock().expect("world").last_command = Instant::now();
                }
                let (delay, reply) = match kind {
                    DeviceKind::Pr => pr_reply(&line, &mut remote, world),
                    DeviceKind::Smc100 => (Duration::ZERO, smc100_reply(&line, name, world)),
                    DeviceKind::Grbl => grbl_line(&line, name, world),
                    _ => (Duration::ZERO, None),
                };
                if !delay.is_zero() {
                    tokio::time::sleep(delay).await;
                }
                let out = reply.and_then(|r| deliver(&mut world.lock().expect("world"), r));
                if let Some(r) = out {
                    let _ = master.write_all(r.as_bytes()).await;
                    let _ = master.flush().await;
                    *replies += 1;
                }
                if vanish.is_some_and(|v| v > 0 && *replies >= v) {
                    *replies = 0;
                    return;
                }
            } else {
                buffer.push(b);
            }
        }
    }
}

/// Side of the simulated camera's images, pixels.
pub const CAMERA_SIZE: u32 = 24;

/// Tethered-capture software with a camera over the sample: once the axes have been still, and the
/// positioners unaddressed, for 150 ms after a positioning move (not after homing), it shoots and writes `IMG_NNNN.png` into `folder` (16-bit linear RGB, the
/// sample's radiance × 0.25 with a ±10 % albedo grain), in two pieces as a real transfer does.
async fn tethered_camera(world: Arc<Mutex<World>>, folder: PathBuf) {
    let mut shot = 0u64;
    let mut count = 0u32;
    loop {
        tokio::time::sleep(Duration::from_millis(20)).await;
        let (moves, homed_at, still_since) = {
            let w = world.lock().expect("world");
            let now = Instant::now();
            let last_end = w
                .axes
                .values()
                .map(|a| a.end.max(a.homing_until.unwrap_or(a.end)))
                .max()
                .unwrap_or(now)
                .max(w.last_command);
            (
                w.moves,
                w.homed_at,
                if w.axes.values().any(|a| a.moving(now) || a.homing_until.is_some_and(|u| now < u)) {
                    None
                } else {
                    Some(last_end)
                },
            )
        };
        if homed_at == moves {
            shot = moves;
        }
        let Some(still) = still_since else { continue };
        if moves == shot || Instant::now() < still + Duration::from_millis(150) {
            continue;
        }
        shot = moves;
        let (radiance, albedo) = {
            let w = world.lock().expect("world");
            (w.radiance() / w.config.sample.albedo.max(1e-12), w.config.sample.albedo)
        };
        let n = CAMERA_SIZE;
        let pixels: Vec<u16> = (0..n * n)
            .flat_map(|p| {
                let grain = 1.0 + 0.1 * (((p * 2_654_435_761) % 1000) as f64 / 500.0 - 1.0);
                let v = (radiance * albedo * grain * 0.25).clamp(1.0 / 65535.0, 1.0);
                let q = (v * 65535.0).round() as u16;
                [q, q, q]
            })
            .collect();
        let mut png = Vec::new();
        let image = image::ImageBuffer::<image::Rgb<u16>, _>::from_raw(n, n, pixels).expect("size");
        if image::DynamicImage::ImageRgb16(image)
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .is_err()
        {
            continue;
        }
        count += 1;
        let path = folder.join(format!("IMG_{count:04}.png"));
        let half = png.len() / 2;
        let _ = std::fs::write(&path, &png[..half]);
        tokio::time::sleep(Duration::from_millis(60)).await;
        use std::io::Write;
        if let Ok(mut f) = std::fs::OpenOptions::new().append(true).open(&path) {
            let _ = f.write_all(&png[half..]);
        }
    }
}

const PR_LAYOUT: (usize, f64, f64, f64) = (101, 380.0, 780.0, 4.0);

fn pr_reply(line: &str, remote: &mut bool, world: &Arc<Mutex<World>>) -> (Duration, Option<String>) {
    let mut w = world.lock().expect("world");
    let ok = |s: &str| Some(format!("00000,{s}\r\n"));
    if line == "PHOTO" {
        *remote = true;
        return (w.scale(0.05), Some(" REMOTE MODE\r\n".into()));
    }
    if !*remote {
        return (Duration::ZERO, None);
    }
    match line {
        "Q" => {
            *remote = false;
            (Duration::ZERO, None)
        }
        "D111" => (w.scale(0.02), ok("PR-670")),
        "D110" => (w.scale(0.02), ok("67081234")),
        "D120" => {
            let (n, a, b, s) = PR_LAYOUT;
            (w.scale(0.02), ok(&format!("{n},0.00,{a:.0},{b:.0},{s:.0}")))
        }
        "M1" | "M5" => {
            let f = w.config.faults.clone();
            let delay = w.scale(2.5);
            if w.rng.random::<f64>() < f.device_error {
                return (delay, Some(format!("{:05},0\r\n", f.error_code.abs())));
            }
            let l = w.radiance();
            let (n, a, _, s) = PR_LAYOUT;
            let spectrum: Vec<(f64, f64)> = (0..n)
                .map(|i| {
                    let nm = a + i as f64 * s;
                    (nm, 0.01 * l * illuminant_a(nm))
                })
                .collect();
            let integrated: f64 = spectrum.iter().map(|p| p.1 * s).sum();
            let photon: f64 = spectrum.iter().map(|p| p.1 * s * p.0 * 5.034e15).sum();
            let peak = spectrum.iter().max_by(|x, y| x.1.total_cmp(&y.1)).map_or(a, |p| p.0);
            if line == "M1" {
                return (delay, ok(&format!("0,{:.5e},0.4476,0.4074", 683.0 * integrated)));
            }
            let mut reply = format!("00000,0,{peak:.0},{integrated:.6e},{photon:.6e}\r\n");
            for (nm, v) in spectrum {
                reply += &format!("{nm:.0},{v:.6e}\r\n");
            }
            (delay, Some(reply))
        }
        _ => (Duration::ZERO, Some("-0010\r\n".into())),
    }
}

fn smc100_reply(line: &str, device: &str, world: &Arc<Mutex<World>>) -> Option<String> {
    let digits: String = line.chars().take_while(|c| c.is_ascii_digit()).collect();
    let address: u8 = digits.parse().ok()?;
    let rest = &line[digits.len()..];
    let (code, arg) = (rest.get(..2)?, &rest[2.min(rest.len())..]);
    let mut w = world.lock().expect("world");
    let role = w.role_of(device, Some(address), None)?;
    let speed = 20.0; // degrees per second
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
            match value.parse::<f64>() {
                Ok(target) if axis.referenced && !axis.moving(now) => {
                    let p = axis.position(now);
                    let duration = Duration::from_secs_f64((target - p).abs() / speed / w.config.faults.speed);
                    let axis = w.axes.get_mut(&role).expect("role");
                    axis.from = p;
                    axis.to = target;
                    axis.start = now;
                    axis.end = now + duration;
                    axis.moves += 1;
                    if unreference.is_some_and(|u| u > 0 && axis.moves % u == 0) {
                        // A power glitch after the move: the reference is lost.
                        axis.referenced = false;
                    }
                    w.moves += 1;
                }
                Ok(_) => error = 'H',
                Err(_) => error = 'C',
            }
            None
        }
        ("ST", "") => {
            let p = axis.position(now);
            axis.from = p;
            axis.to = p;
            axis.end = now;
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

fn grbl_realtime(b: u8, device: &str, world: &Arc<Mutex<World>>) -> Option<String> {
    let mut w = world.lock().expect("world");
    let now = Instant::now();
    w.last_command = now;
    let roles: Vec<(char, Option<String>)> = "XYZA".chars().map(|c| (c, w.role_of(device, None, Some(c)))).collect();
    match b {
        b'?' => {
            let alarm = roles.iter().filter_map(|(_, r)| r.as_ref()).any(|r| !w.axes[r].referenced);
            let moving = roles.iter().filter_map(|(_, r)| r.as_ref()).any(|r| w.axes[r].moving(now));
            let homing =
                roles.iter().filter_map(|(_, r)| r.as_ref()).any(|r| w.axes[r].homing_until.is_some_and(|u| now < u));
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
            for (_, r) in &roles {
                if let Some(a) = r.as_ref().and_then(|r| w.axes.get_mut(r)) {
                    let p = a.position(now);
                    a.from = p;
                    a.to = p;
                    a.end = now;
                }
            }
            (b == 0x18).then(|| "\r\nGrbl 1.1h ['$' for help]\r\n".to_string())
        }
        _ => None,
    }
}

fn grbl_line(line: &str, device: &str, world: &Arc<Mutex<World>>) -> (Duration, Option<String>) {
    let mut w = world.lock().expect("world");
    let now = Instant::now();
    let roles: Vec<(char, Option<String>)> = "XYZA".chars().map(|c| (c, w.role_of(device, None, Some(c)))).collect();
    if line == "$H" {
        let t = w.scale(2.0);
        for (_, r) in &roles {
            if let Some(a) = r.as_ref().and_then(|r| w.axes.get_mut(r)) {
                a.referenced = true;
                a.from = 0.0;
                a.to = 0.0;
                a.end = now;
            }
        }
        w.homed_at = w.moves;
        return (t, Some("ok\r\n".into()));
    }
    let alarm = roles.iter().filter_map(|(_, r)| r.as_ref()).any(|r| !w.axes[r].referenced);
    if let Some(words) = line.strip_prefix("G90 G0 ") {
        if alarm {
            return (Duration::ZERO, Some("error:9\r\n".into()));
        }
        let speed = 30.0 * w.config.faults.speed;
        for word in words.split_whitespace() {
            let (letter, value) = word.split_at(1);
            let (Some(c), Ok(target)) = (letter.chars().next(), value.parse::<f64>()) else {
                return (Duration::ZERO, Some("error:2\r\n".into()));
            };
            let Some(Some(role)) = roles.iter().find(|(l, _)| *l == c).map(|(_, r)| r.clone()) else { continue };
            let a = w.axes.get_mut(&role).expect("role");
            let p = a.position(now);
            a.from = p;
            a.to = target;
            a.start = now;
            a.end = now + Duration::from_secs_f64((target - p).abs() / speed);
            a.moves += 1;
            w.moves += 1;
        }
        return (Duration::ZERO, Some("ok\r\n".into()));
    }
    (Duration::ZERO, Some("error:20\r\n".into()))
}
