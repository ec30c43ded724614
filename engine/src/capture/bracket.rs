//! Exposure brackets: the files of one capture taken at several exposures, merged per pixel and
//! channel in linear space into one value and its weight.
//!
//! Each exposure k (relative exposure t_k) gives v_k = S_k / t_k, S_k the signal it recorded, or
//! a mask where it saturated or was black. The merge takes the exposures where the pixel is
//! neither and weighs each by its exposure:
//!
//! ```text
//! v = Σ t_k v_k / Σ t_k  =  Σ S_k / Σ t_k          (over the valid k)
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

/// Merges one capture's exposures: `planes` with their relative exposures, all of one size and
/// channel count (the caller checks). The result carries the weights.
pub fn merge(planes: &[(Plane, f64)]) -> Plane {
    let total: f64 = planes.iter().map(|(_, t)| t).sum();
    let first = &planes[0].0;
    let n = first.values.len();
    let mut values = vec![0f32; n];
    let mut weights = vec![0f32; n];
    use rayon::prelude::*;
    values.par_iter_mut().zip(weights.par_iter_mut()).enumerate().for_each(|(i, (v, w))| {
        let (mut num, mut den) = (0.0f64, 0.0f64);
        let (mut saturated, mut black) = (false, false);
        for (plane, t) in planes {
            let x = plane.values[i];
            if x.is_finite() {
                num += t * f64::from(x);
                den += t;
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
        let merged = merge(&[(long, 1.0), (short, 1.0 / 16.0)]);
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
}
