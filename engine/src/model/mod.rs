//! The reflectance models, one file per term as in `shaders/` (same names): `torrance_sparrow`
//! (S), `oren_nayar` (D), `lambert`, and `tson` (their combination, L = kS + (1−k)D).
//!
//! Each term splits into a direction-only part, computed once per observation
//! ([`ObservationGeometry`]), and a cheap function of the parameters: the hoisting that makes
//! fitting millions of texels sharing one set of directions fast.

pub mod lambert;
pub mod oren_nayar;
pub mod torrance_sparrow;
pub mod tson;

use glam::DVec3;

use crate::constants::{
    FLAG_BRDF, FLAG_INTERREFLECTION, FLAG_NORMALIZED, MODEL_LAMBERT, MODEL_OREN_NAYAR, MODEL_TORRANCE_SPARROW,
    MODEL_TSON,
};
use crate::geometry::NORMAL;
pub use tson::ObservationGeometry;

/// Which model to evaluate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Model {
    /// L = kS + (1−k)D (eq. 4).
    Tson,
    /// S alone (eq. 2).
    TorranceSparrow,
    /// D alone (eq. 3).
    OrenNayar,
    /// cos θi / π.
    Lambert,
}

impl Model {
    pub const ALL: [Model; 4] = [Model::Tson, Model::TorranceSparrow, Model::OrenNayar, Model::Lambert];

    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Model::Tson => "tson",
            Model::TorranceSparrow => "ts",
            Model::OrenNayar => "on",
            Model::Lambert => "lambert",
        }
    }

    pub fn from_name(name: &str) -> Option<Model> {
        Model::ALL.into_iter().find(|m| m.name() == name)
    }

    /// The identifier the shaders use (`MODEL_*` in `shaders/constants.wgsl`).
    pub fn shader_id(self) -> u32 {
        match self {
            Model::Tson => MODEL_TSON,
            Model::TorranceSparrow => MODEL_TORRANCE_SPARROW,
            Model::OrenNayar => MODEL_OREN_NAYAR,
            Model::Lambert => MODEL_LAMBERT,
        }
    }

    pub fn uses_sigma(self) -> bool {
        self != Model::Lambert
    }

    pub fn uses_k(self) -> bool {
        self == Model::Tson
    }

    /// Radiance for unit head-on irradiance (docs/model.md#the-combination).
    pub fn radiance(self, g: &ObservationGeometry, sigma: f64, k: f64, interreflection: bool) -> f64 {
        match self {
            Model::Tson => g.tson(sigma, k, interreflection),
            Model::TorranceSparrow => g.ts.value(sigma),
            Model::OrenNayar => g.on.value(sigma, interreflection),
            Model::Lambert => g.lambert(),
        }
    }

    /// ∂radiance/∂σ.
    pub fn radiance_dsigma(self, g: &ObservationGeometry, sigma: f64, k: f64, interreflection: bool) -> f64 {
        match self {
            Model::Tson => g.tson_dsigma(sigma, k, interreflection),
            Model::TorranceSparrow => g.ts.dsigma(sigma),
            Model::OrenNayar => g.on.dsigma(sigma, interreflection),
            Model::Lambert => 0.0,
        }
    }
}

impl std::fmt::Display for Model {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What quantity to report, beyond the model and its parameters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EvalOptions {
    /// Add Oren–Nayar's interreflection term L2 to D.
    pub interreflection: bool,
    /// BRDF (radiance / cos θi) instead of radiance.
    pub brdf: bool,
    /// Divide by the value at the normal view θr = 0 for the same light (docs/model.md#normalized-radiance).
    pub normalized: bool,
}

impl EvalOptions {
    /// The shaders' `flags` word.
    pub fn shader_flags(self) -> u32 {
        (if self.interreflection { FLAG_INTERREFLECTION } else { 0 })
            | (if self.brdf { FLAG_BRDF } else { 0 })
            | (if self.normalized { FLAG_NORMALIZED } else { 0 })
    }
}

/// The value asked for at one (l, v) pair; the f64 twin of `model_value` in `shaders/tson.wgsl`.
pub fn value(model: Model, opts: EvalOptions, l: DVec3, v: DVec3, sigma: f64, k: f64) -> f64 {
    let radiance = model.radiance(&ObservationGeometry::new(l, v), sigma, k, opts.interreflection);
    if opts.normalized {
        // Same light, so the BRDF's 1/cos θi cancels.
        return radiance / model.radiance(&ObservationGeometry::new(l, NORMAL), sigma, k, opts.interreflection);
    }
    if opts.brdf {
        return radiance / l.z;
    }
    radiance
}
