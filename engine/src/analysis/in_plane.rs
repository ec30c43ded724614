//! What a capture set measured, reduced to one value per capture (the median over texels of the
//! radiance normalized by the normal view under the same light, docs/model.md#normalized-radiance), and the part of it in
//! the plane of incidence against the signed θr of the paper's Fig. 3: positive toward the source
//! (φr = φi), negative toward the mirror direction (φr = φi + 180°).

use serde::Serialize;

use crate::capture::CaptureSet;
use crate::geometry::{azimuth_difference, Angles};
use crate::model::{self, EvalOptions, Model};
use crate::observations::{Bands, Channels};
use crate::{Error, Result};

/// One capture's normalized median.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct CaptureValue {
    pub index: usize,
    pub light: Angles,
    pub view: Angles,
    /// Median over the texels valid in both captures of L / L(θr = 0).
    pub value: f64,
    pub texels: usize,
}

/// The normalized median of every capture whose light also has a normal-view capture, from at most
/// `max_texels` texels spread evenly over the sample.
pub fn normalized_medians(set: &CaptureSet, max_texels: usize) -> Result<Vec<CaptureValue>> {
    let images = &set.manifest.images;
    let normal_of: Vec<Option<usize>> = images
        .iter()
        .map(|im| images.iter().position(|o| o.view.theta == 0.0 && o.light.same_direction(&im.light)))
        .collect();
    if normal_of.iter().all(Option::is_none) {
        return Err(Error::invalid(
            set.dir.display().to_string(),
            "no capture has a normal view (θr = 0) under its light, which the normalized radiance needs",
        ));
    }
    let bands = Bands::load_channels(set, Channels::Luminance, 256 << 20, &|_| {})?;
    let n = bands.width * bands.height;
    let stride = n.div_ceil(max_texels.max(1)).max(1);
    let m = images.len();
    let mut ratios: Vec<Vec<f64>> = vec![Vec::new(); m];
    for b in 0..bands.count() {
        let pixels = bands.band(b)?;
        let first = bands.first_row(b) * bands.width;
        let y = pixels.luminance();
        let nb = pixels.texels();
        for i in (0..nb).filter(|i| (first + i) % stride == 0) {
            for j in 0..m {
                if let Some(r) = normal_of[j] {
                    let (a, z) = (j * nb + i, r * nb + i);
                    if y[a].is_finite() && y[z].is_finite() && y[z] > 0.0 {
                        ratios[j].push(y[a] as f64 / y[z] as f64);
                    }
                }
            }
        }
    }
    Ok(ratios
        .into_iter()
        .enumerate()
        .filter(|(_, r)| !r.is_empty())
        .map(|(j, mut r)| {
            r.sort_by(f64::total_cmp);
            CaptureValue {
                index: j,
                light: images[j].light,
                view: images[j].view,
                value: r[r.len() / 2],
                texels: r.len(),
            }
        })
        .collect())
}

/// One incident direction's in-plane data: (signed θr in degrees, value), sorted by θr.
#[derive(Clone, Debug, Serialize)]
pub struct InPlaneCurve {
    pub light: Angles,
    pub points: Vec<(f64, f64)>,
}

/// The signed θr of a view in the plane of incidence of `light`, None off the plane.
pub fn signed_theta_r(light: Angles, view: Angles) -> Option<f64> {
    if view.theta == 0.0 {
        return Some(0.0);
    }
    let d = azimuth_difference(view.phi, light.phi);
    if d.abs() < 0.5 {
        Some(view.theta)
    } else if d.abs() > 179.5 {
        Some(-view.theta)
    } else {
        None
    }
}

/// The in-plane captures of each incident direction (those with at least two points).
pub fn in_plane(values: &[CaptureValue]) -> Vec<InPlaneCurve> {
    let mut curves: Vec<InPlaneCurve> = Vec::new();
    for v in values {
        let Some(t) = signed_theta_r(v.light, v.view) else { continue };
        match curves.iter_mut().find(|c| c.light.same_direction(&v.light)) {
            Some(c) => c.points.push((t, v.value)),
            None => curves.push(InPlaneCurve { light: v.light, points: vec![(t, v.value)] }),
        }
    }
    for c in &mut curves {
        c.points.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    curves.retain(|c| c.points.len() >= 2);
    curves.sort_by(|a, b| a.light.theta.total_cmp(&b.light.theta));
    curves
}

/// The normalized TSON model in the plane of incidence of `light` at signed θr (degrees).
pub fn model_curve(light: Angles, sigma: f64, k: f64, signed: &[f64]) -> Vec<f64> {
    let l = light.direction();
    let opts = EvalOptions { normalized: true, ..Default::default() };
    signed
        .iter()
        .map(|&t| {
            let phi = if t >= 0.0 { light.phi } else { light.phi + 180.0 };
            model::value(Model::Tson, opts, l, Angles { theta: t.abs().min(90.0), phi }.direction(), sigma, k)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_in_the_plane_of_incidence_get_their_signed_angle() {
        let light = Angles { theta: 37.4, phi: 180.0 };
        assert_eq!(signed_theta_r(light, Angles { theta: 40.0, phi: -180.0 }), Some(40.0));
        assert_eq!(signed_theta_r(light, Angles { theta: 40.0, phi: 0.0 }), Some(-40.0));
        assert_eq!(signed_theta_r(light, Angles { theta: 0.0, phi: 77.0 }), Some(0.0));
        assert_eq!(signed_theta_r(light, Angles { theta: 40.0, phi: 90.0 }), None);
        let curve = model_curve(light, 0.3, 0.1, &[0.0, -37.4]);
        assert!((curve[0] - 1.0).abs() < 1e-12 && curve[1] > 1.0, "{curve:?}");
    }
}
