//! What each layer of maps.exr (and of a simulation's truth.exr) is, for whoever shows one to a
//! person — the viewer's legends, the previews, the report: what it means, its unit, and how its
//! values read. Most are quantities; `status` and `model` are codes whose names are the engine's
//! own (`fit::Status`, `fit::FitModel`); the standard errors are −1 where undefined (a parameter
//! on a bound, not fitted, or undetermined). docs/capture-format.md#mapsexr has the same table.

use serde::Serialize;

use crate::fit::{FitModel, Status};

/// How a layer's values read.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum LayerValues {
    /// A quantity; where `negative_undefined`, a negative value (−1) means "undefined".
    Quantity { negative_undefined: bool },
    /// A code per texel, each with its name.
    Codes { codes: Vec<LayerCode> },
}

/// One code of a coded layer.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct LayerCode {
    pub code: u32,
    pub name: &'static str,
}

/// A layer as a person is told about it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LayerInfo {
    pub name: String,
    /// What it is, e.g. "σ, the facet slope standard deviation".
    pub meaning: &'static str,
    /// Its unit: "rad", "count", "data" (the unit of value / exposure), or "" where it has none.
    pub unit: &'static str,
    #[serde(flatten)]
    pub values: LayerValues,
}

/// The status codes with their names.
pub fn status_codes() -> Vec<LayerCode> {
    Status::ALL.iter().map(|s| LayerCode { code: s.code(), name: s.name() }).collect()
}

/// The model codes with their names.
pub fn model_codes() -> Vec<LayerCode> {
    FitModel::ALL.iter().map(|m| LayerCode { code: m.code(), name: m.name() }).collect()
}

/// What the layer called `name` is (a layer tson does not write reads as a quantity without unit).
pub fn describe(name: &str) -> LayerInfo {
    let quantity = LayerValues::Quantity { negative_undefined: false };
    let (meaning, unit, values) = match name {
        "sigma" => ("σ, the facet slope standard deviation", "rad", quantity),
        "k" => ("k, the specular fraction", "", quantity),
        "albedo" => ("albedo, the diffuse part a(1 − k)", "", quantity),
        "albedo.R" => ("red albedo, the diffuse part", "", quantity),
        "albedo.G" => ("green albedo, the diffuse part", "", quantity),
        "albedo.B" => ("blue albedo, the diffuse part", "", quantity),
        "specular" => ("specular weight a_s, shared by the channels", "", quantity),
        "rms" => ("RMS residual of the fit", "data", quantity),
        "status" => ("the fit's status", "", LayerValues::Codes { codes: status_codes() }),
        "model" => ("the model kept", "", LayerValues::Codes { codes: model_codes() }),
        "sigma_stderr" => ("standard error of σ", "rad", LayerValues::Quantity { negative_undefined: true }),
        "k_stderr" => ("standard error of k", "", LayerValues::Quantity { negative_undefined: true }),
        "n_valid" => ("observations with positive weight", "count", quantity),
        _ => ("", "", quantity),
    };
    LayerInfo { name: name.to_string(), meaning, unit, values }
}

impl LayerInfo {
    /// Whether `v` is a value of the layer rather than a mark of "undefined" (or not a number).
    pub fn defined(&self, v: f32) -> bool {
        v.is_finite() && !matches!(self.values, LayerValues::Quantity { negative_undefined: true } if v < 0.0)
    }

    /// The codes of a coded layer; None for a quantity.
    pub fn codes(&self) -> Option<&[LayerCode]> {
        match &self.values {
            LayerValues::Codes { codes } => Some(codes),
            LayerValues::Quantity { .. } => None,
        }
    }

    /// The name of code `v` of a coded layer.
    pub fn code_name(&self, v: f32) -> Option<&'static str> {
        self.codes()?.iter().find(|c| c.code as f32 == v).map(|c| c.name)
    }

    /// "σ, the facet slope standard deviation (rad)": the meaning and unit, for a legend's title.
    pub fn title(&self) -> String {
        let what = if self.meaning.is_empty() { self.name.as_str() } else { self.meaning };
        match self.unit {
            "" => what.to_string(),
            "data" => format!("{what} (unit of value / exposure)"),
            unit => format!("{what} ({unit})"),
        }
    }
}

/// The colour of code `code` in a coded layer (d3's category10, the same for every coded layer):
/// what the viewer and the previews draw codes in.
pub fn code_colour(code: u32) -> [u8; 3] {
    let c = colorous::CATEGORY10[code as usize % colorous::CATEGORY10.len()];
    [c.r, c.g, c.b]
}

/// The colour map's colour at `t` in [0, 1] (viridis, clamped): what the previews, the report and
/// the viewer draw quantities in.
pub fn map_colour(t: f64) -> [u8; 3] {
    let c = colorous::VIRIDIS.eval_continuous(t.clamp(0.0, 1.0));
    [c.r, c.g, c.b]
}

/// What a layer's values span: the defined values' smallest and largest (None where there is
/// none), how many texels are undefined, and for a coded layer how many texels have each code.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LayerRange {
    pub min: Option<f32>,
    pub max: Option<f32>,
    pub undefined: usize,
    /// (code, texels) for each code present, in code order; empty for a quantity.
    pub counts: Vec<(u32, usize)>,
}

impl LayerInfo {
    /// The range of `values`, read as this layer's.
    pub fn range(&self, values: &[f32]) -> LayerRange {
        let mut r = LayerRange { min: None, max: None, undefined: 0, counts: Vec::new() };
        let mut counts = std::collections::BTreeMap::<u32, usize>::new();
        for &v in values {
            if !self.defined(v) {
                r.undefined += 1;
                continue;
            }
            r.min = Some(r.min.map_or(v, |m| m.min(v)));
            r.max = Some(r.max.map_or(v, |m| m.max(v)));
            if self.codes().is_some() {
                *counts.entry(v as u32).or_default() += 1;
            }
        }
        r.counts = counts.into_iter().collect();
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_the_engines_own() {
        let status = describe("status");
        for s in Status::ALL {
            assert_eq!(status.code_name(s.code() as f32), Some(s.name()));
        }
        let model = describe("model");
        for m in FitModel::ALL {
            assert_eq!(model.code_name(m.code() as f32), Some(m.name()));
        }
        assert_eq!(status.code_name(9.0), None);
        assert!(describe("sigma").codes().is_none());
    }

    #[test]
    fn minus_one_is_undefined_only_in_the_standard_errors() {
        assert!(!describe("k_stderr").defined(-1.0) && describe("k_stderr").defined(0.01));
        assert!(!describe("sigma_stderr").defined(-1.0));
        assert!(describe("albedo").defined(0.0) && !describe("albedo").defined(f32::NAN));
        assert_eq!(describe("sigma").title(), "σ, the facet slope standard deviation (rad)");
        assert_eq!(describe("rms").title(), "RMS residual of the fit (unit of value / exposure)");
    }

    #[test]
    fn ranges_leave_the_undefined_out_and_count_the_codes() {
        let r = describe("k_stderr").range(&[-1.0, 0.02, -1.0, 0.05, f32::NAN]);
        assert_eq!((r.min, r.max, r.undefined), (Some(0.02), Some(0.05), 3));
        let r = describe("k_stderr").range(&[-1.0; 4]);
        assert_eq!((r.min, r.max, r.undefined), (None, None, 4));
        let r = describe("status").range(&[0.0, 0.0, 2.0, 0.0]);
        assert_eq!(r.counts, vec![(0, 3), (2, 1)]);
        assert_ne!(code_colour(0), code_colour(1));
    }

    #[test]
    fn the_exr_names_the_codes() {
        let mut maps = crate::maps::Maps::new(2, 1);
        maps.push("sigma", vec![0.1, 0.2]);
        maps.push("status", vec![0.0, 2.0]);
        maps.push("model", vec![2.0, 1.0]);
        let path = std::env::temp_dir().join(format!("tson-layers-{}.exr", std::process::id()));
        maps.write_exr(&path).unwrap();
        let meta = exr::meta::MetaData::read_from_file(&path, false).unwrap();
        let _ = std::fs::remove_file(&path);
        let other = &meta.headers[0].own_attributes.other;
        let text = |name: &str| match other.get(&exr::prelude::Text::new_or_panic(name)) {
            Some(exr::prelude::AttributeValue::Text(t)) => t.to_string(),
            v => panic!("{name}: {v:?}"),
        };
        assert_eq!(
            text("codes"),
            "status: 0 converged, 1 iteration_limit, 2 singular, 3 invalid_input; model: 0 lambert, 1 on, 2 tson"
        );
    }

    #[test]
    fn every_layer_a_fit_writes_is_described() {
        use crate::maps::fit::{GREY_LAYERS, RGB_LAYERS};
        for name in GREY_LAYERS.iter().chain(&RGB_LAYERS) {
            assert!(!describe(name).meaning.is_empty(), "{name}");
        }
    }
}
