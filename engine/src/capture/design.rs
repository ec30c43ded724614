//! What a capture set's directions can determine (docs/fitting.md#what-a-capture-set-can-determine):
//! for each model, whether the captures that hold valid pixels are enough to fit it, and if not,
//! what is missing. `tson fit` (through `maps::fit::fit_to_folder`) refuses a model the design
//! cannot determine before fitting anything; `DesignCheck` holds the verdict on every model, for a
//! check of a set without fitting to print.
//!
//! A model of p parameters (scaled form: Lambert 1, Oren–Nayar 2, TSON 3) is determined when
//! 1. at least p + 1 captures hold valid pixels: p to solve for, and one more so that the fit has a
//!    residual and standard errors (with p the model interpolates the data, noise and all);
//! 2. they show at least p + 1 distinct geometries (θi, θr, |φi − φr|): the models are isotropic,
//!    so captures that differ only by a rotation about the normal are one observation;
//! 3. for TSON, the specular lobe is sampled: some capture's half vector h = (l + v)/|l + v| lies
//!    within `MIRROR_HALF_ANGLE_DEG` of the normal (its view is near the mirror direction of its
//!    light), else k is a guess;
//! 4. the Jacobian of the model over these captures has full rank at some σ start (JᵀJ of unit
//!    weights, scaled to unit diagonal, has every pivot above `PIVOT_MIN`): e.g. every view along
//!    the normal leaves Oren–Nayar's σ and its albedo confounded.
//!
//! `auto` chooses per texel between the three by BIC, which the interpolating fits of rule 1 would
//! win; it needs what Oren–Nayar needs. Near-field sets are judged by the directions at the
//! sample's centre.

use serde::Serialize;

use super::manifest::Manifest;
use crate::fit::stats::{jacobian_stats, smallest_unit_pivot};
use crate::fit::{Data, Design, FitModel, Form, ModelChoice, DEFAULT_SIGMA_STARTS};
use crate::geometry::{azimuth_difference, Angles};
use crate::{Error, Result};

/// A capture samples the specular lobe when its half vector is within this angle of the normal,
/// degrees: a Torrance–Sparrow lobe of σ = 0.2 rad keeps exp(−tan²15°/(2·0.2²)) ≈ 0.4 of its peak
/// there. The paper's 69 captures come within 5.6°, 8.8° and 1° of it at their three lights.
pub const MIRROR_HALF_ANGLE_DEG: f64 = 15.0;

/// Geometries closer than this in each of θi, θr and |φi − φr|, degrees, are one observation.
const SAME_GEOMETRY_DEG: f64 = 1e-3;

/// The smallest pivot of a unit-diagonal JᵀJ in f64 that counts as full rank: parallel columns
/// leave pivots at rounding level (1e-16), independent ones far above.
const PIVOT_MIN: f64 = 1e-9;

/// The angle between the normal and the half vector of light `l` and view `v`, degrees (90° where
/// they are opposite).
pub fn half_angle_deg(light: &Angles, view: &Angles) -> f64 {
    let h = light.direction() + view.direction();
    if h.length() < 1e-12 {
        return 90.0;
    }
    h.normalize().z.clamp(-1.0, 1.0).acos().to_degrees()
}

/// The mirror direction of a light: the same θ, the opposite azimuth (φ + 180°, in (−180°, 180°]).
pub fn mirror(light: &Angles) -> Angles {
    Angles { theta: light.theta, phi: azimuth_difference(light.phi + 180.0, 0.0) }
}

/// (θi, θr, |φi − φr|) of a capture, degrees: what an isotropic model sees of it (the azimuth
/// difference is 0 where either direction is the normal and it is undefined).
fn geometry(light: &Angles, view: &Angles) -> [f64; 3] {
    let dphi =
        if light.theta == 0.0 || view.theta == 0.0 { 0.0 } else { azimuth_difference(view.phi, light.phi).abs() };
    [light.theta, view.theta, dphi]
}

/// Whether one model can be fitted, and what is missing where it cannot.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModelDesign {
    /// `tson`, `on`, `lambert` or `auto`: the `--model` names.
    pub model: &'static str,
    pub determined: bool,
    /// What the set lacks, for a person (None where determined).
    pub missing: Option<String>,
}

/// The capture nearest to the mirror direction of its light.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NearestMirror {
    /// Its index in the manifest's `images`.
    pub capture: usize,
    pub file: String,
    /// Its half vector's angle from the normal, degrees.
    pub half_angle_deg: f64,
}

/// What a capture set's directions can determine.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DesignCheck {
    pub captures: usize,
    /// Captures with at least one valid texel: the ones the rules count.
    pub usable_captures: usize,
    pub distinct_lights: usize,
    pub distinct_views: usize,
    /// Distinct (θi, θr, |φi − φr|) among the usable captures.
    pub distinct_geometries: usize,
    /// Usable captures whose half vector is within `MIRROR_HALF_ANGLE_DEG` of the normal.
    pub near_mirror_captures: usize,
    pub nearest_mirror: Option<NearestMirror>,
    /// `tson`, `on`, `lambert`, `auto`, in that order.
    pub models: Vec<ModelDesign>,
}

fn distinct(items: impl Iterator<Item = [f64; 3]>) -> usize {
    let mut seen: Vec<[f64; 3]> = Vec::new();
    for g in items {
        if !seen.iter().any(|s| s.iter().zip(&g).all(|(a, b)| (a - b).abs() < SAME_GEOMETRY_DEG)) {
            seen.push(g);
        }
    }
    seen.len()
}

fn distinct_directions<'a>(items: impl Iterator<Item = &'a Angles>) -> usize {
    let mut seen: Vec<&Angles> = Vec::new();
    for a in items {
        if !seen.iter().any(|s| s.same_direction(a)) {
            seen.push(a);
        }
    }
    seen.len()
}

/// Whether the model's Jacobian over `design` has full rank at some σ start.
fn full_rank(design: &Design, model: FitModel) -> bool {
    let zeros = vec![0.0; design.len()];
    let data = Data { values: &zeros, weights: None };
    let columns: Vec<usize> = (0..model.fitted_params(Form::Scaled).len()).collect();
    DEFAULT_SIGMA_STARTS.iter().any(|&sigma| {
        let stats = jacobian_stats(design, data, model, sigma, 0.5, 1.0);
        smallest_unit_pivot(&stats.jtj, &columns) > PIVOT_MIN
    })
}

impl DesignCheck {
    /// The verdict on `manifest`'s directions, counting the captures for which `usable` holds
    /// (those with valid pixels; all of them where the pixels are not read yet).
    pub fn of(manifest: &Manifest, usable: &[bool]) -> DesignCheck {
        let images = &manifest.images;
        let used: Vec<usize> = (0..images.len()).filter(|&j| usable.get(j).copied().unwrap_or(true)).collect();
        let geometries = distinct(used.iter().map(|&j| geometry(&images[j].light, &images[j].view)));
        let half = |j: usize| half_angle_deg(&images[j].light, &images[j].view);
        let nearest = used.iter().copied().min_by(|&a, &b| half(a).total_cmp(&half(b)));
        let near_mirror = used.iter().filter(|&&j| half(j) <= MIRROR_HALF_ANGLE_DEG).count();
        let pairs: Vec<_> = used.iter().map(|&j| (images[j].light.direction(), images[j].view.direction())).collect();
        let design = Design::new(&pairs, Form::Scaled, false);
        let masked = images.len() - used.len();
        let verdict = |model: FitModel| -> Option<String> {
            let p = model.n_params(Form::Scaled);
            let need = p + 1;
            if used.len() < need {
                let wholly = if masked > 0 {
                    format!(" ({masked} of {} are wholly masked: saturated, black or outside the view)", images.len())
                } else {
                    String::new()
                };
                return Some(format!(
                    "it has {p} parameters and needs at least {need} captures with valid pixels (one more than its \
                     parameters, to leave a residual and standard errors); the set has {}{wholly}",
                    used.len()
                ));
            }
            if geometries < need {
                if geometries == 1 {
                    let [ti, tr, dphi] = geometry(&images[used[0]].light, &images[used[0]].view);
                    return Some(format!(
                        "all {} captures see the sample under one geometry (θi {ti}°, θr {tr}°, |φi − φr| {dphi}°): \
                         rotated about the normal they are one observation to an isotropic model, which needs {need} \
                         distinct ones",
                        used.len()
                    ));
                }
                return Some(format!(
                    "it needs at least {need} distinct geometries (θi, θr, |φi − φr|; captures that differ only by \
                     a rotation about the normal are one observation); the set has {geometries}"
                ));
            }
            if model == FitModel::Tson && near_mirror == 0 {
                let n = nearest.expect("captures");
                return Some(format!(
                    "it needs the specular lobe sampled: a view within {MIRROR_HALF_ANGLE_DEG}° (half-vector angle \
                     from the normal) of the mirror direction of its light; the nearest is images[{n}] ({}) at {:.1}°",
                    images[n].file,
                    half(n)
                ));
            }
            if !full_rank(&design, model) {
                return Some(
                    "its parameters are not separable on these directions (JᵀJ is singular at every σ start: every \
                     view along the normal, for example, confounds Oren–Nayar's σ with the albedo)"
                        .to_string(),
                );
            }
            None
        };
        let mut models: Vec<ModelDesign> = [FitModel::Tson, FitModel::OrenNayar, FitModel::Lambert]
            .into_iter()
            .map(|m| {
                let missing = verdict(m);
                ModelDesign { model: m.name(), determined: missing.is_none(), missing }
            })
            .collect();
        let on = models[1].missing.clone();
        models.push(ModelDesign {
            model: "auto",
            determined: on.is_none(),
            missing: on
                .map(|why| format!("it chooses between lambert, on and tson per texel and needs what on needs: {why}")),
        });
        DesignCheck {
            captures: images.len(),
            usable_captures: used.len(),
            distinct_lights: distinct_directions(images.iter().map(|im| &im.light)),
            distinct_views: distinct_directions(images.iter().map(|im| &im.view)),
            distinct_geometries: geometries,
            near_mirror_captures: near_mirror,
            nearest_mirror: nearest.map(|j| NearestMirror {
                capture: j,
                file: images[j].file.clone(),
                half_angle_deg: half(j),
            }),
            models,
        }
    }

    /// The verdict on one `--model` name (`tson`, `on`, `lambert`, `auto`).
    pub fn model(&self, name: &str) -> Option<&ModelDesign> {
        self.models.iter().find(|m| m.model == name)
    }

    /// Ok where the design determines `choice`; else an input error on `manifest_path` saying
    /// what is missing and which models the set can fit instead.
    pub fn require(&self, choice: ModelChoice, manifest_path: &std::path::Path) -> Result<()> {
        let name = match choice {
            ModelChoice::Fixed(m) => m.name(),
            ModelChoice::Auto => "auto",
        };
        let verdict = self.model(name).expect("every model has a verdict");
        let Some(missing) = &verdict.missing else {
            return Ok(());
        };
        let others: Vec<String> = self
            .models
            .iter()
            .filter(|m| m.determined && m.model != name)
            .map(|m| format!("--model {}", m.model))
            .collect();
        let instead = match others.as_slice() {
            [] => "no model can be fitted to it: add captures from other directions".to_string(),
            [one] => format!("this set can be fitted with {one}"),
            [first @ .., last] => format!("this set can be fitted with {} or {last}", first.join(", ")),
        };
        Err(Error::invalid(
            manifest_path.display().to_string(),
            format!("--model {name} cannot be determined by this capture set: {missing}; {instead}"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::capture::manifest::{ImageEntry, Sample};

    fn angles(theta: f64, phi: f64) -> Angles {
        Angles { theta, phi }
    }

    /// (light θ, φ), (view θ, φ) in degrees.
    type Pair = ((f64, f64), (f64, f64));

    fn manifest(pairs: &[Pair]) -> Manifest {
        let sample = Sample {
            name: "x".into(),
            width_mm: 1.0,
            height_mm: 1.0,
            camera_distance_mm: None,
            light_distance_mm: None,
        };
        let images = pairs
            .iter()
            .enumerate()
            .map(|(j, &(l, v))| ImageEntry::new(format!("{j:03}.png"), angles(l.0, l.1), angles(v.0, v.1)))
            .collect();
        Manifest::new(sample, images)
    }

    fn determined(check: &DesignCheck) -> Vec<&'static str> {
        check.models.iter().filter(|m| m.determined).map(|m| m.model).collect()
    }

    #[test]
    fn the_papers_captures_determine_every_model() {
        let check = DesignCheck::of(&manifest(&crate::plan::paper69_degrees()), &[]);
        assert_eq!(determined(&check), ["tson", "on", "lambert", "auto"]);
        assert_eq!((check.captures, check.distinct_lights, check.distinct_geometries), (69, 3, 69));
        let nearest = check.nearest_mirror.unwrap();
        assert!(nearest.half_angle_deg < 1.0, "{nearest:?}");
    }

    #[test]
    fn each_rule_refuses_what_it_should_and_names_what_is_missing() {
        // Two captures: too few for TSON (3 parameters + 1) and Oren–Nayar (2 + 1).
        let two = manifest(&[((30.0, 180.0), (30.0, 0.0)), ((30.0, 180.0), (40.0, 0.0))]);
        let check = DesignCheck::of(&two, &[]);
        assert_eq!(determined(&check), ["lambert"]);
        let e =
            check.require(ModelChoice::Fixed(FitModel::Tson), Path::new("s/captures.json")).unwrap_err().to_string();
        assert!(e.contains("s/captures.json") && e.contains("at least 4 captures") && e.contains("has 2"), "{e}");
        assert!(e.ends_with("this set can be fitted with --model lambert"), "{e}");
        // The same five captures rotated about the normal: one geometry.
        let rotated: Vec<_> = (0..5).map(|i| ((30.0, 72.0 * i as f64), (30.0, 72.0 * i as f64 + 180.0))).collect();
        let check = DesignCheck::of(&manifest(&rotated), &[]);
        assert_eq!((check.distinct_geometries, check.distinct_lights), (1, 5));
        assert!(determined(&check).is_empty());
        let e = check.require(ModelChoice::Fixed(FitModel::Lambert), Path::new("c.json")).unwrap_err().to_string();
        assert!(e.contains("one geometry") && e.contains("no model can be fitted"), "{e}");
        // Views far from the mirror direction: everything but TSON.
        let off: Vec<_> = (0..6).map(|i| ((40.0, 180.0), (20.0 + 10.0 * i as f64, 180.0))).collect();
        let check = DesignCheck::of(&manifest(&off), &[]);
        assert_eq!(determined(&check), ["on", "lambert", "auto"]);
        let e = check.require(ModelChoice::Fixed(FitModel::Tson), Path::new("c.json")).unwrap_err().to_string();
        assert!(e.contains("specular lobe") && e.contains("images[0] (000.png) at 30.0°"), "{e}");
        assert!(e.ends_with("--model on, --model lambert or --model auto"), "{e}");
        // One mirror view makes TSON determined; masking it out (no valid pixel) undoes that.
        let mut with_mirror = off.clone();
        with_mirror.push(((40.0, 180.0), (40.0, 0.0)));
        assert_eq!(determined(&DesignCheck::of(&manifest(&with_mirror), &[]))[0], "tson");
        let usable: Vec<bool> = (0..7).map(|j| j < 6).collect();
        let check = DesignCheck::of(&manifest(&with_mirror), &usable);
        assert_eq!((check.usable_captures, determined(&check)[0]), (6, "on"));
        // Every view along the normal, the lights beyond 30°: Oren–Nayar's σ and albedo are one,
        // and no half vector is within 15° of the normal.
        let overhead: Vec<_> = (0..6).map(|i| ((34.0 + 10.0 * i as f64, 0.0), (0.0, 0.0))).collect();
        let check = DesignCheck::of(&manifest(&overhead), &[]);
        assert_eq!(determined(&check), ["lambert"]);
        assert!(check.model("on").unwrap().missing.as_ref().unwrap().contains("not separable"), "{check:?}");
        assert!(check.model("auto").unwrap().missing.as_ref().unwrap().contains("needs what on needs"));
    }

    #[test]
    fn half_angles_and_mirrors() {
        assert!(half_angle_deg(&angles(30.0, 180.0), &angles(30.0, 0.0)) < 1e-6);
        assert!((half_angle_deg(&angles(30.0, 0.0), &angles(0.0, 0.0)) - 15.0).abs() < 1e-9);
        assert_eq!(mirror(&angles(17.5, 180.0)), angles(17.5, 0.0));
        assert_eq!(mirror(&angles(20.0, 90.0)), angles(20.0, -90.0));
    }

    use std::path::Path;
}
