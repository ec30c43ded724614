//! The equal-area hemisphere map of the paper's Figs. 2, 4 and 5 (docs/model.md#the-equal-area-hemisphere-map): Lambert's
//! azimuthal equal-area projection onto the unit disk, r = √2·sin(θ/2), (x, y) = r(cos φ, sin φ),
//! so that equal solid angles cover equal areas and θ = 90° lands on r = 1.

use glam::DVec3;

use crate::geometry::direction;

/// Disk coordinates of a direction (θ, φ in radians).
pub fn project(theta: f64, phi: f64) -> (f64, f64) {
    let r = std::f64::consts::SQRT_2 * (0.5 * theta).sin();
    (r * phi.cos(), r * phi.sin())
}

/// The direction at disk point (x, y); None outside the unit disk.
pub fn unproject(x: f64, y: f64) -> Option<DVec3> {
    let r2 = x * x + y * y;
    if r2 > 1.0 {
        return None;
    }
    // θ = 2·asin(r/√2); cos θ = 1 − r², sin θ = r·√(2 − r²).
    let r = r2.sqrt();
    let theta = 2.0 * (r / std::f64::consts::SQRT_2).asin();
    Some(direction(theta, y.atan2(x)))
}

/// A `res` × `res` raster of `value` over the disk (row 0 at y = +1), None outside it.
pub fn raster(res: usize, value: &dyn Fn(DVec3) -> f64) -> Vec<Option<f64>> {
    (0..res * res)
        .map(|p| {
            let (x, y) = ((p % res) as f64 + 0.5, (p / res) as f64 + 0.5);
            unproject(2.0 * x / res as f64 - 1.0, 1.0 - 2.0 * y / res as f64).map(value)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_projection_keeps_areas_and_inverts() {
        // The cap θ ≤ t has solid angle 2π(1 − cos t): twice its disk area π r² (the hemisphere's
        // 2π sr fill the unit disk's π), for every t.
        for t in [0.1f64, 0.5, 1.0, 1.5] {
            let (x, _) = project(t, 0.0);
            assert!((2.0 * std::f64::consts::PI * x * x - 2.0 * std::f64::consts::PI * (1.0 - t.cos())).abs() < 1e-12);
        }
        let w = unproject(project(0.7, 2.0).0, project(0.7, 2.0).1).unwrap();
        assert!((w - direction(0.7, 2.0)).length() < 1e-12);
        assert!(unproject(0.8, 0.8).is_none());
        assert!((project(std::f64::consts::FRAC_PI_2, 0.0).0 - 1.0).abs() < 1e-15);
    }
}
