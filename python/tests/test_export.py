"""tson.export against `tson export`: the same files for the same maps, and bad arguments as
ValueError naming them, with nothing written."""

import pytest

import tson
from conftest import run_cli


@pytest.fixture(scope="module")
def maps(capture_set, tmp_path_factory):
    out = tmp_path_factory.mktemp("export") / "maps"
    run_cli("fit", capture_set, "--backend", "cpu", "--out", out)
    return out


def test_export_writes_what_the_command_writes(maps, tmp_path):
    r = tson.export(maps, "mitsuba", tmp_path / "py", light=(37.4, 180), view=(0, 0))
    assert r["summary"] is None and "scene.xml" in r["files"]
    run_cli("export", maps, "--to", "mitsuba", "--light", "37.4,180", "--view", "0,0", "--out", tmp_path / "cli")
    for f in ("scene.xml", "sigma.exr", "specular.exr", "albedo.exr"):
        assert (tmp_path / "py" / f).read_bytes() == (tmp_path / "cli" / f).read_bytes(), f
    g = tson.export(maps, "gltf", tmp_path / "gltf")
    s = g["summary"]
    assert s["format"] == "tson-export/1" and s["target"] == "gltf" and s["conversion_error"]["texels"] == 256
    assert 0 < s["conversion_error"]["median"] < 1
    assert "export.json" in g["files"] and (tmp_path / "gltf" / "sample.gltf").is_file()
    assert s["backend"].startswith("gpu (f32")
    # The CPU's search is the same code as the command's: the same files.
    tson.export(maps, "gltf", tmp_path / "gltf-py-cpu", backend="cpu")
    run_cli("export", maps, "--to", "gltf", "--backend", "cpu", "--out", tmp_path / "gltf-cli-cpu")
    for f in ("base_color.png", "metallic_roughness.png", "specular.png", "conversion_error.exr"):
        assert (tmp_path / "gltf-py-cpu" / f).read_bytes() == (tmp_path / "gltf-cli-cpu" / f).read_bytes(), f


def test_bad_arguments_are_value_errors_naming_them(maps, tmp_path):
    with pytest.raises(ValueError, match="to"):
        tson.export(maps, "usd", tmp_path / "a")
    with pytest.raises(ValueError, match="view"):
        tson.export(maps, "mitsuba", tmp_path / "b", view=(90, 0))
    with pytest.raises(ValueError, match="light"):
        tson.export(maps, "mitsuba", tmp_path / "c", light=(95, 0))
    with pytest.raises(ValueError, match="none"):
        tson.export(tmp_path / "none", "gltf", tmp_path / "d")
    with pytest.raises(ValueError, match="backend"):
        tson.export(maps, "gltf", tmp_path / "e", backend="tpu")
    with pytest.raises(ValueError, match="backend"):
        tson.export(maps, "mitsuba", tmp_path / "f", backend="tpu")
    assert not any((tmp_path / n).exists() for n in "abcdef")
