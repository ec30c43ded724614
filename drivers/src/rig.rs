//! `rig.toml`: the rig's devices (ports, baud rates, timeouts), which axis moves what (SMC100
//! address or GRBL letter, soft limits, offset, settle time, homing), the kinematics, and for the
//! simulators the sample and the faults to inject. `Rig` opens the devices and sets directions.
//!
//! ```toml
//! [kinematics]
//! mode = "four-axis"                 # or "direct": one axis per angle
//! min_arm_separation = 6.0           # degrees
//!
//! [devices.stage]
//! kind = "smc100"                    # smc100 | grbl | pr | folder-camera | gphoto2
//! port = "/dev/ttyUSB0"
//! baud = 57600
//!
//! [devices.spectro]
//! kind = "pr"
//! port = "/dev/ttyUSB1"
//! baud = 9600
//!
//! [axes.light_arm]                   # four-axis: sample_azimuth, sample_tilt, light_arm, detector_arm
//! device = "stage"                   # direct: light_theta, light_phi, view_theta, view_phi
//! address = 1                        # SMC100 address, or `axis = "X"` on a GRBL controller
//! min = -170.0
//! max = 170.0
//! ```

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use glam::DVec3;
use serde::{Deserialize, Serialize};
use tson_engine::geometry::{polar_angle, Angles};

use crate::camera::{FolderCamera, Gphoto2Camera};
use crate::error::{DriverError, Result};
use crate::grbl::Grbl;
use crate::kinematics::{FourAxis, Unreachable};
use crate::port::{LinePort, PortSettings};
use crate::pr::{PhotoResearch, Spectrum};
use crate::smc100::Smc100Chain;

#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    FourAxis,
    Direct,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Kinematics {
    pub mode: Mode,
    #[serde(default = "default_separation")]
    pub min_arm_separation: f64,
    /// Direct mode: the angles without an axis, degrees.
    #[serde(default)]
    pub fixed: BTreeMap<String, f64>,
}

fn default_separation() -> f64 {
    5.0
}

#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum DeviceKind {
    Smc100,
    Grbl,
    Pr,
    FolderCamera,
    Gphoto2,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DeviceConfig {
    pub kind: DeviceKind,
    /// Serial port (smc100, grbl, pr) or watched folder (folder-camera).
    #[serde(default)]
    pub port: Option<String>,
    #[serde(default)]
    pub path: Option<String>,
    #[serde(default)]
    pub baud: Option<u32>,
    #[serde(default = "default_timeout")]
    pub timeout_ms: u64,
    #[serde(default = "default_move_timeout")]
    pub move_timeout_ms: u64,
    #[serde(default = "default_measure_timeout")]
    pub measure_timeout_ms: u64,
    /// Tries after a transient error (timeout, garbled reply, lost port), reconnecting between.
    #[serde(default = "default_retries")]
    pub retries: u32,
}

fn default_timeout() -> u64 {
    1000
}
fn default_move_timeout() -> u64 {
    120_000
}
fn default_measure_timeout() -> u64 {
    60_000
}
fn default_retries() -> u32 {
    3
}

impl DeviceKind {
    pub fn default_baud(self) -> u32 {
        match self {
            DeviceKind::Smc100 => 57600,
            DeviceKind::Grbl => 115_200,
            DeviceKind::Pr => 9600,
            _ => 0,
        }
    }
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AxisConfig {
    pub device: String,
    /// SMC100 address on the chain.
    #[serde(default)]
    pub address: Option<u8>,
    /// GRBL axis letter.
    #[serde(default)]
    pub axis: Option<char>,
    #[serde(default = "default_min")]
    pub min: f64,
    #[serde(default = "default_max")]
    pub max: f64,
    /// The axis reading at angle 0 (reading = angle + offset).
    #[serde(default)]
    pub offset: f64,
    #[serde(default)]
    pub settle_ms: u64,
    #[serde(default = "default_true")]
    pub home: bool,
}

fn default_min() -> f64 {
    -180.0
}
fn default_max() -> f64 {
    180.0
}
fn default_true() -> bool {
    true
}

/// The simulated sample of `tson sim-devices`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SimSample {
    #[serde(default = "default_sigma")]
    pub sigma: f64,
    #[serde(default = "default_k")]
    pub k: f64,
    #[serde(default = "default_albedo")]
    pub albedo: f64,
}

impl Default for SimSample {
    fn default() -> Self {
        SimSample { sigma: default_sigma(), k: default_k(), albedo: default_albedo() }
    }
}

fn default_sigma() -> f64 {
    0.3524
}
fn default_k() -> f64 {
    0.0268
}
fn default_albedo() -> f64 {
    0.4
}

/// Faults the simulators inject (probabilities per reply, or device behaviour).
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Faults {
    #[serde(default)]
    pub drop: f64,
    #[serde(default)]
    pub garble: f64,
    /// The radiometer's error code on this share of measurements (1: weak light, 2: overload).
    #[serde(default)]
    pub device_error: f64,
    #[serde(default = "default_error_code")]
    pub error_code: i32,
    /// A device disappears (its port closes) after this many replies, and comes back.
    #[serde(default)]
    pub vanish_after: Option<u64>,
    /// SMC100 axes start not referenced and lose their reference after this many moves.
    #[serde(default)]
    pub unreference_after: Option<u64>,
    /// Simulated time runs this much faster than real time (1: real timing).
    #[serde(default = "default_speed")]
    pub speed: f64,
    #[serde(default)]
    pub seed: u64,
}

impl Default for Faults {
    fn default() -> Self {
        Faults {
            drop: 0.0,
            garble: 0.0,
            device_error: 0.0,
            error_code: 1,
            vanish_after: None,
            unreference_after: None,
            speed: 1.0,
            seed: 0,
        }
    }
}

fn default_error_code() -> i32 {
    1
}
fn default_speed() -> f64 {
    1.0
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RigConfig {
    #[serde(default)]
    pub name: Option<String>,
    pub kinematics: Kinematics,
    pub devices: BTreeMap<String, DeviceConfig>,
    pub axes: BTreeMap<String, AxisConfig>,
    #[serde(default)]
    pub sample: SimSample,
    #[serde(default)]
    pub faults: Faults,
}

pub const FOUR_AXIS_ROLES: [&str; 4] = ["sample_azimuth", "sample_tilt", "light_arm", "detector_arm"];
pub const DIRECT_ROLES: [&str; 4] = ["light_theta", "light_phi", "view_theta", "view_phi"];

fn config_error(path: &Path, what: impl std::fmt::Display) -> DriverError {
    DriverError::Config(format!("{}: {what}", path.display()))
}

impl RigConfig {
    pub fn read(path: &Path) -> Result<RigConfig> {
        let text = std::fs::read_to_string(path).map_err(|e| config_error(path, format!("cannot read it: {e}")))?;
        let rig: RigConfig = toml::from_str(&text).map_err(|e| config_error(path, e.to_string().trim()))?;
        rig.check(path)?;
        Ok(rig)
    }

    fn check(&self, path: &Path) -> Result<()> {
        let roles: &[&str] = match self.kinematics.mode {
            Mode::FourAxis => &FOUR_AXIS_ROLES,
            Mode::Direct => &DIRECT_ROLES,
        };
        for (name, axis) in &self.axes {
            if !roles.contains(&name.as_str()) {
                return Err(config_error(
                    path,
                    format!(
                        "[axes.{name}]: not an axis of {:?} kinematics (one of {})",
                        self.kinematics.mode,
                        roles.join(", ")
                    ),
                ));
            }
            let Some(device) = self.devices.get(&axis.device) else {
                return Err(config_error(
                    path,
                    format!("[axes.{name}] device = \"{}\": no [devices.{}]", axis.device, axis.device),
                ));
            };
            match device.kind {
                DeviceKind::Smc100 if axis.address.is_none() => {
                    return Err(config_error(path, format!("[axes.{name}]: an SMC100 axis needs `address`")))
                }
                DeviceKind::Grbl if !axis.axis.is_some_and(|c| "XYZABC".contains(c)) => {
                    return Err(config_error(
                        path,
                        format!("[axes.{name}]: a GRBL axis needs `axis` = one of X Y Z A B C"),
                    ))
                }
                DeviceKind::Smc100 | DeviceKind::Grbl => {}
                _ => {
                    return Err(config_error(
                        path,
                        format!("[axes.{name}]: device `{}` does not move axes", axis.device),
                    ))
                }
            }
            if !(axis.min < axis.max) {
                return Err(config_error(
                    path,
                    format!("[axes.{name}]: min {} must be below max {}", axis.min, axis.max),
                ));
            }
        }
        if self.kinematics.mode == Mode::FourAxis {
            for role in FOUR_AXIS_ROLES {
                if !self.axes.contains_key(role) {
                    return Err(config_error(path, format!("[axes.{role}]: the four-axis rig needs it")));
                }
            }
        } else {
            for role in DIRECT_ROLES {
                if !self.axes.contains_key(role) && !self.kinematics.fixed.contains_key(role) {
                    return Err(config_error(
                        path,
                        format!("[axes.{role}] or kinematics.fixed.{role}: the direct rig needs one"),
                    ));
                }
            }
        }
        for (name, d) in &self.devices {
            let needs_port = matches!(d.kind, DeviceKind::Smc100 | DeviceKind::Grbl | DeviceKind::Pr);
            if needs_port && d.port.is_none() {
                return Err(config_error(path, format!("[devices.{name}]: `port` is missing")));
            }
            if d.kind == DeviceKind::FolderCamera && d.path.is_none() {
                return Err(config_error(path, format!("[devices.{name}]: a folder camera needs `path`")));
            }
        }
        let f = &self.faults;
        for (field, p) in [("drop", f.drop), ("garble", f.garble), ("device_error", f.device_error)] {
            if !(0.0..=1.0).contains(&p) {
                return Err(config_error(path, format!("faults.{field} = {p} is not a probability")));
            }
        }
        if !(f.speed > 0.0) {
            return Err(config_error(path, format!("faults.speed = {} must be positive", f.speed)));
        }
        Ok(())
    }

    pub fn radiometer(&self) -> Option<&str> {
        self.devices.iter().find(|(_, d)| d.kind == DeviceKind::Pr).map(|(n, _)| n.as_str())
    }

    pub fn camera(&self) -> Option<&str> {
        self.devices
            .iter()
            .find(|(_, d)| matches!(d.kind, DeviceKind::FolderCamera | DeviceKind::Gphoto2))
            .map(|(n, _)| n.as_str())
    }

    /// Axis readings (role → degrees, offsets applied) that set (l, v), within every soft limit.
    pub fn targets(&self, l: DVec3, v: DVec3) -> std::result::Result<BTreeMap<String, f64>, String> {
        let within = |targets: &BTreeMap<String, f64>| -> std::result::Result<(), String> {
            for (role, value) in targets {
                if let Some(a) = self.axes.get(role) {
                    if !(a.min..=a.max).contains(value) {
                        return Err(format!(
                            "{role} would be at {value:.2}°, outside its limits [{}, {}]",
                            a.min, a.max
                        ));
                    }
                }
            }
            Ok(())
        };
        let reading = |role: &str, angle: f64| angle + self.axes.get(role).map_or(0.0, |a| a.offset);
        match self.kinematics.mode {
            Mode::FourAxis => {
                let a = FourAxis::inverse(l, v, self.kinematics.min_arm_separation)
                    .map_err(|e: Unreachable| e.to_string())?;
                // The other solution: the arms' plane seen from below.
                let wrap = |x: f64| if x > 180.0 { x - 360.0 } else { x };
                let b = FourAxis {
                    sample_azimuth: wrap(a.sample_azimuth + 180.0),
                    sample_tilt: -a.sample_tilt,
                    light_arm: -a.light_arm,
                    detector_arm: -a.detector_arm,
                };
                let mut last = String::new();
                for s in [a, b] {
                    let t: BTreeMap<String, f64> = [
                        ("sample_azimuth", s.sample_azimuth),
                        ("sample_tilt", s.sample_tilt),
                        ("light_arm", s.light_arm),
                        ("detector_arm", s.detector_arm),
                    ]
                    .iter()
                    .map(|&(r, x)| (r.to_string(), reading(r, x)))
                    .collect();
                    match within(&t) {
                        Ok(()) => return Ok(t),
                        Err(e) => last = e,
                    }
                }
                Err(last)
            }
            Mode::Direct => {
                let (tl, pl, tv, pv) = (
                    polar_angle(l).to_degrees(),
                    l.y.atan2(l.x).to_degrees(),
                    polar_angle(v).to_degrees(),
                    v.y.atan2(v.x).to_degrees(),
                );
                let mut t = BTreeMap::new();
                for (role, value) in [("light_theta", tl), ("light_phi", pl), ("view_theta", tv), ("view_phi", pv)] {
                    match self.kinematics.fixed.get(role) {
                        Some(&fixed) => {
                            let azimuth = role.ends_with("phi");
                            let theta_zero = (role == "light_phi" && tl < 1e-9) || (role == "view_phi" && tv < 1e-9);
                            let diff = if azimuth {
                                ((value - fixed).rem_euclid(360.0)).min((fixed - value).rem_euclid(360.0))
                            } else {
                                (value - fixed).abs()
                            };
                            if diff > 1e-6 && !theta_zero {
                                return Err(format!("{role} is fixed at {fixed}°; this capture needs {value:.2}°"));
                            }
                        }
                        None => {
                            t.insert(role.to_string(), reading(role, value));
                        }
                    }
                }
                within(&t)?;
                Ok(t)
            }
        }
    }

    /// The (light, view) pair that axis readings set.
    pub fn forward(&self, readings: &BTreeMap<String, f64>) -> (DVec3, DVec3) {
        let angle = |role: &str| {
            readings
                .get(role)
                .map(|r| r - self.axes.get(role).map_or(0.0, |a| a.offset))
                .or_else(|| self.kinematics.fixed.get(role).copied())
                .unwrap_or(0.0)
        };
        match self.kinematics.mode {
            Mode::FourAxis => FourAxis {
                sample_azimuth: angle("sample_azimuth"),
                sample_tilt: angle("sample_tilt"),
                light_arm: angle("light_arm"),
                detector_arm: angle("detector_arm"),
            }
            .forward(),
            Mode::Direct => (
                Angles { theta: angle("light_theta"), phi: angle("light_phi") }.direction(),
                Angles { theta: angle("view_theta"), phi: angle("view_phi") }.direction(),
            ),
        }
    }
}

/// Degrees of a direction, as people write them.
pub fn to_angles(w: DVec3) -> Angles {
    let theta = polar_angle(w).to_degrees();
    let phi = if theta < 1e-9 { 0.0 } else { w.y.atan2(w.x).to_degrees() };
    Angles { theta, phi }
}

enum Mover {
    Smc100(Smc100Chain),
    Grbl(Grbl),
}

/// The opened rig: its positioning devices and its radiometer.
pub struct Rig {
    pub config: RigConfig,
    movers: BTreeMap<String, Mover>,
    pub radiometer: Option<PhotoResearch>,
    pub camera: Option<RigCamera>,
}

/// The rig's camera.
pub enum RigCamera {
    Folder(FolderCamera),
    Gphoto2(Gphoto2Camera),
}

impl RigCamera {
    /// What the folder holds before a capture (a gphoto2 camera needs nothing).
    pub fn snapshot(&self) -> Vec<std::path::PathBuf> {
        match self {
            RigCamera::Folder(f) => f.snapshot(),
            RigCamera::Gphoto2(_) => Vec::new(),
        }
    }

    /// The capture's image into `target`.
    pub async fn take(&self, before: &[std::path::PathBuf], target: &Path) -> Result<()> {
        match self {
            RigCamera::Folder(f) => f.take(before, target).await,
            RigCamera::Gphoto2(g) => g.take(target).await,
        }
    }
}

/// Where the axes went and what direction pair that is.
#[derive(Clone, Debug, Serialize)]
pub struct Reached {
    pub axes: BTreeMap<String, f64>,
    pub light: Angles,
    pub view: Angles,
}

fn settings(name: &str, d: &DeviceConfig) -> PortSettings {
    PortSettings {
        device: name.to_string(),
        path: d.port.clone().unwrap_or_default(),
        baud: d.baud.unwrap_or(d.kind.default_baud()),
        xon_xoff: d.kind == DeviceKind::Smc100,
        timeout: Duration::from_millis(d.timeout_ms),
    }
}

impl Rig {
    pub fn open(config: RigConfig) -> Rig {
        let mut movers = BTreeMap::new();
        let mut radiometer = None;
        let mut camera = None;
        for (name, d) in &config.devices {
            match d.kind {
                DeviceKind::Smc100 => {
                    movers.insert(name.clone(), Mover::Smc100(Smc100Chain::new(LinePort::new(settings(name, d)))));
                }
                DeviceKind::Grbl => {
                    movers.insert(name.clone(), Mover::Grbl(Grbl::new(LinePort::new(settings(name, d)))));
                }
                DeviceKind::Pr if radiometer.is_none() => {
                    radiometer = Some(PhotoResearch::new(
                        LinePort::new(settings(name, d)),
                        Duration::from_millis(d.measure_timeout_ms),
                    ));
                }
                DeviceKind::FolderCamera if camera.is_none() => {
                    camera = Some(RigCamera::Folder(FolderCamera {
                        device: name.clone(),
                        folder: d.path.clone().unwrap_or_default().into(),
                        settle: Duration::from_millis(d.timeout_ms.min(500)),
                        timeout: Duration::from_millis(d.measure_timeout_ms),
                    }));
                }
                DeviceKind::Gphoto2 if camera.is_none() => {
                    camera = Some(RigCamera::Gphoto2(Gphoto2Camera {
                        device: name.clone(),
                        timeout: Duration::from_millis(d.measure_timeout_ms),
                    }));
                }
                _ => {}
            }
        }
        Rig { config, movers, radiometer, camera }
    }

    fn device(&self, name: &str) -> &DeviceConfig {
        &self.config.devices[name]
    }

    fn reset(&mut self, device: &str) {
        match self.movers.get_mut(device) {
            Some(Mover::Smc100(s)) => s.port.disconnect(),
            Some(Mover::Grbl(g)) => g.port.disconnect(),
            None => {}
        }
    }

    /// Runs `f` on a device with its retries: a transient error reconnects and tries again.
    async fn with_retries<T>(&mut self, device: &str, mut f: impl AsyncFnMut(&mut Mover) -> Result<T>) -> Result<T> {
        let retries = self.device(device).retries;
        let mut attempt = 0;
        loop {
            let mover = self.movers.get_mut(device).expect("a configured mover");
            match f(mover).await {
                Err(e) if e.is_transient() && attempt < retries => {
                    attempt += 1;
                    self.reset(device);
                    tokio::time::sleep(Duration::from_millis(100 * u64::from(attempt))).await;
                }
                other => return other,
            }
        }
    }

    /// Homes every axis marked `home`, each device in turn.
    pub async fn home(&mut self) -> Result<()> {
        let axes: Vec<(String, AxisConfig)> =
            self.config.axes.iter().filter(|(_, a)| a.home).map(|(n, a)| (n.clone(), a.clone())).collect();
        let mut grbl_homed = Vec::new();
        for (_, axis) in axes {
            let timeout = Duration::from_millis(self.device(&axis.device).move_timeout_ms);
            if let Some(address) = axis.address {
                self.with_retries(&axis.device, async |m| match m {
                    Mover::Smc100(s) => s.home(address, timeout).await,
                    Mover::Grbl(_) => unreachable!(),
                })
                .await?;
            } else if !grbl_homed.contains(&axis.device) {
                self.with_retries(&axis.device, async |m| match m {
                    Mover::Grbl(g) => g.home(timeout).await,
                    Mover::Smc100(_) => unreachable!(),
                })
                .await?;
                grbl_homed.push(axis.device.clone());
            }
        }
        Ok(())
    }

    /// Moves every axis to its target (checked by `RigConfig::targets`), waits for the settle
    /// times, and reads back where the axes are.
    pub async fn set(&mut self, targets: &BTreeMap<String, f64>) -> Result<Reached> {
        let mut reached = BTreeMap::new();
        let mut settle = 0;
        let mut by_device: BTreeMap<String, Vec<(String, AxisConfig, f64)>> = BTreeMap::new();
        for (role, &value) in targets {
            let axis = self.config.axes[role].clone();
            settle = settle.max(axis.settle_ms);
            by_device.entry(axis.device.clone()).or_default().push((role.clone(), axis, value));
        }
        for (device, moves) in by_device {
            let timeout = Duration::from_millis(self.device(&device).move_timeout_ms);
            let positions = self
                .with_retries(&device, async |m| match m {
                    Mover::Smc100(s) => {
                        let mut out = Vec::new();
                        for (_, axis, value) in &moves {
                            let address = axis.address.expect("checked");
                            let at = match s.move_to(address, *value, timeout).await {
                                // An axis that lost its reference is homed again, then moved.
                                Err(DriverError::State { message, .. }) if message.contains("not referenced") => {
                                    s.home(address, timeout).await?;
                                    s.move_to(address, *value, timeout).await?
                                }
                                other => other?,
                            };
                            out.push(at);
                        }
                        Ok(out)
                    }
                    Mover::Grbl(g) => {
                        let words: Vec<(char, f64)> =
                            moves.iter().map(|(_, a, v)| (a.axis.expect("checked"), *v)).collect();
                        let mpos = g.move_to(&words, timeout).await?;
                        Ok(moves
                            .iter()
                            .map(|(_, a, _)| {
                                mpos.get("XYZABC".find(a.axis.expect("checked")).expect("letter"))
                                    .copied()
                                    .unwrap_or(f64::NAN)
                            })
                            .collect())
                    }
                })
                .await?;
            for ((role, _, _), at) in moves.iter().zip(positions) {
                reached.insert(role.clone(), at);
            }
        }
        if settle > 0 {
            tokio::time::sleep(Duration::from_millis(settle)).await;
        }
        let (l, v) = self.config.forward(&reached);
        Ok(Reached { axes: reached, light: to_angles(l), view: to_angles(v) })
    }

    /// Measures a spectrum with the radiometer's retries.
    pub async fn measure(&mut self) -> Result<Spectrum> {
        let name = self
            .config
            .radiometer()
            .ok_or_else(|| DriverError::Config("the rig has no radiometer (a device of kind \"pr\")".into()))?
            .to_string();
        let retries = self.device(&name).retries;
        let pr = self.radiometer.as_mut().expect("opened with the rig");
        let mut attempt = 0;
        loop {
            match pr.measure_spectrum().await {
                Err(e) if e.is_transient() && attempt < retries => {
                    attempt += 1;
                    pr.reset_connection();
                    tokio::time::sleep(Duration::from_millis(100 * u64::from(attempt))).await;
                }
                other => return other,
            }
        }
    }

    /// Stops every axis now (best effort: each device is told even if another fails).
    pub async fn stop(&mut self) {
        let axes: Vec<AxisConfig> = self.config.axes.values().cloned().collect();
        for (name, mover) in self.movers.iter_mut() {
            match mover {
                Mover::Smc100(s) => {
                    for a in axes.iter().filter(|a| &a.device == name) {
                        let _ = s.stop(a.address.unwrap_or(1)).await;
                    }
                }
                Mover::Grbl(g) => {
                    let _ = g.stop().await;
                }
            }
        }
    }
}
