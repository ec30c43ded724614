//! Which planned captures a rig can take (docs/planning.md#candidates): a capture is reachable if
//! its kinematics give axis readings within every soft limit (`RigConfig::targets`). The model
//! is isotropic, so a capture the rig cannot reach as given but can once both directions are
//! rotated about the normal to put the light at φ = 180° (where a direct-mode rig's lamp arm
//! swings) is kept in that rotated form: the same capture for a far-field sample.

use std::path::Path;

use tson_engine::geometry::Angles;
use tson_engine::plan::Capture;

use crate::error::{DriverError, Result};
use crate::rig::RigConfig;

/// The captures of `candidates` that the rig of the file `rig` (rig.toml) reaches (`reachable`),
/// refused where it reaches none.
pub fn reachable_by_rig_file(rig: &Path, candidates: &[Capture], isotropic: bool) -> Result<Vec<Capture>> {
    let config = RigConfig::read(rig)?;
    let kept = reachable(&config, candidates, isotropic);
    if kept.is_empty() {
        return Err(DriverError::Config(format!(
            "{}: the rig reaches none of the {} candidates",
            rig.display(),
            candidates.len()
        )));
    }
    Ok(kept)
}

/// Whether `rig` reaches capture `c` as it is.
pub fn reaches(rig: &RigConfig, c: &Capture) -> bool {
    rig.targets(c.light.direction(), c.view.direction()).is_ok()
}

/// `c` rotated about the normal by `degrees` (light and view together).
fn rotated(c: &Capture, degrees: f64) -> Capture {
    let turn = |a: Angles| Angles { theta: a.theta, phi: wrap(a.phi + degrees) };
    Capture { light: turn(c.light), view: turn(c.view) }
}

/// An azimuth in (−180°, 180°].
fn wrap(phi: f64) -> f64 {
    let p = phi.rem_euclid(360.0);
    if p > 180.0 {
        p - 360.0
    } else {
        p
    }
}

/// The captures of `candidates` that `rig` reaches, each as given or rotated about the normal to
/// put its light at φ = 180° (`isotropic`: only where the sample is far-field and isotropic).
pub fn reachable(rig: &RigConfig, candidates: &[Capture], isotropic: bool) -> Vec<Capture> {
    candidates
        .iter()
        .filter_map(|c| {
            if reaches(rig, c) {
                return Some(*c);
            }
            let r = rotated(c, 180.0 - c.light.phi);
            (isotropic && reaches(rig, &r)).then_some(r)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rotation_keeps_the_angle_between_light_and_view() {
        let c = Capture { light: Angles { theta: 30.0, phi: 40.0 }, view: Angles { theta: 50.0, phi: -100.0 } };
        let r = rotated(&c, 180.0 - 40.0);
        assert!((r.light.phi - 180.0).abs() < 1e-12 && (r.view.phi - 40.0).abs() < 1e-12, "{r:?}");
        let cos = |c: &Capture| c.light.direction().dot(c.view.direction());
        assert!((cos(&c) - cos(&r)).abs() < 1e-12);
        assert_eq!(wrap(-190.0), 170.0);
    }
}
