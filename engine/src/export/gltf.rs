//! A maps folder as glTF 2.0 (docs/export.md#gltf-20): the sample as a textured quad, with each
//! texel's fitted dielectric (`fitted`): `sample.gltf`, `quad.bin`, the textures
//! `base_color.png` (sRGB), `metallic_roughness.png` (G = roughness, B = metallic = 0) and
//! `specular.png` (A = KHR_materials_specular's specular weight), the conversion-error map
//! `conversion_error.exr` and `export.json`.
//!
//! glTF's F0 comes from KHR_materials_specular's specularColorFactor: 25 gives
//! F0 = min(0.04 · 25, 1) = 1, so the Fresnel factor is the constant weight w and the BRDF is
//! f = (1 − w)·baseColor/π + w·D·V, the fitted form with baseColor = ρ_e/(1 − w).

use std::path::Path;

use serde_json::json;

use super::fitted::GgxFit;
use super::summary::{ErrorStats, ExportSummary, FORMAT};
use super::textures::write_exr;
use crate::{Error, Result};

pub const GLTF_FILE: &str = "sample.gltf";
pub const BUFFER_FILE: &str = "quad.bin";
pub const BASE_COLOR_FILE: &str = "base_color.png";
pub const METALLIC_ROUGHNESS_FILE: &str = "metallic_roughness.png";
pub const SPECULAR_FILE: &str = "specular.png";
pub const ERROR_FILE: &str = "conversion_error.exr";

/// KHR_materials_specular's specularColorFactor for F0 = 1 with a dielectric's 0.04.
pub const SPECULAR_COLOR_FACTOR: f64 = 25.0;

/// IEC 61966-2-1's encoding, to 8 bits.
fn srgb8(c: f64) -> u8 {
    let c = c.clamp(0.0, 1.0);
    let e = if c <= 0.0031308 { 12.92 * c } else { 1.055 * c.powf(1.0 / 2.4) - 0.055 };
    (e * 255.0).round() as u8
}

fn linear8(c: f64) -> u8 {
    (c.clamp(0.0, 1.0) * 255.0).round() as u8
}

/// glTF's document for a quad of `size_m` (metres) with the textures above.
fn document(size_m: (f64, f64), buffer_len: usize) -> serde_json::Value {
    let (hw, hh) = (0.5 * size_m.0, 0.5 * size_m.1);
    let texture = |i: usize| json!({"index": i});
    json!({
        "asset": {"version": "2.0", "generator": concat!("tson export ", env!("CARGO_PKG_VERSION"))},
        "extensionsUsed": ["KHR_materials_specular"],
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": "sample"}],
        "meshes": [{"name": "sample", "primitives": [{
            "attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2}, "indices": 3, "material": 0
        }]}],
        "materials": [{
            "name": "tson fitted",
            "pbrMetallicRoughness": {
                "baseColorTexture": texture(0),
                "metallicFactor": 0.0,
                "roughnessFactor": 1.0,
                "metallicRoughnessTexture": texture(1)
            },
            "extensions": {"KHR_materials_specular": {
                "specularFactor": 1.0,
                "specularTexture": texture(2),
                "specularColorFactor": [SPECULAR_COLOR_FACTOR, SPECULAR_COLOR_FACTOR, SPECULAR_COLOR_FACTOR]
            }}
        }],
        "textures": [{"source": 0, "sampler": 0}, {"source": 1, "sampler": 0}, {"source": 2, "sampler": 0}],
        "images": [{"uri": BASE_COLOR_FILE}, {"uri": METALLIC_ROUGHNESS_FILE}, {"uri": SPECULAR_FILE}],
        // One texel is one texture sample: nearest filtering, clamped.
        "samplers": [{"magFilter": 9728, "minFilter": 9728, "wrapS": 33071, "wrapT": 33071}],
        "buffers": [{"uri": BUFFER_FILE, "byteLength": buffer_len}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 48, "target": 34962},
            {"buffer": 0, "byteOffset": 48, "byteLength": 48, "target": 34962},
            {"buffer": 0, "byteOffset": 96, "byteLength": 32, "target": 34962},
            {"buffer": 0, "byteOffset": 128, "byteLength": 12, "target": 34963}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
             "min": [-hw, -hh, 0.0], "max": [hw, hh, 0.0]},
            {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3"},
            {"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC2"},
            {"bufferView": 3, "componentType": 5123, "count": 6, "type": "SCALAR"}
        ]
    })
}

/// The quad's vertices (the sample's top left, top right, bottom right, bottom left: image up is
/// +y, the normal +z, texture v down the image) and its two counter-clockwise triangles.
fn quad_bytes(size_m: (f64, f64)) -> Vec<u8> {
    let (hw, hh) = (0.5 * size_m.0 as f32, 0.5 * size_m.1 as f32);
    let positions = [[-hw, hh, 0.0], [hw, hh, 0.0], [hw, -hh, 0.0], [-hw, -hh, 0.0]];
    let uvs = [[0.0f32, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    let mut out = Vec::new();
    for p in positions {
        p.iter().for_each(|c: &f32| out.extend_from_slice(&c.to_le_bytes()));
    }
    for _ in 0..4 {
        [0.0f32, 0.0, 1.0].iter().for_each(|c| out.extend_from_slice(&c.to_le_bytes()));
    }
    for uv in uvs {
        uv.iter().for_each(|c| out.extend_from_slice(&c.to_le_bytes()));
    }
    for i in [0u16, 3, 2, 0, 2, 1] {
        out.extend_from_slice(&i.to_le_bytes());
    }
    out
}

/// Writes the glTF folder's files into `dir`; returns the summary for export.json
/// (`export_fitted` writes it).
pub fn write(
    dir: &Path,
    grid: (usize, usize),
    size_mm: (f64, f64),
    fits: &[GgxFit],
    design_pairs: usize,
    fit_s: f64,
) -> Result<ExportSummary> {
    let (w, h) = grid;
    let image_error =
        |file: &str, e: image::ImageError| Error::io(dir.join(file), std::io::Error::other(e.to_string()));
    let base_colour = |f: &GgxFit, c: usize| if f.specular < 1.0 { f.albedo[c] / (1.0 - f.specular) } else { 0.0 };
    let rgb: Vec<u8> = fits.iter().flat_map(|f| [0, 1, 2].map(|c| srgb8(base_colour(f, c)))).collect();
    image::RgbImage::from_raw(w as u32, h as u32, rgb)
        .expect("size")
        .save_with_format(dir.join(BASE_COLOR_FILE), image::ImageFormat::Png)
        .map_err(|e| image_error(BASE_COLOR_FILE, e))?;
    let mr: Vec<u8> = fits.iter().flat_map(|f| [0, linear8(f.roughness), 0]).collect();
    image::RgbImage::from_raw(w as u32, h as u32, mr)
        .expect("size")
        .save_with_format(dir.join(METALLIC_ROUGHNESS_FILE), image::ImageFormat::Png)
        .map_err(|e| image_error(METALLIC_ROUGHNESS_FILE, e))?;
    let spec: Vec<u8> = fits.iter().flat_map(|f| [255, 255, 255, linear8(f.specular)]).collect();
    image::RgbaImage::from_raw(w as u32, h as u32, spec)
        .expect("size")
        .save_with_format(dir.join(SPECULAR_FILE), image::ImageFormat::Png)
        .map_err(|e| image_error(SPECULAR_FILE, e))?;
    let errors: Vec<f64> = fits.iter().map(|f| f.error).collect();
    write_exr(&dir.join(ERROR_FILE), w, h, vec![("Y", errors.iter().map(|&e| e as f32).collect())])?;
    let size_m = (size_mm.0 / 1000.0, size_mm.1 / 1000.0);
    let bytes = quad_bytes(size_m);
    crate::files::write_atomic(&dir.join(BUFFER_FILE), &bytes)?;
    let doc = serde_json::to_string_pretty(&document(size_m, bytes.len())).expect("serializable") + "\n";
    crate::files::write_atomic(&dir.join(GLTF_FILE), doc)?;
    let files = [GLTF_FILE, BUFFER_FILE, BASE_COLOR_FILE, METALLIC_ROUGHNESS_FILE, SPECULAR_FILE, ERROR_FILE];
    let summary = ExportSummary {
        format: FORMAT.to_string(),
        target: "gltf".to_string(),
        width: w,
        height: h,
        design_pairs,
        error_map: ERROR_FILE.to_string(),
        conversion_error: ErrorStats::of_fits(fits),
        diffuse_error_map: None,
        diffuse_conversion_error: None,
        files: files.iter().map(|f| f.to_string()).collect(),
        fit_s,
        backend: String::new(),
    };
    Ok(summary)
}
