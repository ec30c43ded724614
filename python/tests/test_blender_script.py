"""The Blender script `tson export --to blender` writes, checked without Blender: it parses, every
Principled BSDF input it sets is one of Blender 4.3+'s (the socket names below, as Blender's
manual lists them), and every texture it loads is beside it. Running it needs the `bpy` wheel,
which the suite does not install (docs/export.md#blender says why and how it was run)."""

import ast
import json

from conftest import run_cli

# Blender 4.3+'s Principled BSDF inputs that the mapping may use (docs/export.md#blender).
PRINCIPLED_INPUTS = {
    "Base Color", "Metallic", "Roughness", "IOR", "Alpha", "Normal", "Weight", "Diffuse Roughness",
    "Specular IOR Level", "Specular Tint", "Anisotropic", "Anisotropic Rotation", "Tangent",
    "Coat Weight", "Coat Roughness", "Sheen Weight", "Emission Color", "Emission Strength",
}


def string_subscripts(tree, name):
    """The string keys of `X.<name>[...]` subscripts in the script."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Subscript) and isinstance(node.value, ast.Attribute) and node.value.attr == name:
            if isinstance(node.slice, ast.Constant) and isinstance(node.slice.value, str):
                out.add(node.slice.value)
    return out


def test_the_blender_script_sets_principled_inputs_and_loads_its_textures(capture_set, tmp_path):
    run_cli("fit", capture_set, "--rgb", "--backend", "cpu", "--out", tmp_path / "maps")
    run_cli("export", tmp_path / "maps", "--to", "blender", "--out", tmp_path / "out")
    out = tmp_path / "out"
    tree = ast.parse((out / "tson_material.py").read_text())
    inputs = string_subscripts(tree, "inputs")
    assert {"Base Color", "Roughness", "Specular IOR Level", "Diffuse Roughness", "Metallic", "IOR"} <= inputs
    assert inputs <= PRINCIPLED_INPUTS | {"Color"}, inputs - PRINCIPLED_INPUTS
    loaded = {
        node.args[1].value
        for node in ast.walk(tree)
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "image" and isinstance(node.args[1], ast.Constant)
    }
    assert loaded == {"base_color.png", "metallic_roughness.png", "specular.png", "diffuse_roughness.png"}
    for f in loaded:
        assert (out / f).is_file(), f
    summary = json.loads((out / "export.json").read_text())
    assert summary["target"] == "blender" and set(summary["files"]) >= loaded
