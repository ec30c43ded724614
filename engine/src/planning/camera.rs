//! The camera as the planner sees it: the exposure a capture is planned at, where its pixels
//! saturate, and how noisy a pixel is (docs/planning.md#exposure-and-saturation).
//!
//! A capture set's linear pixel value p (full scale 1) over the image's exposure e is the texel's
//! relative radiance y = p/e. Photon noise of variance ∝ p and a read-noise floor make
//! var(p) ∝ p + r, so var(y) ∝ (p + r)/e² and a measurement weighs
//!
//!   w = e² / (p + r),   p = y·e.
//!
//! A pixel at or above full scale is masked by the fit (`capture::decode`): a planned capture
//! whose predicted pixel would reach `headroom` × full scale is taken shorter, down to
//! `min_exposure`, or its saturated texels count for nothing.

use std::path::Path;

use serde::Serialize;

use crate::capture::{CaptureSet, Encoding, ImageEntry};
use crate::{Error, Result};

/// The read-noise variance relative to the photon noise of a full-scale pixel (the simulator's:
/// read noise a tenth of the photon noise at full scale).
pub const READ_NOISE: f64 = 0.01;

/// Predicted pixels above this share of full scale count as saturated: the texels a
/// representative stands for spread about it (the simulator's grain alone is ±10 % in albedo).
pub const HEADROOM: f64 = 0.8;

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Camera {
    /// The exposure captures are planned at (the set's own, in its units).
    pub exposure: f64,
    /// The shortest exposure a capture may be given (`exposure`: never shortened).
    pub min_exposure: f64,
    /// The linear pixel value at which a pixel saturates (1: the format's maximum).
    pub full_scale: f64,
    pub headroom: f64,
    pub read_noise: f64,
}

impl Camera {
    /// A camera planned at `exposure`, saturating at full scale 1, never shortened.
    pub fn at(exposure: f64) -> Camera {
        Camera { exposure, min_exposure: exposure, full_scale: 1.0, headroom: HEADROOM, read_noise: READ_NOISE }
    }

    /// The camera of a capture set: its last image's exposure, and the full scale its format and
    /// `saturation` give (a float image without `saturation` does not saturate).
    pub fn of_set(set: &CaptureSet) -> Result<Camera> {
        let im =
            set.manifest.images.last().ok_or_else(|| Error::invalid(set.dir.display().to_string(), "no images"))?;
        let full_scale = full_scale(&set.dir.join(&im.file), im)?;
        Ok(Camera { full_scale, ..Camera::at(im.exposure.unwrap_or(1.0)) })
    }

    /// The linear pixel value of radiance `y` at exposure `e`.
    pub fn pixel(&self, y: f64, e: f64) -> f64 {
        y * e
    }

    /// Whether radiance `y` at exposure `e` is predicted to saturate.
    pub fn saturates(&self, y: f64, e: f64) -> bool {
        self.pixel(y, e) >= self.headroom * self.full_scale
    }

    /// The weight w = e²/(p + r) of radiance `y` measured at exposure `e` (p in full-scale units).
    pub fn weight(&self, y: f64, e: f64) -> f64 {
        e * e / (self.pixel(y, e).max(0.0) / self.full_scale + self.read_noise)
    }

    /// The exposure at which the brightest predicted radiance `peak` sits at the headroom, if it is
    /// shorter than the planned one and the camera can take it (else `min_exposure`, where some
    /// texels still saturate); None where the planned exposure saturates nothing.
    pub fn shortened(&self, peak: f64) -> Option<f64> {
        if !self.saturates(peak, self.exposure) || self.min_exposure >= self.exposure {
            return None;
        }
        // Just below the headroom, so that the peak itself does not count as saturated.
        Some(
            (self.exposure * self.headroom * self.full_scale / self.pixel(peak, self.exposure) * (1.0 - 1e-9))
                .max(self.min_exposure),
        )
    }
}

/// The linear value at which `im`'s pixels saturate, full scale being 1: its `saturation` (a raw
/// value) converted as the decoder converts it, else 1 for an integer format; None (∞) for a
/// float image without one.
fn full_scale(path: &Path, im: &ImageEntry) -> Result<f64> {
    let is_exr = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    let Some(raw) = im.saturation else {
        return Ok(if is_exr { f64::INFINITY } else { 1.0 });
    };
    if is_exr {
        return Ok(raw);
    }
    use image::ImageDecoder;
    let bad = |why: String| Error::invalid(path.display().to_string(), why);
    let decoder = image::ImageReader::open(path)
        .map_err(|e| bad(format!("cannot open it: {e}")))?
        .with_guessed_format()
        .map_err(|e| bad(format!("cannot read it: {e}")))?
        .into_decoder()
        .map_err(|e| bad(format!("cannot decode it: {e}")))?;
    let (max, default) = match decoder.color_type() {
        image::ColorType::L16 | image::ColorType::Rgb16 => (65535.0, Encoding::Linear),
        _ => (255.0, Encoding::Srgb),
    };
    let normalized = (raw / max).min(1.0);
    Ok(match im.encoding.unwrap_or(default) {
        Encoding::Srgb => crate::capture::srgb_to_linear(normalized),
        Encoding::Linear => normalized,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_saturating_peak_gets_the_exposure_that_brings_it_under_the_headroom() {
        let camera = Camera { min_exposure: 0.1, ..Camera::at(2.0) };
        assert_eq!(camera.shortened(0.3), None, "0.6 of full scale saturates nothing");
        let e = camera.shortened(1.0).unwrap();
        assert!((e - 0.8).abs() < 1e-6 && !camera.saturates(1.0, e), "{e}");
        assert_eq!(camera.shortened(100.0), Some(0.1), "no shorter than the camera can");
        assert!(camera.saturates(100.0, 0.1));
        assert_eq!(Camera::at(2.0).shortened(1.0), None, "a camera that cannot shorten");
        // A shorter exposure weighs less: the same radiance, noisier in radiance units.
        assert!(camera.weight(0.3, 1.0) < camera.weight(0.3, 2.0));
    }
}
