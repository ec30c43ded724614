//! The TSON model, paper eq. 4 (docs/model.md#the-combination): L = k·S + (1 − k)·D, 0 ≤ k ≤ 1.
//! Mirrors `shaders/tson.wgsl`.

use glam::DVec3;

use super::lambert::lambert;
use super::oren_nayar::OnTerms;
use super::torrance_sparrow::TsTerms;
use crate::geometry::cos_theta;

/// Everything the models need that depends only on the light and view directions. Computed once
/// per observation (in f64, also for the GPU fits) and shared by every parameter value.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ObservationGeometry {
    pub ts: TsTerms,
    pub on: OnTerms,
    pub cos_theta_i: f64,
}

impl ObservationGeometry {
    pub fn new(l: DVec3, v: DVec3) -> Self {
        ObservationGeometry { ts: TsTerms::new(l, v), on: OnTerms::new(l, v), cos_theta_i: cos_theta(l) }
    }

    /// L(σ, k), eq. 4.
    pub fn tson(&self, sigma: f64, k: f64, interreflection: bool) -> f64 {
        k * self.ts.value(sigma) + (1.0 - k) * self.on.value(sigma, interreflection)
    }

    /// ∂L/∂σ.
    pub fn tson_dsigma(&self, sigma: f64, k: f64, interreflection: bool) -> f64 {
        k * self.ts.dsigma(sigma) + (1.0 - k) * self.on.dsigma(sigma, interreflection)
    }

    /// ∂L/∂k = S − D.
    pub fn tson_dk(&self, sigma: f64, interreflection: bool) -> f64 {
        self.ts.value(sigma) - self.on.value(sigma, interreflection)
    }

    pub fn lambert(&self) -> f64 {
        lambert(self.cos_theta_i)
    }
}
