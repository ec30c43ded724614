//! The opened rig (`Rig`): the positioning devices, the radiometer and the camera that `rig.toml`
//! names, homing, moves to axis targets with the settle times, measurements, and retries that
//! reconnect after a transient error. The file's schema is `config`, the mapping between
//! directions and axis readings `geometry`, a table of readings as directions `poses`.

mod config;
mod geometry;
pub mod poses;

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use serde::Serialize;
use tson_engine::geometry::Angles;

pub use config::{
    AxisConfig, DeviceConfig, DeviceKind, Faults, Kinematics, Mode, RigConfig, SimSample, DIRECT_ROLES, FOUR_AXIS_ROLES,
};
pub use geometry::to_angles;

use crate::camera::{ExposureControl, FolderCamera, Gphoto2Camera};
use crate::error::{DriverError, Result};
use crate::grbl::Grbl;
use crate::port::{LinePort, PortSettings};
use crate::pr::{PhotoResearch, Spectrum};
use crate::smc100::Smc100Chain;

enum Mover {
    Smc100(Smc100Chain),
    Grbl(Grbl),
}

impl Mover {
    fn disconnect(&mut self) {
        match self {
            Mover::Smc100(s) => s.port.disconnect(),
            Mover::Grbl(g) => g.port.disconnect(),
        }
    }
}

/// Runs `f` on `device`, and again up to `retries` times after a transient error (a timeout, a
/// garbled reply, a lost port): `reset` reconnects first, and each new try waits longer, so that a
/// device just unplugged or reset has time to come back.
async fn retrying<D, T>(
    retries: u32,
    device: &mut D,
    reset: impl Fn(&mut D),
    mut f: impl AsyncFnMut(&mut D) -> Result<T>,
) -> Result<T> {
    let mut attempt = 0;
    loop {
        match f(device).await {
            Err(e) if e.is_transient() && attempt < retries => {
                attempt += 1;
                reset(device);
                tokio::time::sleep(Duration::from_millis(100 * u64::from(attempt))).await;
            }
            other => return other,
        }
    }
}

/// The opened rig: its positioning devices and its radiometer.
pub struct Rig {
    pub config: RigConfig,
    movers: BTreeMap<String, Mover>,
    pub radiometer: Option<PhotoResearch>,
    pub camera: Option<RigCamera>,
    /// The camera's exposure control, where rig.toml gives one.
    pub exposure: Option<ExposureControl>,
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
        let mut exposure = None;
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
                DeviceKind::FolderCamera | DeviceKind::Gphoto2 if camera.is_none() => {
                    exposure = d.exposure_command.as_ref().map(|command| ExposureControl {
                        device: name.clone(),
                        command: command.clone(),
                        min_exposure: d.min_exposure.unwrap_or(tson_engine::planning::DEFAULT_SHORTEST),
                        timeout: Duration::from_millis(d.measure_timeout_ms),
                    });
                    camera = Some(if d.kind == DeviceKind::Gphoto2 {
                        RigCamera::Gphoto2(Gphoto2Camera {
                            device: name.clone(),
                            timeout: Duration::from_millis(d.measure_timeout_ms),
                        })
                    } else {
                        RigCamera::Folder(FolderCamera {
                            device: name.clone(),
                            folder: d.path.clone().unwrap_or_default().into(),
                            settle: Duration::from_millis(d.timeout_ms.min(500)),
                            timeout: Duration::from_millis(d.measure_timeout_ms),
                        })
                    });
                }
                _ => {}
            }
        }
        Rig { config, movers, radiometer, camera, exposure }
    }

    fn device(&self, name: &str) -> &DeviceConfig {
        &self.config.devices[name]
    }

    /// Runs `f` on a device with its retries: a transient error reconnects and tries again.
    async fn with_retries<T>(&mut self, device: &str, f: impl AsyncFnMut(&mut Mover) -> Result<T>) -> Result<T> {
        let retries = self.device(device).retries;
        let mover = self.movers.get_mut(device).expect("a configured mover");
        retrying(retries, mover, Mover::disconnect, f).await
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
                        // An axis the status report has no position for is an error, not a NaN
                        // in the journal.
                        moves
                            .iter()
                            .map(|(_, a, _)| {
                                let letter = a.axis.expect("checked");
                                mpos.get("XYZABC".find(letter).expect("letter")).copied().ok_or_else(|| {
                                    DriverError::State {
                                        device: g.port.device().into(),
                                        message: format!(
                                            "the status report has no position for axis {letter} (it reports {} axes)",
                                            mpos.len()
                                        ),
                                    }
                                })
                            })
                            .collect()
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
        retrying(retries, pr, PhotoResearch::reset_connection, async |pr| pr.measure_spectrum().await).await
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
