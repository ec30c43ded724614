//! The numerical hard cases every fit path must survive (`tson bench` prints them, the tests
//! assert them): grazing directions at 89.9°, θi = θr, θ = 0 with any azimuth, σ at 10⁻³ and at its
//! bound, k at 0 and 1, albedo 0, values of 10⁻³⁰ and 10³⁰, every observation masked, NaN and Inf.
//! Whatever the status, no output may be non-finite.

use glam::DVec3;

use crate::fit::{Design, FitModel, FitResult, Form, SIGMA_MAX};
use crate::geometry::direction;

pub struct HardCase {
    pub name: &'static str,
    pub design: Design,
    pub values: Vec<f64>,
    pub weights: Option<Vec<f64>>,
}

fn pairs(degrees: &[(f64, f64, f64, f64)]) -> Vec<(DVec3, DVec3)> {
    degrees
        .iter()
        .map(|&(ti, pi, tr, pr)| {
            (direction(ti.to_radians(), pi.to_radians()), direction(tr.to_radians(), pr.to_radians()))
        })
        .collect()
}

fn case(
    name: &'static str,
    degrees: &[(f64, f64, f64, f64)],
    truth: (f64, f64, f64),
    transform: impl Fn(usize, f64) -> f64,
    weights: Option<Vec<f64>>,
) -> HardCase {
    let design = Design::new(&pairs(degrees), Form::Scaled, false);
    let values =
        (0..design.len()).map(|j| transform(j, design.predict(j, FitModel::Tson, truth.0, truth.1, truth.2))).collect();
    HardCase { name, design, values, weights }
}

/// The cases, each a design and one texel's values (and weights).
pub fn hard_cases() -> Vec<HardCase> {
    let paper: Vec<(f64, f64, f64, f64)> =
        crate::plan::paper69_degrees().into_iter().map(|((a, b), (c, d))| (a, b, c, d)).collect();
    let grazing: Vec<_> =
        (0..40).map(|i| (89.9, 180.0 - 9.0 * i as f64, 89.9 - 0.02 * i as f64, 4.5 * i as f64)).collect();
    let equal: Vec<_> = (0..40)
        .map(|i| {
            let t = 2.0 + 2.1 * i as f64;
            (t, 180.0, t, if i % 2 == 0 { 0.0 } else { 180.0 })
        })
        .collect();
    let normal: Vec<_> = (0..40)
        .map(|i| {
            if i % 2 == 0 {
                (0.0, 37.0 * i as f64, 10.0 + 2.0 * i as f64, 0.0)
            } else {
                (15.0 + 1.5 * i as f64, 180.0, 0.0, 53.0 * i as f64)
            }
        })
        .collect();
    let id = |_: usize, v: f64| v;
    let m = paper.len();
    vec![
        case("directions at 89.9°", &grazing, (0.3, 0.2, 1.0), id, None),
        case("θi = θr (mirror and retro)", &equal, (0.3, 0.2, 1.0), id, None),
        case("θ = 0 with any azimuth", &normal, (0.3, 0.2, 1.0), id, None),
        case("σ = 10⁻³", &paper, (1e-3, 0.3, 1.0), id, None),
        case("σ at its bound", &paper, (SIGMA_MAX, 0.3, 1.0), id, None),
        case("k = 0", &paper, (0.3, 0.0, 1.0), id, None),
        case("k = 1", &paper, (0.3, 1.0, 1.0), id, None),
        case("albedo 0", &paper, (0.3, 0.2, 0.0), id, None),
        case("values of 10⁻³⁰", &paper, (0.3, 0.2, 1e-30), id, None),
        case("values of 10³⁰", &paper, (0.3, 0.2, 1e30), id, None),
        case("every observation masked", &paper, (0.3, 0.2, 1.0), id, Some(vec![0.0; m])),
        case("a NaN value", &paper, (0.3, 0.2, 1.0), |j, v| if j == 5 { f64::NAN } else { v }, None),
        case("an infinite value", &paper, (0.3, 0.2, 1.0), |j, v| if j == 5 { f64::INFINITY } else { v }, None),
        case(
            "NaN and Inf under weight 0",
            &paper,
            (0.3, 0.2, 1.0),
            |j, v| match j {
                5 => f64::NAN,
                6 => f64::INFINITY,
                _ => v,
            },
            Some((0..m).map(|j| if j == 5 || j == 6 { 0.0 } else { 1.0 }).collect()),
        ),
    ]
}

/// Every number a result reports is finite (standard errors may be absent).
pub fn all_finite(r: &FitResult) -> bool {
    [r.sigma, r.k, r.scale, r.cost, r.rms, r.bic].iter().all(|v| v.is_finite())
        && [r.stderr.sigma, r.stderr.k, r.stderr.scale].iter().flatten().all(|v| v.is_finite())
}
