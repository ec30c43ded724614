//! Where an adaptive run starts and when it stops (docs/planning.md#adaptive-acquisition): a seed
//! of six captures spread over the hemisphere, which determines σ, k and a of any texel well
//! enough to linearize around, and the target standard error of σ and k at the 95th percentile
//! of the texels.

use crate::maps::Maps;
use crate::plan::CaptureDegrees;

/// The seed plan, (light, view) in degrees: two incidences (30° and 60°, in the plane φ = 180°
/// as the paper's), each seen from the normal, from the forward side off the mirror direction
/// and from the side: diffuse, lobe and azimuthal shape, none at a mirror peak that would
/// saturate a glossy sample.
pub const SEED: [CaptureDegrees; 6] = [
    ((30.0, 180.0), (0.0, 0.0)),
    ((30.0, 180.0), (60.0, 0.0)),
    ((30.0, 180.0), (45.0, 90.0)),
    ((60.0, 180.0), (0.0, 0.0)),
    ((60.0, 180.0), (30.0, 0.0)),
    ((60.0, 180.0), (45.0, 135.0)),
];

/// The 95th percentile over the texels of the standard errors of σ and of k (`sigma_stderr`,
/// `k_stderr`): ∞ where a texel's is undefined (−1: on a bound or not determined), so that an
/// undetermined texel never counts as measured well enough.
pub fn stderr_p95(maps: &Maps) -> (f64, f64) {
    let p95 = |name: &str| {
        let Some(layer) = maps.get(name) else { return f64::INFINITY };
        let mut v: Vec<f64> =
            layer.iter().map(|&s| if s >= 0.0 && s.is_finite() { s as f64 } else { f64::INFINITY }).collect();
        if v.is_empty() {
            return f64::INFINITY;
        }
        let i = ((v.len() - 1) as f64 * 0.95).round() as usize;
        *v.select_nth_unstable_by(i, f64::total_cmp).1
    };
    (p95("sigma_stderr"), p95("k_stderr"))
}

/// Whether both percentiles are at or below `target`.
pub fn target_reached(maps: &Maps, target: f64) -> bool {
    let (s, k) = stderr_p95(maps);
    s <= target && k <= target
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_undetermined_texel_counts_as_not_measured_well_enough() {
        let mut maps = Maps::new(20, 1);
        maps.push("sigma_stderr", (0..20).map(|i| 0.001 * i as f32).collect());
        maps.push("k_stderr", vec![0.001; 20]);
        let (s, k) = stderr_p95(&maps);
        assert!((s - 0.018).abs() < 1e-6 && (k - 0.001).abs() < 1e-6, "{s} {k}");
        assert!(target_reached(&maps, 0.02) && !target_reached(&maps, 0.01));
        let mut bad = Maps::new(20, 1);
        bad.push("sigma_stderr", vec![0.001; 20]);
        bad.push("k_stderr", (0..20).map(|i| if i < 2 { -1.0 } else { 0.001 }).collect());
        assert_eq!(stderr_p95(&bad).1, f64::INFINITY, "2 of 20 undefined: above the 95th percentile");
    }
}
