//! Measurement plans: the paper's hemisphere sampling (Table 2, SPEC.md §1.1) and its reduction
//! by isotropy and reciprocity to the 69 captures the paper measured.

use glam::DVec3;

use crate::geometry::direction;

/// Table 2: (θ, φ) in degrees of the 40 equal-area faces' centres, minus signs restored
/// (index 21 is −85.3°, printed as a second 85.3).
pub const TABLE2: [(f64, f64); 40] = [
    (17.5, 36.0), (17.5, 108.0), (17.5, 180.0), (17.5, -108.0), (17.5, -36.0),
    (37.4, 36.0), (37.4, 108.0), (37.4, 180.0), (37.4, -108.0), (37.4, -36.0),
    (49.9, 13.3), (49.9, -13.3), (49.9, 58.66), (49.9, -58.66), (49.9, 85.3), (49.9, -85.3),
    (49.9, 130.7), (49.9, -130.7), (49.9, 157.3), (49.9, -157.3),
    (69.9, 17.7), (69.9, -17.7), (69.9, 54.3), (69.9, -54.3), (69.9, 89.7), (69.9, -89.7),
    (69.9, 126.3), (69.9, -126.3), (69.9, 161.7), (69.9, -161.7),
    (79.2, 36.0), (79.2, 108.0), (79.2, 180.0), (79.2, -108.0), (79.2, -36.0),
    (80.9, 0.0), (80.9, 72.0), (80.9, 144.0), (80.9, -144.0), (80.9, -72.0),
];

/// The paper's incident directions (θi, φi), degrees.
pub const PAPER_INCIDENT: [(f64, f64); 3] = [(17.5, 180.0), (37.4, 180.0), (79.2, 180.0)];

/// The 22 view positions left by isotropy with the source at φ = 180°: (θ, φ) ~ (θ, −φ), so one
/// of each mirror pair (φ ≥ 0) remains.
pub fn reduced_views() -> Vec<(f64, f64)> {
    let mut views: Vec<(f64, f64)> = TABLE2.iter().filter(|(_, p)| *p >= 0.0).copied().collect();
    views.dedup();
    views
}

/// The 69 captures: per incident direction, the 22 reduced views and the normal view. (light,
/// view) in degrees.
pub fn paper69_degrees() -> Vec<((f64, f64), (f64, f64))> {
    let mut out = Vec::with_capacity(69);
    for &light in &PAPER_INCIDENT {
        for &view in reduced_views().iter().chain(std::iter::once(&(0.0, 0.0))) {
            out.push((light, view));
        }
    }
    out
}

/// `paper69_degrees` as unit vectors.
pub fn paper69() -> Vec<(DVec3, DVec3)> {
    paper69_degrees()
        .into_iter()
        .map(|((ti, pi), (tr, pr))| (direction(ti.to_radians(), pi.to_radians()), direction(tr.to_radians(), pr.to_radians())))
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
    }
}
