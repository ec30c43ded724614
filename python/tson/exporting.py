"""The maps written for other renderers, as ``tson export`` writes them (docs/export.md)."""

from __future__ import annotations

import json
import os
from typing import Any, Dict, Tuple, Union

from . import _tson

PathLike = Union[str, "os.PathLike[str]"]


def export(
    maps: PathLike,
    to: str,
    out: PathLike,
    light: Tuple[float, float] = (45.0, 180.0),
    view: Tuple[float, float] = (45.0, 0.0),
    force: bool = False,
    backend: str = "gpu",
) -> Dict[str, Any]:
    """Writes the maps folder `maps` (or its ``maps.exr``) for another renderer into the folder
    `out`, whole or not at all, as ``tson export MAPS --to TO --out OUT`` does.

    `to` is "mitsuba" (the exact TSON BSDF, :mod:`tson.mitsuba3`, in a scene lit from `light` and
    seen from `view`, (θ, φ) in degrees), "gltf", "materialx" or "blender" (each texel's GGX
    dielectric fitted to its TSON BRDF, with the conversion error; for "materialx"'s OpenPBR
    document and for "blender", the EON diffuse fitted to its TSON diffuse part too). An existing `out` is replaced
    only if tson wrote it, or with `force`. `backend` is where the fitted targets' searches run (the
    GGX roughness, and the EON albedo): "gpu" (f32, each texel finished in f64) or "cpu" (f64). Returns ``{"files": [...], "summary": ...}``, the
    summary being ``export.json`` (None for "mitsuba")."""
    files, summary = _tson.export_maps(
        os.fspath(maps), to, os.fspath(out), tuple(map(float, light)), tuple(map(float, view)), force, backend
    )
    return {"files": list(files), "summary": None if summary is None else json.loads(summary)}
