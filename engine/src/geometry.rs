//! Directions in the surface frame (docs/model.md#geometry-and-conventions): macroscopic normal n = +z, a direction (θ, φ) is
//! (sin θ cos φ, sin θ sin φ, cos θ), pointing away from the surface. Mirrors `shaders/geometry.wgsl`.
//!
//! As in pbrt, models use the vector components (cos θ = w.z) rather than angles recovered with
//! acos, which keeps full accuracy near 0° and 90°.

use glam::DVec3;

/// Unit vector of (θ, φ) in radians. z is clamped at 0 so θ = 90° stays on the hemisphere.
pub fn direction(theta: f64, phi: f64) -> DVec3 {
    let (s, c) = theta.sin_cos();
    DVec3::new(s * phi.cos(), s * phi.sin(), c.max(0.0))
}

pub fn cos_theta(w: DVec3) -> f64 {
    w.z
}

pub fn sin_theta(w: DVec3) -> f64 {
    w.x.hypot(w.y)
}

/// Polar angle; atan2 keeps full relative accuracy near 0° and near 90°.
pub fn polar_angle(w: DVec3) -> f64 {
    sin_theta(w).atan2(cos_theta(w))
}

/// cos(φr − φi); 0 where an azimuth is undefined (θ = 0). Every term that uses it is multiplied by
/// a factor that vanishes there, so the choice does not change any value.
pub fn cos_delta_phi(l: DVec3, v: DVec3) -> f64 {
    let d = sin_theta(l) * sin_theta(v);
    if d <= 0.0 {
        return 0.0;
    }
    ((l.x * v.x + l.y * v.y) / d).clamp(-1.0, 1.0)
}

/// The macroscopic normal, also the normal view direction θr = 0 of the normalized form.
pub const NORMAL: DVec3 = DVec3::Z;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn direction_is_unit_and_on_the_hemisphere() {
        for i in 0..=90 {
            let w = direction((i as f64).to_radians(), 1.234);
            assert!((w.length() - 1.0).abs() < 1e-15);
            assert!(w.z >= 0.0);
            assert!((polar_angle(w) - (i as f64).to_radians()).abs() < 1e-14);
        }
    }

    #[test]
    fn azimuth_difference_is_zero_where_undefined() {
        assert_eq!(cos_delta_phi(NORMAL, direction(0.5, 2.0)), 0.0);
        let c = cos_delta_phi(direction(0.3, 0.2), direction(0.7, 1.2));
        assert!((c - 1.0f64.cos()).abs() < 1e-14);
    }
}

/// A direction as a person writes it: (θ, φ) in degrees (manifests, plan files).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Angles {
    /// Degrees, [0, 90].
    pub theta: f64,
    /// Degrees.
    pub phi: f64,
}

impl Angles {
    pub fn direction(&self) -> DVec3 {
        direction(self.theta.to_radians(), self.phi.to_radians())
    }

    /// The same direction as written (to 10⁻⁶°): equal θ, and φ equal modulo 360° unless θ = 0,
    /// where any azimuth names the normal.
    pub fn same_direction(&self, other: &Angles) -> bool {
        (self.theta - other.theta).abs() < 1e-6
            && (self.theta == 0.0 || azimuth_difference(self.phi, other.phi).abs() < 1e-6)
    }
}

/// a − b in degrees, folded into (−180°, 180°].
pub fn azimuth_difference(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(360.0);
    if d > 180.0 {
        d - 360.0
    } else {
        d
    }
}
