//! Oren–Nayar rough diffuse term D, paper eq. 3 (docs/model.md#oren-nayar), with ρ = E0 = 1, and the optional
//! interreflection term L2 of Oren & Nayar (1994). Mirrors `shaders/oren_nayar.wgsl`.
//!
//!   D = (1/π) cos θi [C1 + cos(φr−φi) C2 tan β + (1 − |cos(φr−φi)|) C3 tan((α+β)/2)]
//!
//! With s = σ² every σ-dependence is a ratio s/(s + a), so D factors into direction-only constants
//! (`OnTerms`, once per observation) and rational functions of s:
//!
//!   D(σ) = c · (1 − 0.5 s/(s+0.33)) + e · s/(s+0.09) [+ ir · s/(s+0.13)]

use std::f64::consts::PI;

use glam::DVec3;

use crate::constants::{ON_C1_GAIN, ON_C1_SIGMA2, ON_C23_SIGMA2, ON_C2_GAIN, ON_C3_GAIN, ON_L2_GAIN, ON_L2_SIGMA2};
use crate::geometry::{cos_delta_phi, cos_theta, polar_angle, sin_theta};

/// The direction-only part of D for one observation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct OnTerms {
    /// cos θi / π: the weight of C1.
    pub c: f64,
    /// The C2 and C3 angular parts, times 0.45 resp. 0.125 and cos θi / π.
    pub e: f64,
    /// The L2 angular part: 0.17 cos θi (1 − cos(φr−φi)(2β/π)²) / π.
    pub ir: f64,
}

impl OnTerms {
    pub fn new(l: DVec3, v: DVec3) -> Self {
        let cos_i = cos_theta(l);
        let cos_phi = cos_delta_phi(l, v);
        // α = max(θi, θr), β = min(θi, θr), each with its own direction's sine and cosine: every
        // trigonometric factor below is then a ratio of components, with no sin/cos/tan call.
        let (a, b) = if cos_theta(v) > cos_theta(l) { (l, v) } else { (v, l) };
        let (alpha, beta) = (polar_angle(a), polar_angle(b));
        let (sin_alpha, sin_beta) = (sin_theta(a), sin_theta(b));
        let (cos_alpha, cos_beta) = (cos_theta(a), cos_theta(b));
        let beta_frac = 2.0 * beta / PI;

        // C2's angular factor: sin α, less (2β/π)³ when the directions face away from each other.
        let mut c2_angle = sin_alpha;
        if cos_phi < 0.0 {
            c2_angle -= beta_frac.powi(3);
        }
        // cos θi · tan β = sin β · (cos θi / cos β), and cos θi ≤ cos β: bounded by sin β, 0/0-free.
        let ratio_beta = if cos_i < cos_beta { cos_i / cos_beta } else { 1.0 };
        // cos θi · tan((α+β)/2), with tan((α+β)/2) = (sin α + sin β)/(cos α + cos β): no
        // cancellation, and cos θi is one of the two cosines, so the quotient is ≤ sin α + sin β ≤ 2.
        // Where both directions are grazing (0/0) it takes its limit along θi = θr, which is 1.
        let cos_sum = cos_alpha + cos_beta;
        let ci_tan_mid = if cos_sum > 0.0 { cos_i * (sin_alpha + sin_beta) / cos_sum } else { 1.0 };
        let c3_angle = 4.0 * alpha * beta / (PI * PI);

        OnTerms {
            c: cos_i / PI,
            e: (cos_phi * ON_C2_GAIN * c2_angle * sin_beta * ratio_beta
                + (1.0 - cos_phi.abs()) * ON_C3_GAIN * c3_angle * c3_angle * ci_tan_mid)
                / PI,
            ir: ON_L2_GAIN * cos_i * (1.0 - cos_phi * beta_frac * beta_frac) / PI,
        }
    }

    /// D(σ), eq. 3 (plus L2 when `interreflection`). The σ-only factors are grouped on their own,
    /// as in the shader, where a pass over many observations at one σ computes them once.
    pub fn value(&self, sigma: f64, interreflection: bool) -> f64 {
        let s = sigma * sigma;
        let mut d = self.c * (1.0 - ON_C1_GAIN * (s / (s + ON_C1_SIGMA2))) + self.e * (s / (s + ON_C23_SIGMA2));
        if interreflection {
            d += self.ir * (s / (s + ON_L2_SIGMA2));
        }
        d
    }

    /// ∂D/∂σ = 2σ ∂D/∂s, with ∂/∂s [s/(s+a)] = a/(s+a)².
    pub fn dsigma(&self, sigma: f64, interreflection: bool) -> f64 {
        let s = sigma * sigma;
        let (q1, q2) = (s + ON_C1_SIGMA2, s + ON_C23_SIGMA2);
        let mut d = self.c * (-2.0 * sigma * ON_C1_GAIN * ON_C1_SIGMA2 / (q1 * q1))
            + self.e * (2.0 * sigma * ON_C23_SIGMA2 / (q2 * q2));
        if interreflection {
            let q3 = s + ON_L2_SIGMA2;
            d += self.ir * (2.0 * sigma * ON_L2_SIGMA2 / (q3 * q3));
        }
        d
    }
}
