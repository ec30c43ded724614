//! Near-field geometry: with the camera and/or the lamp at a finite distance from the sample's
//! centre (`camera_distance_mm`, `light_distance_mm` in captures.json), each texel sees them from
//! its own direction. The capture's (θ, φ) are the directions from the sample's centre.
//!
//! Texel (x, y) of a W × H rectified image lies at ((x + ½)/W − ½)·width, (½ − (y + ½)/H)·height
//! on the sample (mm; image right is the sample's +x, image up its +y, as the azimuth φ counts).

use glam::DVec3;

/// Finite distances of the camera and the lamp from the sample's centre, mm.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NearField {
    pub camera_mm: Option<f64>,
    pub light_mm: Option<f64>,
}

impl NearField {
    pub fn is_far(&self) -> bool {
        self.camera_mm.is_none() && self.light_mm.is_none()
    }

    /// Where texel (x, y) of a `grid` lies on a sample of `size_mm`.
    pub fn texel_position(x: usize, y: usize, grid: (usize, usize), size_mm: (f64, f64)) -> DVec3 {
        DVec3::new(
            ((x as f64 + 0.5) / grid.0 as f64 - 0.5) * size_mm.0,
            (0.5 - (y as f64 + 0.5) / grid.1 as f64) * size_mm.1,
            0.0,
        )
    }

    /// The direction from `p` to a source at `distance` along `nominal` from the centre (the
    /// nominal direction itself when the source is distant).
    fn toward(nominal: DVec3, distance: Option<f64>, p: DVec3) -> DVec3 {
        match distance {
            None => nominal,
            Some(d) => {
                let w = (d * nominal - p).normalize();
                // A source in the sample's plane stays on the hemisphere (θ = 90°).
                DVec3::new(w.x, w.y, w.z.max(0.0)).normalize()
            }
        }
    }

    /// The (light, view) pairs that texel position `p` sees for the nominal `pairs`.
    pub fn texel_pairs(&self, pairs: &[(DVec3, DVec3)], p: DVec3) -> Vec<(DVec3, DVec3)> {
        pairs.iter().map(|&(l, v)| (Self::toward(l, self.light_mm, p), Self::toward(v, self.camera_mm, p))).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn texels_see_the_source_from_their_own_side() {
        let nf = NearField { camera_mm: Some(100.0), light_mm: None };
        let pairs = [(DVec3::Z, DVec3::Z)];
        let right = NearField::texel_position(9, 5, (10, 10), (50.0, 50.0));
        assert!((right.x - 22.5).abs() < 1e-12 && right.y.abs() < 2.6);
        let (l, v) = nf.texel_pairs(&pairs, right)[0];
        assert_eq!(l, DVec3::Z);
        // The camera above the centre is toward −x from a texel on the right.
        assert!(v.x < 0.0 && (v.length() - 1.0).abs() < 1e-12);
        assert!((v.x / v.z + 22.5 / 100.0).abs() < 1e-12);
        assert!(NearField::default().is_far());
    }
}
