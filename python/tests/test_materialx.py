"""The MaterialX documents `tson export --to materialx` writes: a standard_surface and an
open_pbr_surface material, each valid under the materialx package's validate() against its
standard libraries, reading the textures written beside them."""

import json

import MaterialX as mx
import pytest

from conftest import run_cli


@pytest.fixture(scope="module")
def libraries():
    lib = mx.createDocument()
    mx.loadLibraries(mx.getDefaultDataLibraryFolders(), mx.getDefaultDataSearchPath(), lib)
    return lib


def validate(path, libraries):
    doc = mx.createDocument()
    mx.readFromXmlFile(doc, str(path))
    doc.importLibrary(libraries)
    return doc, doc.validate()


@pytest.fixture(scope="module")
def exported(capture_set, tmp_path_factory):
    d = tmp_path_factory.mktemp("materialx")
    run_cli("fit", capture_set, "--rgb", "--backend", "cpu", "--out", d / "maps")
    run_cli("export", d / "maps", "--to", "materialx", "--out", d / "out")
    return d / "out"


@pytest.mark.parametrize("name,shader", [("standard_surface", "standard_surface"), ("open_pbr_surface", "open_pbr_surface")])
def test_the_documents_are_valid_materialx(exported, libraries, name, shader):
    doc, (ok, message) = validate(exported / f"{name}.mtlx", libraries)
    assert ok, message
    shaders = [n for n in doc.getNodes() if n.getCategory() == shader]
    assert len(shaders) == 1
    material = doc.getNode("tson_material")
    assert material.getCategory() == "surfacematerial"
    files = [n.getInputValue("file") for n in doc.getNodes() if n.getCategory() == "image"]
    assert len(files) == 4
    for f in files:
        assert (exported / f).is_file(), f
    summary = json.loads((exported / "export.json").read_text())
    assert summary["target"] == "materialx" and summary["conversion_error"]["texels"] == 256
    # OpenPBR's diffuse is the EON fit's, with its own error map; standard_surface's is σ.
    eon = name == "open_pbr_surface"
    assert ("open_pbr_diffuse_roughness.exr" in files) == eon and ("diffuse_roughness.exr" in files) != eon
    assert summary["diffuse_error_map"] in summary["files"] and summary["diffuse_conversion_error"]["texels"] == 256


def test_validate_catches_a_wrong_input(exported, libraries, tmp_path):
    # The validator can fail: the same document with one input misnamed is refused.
    text = (exported / "standard_surface.mtlx").read_text().replace('name="specular_roughness"', 'name="specular_roughnes"')
    (tmp_path / "bad.mtlx").write_text(text)
    _, (ok, message) = validate(tmp_path / "bad.mtlx", libraries)
    assert not ok and "specular_roughnes" in message
