//! `rig.toml`, the file that says what a rig is: its devices (ports, baud rates, timeouts), which
//! axis moves what (SMC100 address or GRBL letter, soft limits, offset, settle time, homing), the
//! kinematics, and for the simulators the sample and the faults to inject. The serde types, their
//! defaults, and `RigConfig::read`, which refuses a file that names a missing device, lacks an axis
//! the kinematics needs, or holds a value out of range, naming the field.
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

use serde::{Deserialize, Serialize};

use crate::error::{DriverError, Result};
use crate::limits;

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
    /// A camera's exposure control: the command run before each capture (program and
    /// arguments), `{exposure}` in them replaced by the capture's exposure relative to the rig's
    /// base exposure 1 (the tethering software's or the camera's own command line).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exposure_command: Option<Vec<String>>,
    /// The shortest relative exposure the adaptive planner may give a capture that would
    /// saturate at the base exposure (needs `exposure_command`; 1/64 where it is left out).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_exposure: Option<f64>,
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
    /// The simulated camera's linear pixel value (full scale 1) per unit radiance at exposure 1.
    #[serde(default = "default_camera_gain")]
    pub camera_gain: f64,
}

impl Default for SimSample {
    fn default() -> Self {
        SimSample {
            sigma: default_sigma(),
            k: default_k(),
            albedo: default_albedo(),
            camera_gain: default_camera_gain(),
        }
    }
}

fn default_camera_gain() -> f64 {
    0.25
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
        RigConfig::parse(&text, path)
    }

    /// A rig file's text, checked as `read` checks it; errors name `path`.
    pub fn parse(text: &str, path: &Path) -> Result<RigConfig> {
        let rig: RigConfig = toml::from_str(text).map_err(|e| config_error(path, e.to_string().trim()))?;
        rig.check(path)?;
        Ok(rig)
    }

    fn check(&self, path: &Path) -> Result<()> {
        let bad = |field: String, why: String| config_error(path, format!("{field}: {why}"));
        let roles: &[&str] = match self.kinematics.mode {
            Mode::FourAxis => &FOUR_AXIS_ROLES,
            Mode::Direct => &DIRECT_ROLES,
        };
        let k = &self.kinematics;
        limits::separation(k.min_arm_separation).map_err(|why| bad("kinematics.min_arm_separation".into(), why))?;
        for (role, &value) in &k.fixed {
            if !DIRECT_ROLES.contains(&role.as_str()) {
                return Err(bad(
                    format!("kinematics.fixed.{role}"),
                    format!("not an angle of the direct kinematics (one of {})", DIRECT_ROLES.join(", ")),
                ));
            }
            let range = if role.ends_with("theta") { limits::polar(value) } else { limits::angle(value) };
            range.map_err(|why| bad(format!("kinematics.fixed.{role}"), why))?;
        }
        let mut taken: Vec<(&str, String)> = Vec::new();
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
            if let Some(address) = axis.address {
                limits::address(address).map_err(|why| bad(format!("[axes.{name}].address"), why))?;
            }
            let slot = match device.kind {
                DeviceKind::Smc100 => format!("address {}", axis.address.unwrap_or(0)),
                _ => format!("axis {}", axis.axis.unwrap_or('?')),
            };
            if let Some((other, _)) = taken.iter().find(|(o, s)| self.axes[*o].device == axis.device && *s == slot) {
                return Err(config_error(
                    path,
                    format!("[axes.{name}]: {slot} of device `{}` moves [axes.{other}] already", axis.device),
                ));
            }
            taken.push((name.as_str(), slot));
            for (field, value) in [("min", axis.min), ("max", axis.max), ("offset", axis.offset)] {
                limits::angle(value).map_err(|why| bad(format!("[axes.{name}].{field}"), why))?;
            }
            if axis.min.partial_cmp(&axis.max) != Some(std::cmp::Ordering::Less) {
                return Err(config_error(
                    path,
                    format!("[axes.{name}]: min {} must be below max {}", axis.min, axis.max),
                ));
            }
            limits::SETTLE_MS.check(axis.settle_ms).map_err(|why| bad(format!("[axes.{name}].settle_ms"), why))?;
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
        let cameras: Vec<&String> = self
            .devices
            .iter()
            .filter(|(_, d)| matches!(d.kind, DeviceKind::FolderCamera | DeviceKind::Gphoto2))
            .map(|(n, _)| n)
            .collect();
        if let [first, second, ..] = cameras[..] {
            return Err(config_error(
                path,
                format!("[devices.{second}]: a rig has one camera, and [devices.{first}] is one already"),
            ));
        }
        for (name, d) in &self.devices {
            let needs_port = matches!(d.kind, DeviceKind::Smc100 | DeviceKind::Grbl | DeviceKind::Pr);
            if needs_port && d.port.is_none() {
                return Err(config_error(path, format!("[devices.{name}]: `port` is missing")));
            }
            if d.kind == DeviceKind::FolderCamera && d.path.is_none() {
                return Err(config_error(path, format!("[devices.{name}]: a folder camera needs `path`")));
            }
            let camera = matches!(d.kind, DeviceKind::FolderCamera | DeviceKind::Gphoto2);
            if !camera && (d.exposure_command.is_some() || d.min_exposure.is_some()) {
                return Err(config_error(
                    path,
                    format!("[devices.{name}]: `exposure_command` and `min_exposure` are a camera's"),
                ));
            }
            if d.min_exposure.is_some() && d.exposure_command.is_none() {
                return Err(config_error(
                    path,
                    format!("[devices.{name}].min_exposure: needs `exposure_command`, which sets the exposure"),
                ));
            }
            let runnable = |c: &Vec<String>| {
                c.first().is_some_and(|p| !p.trim().is_empty()) && c.iter().skip(1).any(|a| a.contains("{exposure}"))
            };
            if let Some(c) = d.exposure_command.as_ref().filter(|c| !runnable(c)) {
                return Err(config_error(
                    path,
                    format!(
                        "[devices.{name}].exposure_command: a program and its arguments, one of them holding \
                         `{{exposure}}`, got {c:?}"
                    ),
                ));
            }
            if let Some(e) = d.min_exposure {
                limits::min_exposure(e).map_err(|why| bad(format!("[devices.{name}].min_exposure"), why))?;
            }
            if let Some(baud) = d.baud {
                limits::BAUD.check(u64::from(baud)).map_err(|why| bad(format!("[devices.{name}].baud"), why))?;
            }
            for (field, value, limit) in [
                ("timeout_ms", d.timeout_ms, limits::TIMEOUT_MS),
                ("move_timeout_ms", d.move_timeout_ms, limits::MOVE_TIMEOUT_MS),
                ("measure_timeout_ms", d.measure_timeout_ms, limits::MEASURE_TIMEOUT_MS),
                ("retries", u64::from(d.retries), limits::RETRIES),
            ] {
                limit.check(value).map_err(|why| bad(format!("[devices.{name}].{field}"), why))?;
            }
        }
        let s = &self.sample;
        limits::sigma(s.sigma).map_err(|why| bad("[sample].sigma".into(), why))?;
        limits::fraction(s.k).map_err(|why| bad("[sample].k".into(), why))?;
        limits::fraction(s.albedo).map_err(|why| bad("[sample].albedo".into(), why))?;
        limits::camera_gain(s.camera_gain).map_err(|why| bad("[sample].camera_gain".into(), why))?;
        let f = &self.faults;
        for (field, p) in [("drop", f.drop), ("garble", f.garble), ("device_error", f.device_error)] {
            limits::fraction(p).map_err(|why| bad(format!("[faults].{field}"), why))?;
        }
        limits::speed(f.speed).map_err(|why| bad("[faults].speed".into(), why))?;
        limits::error_code(f.error_code).map_err(|why| bad("[faults].error_code".into(), why))?;
        for (field, value) in [("vanish_after", f.vanish_after), ("unreference_after", f.unreference_after)] {
            if let Some(n) = value {
                limits::AFTER.check(n).map_err(|why| bad(format!("[faults].{field}"), why))?;
            }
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
}

#[cfg(test)]
mod tests {
    use super::*;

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
min = 0.0
max = 90.0
[axes.view_theta]
device = "stage"
address = 1
min = 0.0
max = 90.0
[axes.view_phi]
device = "stage"
address = 2
"#;

    /// The rig with `from` replaced by `to` (or `to` appended where `from` is empty): the error, if any.
    fn refused(from: &str, to: &str) -> Option<String> {
        let text = if from.is_empty() { format!("{RIG}\n{to}\n") } else { RIG.replacen(from, to, 1) };
        assert!(from.is_empty() || RIG.contains(from), "{from}");
        RigConfig::parse(&text, Path::new("bench/rig.toml")).err().map(|e| {
            assert!(e.is_input_error(), "{e}");
            e.to_string()
        })
    }

    #[test]
    fn the_example_rig_is_accepted() {
        assert_eq!(refused("", ""), None);
    }

    /// NaN, infinities, values out of range and durations or counts past their ceiling are refused,
    /// each naming the file and the field, and the ceiling where there is one.
    #[test]
    fn every_number_out_of_range_is_refused_naming_its_field() {
        let cases: &[(&str, &str, &[&str])] = &[
            ("light_phi = 180.0", "light_phi = nan", &["kinematics.fixed.light_phi", "NaN"]),
            ("light_phi = 180.0", "light_phi = inf", &["kinematics.fixed.light_phi", "inf"]),
            ("light_phi = 180.0", "light_phi = 1e308", &["kinematics.fixed.light_phi", "360"]),
            ("light_phi = 180.0", "light_theta = 95.0", &["kinematics.fixed.light_theta", "[0, 90]"]),
            ("light_phi = 180.0", "light_phi = 180.0, view_tilt = 3.0", &["kinematics.fixed.view_tilt"]),
            ("mode = \"direct\"", "mode = \"direct\"\nmin_arm_separation = -1.0", &["kinematics.min_arm_separation"]),
            (
                "min = 0.0\nmax = 90.0\n[axes.view_theta]",
                "min = nan\nmax = 90.0\n[axes.view_theta]",
                &["[axes.light_theta].min"],
            ),
            ("address = 2", "address = 2\nmax = inf", &["[axes.view_phi].max"]),
            ("address = 2", "address = 2\noffset = -1e300", &["[axes.view_phi].offset"]),
            ("address = 2", "address = 2\nsettle_ms = 9223372036854775807", &["[axes.view_phi].settle_ms", "600000"]),
            ("address = 2", "address = 0", &["[axes.view_phi].address", "[1, 31]"]),
            ("address = 2", "address = 1", &["[axes.view_phi]", "address 1", "[axes.view_theta]"]),
            ("port = \"lamp\"", "port = \"lamp\"\ntimeout_ms = 0", &["[devices.lamp].timeout_ms", "60000"]),
            (
                "port = \"lamp\"",
                "port = \"lamp\"\nmove_timeout_ms = 9223372036854775807",
                &["[devices.lamp].move_timeout_ms", "3600000"],
            ),
            (
                "port = \"spectro\"",
                "port = \"spectro\"\nmeasure_timeout_ms = 100000000",
                &["[devices.spectro].measure_timeout_ms", "600000"],
            ),
            ("port = \"stage\"", "port = \"stage\"\nretries = 4000000000", &["[devices.stage].retries", "100"]),
            ("port = \"stage\"", "port = \"stage\"\nbaud = 0", &["[devices.stage].baud"]),
            ("port = \"stage\"", "port = \"stage\"\nmin_exposure = 0.5", &["[devices.stage]", "a camera's"]),
            (
                "",
                "[devices.camera]\nkind = \"gphoto2\"\nmin_exposure = 0.5",
                &["[devices.camera].min_exposure", "exposure_command"],
            ),
            (
                "",
                "[devices.camera]\nkind = \"gphoto2\"\nexposure_command = [\"set-exposure\"]",
                &["[devices.camera].exposure_command", "{exposure}"],
            ),
            (
                "",
                "[devices.camera]\nkind = \"gphoto2\"\nexposure_command = [\" \", \"{exposure}\"]",
                &["[devices.camera].exposure_command", "a program"],
            ),
            (
                "",
                "[devices.camera]\nkind = \"gphoto2\"\n[devices.other]\nkind = \"gphoto2\"",
                &["[devices.other]", "one camera", "[devices.camera]"],
            ),
            (
                "",
                "[devices.camera]\nkind = \"gphoto2\"\nexposure_command = [\"x\", \"{exposure}\"]\nmin_exposure = 2.0",
                &["[devices.camera].min_exposure", "relative to the base exposure"],
            ),
            ("", "[sample]\nsigma = -1.0", &["[sample].sigma", "(0, 1.5]"]),
            ("", "[sample]\nk = 2.0", &["[sample].k", "[0, 1]"]),
            ("", "[sample]\nalbedo = nan", &["[sample].albedo", "NaN"]),
            ("", "[sample]\ncamera_gain = 0.0", &["[sample].camera_gain"]),
            ("", "[faults]\ngarble = nan", &["[faults].garble"]),
            ("", "[faults]\nspeed = inf", &["[faults].speed", "10000"]),
            ("", "[faults]\nspeed = 0.0", &["[faults].speed"]),
            ("", "[faults]\nerror_code = 0", &["[faults].error_code"]),
            ("", "[faults]\nvanish_after = 0", &["[faults].vanish_after", "leave it out"]),
        ];
        for (from, to, needles) in cases {
            let e = refused(from, to).unwrap_or_else(|| panic!("`{to}` was accepted"));
            assert!(e.starts_with("bench/rig.toml: "), "{e}");
            for n in *needles {
                assert!(e.contains(n), "`{to}`: {e:?} lacks {n:?}");
            }
        }
    }
}
