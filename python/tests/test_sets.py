"""Capture sets, fits of them, maps folders, rendering and plans from Python against the command
line's files for the same inputs."""

import json
import shutil

import numpy as np
import pytest

import tson
from conftest import run_cli


def exr_layers(path):
    """The layers of a maps.exr as the package reads them."""
    return tson.Maps.open(path).layers


def test_capture_set_opens_and_decodes(capture_set):
    s = tson.CaptureSet.open(capture_set)
    assert len(s) == 69 and s.sample["name"] == "mixed"
    assert s.check() == (16, 16, 3)
    np.testing.assert_array_equal(s.directions(), tson.plan.paper().directions())
    grey = s.observations()
    colour = s.observations(rgb=True)
    assert grey.values.shape == (256, 69) and colour.values.shape == (256, 69, 3)
    assert grey.values.flags.f_contiguous and colour.values.dtype == np.float32
    # The luminance is Rec. 709's of the channels wherever all three are valid.
    valid = np.isfinite(colour.values).all(axis=2)
    y = colour.values @ np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)
    np.testing.assert_allclose(grey.values[valid], y[valid], rtol=1e-6)
    assert grey.image(3).shape == (16, 16)


def test_a_bad_capture_set_is_a_value_error_naming_the_field(tmp_path, capture_set):
    bad = tmp_path / "bad"
    shutil.copytree(capture_set, bad)
    manifest = json.loads((bad / "captures.json").read_text())
    manifest["images"][2]["light"]["theta"] = 95
    (bad / "captures.json").write_text(json.dumps(manifest))
    cli = run_cli("fit", bad, "--out", tmp_path / "m", check=False)
    assert cli.returncode == 2
    with pytest.raises(ValueError) as e:
        tson.CaptureSet.open(bad)
    assert str(e.value) in cli.stderr and "images[2]" in str(e.value)
    with pytest.raises(ValueError, match=r"nowhere/captures.json: cannot read it"):
        tson.CaptureSet.open(tmp_path / "nowhere")


@pytest.mark.parametrize("backend,rgb", [("cpu", False), ("gpu", False), ("gpu", True)])
def test_fit_gives_the_maps_of_tson_fit(tmp_path, capture_set, backend, rgb):
    flags = ["--rgb"] if rgb else []
    run_cli("fit", capture_set, "--out", tmp_path / "cli", "--backend", backend, *flags)
    expected = exr_layers(tmp_path / "cli")
    maps = tson.fit(capture_set, rgb=rgb, backend=backend, out=tmp_path / "py")
    assert set(maps.layers) == set(expected)
    for name, layer in expected.items():
        np.testing.assert_array_equal(maps[name], layer, err_msg=name)
        np.testing.assert_array_equal(exr_layers(tmp_path / "py")[name], layer, err_msg=name)
    summary = json.loads((tmp_path / "py" / "summary.json").read_text())
    assert summary["format"] == "tson-maps/1" and summary["channels"] == (3 if rgb else 1)
    assert not summary["captures"].startswith("/")
    assert maps.summary["stats"] == summary["stats"]


def test_convert_writes_what_tson_captures_convert_writes_and_fits_alike(tmp_path, capture_set):
    run_cli("captures", "convert", capture_set, "--out", tmp_path / "cli")
    converted = tson.CaptureSet.open(capture_set).convert(tmp_path / "py")
    assert all(im["file"].endswith(".exr") for im in converted.manifest["images"])
    assert converted.manifest == json.loads((tmp_path / "cli" / "captures.json").read_text())
    for im in converted.manifest["images"]:
        assert (tmp_path / "py" / im["file"]).read_bytes() == (tmp_path / "cli" / im["file"]).read_bytes()
    original = tson.fit(capture_set, backend="cpu")
    again = tson.fit(converted, backend="cpu")
    for name, layer in original.layers.items():
        np.testing.assert_array_equal(again[name], layer, err_msg=name)
    with pytest.raises(ValueError, match="an output never replaces or writes into an input"):
        converted.convert(tmp_path / "py")


def test_maps_saved_from_python_are_a_maps_folder_the_command_line_reads(tmp_path, capture_set):
    maps = tson.fit(capture_set, backend="gpu")
    maps.layers["sigma"] = maps["sigma"] * 1.0  # an edited layer goes out as it is
    out = tmp_path / "edited"
    maps.save(out)
    again = tson.Maps.open(out)
    for name in maps.layers:
        np.testing.assert_array_equal(again[name], maps[name])
    assert (out / "preview_sigma.png").exists()
    run_cli("render", out, "--light", "30,0", "--view", "20,180", "--out", tmp_path / "r.png")
    with pytest.raises(ValueError, match="not written by tson|replace"):
        (tmp_path / "foreign").mkdir()
        (tmp_path / "foreign" / "notes.txt").write_text("mine")
        maps.save(tmp_path / "foreign")
    assert (tmp_path / "foreign" / "notes.txt").read_text() == "mine"


def test_render_draws_what_tson_render_draws(tmp_path, capture_set):
    maps_dir = tmp_path / "maps"
    run_cli("fit", capture_set, "--out", maps_dir)
    png = tmp_path / "relit.png"
    exr = tmp_path / "relit.exr"
    run_cli("render", maps_dir, "--light", "37.4,180", "--view", "30,0", "--exposure", "1.5", "--out", png)
    run_cli("render", maps_dir, "--light", "37.4,180", "--view", "30,0", "--exposure", "1.5", "--out", exr)
    display = tson.render(maps_dir, (37.4, 180), (30, 0), exposure=1.5)
    linear = tson.render(tson.Maps.open(maps_dir), (37.4, 180), (30, 0), exposure=1.5, linear=True)
    assert display.shape == linear.shape == (16, 16, 3)
    cli_linear = exr_layers(exr)
    np.testing.assert_array_equal(linear, np.stack([cli_linear[c] for c in "RGB"], axis=2))
    np.testing.assert_array_equal(np.round(np.clip(display, 0, 1) * 255).astype(np.uint8), read_png_rgb8(png))
    with pytest.raises(ValueError, match=r"light: \(95°, 0°\): θ must lie in \[0°, 90°\]"):
        tson.render(maps_dir, (95, 0), (0, 0))
    with pytest.raises(ValueError, match="light_distance: 10 mm is within the sample"):
        tson.render(maps_dir, (30, 0), (0, 0), light_distance=10)


def read_png_rgb8(path):
    """An 8-bit RGB PNG's pixels (the format `tson render` writes), decoded with zlib alone."""
    import struct
    import zlib

    data = path.read_bytes()
    pos, chunks = 8, {}
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        chunks.setdefault(kind, b"")
        chunks[kind] += data[pos + 8 : pos + 8 + length]
        pos += 12 + length
    width, height, depth, colour = struct.unpack(">IIBB", chunks[b"IHDR"][:10])
    assert (depth, colour) == (8, 2)
    raw = zlib.decompress(chunks[b"IDAT"])
    stride = 3 * width
    out = np.zeros((height, stride), dtype=np.int32)
    for y in range(height):
        kind, line = raw[y * (stride + 1)], np.frombuffer(raw, np.uint8, stride, y * (stride + 1) + 1).astype(np.int32)
        prev = out[y - 1] if y else np.zeros(stride, np.int32)
        row = np.zeros(stride, np.int32)
        for x in range(stride):
            a = row[x - 3] if x >= 3 else 0
            c = prev[x - 3] if x >= 3 else 0
            b = prev[x]
            if kind == 0:
                pred = 0
            elif kind == 1:
                pred = a
            elif kind == 2:
                pred = b
            elif kind == 3:
                pred = (a + b) // 2
            else:
                p_ = a + b - c
                pa, pb, pc = abs(p_ - a), abs(p_ - b), abs(p_ - c)
                pred = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
            row[x] = (line[x] + pred) & 0xFF
        out[y] = row
    return out.reshape(height, width, 3).astype(np.uint8)


def test_simulate_writes_what_tson_simulate_writes(tmp_path):
    run_cli("simulate", "--preset", "brick", "--size", "8", "--seed", "5", "--out", tmp_path / "cli")
    s = tson.simulate(tmp_path / "py", preset="brick", size=8, seed=5)
    assert isinstance(s, tson.CaptureSet) and len(s) == 69
    for f in sorted((tmp_path / "cli").iterdir()):
        assert (tmp_path / "py" / f.name).read_bytes() == f.read_bytes(), f.name
    with pytest.raises(ValueError, match="preset: one of brick, painted-brick"):
        tson.simulate(tmp_path / "x", preset="marble")


def test_plans_are_the_command_lines(tmp_path):
    for args, plan in [(["--paper"], tson.plan.paper()), (["--faces", "30"], tson.plan.faces(30))]:
        cli = json.loads(run_cli("plan", *args, "--json").stdout)
        assert [(c["light"]["theta"], c["light"]["phi"], c["view"]["theta"], c["view"]["phi"]) for c in cli["captures"]] == [
            tuple(r) for r in plan.directions().tolist()
        ]
    path = tmp_path / "p.json"
    run_cli("plan", "--faces", "12", "--json", "--out", path)
    assert tson.plan.read(path).captures == tson.plan.faces(12).captures
    with pytest.raises(ValueError, match="p.json"):
        path.write_text('{"hemisphere": [], "incident": [], "reduced": [], "captures": []}')
        tson.plan.read(path)
