//! The maps leave tson (docs/export.md): a maps folder written out for other renderers.
//!
//! - `mitsuba`: the exact model, for the TSON BSDF of the Python package (`tson.mitsuba3`) in
//!   Mitsuba 3: the σ, specular-weight and albedo textures and a scene (a textured plane, a
//!   directional light, a camera that sees one texel per pixel) that renders the sample as
//!   `tson render` relights it.
//! - `gltf`: fitted, glTF 2.0's dielectric (GGX, KHR_materials_specular) fitted to each texel's
//!   TSON BRDF over the hemisphere (`fitted`), with the per-texel conversion error.
//! - `materialx`: the same fit as `standard_surface` and `open_pbr_surface` documents, with σ as
//!   the diffuse roughness.
//! - `blender`: the same fit and a script that builds a Principled BSDF material in Blender.

pub mod blender;
pub mod eon;
pub mod eon_fit;
pub mod fitted;
pub mod ggx;
pub mod gltf;
pub mod materialx;
pub mod mitsuba;
pub mod summary;
pub mod textures;

use std::path::Path;

use glam::DVec3;

use self::textures::MaterialWeights;
use crate::backend::Backend;
use crate::files::{OutputFolder, StagedDir};
use crate::maps::Maps;
use crate::{Error, Result};

/// Where the exported sample is seen from and lit from, for the scene an export writes.
#[derive(Clone, Copy, Debug)]
pub struct ExportView {
    /// The direction toward the light (unit, n = +z).
    pub light: DVec3,
    /// The direction toward the camera (unit, n = +z).
    pub view: DVec3,
}

/// What an export wrote.
#[derive(Clone, Debug)]
pub struct Exported {
    /// The files written, relative to the output folder.
    pub files: Vec<String>,
    pub width: usize,
    pub height: usize,
    /// Why the sample's size was taken as 50 mm wide, where it was.
    pub warning: Option<String>,
}

/// Writes `maps` (read from `maps_file`, a maps folder's maps.exr) as a Mitsuba 3 scene folder
/// `out`, whole or not at all.
pub fn export_mitsuba(maps_file: &Path, maps: &Maps, view: &ExportView, out: OutputFolder<'_>) -> Result<Exported> {
    let out = OutputFolder { kind: "export", ..out };
    out.check()?;
    let weights =
        MaterialWeights::from_maps(maps).map_err(|e| Error::invalid(maps_file.display().to_string(), e.to_string()))?;
    let maps_dir = maps_file.parent().unwrap_or(Path::new("."));
    let staged = StagedDir::new(out)?;
    let (files, warning) = mitsuba::write(staged.path(), maps_dir, maps, &weights, view)?;
    staged.commit()?;
    Ok(Exported { files, width: maps.width, height: maps.height, warning })
}

/// A fitted target.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fitted {
    Gltf,
    MaterialX,
    Blender,
}

/// Writes `maps` (read from `maps_file`) as a glTF 2.0 or MaterialX folder `out` with each
/// texel's fitted material and the conversion-error map, whole or not at all.
pub fn export_fitted(
    target: Fitted,
    backend: Backend<'_>,
    maps_file: &Path,
    maps: &Maps,
    out: OutputFolder<'_>,
) -> Result<(Exported, summary::ExportSummary)> {
    let out = OutputFolder { kind: "export", ..out };
    out.check()?;
    let weights =
        MaterialWeights::from_maps(maps).map_err(|e| Error::invalid(maps_file.display().to_string(), e.to_string()))?;
    let maps_dir = maps_file.parent().unwrap_or(Path::new("."));
    let (size_mm, warning) = crate::relight::sample_size_mm(maps_dir, maps);
    let staged = StagedDir::new(out)?;
    let started = std::time::Instant::now();
    let design = fitted::Design::new();
    let fits = fitted::fit_all(backend, &fitted::Tables::new(&design), &weights)?;
    // OpenPBR's and Blender's diffuse lobe is EON, fitted on its own, its albedo under the GGX
    // fit's specular weight w held to 1 − w as the exported base colour is.
    let eon = || {
        let max_albedo: Vec<f64> = fits.iter().map(|f| 1.0 - f.specular).collect();
        eon_fit::fit_all(backend, &eon_fit::EonTables::new(&design), &weights, &max_albedo)
    };
    let seconds = || started.elapsed().as_secs_f64();
    let (dir, pairs) = (staged.path(), design.len());
    let summary = match target {
        Fitted::Gltf => gltf::write(dir, (maps.width, maps.height), size_mm, &fits, pairs, seconds())?,
        Fitted::MaterialX => {
            let eon = eon()?;
            materialx::write(dir, &weights, &fits, &eon, pairs, seconds())?
        }
        Fitted::Blender => {
            let eon = eon()?;
            blender::write(dir, &weights, size_mm, &fits, &eon, pairs, seconds())?
        }
    };
    let summary = summary::ExportSummary { backend: backend.describe(), ..summary };
    summary.write(dir)?;
    staged.commit()?;
    let mut files = summary.files.clone();
    files.push(summary::SUMMARY_FILE.to_string());
    Ok((Exported { files, width: maps.width, height: maps.height, warning }, summary))
}
