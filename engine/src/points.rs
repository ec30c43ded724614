//! Points files: one sample's measurements as CSV, a row per (light, view) pair —
//! `theta_i,phi_i,theta_r,phi_r,value` in degrees, an optional `weight` (≥ 0; 0 masks the row) and
//! an optional `capture` (the plan index a rig measured the row at). `tson acquire` writes them
//! for a radiometer rig, `tson fit-points` and `tson report` read them; `live.json`, the fit of
//! the points measured so far, is written beside them during a run (`LiveFit`).

use std::path::Path;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::fit::{self, Data, Design, FitConfig, FitModel, Form, ModelChoice, Refine, Status};
use crate::geometry::direction;
use crate::table::CsvTable;
use crate::{Error, Result};

pub const HEADER: &str = "theta_i,phi_i,theta_r,phi_r,value";

/// The rows of a points file, column by column.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Points {
    /// θi, φi, θr, φr of each row, degrees.
    pub degrees: Vec<[f64; 4]>,
    pub values: Vec<f64>,
    /// The `weight` column, where the file has one.
    pub weights: Option<Vec<f64>>,
    /// The `capture` column, where the file has one.
    pub captures: Option<Vec<usize>>,
}

impl Points {
    /// Reads a points file (`-`: standard input); errors name the file, line and column. θi = 90°
    /// is refused for the forms that divide by the irradiance.
    pub fn read(path: &Path, form: Form) -> Result<Points> {
        let csv = CsvTable::read(path, HEADER)?;
        let dirs = csv.direction_columns()?;
        let value_col = csv.require("value")?;
        let (weight_col, capture_col) = (csv.column("weight"), csv.column("capture"));
        let mut points = Points {
            weights: weight_col.map(|_| Vec::new()),
            captures: capture_col.map(|_| Vec::new()),
            ..Default::default()
        };
        for record in &csv.records {
            let [ti, pi, tr, pr] = csv.directions(record, &dirs)?;
            if ti >= 90.0 && form != Form::Scaled {
                return Err(Error::invalid(
                    csv.at(record, "theta_i"),
                    format!(
                        "θi = 90° has no irradiance; the {} form is undefined there",
                        if form == Form::Normalized { "normalized" } else { "BRDF" }
                    ),
                ));
            }
            points.values.push(csv.number(record, value_col, "value")?);
            if let (Some(i), Some(weights)) = (weight_col, points.weights.as_mut()) {
                let w = csv.number(record, i, "weight")?;
                if w < 0.0 {
                    return Err(Error::invalid(csv.at(record, "weight"), format!("weights must be ≥ 0, got {w}")));
                }
                weights.push(w);
            }
            if let (Some(i), Some(captures)) = (capture_col, points.captures.as_mut()) {
                let c = csv.number(record, i, "capture")?;
                if !(c >= 0.0 && c.fract() == 0.0) {
                    return Err(Error::invalid(csv.at(record, "capture"), format!("must be a plan index, got {c}")));
                }
                captures.push(c as usize);
            }
            points.degrees.push([ti, pi, tr, pr]);
        }
        Ok(points)
    }

    /// Writes the points, whole or not at all.
    pub fn write(&self, path: &Path) -> Result<()> {
        let mut text = String::from(HEADER);
        for (name, present) in [("weight", self.weights.is_some()), ("capture", self.captures.is_some())] {
            if present {
                text += ",";
                text += name;
            }
        }
        text.push('\n');
        for (i, [ti, pi, tr, pr]) in self.degrees.iter().enumerate() {
            text += &format!("{ti},{pi},{tr},{pr},{}", self.values[i]);
            if let Some(w) = &self.weights {
                text += &format!(",{}", w[i]);
            }
            if let Some(c) = &self.captures {
                text += &format!(",{}", c[i]);
            }
            text.push('\n');
        }
        crate::files::write_atomic(path, text)
    }

    pub fn len(&self) -> usize {
        self.values.len()
    }

    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// (light, view) unit vectors of each row.
    pub fn pairs(&self) -> Vec<(DVec3, DVec3)> {
        let radians = |t: f64, p: f64| direction(t.to_radians(), p.to_radians());
        self.degrees.iter().map(|d| (radians(d[0], d[1]), radians(d[2], d[3]))).collect()
    }

    /// Each row's weight: the `weight` column, or 1.
    pub fn weight(&self, i: usize) -> f64 {
        self.weights.as_ref().map_or(1.0, |w| w[i])
    }
}

/// `live.json`: the scaled TSON fit (CPU, f64) of the points measured so far, rewritten after
/// every measurement of a radiometer rig's run (`tson acquire --live`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LiveFit {
    pub measurements: usize,
    pub sigma: f64,
    pub k: f64,
    pub scale: f64,
    pub rms: f64,
    pub status: Status,
}

pub const LIVE_FIT: &str = "live.json";

impl LiveFit {
    /// Fits `points` (the best σ start refined).
    pub fn of(points: &Points) -> LiveFit {
        let design = Design::new(&points.pairs(), Form::Scaled, false);
        let config =
            FitConfig { model: ModelChoice::Fixed(FitModel::Tson), refine: Refine::BestStart, ..Default::default() };
        let r = fit::fit(&design, Data { values: &points.values, weights: points.weights.as_deref() }, &config);
        LiveFit { measurements: points.len(), sigma: r.sigma, k: r.k, scale: r.scale, rms: r.rms, status: r.status }
    }

    /// Writes `DIR/live.json` whole or not at all.
    pub fn write(&self, dir: &Path) -> Result<()> {
        crate::files::write_atomic(&dir.join(LIVE_FIT), serde_json::to_string(self).expect("a live fit serializes"))
    }

    pub fn read(dir: &Path) -> Result<LiveFit> {
        let path = dir.join(LIVE_FIT);
        let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
        serde_json::from_str(&text).map_err(|e| Error::invalid(path.display().to_string(), e.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_round_trip_through_their_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("points.csv");
        let points = Points {
            degrees: vec![[17.5, 180.0, 0.0, 0.0], [37.4, 180.0, 49.9, -85.3]],
            values: vec![0.25, 1.5e-3],
            weights: Some(vec![1.0, 0.0]),
            captures: Some(vec![0, 7]),
        };
        points.write(&path).unwrap();
        assert_eq!(Points::read(&path, Form::Scaled).unwrap(), points);
        let bare = Points { weights: None, captures: None, ..points };
        bare.write(&path).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap().lines().next(), Some(HEADER));
        assert_eq!(Points::read(&path, Form::Scaled).unwrap(), bare);
    }

    #[test]
    fn a_live_fit_round_trips() {
        let dir = tempfile::tempdir().unwrap();
        let live = LiveFit { measurements: 9, sigma: 0.3, k: 0.05, scale: 1.2, rms: 1e-4, status: Status::Converged };
        live.write(dir.path()).unwrap();
        assert_eq!(LiveFit::read(dir.path()).unwrap(), live);
    }
}
