//! `export.json` (format `tson-export/1`) of a fitted export: the target, the texel grid, the fit's
//! design and the conversion error's statistics over the texels. One type with one writer (the
//! fitted exports) and one reader (`ExportSummary::read`).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::{Error, Result};

pub const FORMAT: &str = "tson-export/1";
pub const SUMMARY_FILE: &str = "export.json";

/// Statistics of the per-texel conversion error (relative RMS over the hemisphere) over the
/// texels that hold a material (failed fits, drawn black, are left out).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ErrorStats {
    pub median: f64,
    pub p95: f64,
    pub max: f64,
    pub mean: f64,
    pub texels: usize,
}

impl ErrorStats {
    /// Over the fitted texels that hold a material.
    pub fn of_fits(fits: &[crate::export::fitted::GgxFit]) -> ErrorStats {
        let held: Vec<f64> =
            fits.iter().filter(|f| f.specular > 0.0 || f.albedo != [0.0; 3]).map(|f| f.error).collect();
        ErrorStats::of(&held)
    }

    /// Over the EON fits of the texels whose TSON material has a diffuse part.
    pub fn of_eon_fits(
        fits: &[crate::export::eon_fit::EonFit],
        weights: &crate::export::textures::MaterialWeights,
    ) -> ErrorStats {
        let held: Vec<f64> =
            fits.iter().zip(&weights.albedo).filter(|(_, a)| **a != [0.0; 3]).map(|(f, _)| f.error).collect();
        ErrorStats::of(&held)
    }

    pub fn of(errors: &[f64]) -> ErrorStats {
        let mut v: Vec<f64> = errors.iter().copied().filter(|e| e.is_finite()).collect();
        if v.is_empty() {
            return ErrorStats::default();
        }
        v.sort_by(f64::total_cmp);
        let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
        ErrorStats {
            median: at(0.5),
            p95: at(0.95),
            max: v[v.len() - 1],
            mean: v.iter().sum::<f64>() / v.len() as f64,
            texels: v.len(),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExportSummary {
    pub format: String,
    /// `gltf`, `materialx` or `blender`.
    pub target: String,
    pub width: usize,
    pub height: usize,
    /// The number of (light, view) pairs of the fit's design.
    pub design_pairs: usize,
    /// The conversion-error map's file (channel `Y`).
    pub error_map: String,
    pub conversion_error: ErrorStats,
    /// Where the target's diffuse lobe is EON (OpenPBR, Blender): its map of the relative RMS
    /// against TSON's diffuse part (channel `Y`) and the statistics.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diffuse_error_map: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diffuse_conversion_error: Option<ErrorStats>,
    pub files: Vec<String>,
    /// Seconds the fits took.
    pub fit_s: f64,
    /// Where the roughness was searched ("gpu (f32, ADAPTER)" or "cpu (f64, N threads)").
    #[serde(default)]
    pub backend: String,
}

impl ExportSummary {
    pub fn write(&self, dir: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self).expect("serializable") + "\n";
        crate::files::write_atomic(&dir.join(SUMMARY_FILE), text)
    }

    pub fn read(dir: &Path) -> Result<ExportSummary> {
        let path = dir.join(SUMMARY_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
        let s: ExportSummary =
            serde_json::from_str(&text).map_err(|e| Error::invalid(path.display().to_string(), e.to_string()))?;
        if s.format != FORMAT {
            return Err(Error::invalid(path.display().to_string(), format!("format `{}`, not {FORMAT}", s.format)));
        }
        Ok(s)
    }
}
