//! Torrance–Sparrow specular term S, paper eqs. 1–2 (docs/model.md#torrance-sparrow), with F = c = 1.
//! Mirrors `shaders/torrance_sparrow.wgsl`.
//!
//!   S = G · exp(−θa² / (2σ²)) / (cos θr · cos θa),   h = normalize(l + v), cos θa = n·h,
//!   G = min(1, 2(n·h)(n·l)/(v·h), 2(n·h)(n·v)/(v·h))                               (eq. 1)

use glam::DVec3;

use crate::geometry::{cos_theta, polar_angle};

/// The σ-only factor of S's exponent, −1/(2σ²).
pub fn exponent_scale(sigma: f64) -> f64 {
    -0.5 / (sigma * sigma)
}

/// The direction-only part of S for one observation (shared by every σ).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TsTerms {
    /// G / (cos θr · cos θa): bounded everywhere on the hemisphere.
    pub gain: f64,
    /// θa², the squared angle between the half vector and the normal.
    pub theta_a2: f64,
}

impl TsTerms {
    pub fn new(l: DVec3, v: DVec3) -> Self {
        // Degenerate case: l = −v (both grazing, opposite) has no half vector; no facet reflects.
        let sum = l + v;
        let len = sum.length();
        if len <= 0.0 {
            return TsTerms::default();
        }
        let h = sum / len;
        // v·h = l·h = |l + v| / 2 exactly, since |l + v|² = 2 + 2 l·v.
        let vh = 0.5 * len;
        let (nh, nl, nv) = (cos_theta(h), cos_theta(l), cos_theta(v));
        let theta_a = polar_angle(h);
        // G / (cos θr cos θa) is 0/0 at grazing; each branch of eq. 1 is evaluated reduced.
        let m = nl.min(nv);
        let gain = if 2.0 * nh * m < vh {
            if nv <= nl {
                2.0 / vh // masking
            } else {
                2.0 * nl / (vh * nv) // shadowing
            }
        } else {
            1.0 / (nv * nh) // G = 1; here n·v ≥ m > 0 and n·h > 0
        };
        TsTerms { gain, theta_a2: theta_a * theta_a }
    }

    /// S(σ), eq. 2. The σ-only factor is grouped on its own, as in the shader, where a pass over
    /// many observations at one σ computes it once.
    pub fn value(&self, sigma: f64) -> f64 {
        self.value_of(exponent_scale(sigma))
    }

    /// S from the σ-only factor of its exponent, `exponent_scale(σ)`.
    pub fn value_of(&self, exponent_scale: f64) -> f64 {
        self.gain * (self.theta_a2 * exponent_scale).exp()
    }

    /// ∂S/∂σ = S · θa² / σ³.
    pub fn dsigma(&self, sigma: f64) -> f64 {
        self.value(sigma) * (self.theta_a2 * (1.0 / (sigma * sigma * sigma)))
    }
}
