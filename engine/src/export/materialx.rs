//! A maps folder as MaterialX 1.39 documents (docs/export.md#materialx): `standard_surface.mtlx`
//! and `open_pbr_surface.mtlx`, each a surface shader and its `surfacematerial` reading the
//! textures `specular.exr` (w) and `specular_roughness.exr` (r) and its own base colour (RGB,
//! linear Rec. 709) and diffuse roughness, with `conversion_error.exr`,
//! `diffuse_conversion_error.exr` and `export.json`.
//!
//! The mapping: standard_surface's diffuse roughness is σ itself (MaterialX's Oren–Nayar takes
//! σ² = roughness² in the same A = 1 − 0.5σ²/(σ² + 0.33), B = 0.45σ²/(σ² + 0.09) coefficients),
//! with the GGX fit's diffuse ρ_e; open_pbr_surface's diffuse is EON, whose roughness and albedo
//! are fitted to TSON's diffuse part (`eon_fit`). The specular weight and roughness are the GGX
//! fit's (`fitted`), and the specular IOR is set so that F0 = ((n − 1)/(n + 1))² ≈ 1, as TSON
//! has no Fresnel factor.

use std::path::Path;

use super::eon_fit::EonFit;
use super::fitted::GgxFit;
use super::summary::{ErrorStats, ExportSummary, FORMAT};
use super::textures::{write_exr, MaterialWeights};
use crate::Result;

pub const STANDARD_SURFACE_FILE: &str = "standard_surface.mtlx";
pub const OPEN_PBR_FILE: &str = "open_pbr_surface.mtlx";
pub const BASE_COLOR_FILE: &str = "base_color.exr";
pub const DIFFUSE_ROUGHNESS_FILE: &str = "diffuse_roughness.exr";
pub const OPEN_PBR_BASE_COLOR_FILE: &str = "open_pbr_base_color.exr";
pub const OPEN_PBR_DIFFUSE_ROUGHNESS_FILE: &str = "open_pbr_diffuse_roughness.exr";
pub const DIFFUSE_ERROR_FILE: &str = "diffuse_conversion_error.exr";
pub const SPECULAR_FILE: &str = "specular.exr";
pub const SPECULAR_ROUGHNESS_FILE: &str = "specular_roughness.exr";
pub const ERROR_FILE: &str = "conversion_error.exr";

/// The IOR whose normal-incidence reflectance ((n − 1)/(n + 1))² is 0.996.
pub const SPECULAR_IOR: f64 = 1000.0;

/// The shader's input names: (node, base weight, base colour, diffuse roughness, specular weight,
/// specular colour, specular roughness, specular IOR), and the files of its base colour and
/// diffuse roughness.
struct Inputs {
    node: &'static str,
    names: [&'static str; 7],
    base_color_file: &'static str,
    diffuse_roughness_file: &'static str,
}

const STANDARD_SURFACE: Inputs = Inputs {
    base_color_file: BASE_COLOR_FILE,
    diffuse_roughness_file: DIFFUSE_ROUGHNESS_FILE,
    node: "standard_surface",
    names: [
        "base",
        "base_color",
        "diffuse_roughness",
        "specular",
        "specular_color",
        "specular_roughness",
        "specular_IOR",
    ],
};

const OPEN_PBR: Inputs = Inputs {
    base_color_file: OPEN_PBR_BASE_COLOR_FILE,
    diffuse_roughness_file: OPEN_PBR_DIFFUSE_ROUGHNESS_FILE,
    node: "open_pbr_surface",
    names: [
        "base_weight",
        "base_color",
        "base_diffuse_roughness",
        "specular_weight",
        "specular_color",
        "specular_roughness",
        "specular_ior",
    ],
};

fn document(inputs: &Inputs) -> String {
    let image = |name: &str, ty: &str, file: &str| {
        let colourspace = if ty == "color3" { " colorspace=\"lin_rec709\"" } else { "" };
        format!(
            "  <image name=\"{name}\" type=\"{ty}\">\n    <input name=\"file\" type=\"filename\" value=\"{file}\"{colourspace}/>\n    <input name=\"filtertype\" type=\"string\" value=\"closest\"/>\n  </image>\n"
        )
    };
    let [base, base_color, diffuse_roughness, specular, specular_color, specular_roughness, ior] = inputs.names;
    let node = inputs.node;
    let mut s = String::from("<?xml version=\"1.0\"?>\n<!-- Written by tson export: each texel's fitted material (docs/export.md). -->\n<materialx version=\"1.39\">\n");
    s += &image("base_color_image", "color3", inputs.base_color_file);
    s += &image("diffuse_roughness_image", "float", inputs.diffuse_roughness_file);
    s += &image("specular_image", "float", SPECULAR_FILE);
    s += &image("specular_roughness_image", "float", SPECULAR_ROUGHNESS_FILE);
    s += &format!(
        "  <{node} name=\"tson_fitted\" type=\"surfaceshader\">\n    <input name=\"{base}\" type=\"float\" value=\"1\"/>\n    <input name=\"{base_color}\" type=\"color3\" nodename=\"base_color_image\"/>\n    <input name=\"{diffuse_roughness}\" type=\"float\" nodename=\"diffuse_roughness_image\"/>\n    <input name=\"{specular}\" type=\"float\" nodename=\"specular_image\"/>\n    <input name=\"{specular_color}\" type=\"color3\" value=\"1, 1, 1\"/>\n    <input name=\"{specular_roughness}\" type=\"float\" nodename=\"specular_roughness_image\"/>\n    <input name=\"{ior}\" type=\"float\" value=\"{SPECULAR_IOR}\"/>\n  </{node}>\n"
    );
    s += "  <surfacematerial name=\"tson_material\" type=\"material\">\n    <input name=\"surfaceshader\" type=\"surfaceshader\" nodename=\"tson_fitted\"/>\n  </surfacematerial>\n</materialx>\n";
    s
}

/// Base colour per channel, ρ/(1 − w) for diffuse albedo ρ under specular weight w (black where
/// the specular takes all).
fn base_colour(albedo: impl Iterator<Item = ([f64; 3], f64)>) -> Vec<(&'static str, Vec<f32>)> {
    let mut rgb = [Vec::new(), Vec::new(), Vec::new()];
    for (rho, w) in albedo {
        for c in 0..3 {
            rgb[c].push(if w < 1.0 { (rho[c] / (1.0 - w)).min(1.0) as f32 } else { 0.0 });
        }
    }
    let [r, g, b] = rgb;
    vec![("R", r), ("G", g), ("B", b)]
}

/// Writes the MaterialX folder's files into `dir`; returns the summary for export.json
/// (`export_fitted` writes it).
pub fn write(
    dir: &Path,
    weights: &MaterialWeights,
    fits: &[GgxFit],
    eon: &[EonFit],
    design_pairs: usize,
    fit_s: f64,
) -> Result<ExportSummary> {
    let (w, h) = (weights.width, weights.height);
    let exr = |file: &str, channels| write_exr(&dir.join(file), w, h, channels);
    let y = |v: Vec<f32>| vec![("Y", v)];
    exr(BASE_COLOR_FILE, base_colour(fits.iter().map(|f| (f.albedo, f.specular))))?;
    exr(DIFFUSE_ROUGHNESS_FILE, y(weights.sigma.iter().map(|s| s.clamp(0.0, 1.0)).collect()))?;
    exr(OPEN_PBR_BASE_COLOR_FILE, base_colour(eon.iter().zip(fits).map(|(e, f)| (e.albedo, f.specular))))?;
    exr(OPEN_PBR_DIFFUSE_ROUGHNESS_FILE, y(eon.iter().map(|e| e.roughness as f32).collect()))?;
    exr(SPECULAR_FILE, y(fits.iter().map(|f| f.specular as f32).collect()))?;
    exr(SPECULAR_ROUGHNESS_FILE, y(fits.iter().map(|f| f.roughness as f32).collect()))?;
    exr(ERROR_FILE, y(fits.iter().map(|f| f.error as f32).collect()))?;
    exr(DIFFUSE_ERROR_FILE, y(eon.iter().map(|e| e.error as f32).collect()))?;
    crate::files::write_atomic(&dir.join(STANDARD_SURFACE_FILE), document(&STANDARD_SURFACE))?;
    crate::files::write_atomic(&dir.join(OPEN_PBR_FILE), document(&OPEN_PBR))?;
    let files = [
        STANDARD_SURFACE_FILE,
        OPEN_PBR_FILE,
        BASE_COLOR_FILE,
        DIFFUSE_ROUGHNESS_FILE,
        OPEN_PBR_BASE_COLOR_FILE,
        OPEN_PBR_DIFFUSE_ROUGHNESS_FILE,
        SPECULAR_FILE,
        SPECULAR_ROUGHNESS_FILE,
        ERROR_FILE,
        DIFFUSE_ERROR_FILE,
    ];
    let summary = ExportSummary {
        format: FORMAT.to_string(),
        target: "materialx".to_string(),
        width: w,
        height: h,
        design_pairs,
        error_map: ERROR_FILE.to_string(),
        conversion_error: ErrorStats::of_fits(fits),
        diffuse_error_map: Some(DIFFUSE_ERROR_FILE.to_string()),
        diffuse_conversion_error: Some(ErrorStats::of_eon_fits(eon, weights)),
        files: files.iter().map(|f| f.to_string()).collect(),
        fit_s,
        backend: String::new(),
    };
    Ok(summary)
}
