//! The rig's geometry: the axis readings that set a (light, view) direction pair, within every soft
//! limit, and the pair that readings set, with the axes' offsets and the direct mode's fixed angles
//! applied (`kinematics` solves the four-axis arms themselves).

use std::collections::BTreeMap;

use glam::DVec3;
use tson_engine::geometry::{polar_angle, Angles};

use super::config::{Mode, RigConfig};
use crate::kinematics::{FourAxis, Unreachable};

impl RigConfig {
    /// Axis readings (role → degrees, offsets applied) that set (l, v), within every soft limit.
    pub fn targets(&self, l: DVec3, v: DVec3) -> std::result::Result<BTreeMap<String, f64>, String> {
        let within = |targets: &BTreeMap<String, f64>| -> std::result::Result<(), String> {
            for (role, value) in targets {
                if let Some(a) = self.axes.get(role) {
                    if !(a.min..=a.max).contains(value) {
                        return Err(format!(
                            "{role} would be at {value:.2}°, outside its limits [{}, {}]",
                            a.min, a.max
                        ));
                    }
                }
            }
            Ok(())
        };
        let reading = |role: &str, angle: f64| angle + self.axes.get(role).map_or(0.0, |a| a.offset);
        match self.kinematics.mode {
            Mode::FourAxis => {
                let a = FourAxis::inverse(l, v, self.kinematics.min_arm_separation)
                    .map_err(|e: Unreachable| e.to_string())?;
                // The other solution: the arms' plane seen from below.
                let wrap = |x: f64| if x > 180.0 { x - 360.0 } else { x };
                let b = FourAxis {
                    sample_azimuth: wrap(a.sample_azimuth + 180.0),
                    sample_tilt: -a.sample_tilt,
                    light_arm: -a.light_arm,
                    detector_arm: -a.detector_arm,
                };
                let mut last = String::new();
                for s in [a, b] {
                    let t: BTreeMap<String, f64> = [
                        ("sample_azimuth", s.sample_azimuth),
                        ("sample_tilt", s.sample_tilt),
                        ("light_arm", s.light_arm),
                        ("detector_arm", s.detector_arm),
                    ]
                    .iter()
                    .map(|&(r, x)| (r.to_string(), reading(r, x)))
                    .collect();
                    match within(&t) {
                        Ok(()) => return Ok(t),
                        Err(e) => last = e,
                    }
                }
                Err(last)
            }
            Mode::Direct => {
                let (tl, pl, tv, pv) = (
                    polar_angle(l).to_degrees(),
                    l.y.atan2(l.x).to_degrees(),
                    polar_angle(v).to_degrees(),
                    v.y.atan2(v.x).to_degrees(),
                );
                let mut t = BTreeMap::new();
                for (role, value) in [("light_theta", tl), ("light_phi", pl), ("view_theta", tv), ("view_phi", pv)] {
                    match self.kinematics.fixed.get(role) {
                        Some(&fixed) => {
                            let azimuth = role.ends_with("phi");
                            let theta_zero = (role == "light_phi" && tl < 1e-9) || (role == "view_phi" && tv < 1e-9);
                            let diff = if azimuth {
                                ((value - fixed).rem_euclid(360.0)).min((fixed - value).rem_euclid(360.0))
                            } else {
                                (value - fixed).abs()
                            };
                            if diff > 1e-6 && !theta_zero {
                                return Err(format!("{role} is fixed at {fixed}°; this capture needs {value:.2}°"));
                            }
                        }
                        None => {
                            t.insert(role.to_string(), reading(role, value));
                        }
                    }
                }
                within(&t)?;
                Ok(t)
            }
        }
    }

    /// The (light, view) pair that axis readings set.
    pub fn forward(&self, readings: &BTreeMap<String, f64>) -> (DVec3, DVec3) {
        let angle = |role: &str| {
            readings
                .get(role)
                .map(|r| r - self.axes.get(role).map_or(0.0, |a| a.offset))
                .or_else(|| self.kinematics.fixed.get(role).copied())
                .unwrap_or(0.0)
        };
        match self.kinematics.mode {
            Mode::FourAxis => FourAxis {
                sample_azimuth: angle("sample_azimuth"),
                sample_tilt: angle("sample_tilt"),
                light_arm: angle("light_arm"),
                detector_arm: angle("detector_arm"),
            }
            .forward(),
            Mode::Direct => (
                Angles { theta: angle("light_theta"), phi: angle("light_phi") }.direction(),
                Angles { theta: angle("view_theta"), phi: angle("view_phi") }.direction(),
            ),
        }
    }
}

/// Degrees of a direction, as people write them.
pub fn to_angles(w: DVec3) -> Angles {
    let theta = polar_angle(w).to_degrees();
    let phi = if theta < 1e-9 { 0.0 } else { w.y.atan2(w.x).to_degrees() };
    Angles { theta, phi }
}
