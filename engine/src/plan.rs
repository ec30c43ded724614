//! Measurement plans: the paper's hemisphere sampling (Table 2, docs/reference-values.md#the-papers-hemisphere-sampling-table-2) and its reduction
//! by isotropy and reciprocity to the 69 captures the paper measured; equal-area samplings of the
//! hemisphere for other numbers of faces; plan files (`tson plan --json`), which `tson simulate
//! --views` and `tson acquire` read.

use std::path::Path;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::geometry::{direction, Angles};
use crate::{Error, Result};

/// Table 2 in the paper's index order (index i at `TABLE2[i - 1]`): (θ, φ) in degrees of the 40
/// equal-area faces' centres, minus signs restored (index 21 is −85.3°, printed as a second 85.3).
pub const TABLE2: [(f64, f64); 40] = [
    (37.4, 36.0),
    (37.4, 108.0),
    (37.4, 180.0),
    (37.4, -108.0),
    (37.4, -36.0),
    (79.2, 36.0),
    (79.2, 108.0),
    (79.2, 180.0),
    (79.2, -108.0),
    (79.2, -36.0),
    (17.5, 36.0),
    (49.9, 58.66),
    (49.9, 13.3),
    (17.5, 108.0),
    (49.9, 130.7),
    (49.9, 85.3),
    (17.5, 180.0),
    (49.9, -157.3),
    (49.9, 157.3),
    (17.5, -108.0),
    (49.9, -85.3),
    (49.9, -130.7),
    (17.5, -36.0),
    (49.9, -13.3),
    (49.9, -58.66),
    (69.9, 17.7),
    (69.9, 54.3),
    (69.9, 89.7),
    (69.9, 126.3),
    (69.9, 161.7),
    (69.9, -161.7),
    (69.9, -126.3),
    (69.9, -89.7),
    (69.9, -54.3),
    (69.9, -17.7),
    (80.9, 72.0),
    (80.9, 144.0),
    (80.9, -144.0),
    (80.9, -72.0),
    (80.9, 0.0),
];

/// The paper's incident directions (θi, φi), degrees.
pub const PAPER_INCIDENT: [(f64, f64); 3] = [(17.5, 180.0), (37.4, 180.0), (79.2, 180.0)];

/// A capture as (light, view), each (θ, φ) in degrees.
pub type CaptureDegrees = ((f64, f64), (f64, f64));

/// The 22 view positions left by isotropy with the source at φ = 180°: (θ, φ) ~ (θ, −φ), so one
/// of each mirror pair (φ ≥ 0) remains.
pub fn reduced_views() -> Vec<(f64, f64)> {
    reduce(&TABLE2)
}

/// One of each mirror pair (θ, φ) ~ (θ, −φ) of a sampling symmetric about the plane of incidence:
/// those with 0° ≤ φ ≤ 180°.
pub fn reduce(faces: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let views: Vec<(f64, f64)> = faces.iter().filter(|(_, p)| (0.0..=180.0).contains(p)).copied().collect();
    views
}

/// Per incident direction, the reduced views and the normal view (unless a face is centred on
/// the normal already). (light, view) in degrees.
pub fn captures_of(incident: &[(f64, f64)], faces: &[(f64, f64)]) -> Vec<CaptureDegrees> {
    let mut views = reduce(faces);
    if !views.iter().any(|&(t, _)| t == 0.0) {
        views.push((0.0, 0.0));
    }
    incident.iter().flat_map(|&light| views.iter().map(move |&view| (light, view))).collect()
}

/// The 69 captures: per incident direction, the 22 reduced views and the normal view. (light,
/// view) in degrees.
pub fn paper69_degrees() -> Vec<CaptureDegrees> {
    captures_of(&PAPER_INCIDENT, &TABLE2)
}

/// An equal-area partition of the hemisphere into `n` faces, in rings as the paper's Table 2:
/// ring count and initial ring edges chosen so that faces are about as tall as wide, each ring's
/// face count rounded (with the remainder carried) from its share of the area, then the ring
/// edges moved so that every face has exactly the solid angle 2π/n (cos θ at the edges is
/// 1 − (faces so far)/n). A first ring of one face is a polar cap.
#[derive(Clone, Debug)]
pub struct EqualArea {
    pub rings: Vec<Ring>,
}

#[derive(Clone, Copy, Debug)]
pub struct Ring {
    /// Edges, radians.
    pub theta_lo: f64,
    pub theta_hi: f64,
    pub faces: usize,
}

impl Ring {
    /// θ of the faces' centres, radians: the cap's pole, else the ring's area midpoint (half
    /// the ring's solid angle on either side).
    pub fn theta_centre(&self) -> f64 {
        if self.theta_lo == 0.0 && self.faces == 1 {
            return 0.0;
        }
        (0.5 * (self.theta_lo.cos() + self.theta_hi.cos())).acos()
    }

    /// φ of face i's centre, degrees in (−180°, 180°]: (i + ½)·360°/faces, which makes the ring
    /// symmetric about the plane of incidence (φ → −φ).
    pub fn phi_centre(&self, i: usize) -> f64 {
        let phi = (i as f64 + 0.5) * 360.0 / self.faces as f64;
        if phi > 180.0 {
            phi - 360.0
        } else {
            phi
        }
    }

    /// Solid angle of one face, steradians.
    pub fn face_solid_angle(&self) -> f64 {
        2.0 * std::f64::consts::PI * (self.theta_lo.cos() - self.theta_hi.cos()) / self.faces as f64
    }

    /// Height over width of a face at its centre (1 is square; the cap counts as 1).
    pub fn aspect(&self) -> f64 {
        let t = self.theta_centre();
        if t == 0.0 {
            return 1.0;
        }
        (self.theta_hi - self.theta_lo) / (t.sin() * 2.0 * std::f64::consts::PI / self.faces as f64)
    }
}

impl EqualArea {
    pub fn new(n: usize) -> Result<EqualArea> {
        if !(1..=100_000).contains(&n) {
            return Err(Error::invalid("--faces", format!("must be in 1..=100000, got {n}")));
        }
        let half_pi = std::f64::consts::FRAC_PI_2;
        let side = (2.0 * std::f64::consts::PI / n as f64).sqrt();
        let ring_count = ((half_pi / side).round() as usize).clamp(1, n);
        let mut counts = Vec::with_capacity(ring_count);
        let (mut carried, mut so_far) = (0.0, 0usize);
        for r in 0..ring_count {
            let (lo, hi) = (r as f64 * half_pi / ring_count as f64, (r + 1) as f64 * half_pi / ring_count as f64);
            carried += n as f64 * (lo.cos() - hi.cos());
            let upto = if r + 1 == ring_count {
                n
            } else {
                (carried.round() as usize).clamp(so_far + 1, n - (ring_count - r - 1))
            };
            counts.push(upto - so_far);
            so_far = upto;
        }
        let mut rings = Vec::with_capacity(ring_count);
        let mut before = 0usize;
        for faces in counts {
            let edge = |k: usize| if k == n { half_pi } else { (1.0 - k as f64 / n as f64).acos() };
            rings.push(Ring { theta_lo: edge(before), theta_hi: edge(before + faces), faces });
            before += faces;
        }
        Ok(EqualArea { rings })
    }

    /// Face centres (θ, φ), degrees, ring by ring.
    pub fn faces(&self) -> Vec<(f64, f64)> {
        self.rings
            .iter()
            .flat_map(|r| (0..r.faces).map(move |i| (r.theta_centre().to_degrees(), r.phi_centre(i))))
            .collect()
    }

    /// (smallest, largest) face aspect ratio.
    pub fn aspect_range(&self) -> (f64, f64) {
        self.rings.iter().map(Ring::aspect).fold((f64::INFINITY, 0.0), |(lo, hi), a| (lo.min(a), hi.max(a)))
    }

    /// Largest relative deviation of a face's solid angle from 2π/n (rounding only).
    pub fn area_deviation(&self) -> f64 {
        let n: usize = self.rings.iter().map(|r| r.faces).sum();
        let ideal = 2.0 * std::f64::consts::PI / n as f64;
        self.rings.iter().map(|r| (r.face_solid_angle() / ideal - 1.0).abs()).fold(0.0, f64::max)
    }
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Face {
    pub index: usize,
    pub theta: f64,
    pub phi: f64,
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Capture {
    pub light: Angles,
    pub view: Angles,
}

/// A plan file (`tson plan --json`): the hemisphere sampling, the incident directions, the views
/// left by reciprocity and isotropy, and the captures to take.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Plan {
    pub hemisphere: Vec<Face>,
    pub incident: Vec<Angles>,
    pub reduced: Vec<Angles>,
    pub captures: Vec<Capture>,
}

fn angles((theta, phi): (f64, f64)) -> Angles {
    Angles { theta, phi }
}

impl Plan {
    fn from_faces(faces: &[(f64, f64)], incident: &[(f64, f64)]) -> Plan {
        Plan {
            hemisphere: faces.iter().enumerate().map(|(i, &(theta, phi))| Face { index: i + 1, theta, phi }).collect(),
            incident: incident.iter().copied().map(angles).collect(),
            reduced: reduce(faces).into_iter().map(angles).collect(),
            captures: captures_of(incident, faces)
                .into_iter()
                .map(|(l, v)| Capture { light: angles(l), view: angles(v) })
                .collect(),
        }
    }

    /// The paper's plan: Table 2 (indices 1–40), its three incident directions, 69 captures.
    pub fn paper() -> Plan {
        Plan::from_faces(&TABLE2, &PAPER_INCIDENT)
    }

    /// An equal-area plan of `faces` faces at the given incident directions.
    pub fn equal_area(faces: usize, incident: &[(f64, f64)]) -> Result<Plan> {
        Ok(Plan::from_faces(&EqualArea::new(faces)?.faces(), incident))
    }

    /// Reads and checks a plan file: every direction's θ in [0°, 90°], φ finite, at least one
    /// capture. Errors name the file and the field.
    pub fn read(path: &Path) -> Result<Plan> {
        let at = |what: String| Error::invalid(path.display().to_string(), what);
        let text = std::fs::read_to_string(path).map_err(|e| at(format!("cannot read it: {e}")))?;
        let plan: Plan = serde_json::from_str(&text).map_err(|e| at(format!("not a plan file: {e}")))?;
        if plan.captures.is_empty() {
            return Err(at("field `captures` is empty".into()));
        }
        for (i, c) in plan.captures.iter().enumerate() {
            for (name, a) in [("light", c.light), ("view", c.view)] {
                if !(0.0..=90.0).contains(&a.theta) || !(a.phi.abs() <= 360.0) {
                    return Err(at(format!(
                        "captures[{i}].{name}: θ = {:?}°, φ = {:?}° (θ must be in [0°, 90°], φ in [−360°, 360°])",
                        a.theta, a.phi
                    )));
                }
            }
            if let Some(k) = plan.captures[..i]
                .iter()
                .position(|o| o.light.same_direction(&c.light) && o.view.same_direction(&c.view))
            {
                return Err(at(format!("captures[{i}]: the same light and view as captures[{k}]")));
            }
        }
        Ok(plan)
    }

    /// The plan file's text.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a plan serializes") + "\n"
    }

    /// Writes the plan file, whole or not at all.
    pub fn write(&self, path: &Path) -> Result<()> {
        crate::files::write_atomic(path, self.to_json())
    }

    /// The captures as (light, view) in degrees.
    pub fn capture_degrees(&self) -> Vec<CaptureDegrees> {
        self.captures.iter().map(|c| ((c.light.theta, c.light.phi), (c.view.theta, c.view.phi))).collect()
    }
}

/// `paper69_degrees` as unit vectors.
pub fn paper69() -> Vec<(DVec3, DVec3)> {
    paper69_degrees()
        .into_iter()
        .map(|((ti, pi), (tr, pr))| {
            (direction(ti.to_radians(), pi.to_radians()), direction(tr.to_radians(), pr.to_radians()))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reduction_gives_22_and_69() {
        assert_eq!(reduced_views().len(), 22);
        assert_eq!(paper69().len(), 69);
        // Every Table 2 direction is one of the reduced ones or its mirror.
        let r = reduced_views();
        for (t, p) in TABLE2 {
            assert!(r.contains(&(t, p.abs())), "({t}, {p})");
        }
        let plan = Plan::paper();
        assert_eq!((plan.hemisphere.len(), plan.reduced.len(), plan.captures.len()), (40, 22, 69));
        assert_eq!((plan.hemisphere[20].index, plan.hemisphere[20].theta, plan.hemisphere[20].phi), (21, 49.9, -85.3));
        assert_eq!((plan.hemisphere[15].index, plan.hemisphere[15].phi), (16, 85.3));
        // Six rings as docs/reference-values.md#the-papers-hemisphere-sampling-table-2 lists them.
        for (theta, count) in [(17.5, 5), (37.4, 5), (49.9, 10), (69.9, 10), (79.2, 5), (80.9, 5)] {
            assert_eq!(TABLE2.iter().filter(|d| d.0 == theta).count(), count, "θ = {theta}");
        }
    }

    #[test]
    fn equal_area_faces_have_equal_solid_angles_and_near_square_shapes() {
        for n in [1, 2, 5, 10, 22, 40, 69, 100, 145, 500, 1000, 5000] {
            let ea = EqualArea::new(n).unwrap();
            let faces = ea.faces();
            assert_eq!(faces.len(), n);
            let total: f64 = ea.rings.iter().map(|r| r.face_solid_angle() * r.faces as f64).sum();
            assert!((total - 2.0 * std::f64::consts::PI).abs() < 1e-12, "{n}: total {total}");
            assert!(ea.area_deviation() < 1e-12, "{n}: {}", ea.area_deviation());
            let (lo, hi) = ea.aspect_range();
            if n >= 10 {
                assert!(lo > 0.5 && hi < 2.0, "{n}: aspect {lo}..{hi}");
            }
            for &(t, p) in &faces {
                assert!((0.0..90.0).contains(&t), "{n}: θ {t}");
                // Symmetric about the plane of incidence: the mirror face exists.
                assert!(
                    faces.iter().any(|&(t2, p2)| t2 == t && ((p2 + p).abs() < 1e-9 || (p.abs() == 180.0 && p2 == p))),
                    "{n}: ({t}, {p})"
                );
            }
        }
    }

    #[test]
    fn plan_files_round_trip_and_bad_ones_are_named() {
        let dir = std::env::temp_dir().join(format!("tson-plan-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let plan = Plan::equal_area(100, &PAPER_INCIDENT).unwrap();
        let path = dir.join("plan.json");
        plan.write(&path).unwrap();
        let back = Plan::read(&path).unwrap();
        assert_eq!(back.captures.len(), plan.captures.len());
        for (a, b) in back.capture_degrees().iter().zip(plan.capture_degrees()) {
            let close = |x: f64, y: f64| (x - y).abs() < 1e-12;
            assert!(
                close(a.0 .0, b.0 .0) && close(a.0 .1, b.0 .1) && close(a.1 .0, b.1 .0) && close(a.1 .1, b.1 .1),
                "{a:?} vs {b:?}"
            );
        }
        std::fs::write(&path, r#"{"hemisphere": [], "incident": [], "reduced": [], "captures": [{"light": {"theta": 95, "phi": 0}, "view": {"theta": 0, "phi": 0}}]}"#).unwrap();
        let e = Plan::read(&path).unwrap_err().to_string();
        assert!(e.contains("plan.json") && e.contains("captures[0].light"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
