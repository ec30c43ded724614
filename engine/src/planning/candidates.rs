//! The captures the planner chooses among (docs/planning.md#candidates): every pair of a light
//! and a view direction of an equal-area sampling, or a plan file's captures (a rig's reach is
//! the drivers' to say), and which of them would repeat a capture already taken.
//!
//! The model is isotropic: rotating both directions about the normal changes no value, so a
//! capture is known by its invariants (cos θi, cos θr, l·v). A candidate with the invariants of a
//! capture taken (or picked) is a repeat, and is not picked again.

use glam::DVec3;

use crate::geometry::Angles;
use crate::plan::{Capture, EqualArea, Plan};
use crate::Result;

/// Every (light, view) pair of an equal-area sampling of `faces` faces: faces² captures.
pub fn face_pairs(faces: usize) -> Result<Vec<Capture>> {
    let directions: Vec<Angles> =
        EqualArea::new(faces)?.faces().into_iter().map(|(theta, phi)| Angles { theta, phi }).collect();
    Ok(directions.iter().flat_map(|&light| directions.iter().map(move |&view| Capture { light, view })).collect())
}

/// A plan file's captures.
pub fn of_plan(plan: &Plan) -> Vec<Capture> {
    plan.captures.clone()
}

/// A capture's (light, view) unit vectors.
pub fn vectors(c: &Capture) -> (DVec3, DVec3) {
    (c.light.direction(), c.view.direction())
}

/// Within this, two captures' invariants are the same.
const SAME: f64 = 1e-6;

/// Whether two captures are the same: the same directions (`isotropic` false) or the same up to
/// a rotation about the normal.
pub fn same_capture(a: (DVec3, DVec3), b: (DVec3, DVec3), isotropic: bool) -> bool {
    if isotropic {
        (a.0.z - b.0.z).abs() < SAME && (a.1.z - b.1.z).abs() < SAME && (a.0.dot(a.1) - b.0.dot(b.1)).abs() < SAME
    } else {
        (a.0 - b.0).length() < SAME && (a.1 - b.1).length() < SAME
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::direction;

    #[test]
    fn face_pairs_are_every_light_with_every_view() {
        let pairs = face_pairs(12).unwrap();
        assert_eq!(pairs.len(), 144);
        assert_eq!(pairs[13].light, pairs[12 + 5].light);
        assert!(face_pairs(0).is_err());
    }

    #[test]
    fn a_capture_rotated_about_the_normal_is_the_same_capture() {
        let d = |t: f64, p: f64| direction(t.to_radians(), p.to_radians());
        let a = (d(30.0, 180.0), d(45.0, 20.0));
        let rotated = (d(30.0, 250.0), d(45.0, 90.0));
        let mirrored = (d(30.0, 180.0), d(45.0, -20.0));
        let other = (d(30.0, 180.0), d(45.0, 25.0));
        assert!(same_capture(a, rotated, true) && same_capture(a, mirrored, true));
        assert!(!same_capture(a, other, true));
        assert!(!same_capture(a, rotated, false) && same_capture(a, a, false));
    }
}
