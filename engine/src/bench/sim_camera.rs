//! A simulated camera in memory, for the planning benchmark: a `simulate` sample's grey
//! (luminance) radiance at any (light, view) and exposure, with the simulator's noise (photon
//! noise noise·√v and read noise noise/10, v in full-scale units), quantized to 16 bits and
//! masked where it saturates, as `tson simulate` writes and `tson fit` reads a capture set —
//! without the files, so that a run can take one capture at a time and refit after each.
//!
//! The noise of a capture depends only on its geometry and exposure (it is seeded by them), so
//! that every plan that takes the same capture sees the same pixels.

use rand::{Rng, SeedableRng};
use rayon::prelude::*;

use crate::fit::{self, Data, Design, FitConfig, FitResult, Form, Refine};
use crate::geometry::Angles;
use crate::model::ObservationGeometry;
use crate::plan::Capture;
use crate::simulate::{truth, Preset, Texel};

pub struct SimCamera {
    pub texels: Vec<Texel>,
    pub noise: f64,
    pub seed: u64,
}

/// One capture's pixels: each texel's radiance (pixel / exposure) and weight (0: saturated).
pub struct Shot {
    pub capture: Capture,
    pub exposure: f64,
    pub values: Vec<f64>,
    pub weights: Vec<f64>,
}

fn mix(mut z: u64) -> u64 {
    // splitmix64's finalizer.
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl SimCamera {
    pub fn new(preset: Preset, size: usize, noise: f64, seed: u64) -> SimCamera {
        SimCamera { texels: truth(preset, size, seed), noise, seed }
    }

    /// Each texel's grey radiance under `c`: a_s·S + albedo·D.
    pub fn radiance(&self, c: &Capture) -> Vec<f64> {
        let g = ObservationGeometry::new(c.light.direction(), c.view.direction());
        self.texels
            .par_iter()
            .map(|t| t.specular() * g.ts.value(t.sigma) + t.grey_albedo() * g.on.value(t.sigma, false))
            .collect()
    }

    /// The exposure `tson simulate` gives a set of these captures: their 90th percentile radiance
    /// at 45 % of full scale.
    pub fn exposure_for(&self, captures: &[Capture]) -> f64 {
        let mut all: Vec<f64> = captures.iter().flat_map(|c| self.radiance(c)).collect();
        all.sort_by(f64::total_cmp);
        0.45 / all[(all.len() * 9) / 10].max(1e-12)
    }

    /// Takes capture `c` at `exposure`.
    pub fn shoot(&self, c: &Capture, exposure: f64) -> Shot {
        let key = [c.light.theta, c.light.phi, c.view.theta, c.view.phi, exposure]
            .iter()
            .fold(self.seed, |h, x| mix(h ^ x.to_bits()));
        let mut rng = rand::rngs::StdRng::seed_from_u64(key);
        let mut normal = move || {
            let (u1, u2): (f64, f64) = (rng.random_range(1e-12..1.0), rng.random());
            (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
        };
        let (mut values, mut weights) = (Vec::with_capacity(self.texels.len()), Vec::with_capacity(self.texels.len()));
        for y in self.radiance(c) {
            let v = y * exposure;
            let noisy = (v + self.noise * (v.max(0.0).sqrt() * normal() + 0.1 * normal())).clamp(1.0 / 65535.0, 1.0);
            let q = (noisy * 65535.0).round();
            // At the format's maximum: masked, as `capture::decode` masks it.
            let saturated = q >= 65535.0;
            values.push(if saturated { 0.0 } else { q / 65535.0 / exposure });
            weights.push(if saturated { 0.0 } else { 1.0 });
        }
        Shot { capture: *c, exposure, values, weights }
    }
}

/// Fits every texel to `shots` as `tson fit` does (TSON, scaled, the best start refined).
pub fn fit_shots(shots: &[Shot], texels: usize) -> Vec<FitResult> {
    let pairs: Vec<_> = shots.iter().map(|s| (s.capture.light.direction(), s.capture.view.direction())).collect();
    let design = Design::new(&pairs, Form::Scaled, false);
    let config = FitConfig { refine: Refine::BestStart, ..Default::default() };
    (0..texels)
        .into_par_iter()
        .map(|i| {
            let values: Vec<f64> = shots.iter().map(|s| s.values[i]).collect();
            let weights: Vec<f64> = shots.iter().map(|s| s.weights[i]).collect();
            fit::fit(&design, Data { values: &values, weights: Some(&weights) }, &config)
        })
        .collect()
}

/// A capture of (θ, φ) pairs in degrees.
pub fn capture((light, view): crate::plan::CaptureDegrees) -> Capture {
    Capture { light: Angles { theta: light.0, phi: light.1 }, view: Angles { theta: view.0, phi: view.1 } }
}
