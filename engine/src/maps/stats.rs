//! The counts and medians of a fit, read off its maps: texels per status and per model, and the
//! medians of σ, k, the albedo (for colour fits, of the albedos' Rec. 709 luminance) and the RMS,
//! over the finite values of all texels. summary.json records them as `stats`; the warnings after
//! a fit (`warnings`) are judged on them.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::Maps;
use crate::fit::{FitModel, Status};

/// Counts and medians of a fit.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MapStats {
    pub texels: usize,
    /// Texels per status name (`fit::Status::name`).
    pub status: BTreeMap<String, usize>,
    /// Texels per model name (`fit::FitModel::name`).
    pub model: BTreeMap<String, usize>,
    pub median_sigma: f64,
    pub median_k: f64,
    pub median_albedo: f64,
    pub median_rms: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return 0.0;
    }
    let middle = v.len() / 2;
    *v.select_nth_unstable_by(middle, f64::total_cmp).1
}

impl MapStats {
    /// Counts per status and model, and the medians, read off finished maps.
    pub fn of(maps: &Maps) -> MapStats {
        let layer = |name: &str| maps.get(name).unwrap_or(&[]);
        let mut stats = MapStats { texels: maps.width * maps.height, ..Default::default() };
        // Counted by code, named once per code.
        let counts = |name: &str| {
            let mut by_code = std::collections::BTreeMap::<u32, usize>::new();
            for &code in layer(name) {
                *by_code.entry(code as u32).or_default() += 1;
            }
            by_code
        };
        for (code, count) in counts("status") {
            let name = Status::from_code(code).map_or("unknown", Status::name);
            *stats.status.entry(name.to_string()).or_default() += count;
        }
        for (code, count) in counts("model") {
            *stats.model.entry(FitModel::from_code(code).name().to_string()).or_default() += count;
        }
        let values = |name: &str| layer(name).iter().map(|&v| v as f64).collect::<Vec<_>>();
        stats.median_sigma = median(values("sigma"));
        stats.median_k = median(values("k"));
        stats.median_albedo = if maps.get("albedo").is_some() {
            median(values("albedo"))
        } else {
            let (r, g, b) = (layer("albedo.R"), layer("albedo.G"), layer("albedo.B"));
            median((0..r.len()).map(|i| 0.2126 * r[i] as f64 + 0.7152 * g[i] as f64 + 0.0722 * b[i] as f64).collect())
        };
        stats.median_rms = median(values("rms"));
        stats
    }
}
