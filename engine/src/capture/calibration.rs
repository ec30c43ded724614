//! A camera's calibration frames, read once per set and applied to every image of that camera
//! (`radiance`):
//!
//! - the **dark frame**, an exposure with no light: its raw values, subtracted pixel by pixel in
//!   place of the black level (they hold the black level, the dark current and hot pixels);
//! - the **flat field**, an image of a uniform white target (or of the lamp's light on it): read
//!   as a linear image with the camera's black level, then divided per channel by its mean over
//!   the image's centre (the central tenth of each side: the optical axis, where a lens does not
//!   vignette, and the sample's centre, from which the directions are given), so that dividing an
//!   image by it removes the lens's vignetting and the lamp's non-uniformity and keeps the scale
//!   the centre has. A flat-field pixel that is masked or not positive masks the images'.

use std::collections::BTreeMap;
use std::path::Path;

use super::decode::{self, Values};
use super::manifest::{Camera, Manifest};
use super::radiance::{to_radiance, CameraFrames, Frame, Given};
use crate::{Error, Result};

/// The pixels (indices) of the central tenth of each side of a `width` × `height` image, at least
/// one: where the flat field is normalized to 1.
fn central_window(width: usize, height: usize) -> impl Iterator<Item = usize> + Clone {
    let span = |n: usize| {
        let w = (n / 10).max(1);
        let start = (n - w) / 2;
        start..start + w
    };
    let (xs, ys) = (span(width), span(height));
    ys.flat_map(move |y| xs.clone().map(move |x| y * width + x))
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
            let window = central_window(plane.width, plane.height);
            let mut values = plane.values;
            for ch in 0..c {
                let (sum, count) = window
                    .clone()
                    .map(|p| values[p * c + ch])
                    .filter(|v| v.is_finite() && *v > 0.0)
                    .fold((0.0f64, 0usize), |(s, n), v| (s + f64::from(v), n + 1));
                if count == 0 {
                    return Err(Error::invalid(
                        path.display().to_string(),
                        format!("cameras.{name}.flat_field: channel {ch} has no pixel with light at its centre"),
                    ));
                }
                let centre = sum / count as f64;
                for v in values.iter_mut().skip(ch).step_by(c) {
                    *v = (f64::from(*v) / centre) as f32;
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
