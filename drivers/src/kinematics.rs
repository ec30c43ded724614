//! From a (light, view) pair in the sample's frame to axis angles, and back.
//!
//! **Four-axis gonioreflectometer.** The lamp and the detector ride on arms that turn about the
//! vertical lab axis through the sample, so both point along the horizontal plane: the light arm
//! at angle λ, the detector arm at δ from lab +x. The sample's normal is tilted out of that plane
//! by τ (n = (cos τ, 0, sin τ) in the lab) and the sample turns about its normal by ψ, measured
//! from the lab vertical as projected onto the sample (u = (−sin τ, 0, cos τ)) toward n × u: the
//! sample's +x axis is cos ψ·u + sin ψ·(n × u).
//!
//! Inverse: the arms' plane is the plane of l and v, so its normal p = l × v / |l × v| (in sample
//! coordinates) is the lab vertical; sin τ = p·n; the lab x axis is n projected onto the arms'
//! plane, which gives λ and δ as the angles of l and v in that plane, and ψ follows from where the
//! sample's x axis lies. Pairs closer than the arms can come (`min_separation`) and pairs whose arms
//! plane is the sample's own (both directions grazing) cannot be set.
//!
//! **Direct.** One axis per angle (θi, φi, θr, φr), each angle without an axis fixed.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Axis angles of the four-axis rig, degrees.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FourAxis {
    pub sample_azimuth: f64,
    pub sample_tilt: f64,
    pub light_arm: f64,
    pub detector_arm: f64,
}

/// Why a pair cannot be set.
#[derive(Clone, Debug, PartialEq)]
pub enum Unreachable {
    ArmsTooClose { separation_deg: f64, min_deg: f64 },
    GrazingPlane,
}

impl std::fmt::Display for Unreachable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Unreachable::ArmsTooClose { separation_deg, min_deg } => {
                write!(f, "the lamp and the detector would be {separation_deg:.2}° apart; the arms come no closer than {min_deg}°")
            }
            Unreachable::GrazingPlane => write!(f, "both directions lie in the sample's plane: no tilt sets them"),
        }
    }
}

fn lab_frame(tilt: f64, azimuth: f64) -> (DVec3, DVec3, DVec3) {
    let (st, ct) = tilt.sin_cos();
    let n = DVec3::new(ct, 0.0, st);
    let u = DVec3::new(-st, 0.0, ct);
    let w = n.cross(u);
    let (sa, ca) = azimuth.sin_cos();
    let x = ca * u + sa * w;
    let y = n.cross(x);
    (x, y, n)
}

impl FourAxis {
    /// The (light, view) pair in the sample's frame that these axis angles set.
    pub fn forward(&self) -> (DVec3, DVec3) {
        let (x, y, n) = lab_frame(self.sample_tilt.to_radians(), self.sample_azimuth.to_radians());
        let arm = |a: f64| DVec3::new(a.to_radians().cos(), a.to_radians().sin(), 0.0);
        let to_sample = |d: DVec3| DVec3::new(d.dot(x), d.dot(y), d.dot(n));
        (to_sample(arm(self.light_arm)), to_sample(arm(self.detector_arm)))
    }

    /// Axis angles that set (l, v), both unit vectors in the sample's frame.
    pub fn inverse(l: DVec3, v: DVec3, min_separation_deg: f64) -> Result<FourAxis, Unreachable> {
        let separation = l.dot(v).clamp(-1.0, 1.0).acos().to_degrees();
        if separation < min_separation_deg.max(1e-6) {
            return Err(Unreachable::ArmsTooClose { separation_deg: separation, min_deg: min_separation_deg });
        }
        let p = l.cross(v).normalize();
        let n = DVec3::Z;
        let sin_tilt = p.dot(n);
        if sin_tilt.abs() > 1.0 - 1e-9 {
            return Err(Unreachable::GrazingPlane);
        }
        let e1 = (n - sin_tilt * p).normalize();
        let e2 = p.cross(e1);
        let light_arm = l.dot(e2).atan2(l.dot(e1)).to_degrees();
        let detector_arm = v.dot(e2).atan2(v.dot(e1)).to_degrees();
        // The vertical projected onto the sample, in sample coordinates, and ψ from it to +x.
        let u = (p - sin_tilt * n).normalize();
        let x = DVec3::X;
        let sample_azimuth = u.cross(x).dot(n).atan2(u.dot(x)).to_degrees();
        Ok(FourAxis { sample_azimuth, sample_tilt: sin_tilt.asin().to_degrees(), light_arm, detector_arm })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tson_engine::geometry::direction;

    #[test]
    fn inverse_then_forward_gives_the_pair_back() {
        let mut worst: f64 = 0.0;
        for ti in [5.0f64, 17.5, 37.4, 60.0, 79.2, 89.0] {
            for pi in [-150.0f64, 0.0, 90.0, 180.0] {
                for tr in [0.0f64, 10.0, 49.9, 80.9] {
                    for pr in [-100.0f64, 0.0, 45.0, 180.0] {
                        let (l, v) =
                            (direction(ti.to_radians(), pi.to_radians()), direction(tr.to_radians(), pr.to_radians()));
                        match FourAxis::inverse(l, v, 5.0) {
                            Ok(a) => {
                                let (l2, v2) = a.forward();
                                worst = worst.max((l2 - l).length()).max((v2 - v).length());
                            }
                            Err(Unreachable::ArmsTooClose { separation_deg, .. }) => assert!(separation_deg < 5.0),
                            Err(e) => panic!("({ti}, {pi}) ({tr}, {pr}): {e}"),
                        }
                    }
                }
            }
        }
        assert!(worst < 1e-12, "{worst}");
    }

    #[test]
    fn the_normal_view_with_the_source_in_the_arms_plane_needs_no_tilt() {
        let a = FourAxis::inverse(direction(30f64.to_radians(), std::f64::consts::PI), DVec3::Z, 5.0).unwrap();
        assert!(a.sample_tilt.abs() < 1e-9 && (a.detector_arm).abs() < 1e-9, "{a:?}");
        assert!((a.light_arm.abs() - 30.0).abs() < 1e-9);
        assert!(matches!(FourAxis::inverse(DVec3::Z, DVec3::Z, 5.0), Err(Unreachable::ArmsTooClose { .. })));
    }
}
