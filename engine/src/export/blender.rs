//! A maps folder for Blender (docs/export.md#blender): `tson_material.py`, a script that builds
//! the sample as a plane of its size with a Principled BSDF material reading the fitted textures
//! (the glTF export's `base_color.png`, `metallic_roughness.png`, `specular.png`, and
//! `diffuse_roughness.png`, σ), with `conversion_error.exr` and `export.json`.
//!
//! The mapping (Blender 4.3 and later): Base Color = ρ_e/(1 − w), Roughness = r (Blender's GGX
//! takes α = r², as glTF), Metallic 0, Diffuse Roughness = σ (unfitted to Blender's EON diffuse),
//! IOR 1000 (F0 ≈ 1, as TSON has no Fresnel factor) and Specular IOR Level = w/2 (which scales F0
//! by 2 × level: F0 ≈ w at normal incidence).

use std::path::Path;

use super::fitted::GgxFit;
use super::gltf;
use super::summary::ExportSummary;
use super::textures::MaterialWeights;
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

/// Writes the Blender folder's files into `dir` (the glTF folder's textures, σ, the script);
/// returns the summary it wrote.
pub fn write(
    dir: &Path,
    weights: &MaterialWeights,
    size_mm: (f64, f64),
    fits: &[GgxFit],
    design_pairs: usize,
    fit_s: f64,
) -> Result<ExportSummary> {
    let (w, h) = (weights.width, weights.height);
    let mut summary = gltf::write(dir, (w, h), size_mm, fits, design_pairs, fit_s)?;
    // The glTF document and buffer are not Blender's: the script builds the plane itself.
    for file in [gltf::GLTF_FILE, gltf::BUFFER_FILE] {
        std::fs::remove_file(dir.join(file)).map_err(|e| Error::io(dir.join(file), e))?;
    }
    let sigma: Vec<u8> = weights.sigma.iter().map(|s| (s.clamp(0.0, 1.0) * 255.0).round() as u8).collect();
    image::GrayImage::from_raw(w as u32, h as u32, sigma)
        .expect("size")
        .save_with_format(dir.join(DIFFUSE_ROUGHNESS_FILE), image::ImageFormat::Png)
        .map_err(|e| Error::io(dir.join(DIFFUSE_ROUGHNESS_FILE), std::io::Error::other(e.to_string())))?;
    crate::files::write_atomic(&dir.join(SCRIPT_FILE), script((size_mm.0 / 1000.0, size_mm.1 / 1000.0)))?;
    summary.target = "blender".to_string();
    summary.files = [
        SCRIPT_FILE,
        gltf::BASE_COLOR_FILE,
        gltf::METALLIC_ROUGHNESS_FILE,
        gltf::SPECULAR_FILE,
        DIFFUSE_ROUGHNESS_FILE,
        gltf::ERROR_FILE,
    ]
    .map(String::from)
    .to_vec();
    summary.write(dir)?;
    Ok(summary)
}
