//! Instrument drivers for gonioreflectometer rigs, async on tokio: the positioner, radiometer and
//! camera traits; real protocols over serial ports (`pr`: Photo Research PR-655/670/7xx, `smc100`:
//! Newport SMC100 daisy chains, `grbl`: GRBL controllers), cameras (`camera`: a folder watcher and
//! gphoto2); `rig` (rig.toml, and the opened rig) with its `kinematics`; `limits`: the range every
//! number read is held to; `sim`: simulators of each device on pseudo-terminals, with fault
//! injection; `acquire`: journaled, resumable measurement runs. Every exchange has a timeout, and
//! every reply is parsed strictly (`error`).
//!
//! What it is not: the model or the fitting (`tson-engine`), nor the command line (`tson`).

#![allow(async_fn_in_trait)]

pub mod acquire;
pub mod adaptive;
pub mod camera;
pub mod error;
pub mod grbl;
pub mod kinematics;
pub mod limits;
pub mod port;
pub mod pr;
pub mod reach;
pub mod rig;
pub mod sim;
pub mod smc100;

use std::collections::BTreeMap;

pub use error::{DriverError, Result};

/// Reaches a (light, view) geometry.
pub trait Positioner {
    async fn home(&mut self) -> Result<()>;
    /// Moves to axis targets (from `rig::RigConfig::targets`) and reports where it arrived.
    async fn set(&mut self, targets: &BTreeMap<String, f64>) -> Result<rig::Reached>;
    /// Stops all motion now.
    async fn stop(&mut self);
}

/// Measures a spectrum and its luminance.
pub trait Radiometer {
    async fn measure(&mut self) -> Result<pr::Spectrum>;
}

/// Captures an image into a file.
pub trait Camera {
    async fn capture(&mut self, target: &std::path::Path) -> Result<()>;
}

impl Positioner for rig::Rig {
    async fn home(&mut self) -> Result<()> {
        rig::Rig::home(self).await
    }
    async fn set(&mut self, targets: &BTreeMap<String, f64>) -> Result<rig::Reached> {
        rig::Rig::set(self, targets).await
    }
    async fn stop(&mut self) {
        rig::Rig::stop(self).await
    }
}

impl Radiometer for pr::PhotoResearch {
    async fn measure(&mut self) -> Result<pr::Spectrum> {
        self.measure_spectrum().await
    }
}

impl Camera for camera::FolderCamera {
    async fn capture(&mut self, target: &std::path::Path) -> Result<()> {
        let before = self.snapshot();
        self.take(&before, target).await
    }
}

impl Camera for camera::Gphoto2Camera {
    async fn capture(&mut self, target: &std::path::Path) -> Result<()> {
        self.take(target).await
    }
}
