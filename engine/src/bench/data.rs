//! The simulated texels the benchmarks fit: TSON with parameters around the paper's samples, at a
//! design's directions, with multiplicative noise; and random designs over the hemisphere.

use glam::DVec3;

use crate::fit::{Design, FitModel, Form};
use crate::geometry::direction;

/// Texels of known truth.
pub struct Texels {
    pub design: Design,
    /// (σ, k, a) of each texel.
    pub truth: Vec<[f64; 3]>,
    /// Fit-major values (texel i at `[i·m, (i+1)·m)`), f32 as the GPU reads them.
    pub values: Vec<f32>,
}

/// A small, fast generator (xorshift) of uniform numbers in [0, 1), seeded.
pub fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed.max(1);
    move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// `n` texels of TSON, σ ∈ [0.08, 0.58], k ∈ [0.02, 0.42], a ∈ [0.2, 1.0], with multiplicative
/// noise of relative standard deviation `noise` (uniform).
pub fn texels(design: Design, n: usize, seed: u64, noise: f64) -> Texels {
    let mut u = uniform(seed);
    let m = design.len();
    let mut truth = Vec::with_capacity(n);
    let mut values = Vec::with_capacity(n * m);
    for _ in 0..n {
        let t = [0.08 + 0.5 * u(), 0.02 + 0.4 * u(), 0.2 + 0.8 * u()];
        for j in 0..m {
            let factor = 1.0 + noise * (2.0 * u() - 1.0) * 3f64.sqrt();
            values.push((design.predict(j, FitModel::Tson, t[0], t[1], t[2]) * factor) as f32);
        }
        truth.push(t);
    }
    Texels { design, truth, values }
}

/// `m` random (light, view) pairs over the hemisphere (θ ≤ 80°).
pub fn random_design(m: usize, seed: u64) -> Design {
    let mut u = uniform(seed);
    let mut d = || direction((80f64 * u().sqrt()).to_radians(), (360.0 * u()).to_radians());
    let pairs: Vec<(DVec3, DVec3)> = (0..m).map(|_| (d(), d())).collect();
    Design::new(&pairs, Form::Scaled, false)
}

/// The same design with every observation taken twice.
pub fn doubled(d: &Design) -> Design {
    Design {
        geometry: [&d.geometry[..], &d.geometry[..]].concat(),
        normal_geometry: [&d.normal_geometry[..], &d.normal_geometry[..]].concat(),
        factor: [&d.factor[..], &d.factor[..]].concat(),
        ..d.clone()
    }
}

/// Fit-major values with each texel's `count` brightest observations masked (+∞, as a capture
/// set marks a saturated pixel), and the share of observations masked.
pub fn mask_brightest(values: &[f32], m: usize, count: usize) -> (Vec<f32>, f64) {
    let mut out = values.to_vec();
    for row in out.chunks_mut(m.max(1)) {
        let mut order: Vec<usize> = (0..row.len()).collect();
        order.sort_by(|&a, &b| row[b].total_cmp(&row[a]));
        for &j in order.iter().take(count) {
            row[j] = f32::INFINITY;
        }
    }
    (out, count.min(m) as f64 / m.max(1) as f64)
}
