//! Exposure brackets: the files of one capture taken at several exposures, merged per pixel and
//! channel in linear space into one value and its weight.
//!
//! Each exposure k (relative exposure t_k) gives v_k = S_k / t_k, S_k the signal it recorded (a
//! fraction of full scale, after white balance and flat field), or a mask where it saturated or
//! was black. The merge takes the exposures where the pixel is neither, and of those the ones
//! whose signal is at or above the noise floor F (S_k = v_k t_k ≥ F: below it read noise and
//! quantization, not photons, make most of the value) wherever one is — where none is, every valid
//! exposure, as well as the bracket measured the pixel — and weighs each by its exposure:
//!
//! ```text
//! v = Σ t_k v_k / Σ t_k  =  Σ S_k / Σ t_k          (over the k taken)
//! w = Σ t_k / T,  T = Σ t_k over every exposure of the bracket
//! ```
//!
//! Under photon (shot) noise the variance of S_k is proportional to S_k, so v is the
//! maximum-likelihood estimate of the radiance and its variance is v / Σ t_k: w is its inverse
//! variance relative to a pixel that every exposure measured (w = 1). A glossy peak that
//! saturates the long exposures is measured by the short ones, with the weight of their share of
//! the light (a texel seen only in a short exposure weighs less). Where no exposure is valid the
//! pixel is masked: saturated if any exposure saturated, else black, else missing.

use super::rectify::Plane;

/// The noise floor F unless the manifest gives one: 2⁻¹⁰ of full scale, ten stops below
/// saturation, where a camera's read noise is a few percent of the signal.
pub const NOISE_FLOOR: f64 = 1.0 / 1024.0;

/// Merges one capture's exposures: `planes` with their relative exposures, all of one size and
/// channel count (the caller checks), with the noise floor `floor`. The result carries the weights.
pub fn merge(planes: &[(Plane, f64)], floor: f64) -> Plane {
    let total: f64 = planes.iter().map(|(_, t)| t).sum();
    let first = &planes[0].0;
    let n = first.values.len();
    let mut values = vec![0f32; n];
    let mut weights = vec![0f32; n];
    use rayon::prelude::*;
    values.par_iter_mut().zip(weights.par_iter_mut()).enumerate().for_each(|(i, (v, w))| {
        let (mut num, mut den) = (0.0f64, 0.0f64);
        let (mut saturated, mut black) = (false, false);
        let above = |x: f32, t: f64| x.is_finite() && (floor <= 0.0 || f64::from(x) * t >= floor);
        let any_above = planes.iter().any(|(plane, t)| above(plane.values[i], *t));
        for (plane, t) in planes {
            let x = plane.values[i];
            if x.is_finite() && (above(x, *t) || !any_above) {
                num += t * f64::from(x);
                den += t;
            } else if x.is_finite() {
                // Under the floor, where another exposure measured the pixel above it.
            } else if x == f32::INFINITY {
                saturated = true;
            } else if x == f32::NEG_INFINITY {
                black = true;
            }
        }
        (*v, *w) = if den > 0.0 {
            ((num / den) as f32, (den / total) as f32)
        } else if saturated {
            (f32::INFINITY, 0.0)
        } else if black {
            (f32::NEG_INFINITY, 0.0)
        } else {
            (f32::NAN, 0.0)
        };
    });
    let raw_bytes = planes.iter().map(|(p, _)| p.raw_bytes).sum();
    Plane {
        width: first.width,
        height: first.height,
        channels: first.channels,
        values,
        weights: Some(weights),
        raw_bytes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plane(values: Vec<f32>) -> Plane {
        Plane { width: values.len(), height: 1, channels: 1, values, weights: None, raw_bytes: 0 }
    }

    #[test]
    fn a_peak_saturated_in_the_long_exposure_is_taken_from_the_short_one_with_its_share_of_the_weight() {
        // Radiance 0.5 everywhere but a peak of 8 at pixel 1; exposures 1 and 1/16, full scale 1.
        let long = plane(vec![0.5, f32::INFINITY, f32::NEG_INFINITY, f32::NAN]);
        let short = plane(vec![0.52, 8.0, f32::NEG_INFINITY, f32::INFINITY]);
        let merged = merge(&[(long, 1.0), (short, 1.0 / 16.0)], 0.0);
        let w = merged.weights.as_ref().unwrap();
        // Both valid: the exposure-weighted mean, full weight.
        let expect = (1.0 * 0.5 + 0.0625 * 0.52) / 1.0625;
        assert!((merged.values[0] as f64 - expect).abs() < 1e-6);
        assert_eq!(w[0], 1.0);
        // The peak from the short exposure alone, at its share of the total exposure.
        assert_eq!(merged.values[1], 8.0);
        assert!((w[1] as f64 - 0.0625 / 1.0625).abs() < 1e-7);
        // Nothing valid: black stays black, a saturation anywhere wins over missing.
        assert_eq!((merged.values[2], w[2]), (f32::NEG_INFINITY, 0.0));
        assert_eq!((merged.values[3], w[3]), (f32::INFINITY, 0.0));
    }

    #[test]
    fn an_exposure_under_the_noise_floor_is_left_out_where_another_measured_the_pixel_above_it() {
        // Pixel 0: 0.5 in the long exposure, 0.48 in the short one, whose signal 0.48/64 is under
        // the floor 1/1024 · 8. Pixel 1: dim in both (under the floor): both taken.
        let long = plane(vec![0.5, 0.002]);
        let short = plane(vec![0.48, 0.004]);
        let floor = 8.0 / 1024.0;
        let merged = merge(&[(long, 1.0), (short, 1.0 / 64.0)], floor);
        let w = merged.weights.as_ref().unwrap();
        assert_eq!(merged.values[0], 0.5, "the long exposure alone");
        assert!((w[0] as f64 - 1.0 / (1.0 + 1.0 / 64.0)).abs() < 1e-7, "at its share of the exposure");
        let both = (0.002 + 0.004 / 64.0) / (1.0 + 1.0 / 64.0);
        assert!((merged.values[1] as f64 - both).abs() < 1e-9 && w[1] == 1.0, "every valid exposure");
    }
}
