//! A camera's calibration frames, read once per set and applied to every image of that camera
//! (`radiance`):
//!
//! - the **dark frame**, an exposure with no light: its raw values, subtracted pixel by pixel in
//!   place of the black level (they hold the black level, the dark current and hot pixels);
//! - the **flat field**, an image of a uniform white target (or of the lamp's light on it): read
//!   as a linear image with the camera's black level, then divided by its mean per channel, so
//!   that dividing an image by it removes the lens's vignetting and the lamp's non-uniformity and
//!   keeps the image's mean. A flat-field pixel that is masked or not positive masks the images'.

use std::collections::BTreeMap;
use std::path::Path;

use super::decode::{self, Values};
use super::manifest::{Camera, Manifest};
use super::radiance::{to_radiance, Given};
use crate::{Error, Result};

/// One calibration frame, as `radiance` applies it.
#[derive(Clone, Debug)]
pub struct Frame {
    /// "flat field" or "dark frame", for messages.
    pub role: &'static str,
    /// Its file, as the manifest names it.
    pub file: String,
    pub width: usize,
    pub height: usize,
    pub channels: usize,
    /// Interleaved: raw values (dark frame) or the normalized flat field.
    pub values: Vec<f32>,
}

#[derive(Clone, Debug, Default)]
pub struct CameraFrames {
    pub dark: Option<Frame>,
    pub flat: Option<Frame>,
}

/// Every camera's frames, by the camera's name.
pub fn load(dir: &Path, manifest: &Manifest) -> Result<BTreeMap<String, CameraFrames>> {
    manifest.cameras.iter().map(|(name, camera)| Ok((name.clone(), camera_frames(dir, name, camera)?))).collect()
}

fn camera_frames(dir: &Path, name: &str, camera: &Camera) -> Result<CameraFrames> {
    let given = Given::of_frame(camera);
    let dark = match &camera.dark_frame {
        None => None,
        Some(file) => {
            let path = dir.join(file);
            let stored = decode::read(&path, &|f| given.saturation(f, None))?;
            let values = match stored.values {
                Values::Int { values, .. } => values.iter().map(|&v| f32::from(v)).collect(),
                Values::Float(values) => values,
            };
            if values.iter().any(|v| !v.is_finite()) {
                return Err(Error::invalid(
                    path.display().to_string(),
                    format!("cameras.{name}.dark_frame: has saturated or non-finite values; a dark frame has no light"),
                ));
            }
            Some(Frame {
                role: "dark frame",
                file: file.clone(),
                width: stored.width,
                height: stored.height,
                channels: stored.channels,
                values,
            })
        }
    };
    let flat = match &camera.flat_field {
        None => None,
        Some(file) => {
            let path = dir.join(file);
            let stored = decode::read(&path, &|f| given.saturation(f, None))?;
            let levels = given.resolve(&stored, 1.0);
            let plane = to_radiance(&stored, &levels, &CameraFrames::default(), &path)?;
            let c = plane.channels;
            let mut values = plane.values;
            for ch in 0..c {
                let (sum, count) = values
                    .iter()
                    .skip(ch)
                    .step_by(c)
                    .filter(|v| v.is_finite() && **v > 0.0)
                    .fold((0.0f64, 0usize), |(s, n), &v| (s + f64::from(v), n + 1));
                if count == 0 {
                    return Err(Error::invalid(
                        path.display().to_string(),
                        format!("cameras.{name}.flat_field: channel {ch} has no pixel with light"),
                    ));
                }
                let mean = sum / count as f64;
                for v in values.iter_mut().skip(ch).step_by(c) {
                    *v = (f64::from(*v) / mean) as f32;
                }
            }
            Some(Frame {
                role: "flat field",
                file: file.clone(),
                width: plane.width,
                height: plane.height,
                channels: c,
                values,
            })
        }
    };
    Ok(CameraFrames { dark, flat })
}
