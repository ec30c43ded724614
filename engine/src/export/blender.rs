//! A maps folder for Blender (docs/export.md#blender): `tson_material.py`, a script that builds
//! the sample as a plane of its size with a Principled BSDF material reading the fitted textures
//! (the glTF export's `base_color.png`, `metallic_roughness.png`, `specular.png`, and
//! `diffuse_roughness.png`), with `conversion_error.exr`, `diffuse_conversion_error.exr` and
//! `export.json`.
//!
//! The mapping (Blender 4.3 and later, whose Principled diffuse is EON): Base Color = ρ/(1 − w)
//! and Diffuse Roughness = r_EON from the EON fit to TSON's diffuse part (`eon_fit`; ρ held to
//! at most 1 − w), Roughness = r (Blender's GGX takes α = r², as glTF), Metallic 0, IOR 1000
//! (F0 ≈ 1, as TSON has no Fresnel factor) and Specular IOR Level = w/2 (which scales F0 by
//! 2 × level: F0 ≈ w at normal incidence).

use std::path::Path;

use super::eon_fit::EonFit;
use super::fitted::GgxFit;
use super::summary::{ErrorStats, ExportSummary};
use super::textures::{write_exr, MaterialWeights};
use super::{gltf, materialx};
use crate::{Error, Result};

pub const SCRIPT_FILE: &str = "tson_material.py";
pub const DIFFUSE_ROUGHNESS_FILE: &str = "diffuse_roughness.png";

/// Principled BSDF's IOR for F0 = ((n − 1)/(n + 1))² ≈ 1 (the socket's largest value).
pub const IOR: f64 = 1000.0;

fn script(size_m: (f64, f64)) -> String {
    format!(
        r#""""Written by tson export (docs/export.md#blender): builds the fitted sample in Blender 4.3+.

Run `blender --python tson_material.py`, or `import bpy` and `exec` this file: a plane of the
sample's size ({w} m x {h} m) named "tson sample" with the material "tson fitted", a Principled
BSDF reading the textures beside this file.
"""

import os

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
SIZE_M = ({w}, {h})
IOR = {IOR}


def image(tree, file, colour):
    node = tree.nodes.new("ShaderNodeTexImage")
    node.image = bpy.data.images.load(os.path.join(HERE, file))
    node.image.colorspace_settings.name = "sRGB" if colour else "Non-Color"
    node.interpolation = "Closest"
    return node


def build():
    material = bpy.data.materials.new("tson fitted")
    material.use_nodes = True
    tree = material.node_tree
    bsdf = next(n for n in tree.nodes if n.type == "BSDF_PRINCIPLED")
    links = tree.links
    links.new(image(tree, "{base}", True).outputs["Color"], bsdf.inputs["Base Color"])
    channels = tree.nodes.new("ShaderNodeSeparateColor")
    links.new(image(tree, "{mr}", False).outputs["Color"], channels.inputs["Color"])
    links.new(channels.outputs["Green"], bsdf.inputs["Roughness"])
    half = tree.nodes.new("ShaderNodeMath")
    half.operation = "MULTIPLY"
    half.inputs[1].default_value = 0.5
    links.new(image(tree, "{spec}", False).outputs["Alpha"], half.inputs[0])
    links.new(half.outputs["Value"], bsdf.inputs["Specular IOR Level"])
    if "Diffuse Roughness" in bsdf.inputs:
        links.new(image(tree, "{diffuse}", False).outputs["Color"], bsdf.inputs["Diffuse Roughness"])
    bsdf.inputs["Metallic"].default_value = 0.0
    bsdf.inputs["IOR"].default_value = IOR
    hw, hh = 0.5 * SIZE_M[0], 0.5 * SIZE_M[1]
    mesh = bpy.data.meshes.new("tson sample")
    mesh.from_pydata([(-hw, -hh, 0.0), (hw, -hh, 0.0), (hw, hh, 0.0), (-hw, hh, 0.0)], [], [(0, 1, 2, 3)])
    uv = mesh.uv_layers.new(name="UVMap")
    for loop, coords in zip(mesh.loops, [(0, 0), (1, 0), (1, 1), (0, 1)]):
        uv.data[loop.index].uv = coords
    mesh.materials.append(material)
    sample = bpy.data.objects.new("tson sample", mesh)
    bpy.context.scene.collection.objects.link(sample)
    return sample, material


if __name__ == "__main__":
    build()
"#,
        w = size_m.0,
        h = size_m.1,
        base = gltf::BASE_COLOR_FILE,
        mr = gltf::METALLIC_ROUGHNESS_FILE,
        spec = gltf::SPECULAR_FILE,
        diffuse = DIFFUSE_ROUGHNESS_FILE,
    )
}

/// Writes the Blender folder's files into `dir` (the glTF folder's textures, EON's roughness, the
/// script); returns the summary for export.json
/// (`export_fitted` writes it).
pub fn write(
    dir: &Path,
    weights: &MaterialWeights,
    size_mm: (f64, f64),
    fits: &[GgxFit],
    eon: &[EonFit],
    design_pairs: usize,
    fit_s: f64,
) -> Result<ExportSummary> {
    let (w, h) = (weights.width, weights.height);
    // The diffuse of the glTF textures is EON's (fitted within ρ ≤ 1 − w).
    let with_eon: Vec<GgxFit> = fits.iter().zip(eon).map(|(f, e)| GgxFit { albedo: e.albedo, ..*f }).collect();
    let mut summary = gltf::write(dir, (w, h), size_mm, &with_eon, design_pairs, fit_s)?;
    // The glTF document and buffer are not Blender's: the script builds the plane itself.
    for file in [gltf::GLTF_FILE, gltf::BUFFER_FILE] {
        std::fs::remove_file(dir.join(file)).map_err(|e| Error::io(dir.join(file), e))?;
    }
    let roughness: Vec<u8> = eon.iter().map(|e| (e.roughness.clamp(0.0, 1.0) * 255.0).round() as u8).collect();
    image::GrayImage::from_raw(w as u32, h as u32, roughness)
        .expect("size")
        .save_with_format(dir.join(DIFFUSE_ROUGHNESS_FILE), image::ImageFormat::Png)
        .map_err(|e| Error::io(dir.join(DIFFUSE_ROUGHNESS_FILE), std::io::Error::other(e.to_string())))?;
    let diffuse_error = eon.iter().map(|e| e.error as f32).collect();
    write_exr(&dir.join(materialx::DIFFUSE_ERROR_FILE), w, h, vec![("Y", diffuse_error)])?;
    crate::files::write_atomic(&dir.join(SCRIPT_FILE), script((size_mm.0 / 1000.0, size_mm.1 / 1000.0)))?;
    summary.target = "blender".to_string();
    summary.diffuse_error_map = Some(materialx::DIFFUSE_ERROR_FILE.to_string());
    summary.diffuse_conversion_error = Some(ErrorStats::of_eon_fits(eon, weights));
    summary.files = [
        SCRIPT_FILE,
        gltf::BASE_COLOR_FILE,
        gltf::METALLIC_ROUGHNESS_FILE,
        gltf::SPECULAR_FILE,
        DIFFUSE_ROUGHNESS_FILE,
        gltf::ERROR_FILE,
        materialx::DIFFUSE_ERROR_FILE,
    ]
    .map(String::from)
    .to_vec();
    Ok(summary)
}
