//! `tson captures check`: what a fit of a capture set will see, without fitting — its captures,
//! the distinct light and view directions, each capture's saturated and masked fractions on the
//! texel grid, and whether its design can determine each model.
//!
//! A model with p free parameters (`FitModel::n_params` in the scaled form) needs at least p
//! distinct geometries among the captures that have valid pixels: an isotropic model sees a
//! capture only through (θi, θr, |φi − φr|), and by reciprocity not the order of θi and θr, so
//! captures that agree in those are one geometry. TSON also needs its specular lobe sampled:
//! some valid capture whose half vector lies within `MIRROR_HALF_ANGLE_DEG` of the sample's
//! normal (its view within about twice that of the light's mirror direction).

use glam::DVec3;
use rayon::prelude::*;

use super::CaptureSet;
use crate::fit::{FitModel, Form};
use crate::geometry::Angles;
use crate::Result;

/// The half-vector angle from the normal within which a capture samples the specular lobe,
/// degrees: the lobes of the paper's glossy samples (σ ≈ 0.1 rad, 6°) are mostly inside it.
pub const MIRROR_HALF_ANGLE_DEG: f64 = 10.0;

/// One capture as the fit will see it.
#[derive(Clone, Debug, PartialEq)]
pub struct CaptureStats {
    pub file: String,
    /// Files of the capture: 1, or the exposures of its bracket.
    pub files: usize,
    pub light: Angles,
    pub view: Angles,
    /// Fraction of its texels with a channel saturated in every exposure.
    pub saturated: f64,
    /// Fraction of its texels with a channel masked for any reason (saturated, black, outside
    /// its view, no light in the flat field).
    pub masked: f64,
    /// The half vector's angle from the normal, degrees.
    pub half_angle_deg: f64,
}

/// Whether the design can determine one model, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelDesign {
    pub model: FitModel,
    pub determined: bool,
    pub reason: String,
}

/// What `check` found.
#[derive(Clone, Debug)]
pub struct SetCheck {
    /// (width, height, channels) of the texel grid.
    pub grid: (usize, usize, usize),
    pub captures: Vec<CaptureStats>,
    /// The distinct light directions, in the order of their first capture.
    pub lights: Vec<Angles>,
    pub views: Vec<Angles>,
    pub models: Vec<ModelDesign>,
}

/// The angle between the half vector of (l, v) and the normal, degrees.
fn half_angle_deg(l: DVec3, v: DVec3) -> f64 {
    let h = (l + v).normalize_or_zero();
    h.z.clamp(-1.0, 1.0).acos().to_degrees()
}

fn distinct(directions: impl Iterator<Item = Angles>) -> Vec<Angles> {
    let mut out: Vec<Angles> = Vec::new();
    for a in directions {
        if !out.iter().any(|b| b.same_direction(&a)) {
            out.push(a);
        }
    }
    out
}

/// An isotropic, reciprocal model's view of a capture: (smaller θ, larger θ, |Δφ| folded to
/// [0°, 180°]; 0 where either θ is 0), rounded to 0.01°.
fn geometry_key(light: Angles, view: Angles) -> (i64, i64, i64) {
    let r = |x: f64| (x * 100.0).round() as i64;
    let dphi = if light.theta < 1e-9 || view.theta < 1e-9 {
        0.0
    } else {
        let d = (light.phi - view.phi).rem_euclid(360.0);
        d.min(360.0 - d)
    };
    (r(light.theta.min(view.theta)), r(light.theta.max(view.theta)), r(dphi))
}

/// Whether captures at `valid` (light, view) pairs determine each model (see the module's text).
pub fn model_designs(valid: &[(Angles, Angles)]) -> Vec<ModelDesign> {
    let mut keys: Vec<(i64, i64, i64)> = valid.iter().map(|(l, v)| geometry_key(*l, *v)).collect();
    keys.sort();
    keys.dedup();
    let geometries = keys.len();
    let lobe =
        valid.iter().filter(|(l, v)| half_angle_deg(l.direction(), v.direction()) <= MIRROR_HALF_ANGLE_DEG).count();
    FitModel::ALL
        .iter()
        .map(|&model| {
            let p = model.n_params(Form::Scaled);
            let (determined, reason) = if geometries < p {
                (false, format!("{geometries} distinct geometries among the valid captures; it has {p} parameters"))
            } else if model == FitModel::Tson && lobe == 0 {
                (
                    false,
                    format!(
                        "no valid capture samples the specular lobe (a view within about {}° of a light's mirror \
                         direction)",
                        2.0 * MIRROR_HALF_ANGLE_DEG
                    ),
                )
            } else if model == FitModel::Tson {
                (
                    true,
                    format!(
                        "{geometries} distinct geometries for {p} parameters; {lobe} capture(s) in the specular lobe"
                    ),
                )
            } else {
                (true, format!("{geometries} distinct geometries for {p} parameter(s)"))
            };
            ModelDesign { model, determined, reason }
        })
        .collect()
}

/// Reads every capture of `set` onto its texel grid and reports what a fit will see.
pub fn check(set: &CaptureSet) -> Result<SetCheck> {
    let grid = set.grid()?;
    let images = &set.manifest.images;
    let captures: Vec<CaptureStats> = (0..images.len())
        .into_par_iter()
        .map(|j| {
            let plane = set.rectified_plane(j, (grid.0, grid.1))?;
            let c = plane.channels;
            let texels = plane.values.len() / c;
            let (mut saturated, mut masked) = (0usize, 0usize);
            for px in plane.values.chunks(c) {
                saturated += usize::from(px.contains(&f32::INFINITY));
                masked += usize::from(px.iter().any(|v| !v.is_finite()));
            }
            let im = &images[j];
            Ok(CaptureStats {
                file: im.file.clone(),
                files: 1 + im.bracket.len(),
                light: im.light,
                view: im.view,
                saturated: saturated as f64 / texels.max(1) as f64,
                masked: masked as f64 / texels.max(1) as f64,
                half_angle_deg: half_angle_deg(im.light.direction(), im.view.direction()),
            })
        })
        .collect::<Result<_>>()?;
    let valid: Vec<(Angles, Angles)> = captures.iter().filter(|c| c.masked < 1.0).map(|c| (c.light, c.view)).collect();
    Ok(SetCheck {
        grid,
        lights: distinct(images.iter().map(|im| im.light)),
        views: distinct(images.iter().map(|im| im.view)),
        models: model_designs(&valid),
        captures,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn a(theta: f64, phi: f64) -> Angles {
        Angles { theta, phi }
    }

    fn determined(valid: &[(Angles, Angles)]) -> Vec<bool> {
        model_designs(valid).iter().map(|m| m.determined).collect()
    }

    #[test]
    fn each_model_needs_its_parameters_in_distinct_geometries_and_tson_its_lobe() {
        // One capture: Lambert only.
        assert_eq!(determined(&[(a(30.0, 180.0), a(0.0, 0.0))]), [true, false, false]);
        // Two captures that an isotropic, reciprocal model cannot tell apart (the azimuths turned
        // together; light and view exchanged) are one geometry.
        let same = [(a(30.0, 180.0), a(20.0, 0.0)), (a(30.0, 90.0), a(20.0, -90.0)), (a(20.0, 0.0), a(30.0, 180.0))];
        assert_eq!(determined(&same), [true, false, false]);
        // Three geometries, none near the mirror direction: not TSON.
        let off = [(a(30.0, 180.0), a(0.0, 0.0)), (a(30.0, 180.0), a(60.0, 180.0)), (a(30.0, 180.0), a(45.0, 90.0))];
        let designs = model_designs(&off);
        assert_eq!(designs.iter().map(|m| m.determined).collect::<Vec<_>>(), [true, true, false]);
        assert!(designs[2].reason.contains("specular lobe"), "{}", designs[2].reason);
        // A view at the mirror direction samples the lobe.
        let lobe = [off[0], off[1], (a(30.0, 180.0), a(32.0, 0.0))];
        assert_eq!(determined(&lobe), [true, true, true]);
    }
}
