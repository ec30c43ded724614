"""Maps: the per-texel results of a capture set's fit (``maps.exr`` and ``summary.json`` of a maps
folder), fitting a capture set into them, and relighting them."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Dict, Optional, Tuple, Union

import numpy as np

from . import _tson
from .captures import CaptureSet

PathLike = Union[str, "os.PathLike[str]"]


class Maps:
    """Per-texel maps: ``layers`` maps each layer's name (``sigma``, ``k``, ``albedo`` — or
    ``albedo.R/G/B`` and ``specular`` for colour fits —, ``rms``, ``status``, ``model``,
    ``sigma_stderr``, ``k_stderr``, ``n_valid``) to a (height, width) float32 array;
    ``summary`` is ``summary.json`` as Python objects (its ``captures`` an absolute path)."""

    def __init__(self, width: int, height: int, layers: Dict[str, np.ndarray], summary: Optional[Dict[str, Any]]):
        self.width = width
        self.height = height
        self.layers = layers
        self.summary = summary

    @classmethod
    def _from(cls, width: int, height: int, layers, summary: Optional[str]) -> "Maps":
        return cls(
            width,
            height,
            {name: values.reshape(height, width) for name, values in layers},
            None if summary is None else json.loads(summary),
        )

    @classmethod
    def open(cls, path: PathLike) -> "Maps":
        """Reads a maps folder (``maps.exr`` and ``summary.json``) or a ``maps.exr`` file."""
        return cls._from(*_tson.maps_open(os.fspath(path)))

    def __getitem__(self, name: str) -> np.ndarray:
        return self.layers[name]

    def __contains__(self, name: str) -> bool:
        return name in self.layers

    def __repr__(self) -> str:
        return f"Maps({self.width}×{self.height}: {', '.join(self.layers)})"

    def save(self, path: PathLike, previews: bool = True, force: bool = False) -> None:
        """Writes the maps folder `path` as ``tson fit`` does: ``maps.exr``, a preview PNG of each
        layer (with `previews`) and ``summary.json``, whole or not at all. An existing folder is
        replaced only if tson wrote it (or with `force`), never the capture set."""
        if self.summary is None:
            raise ValueError("save: these maps have no summary (they were read from a bare maps.exr)")
        layers = [(n, np.ascontiguousarray(v, dtype=np.float32).reshape(-1)) for n, v in self.layers.items()]
        _tson.maps_save(os.fspath(path), self.width, self.height, layers, json.dumps(self.summary), previews, force)

    def sample_size_mm(self) -> Tuple[float, float]:
        """The sample's width and height in mm, from its capture set (50 × 50 where it is not found)."""
        captures = (self.summary or {}).get("captures")
        try:
            sample = CaptureSet.open(captures).sample
            return float(sample["width_mm"]), float(sample["height_mm"])
        except (OSError, ValueError, TypeError):
            return 50.0, 50.0


def fit(
    captures: Union[CaptureSet, PathLike],
    rgb: bool = False,
    model: str = "tson",
    backend: str = "gpu",
    out: Optional[PathLike] = None,
    force: bool = False,
    band_mib: int = 512,
) -> Maps:
    """Fits every texel of a capture set, as ``tson fit`` does, and returns the maps.

    With `out`, the maps folder is also written there (``maps.exr``, previews, ``summary.json``;
    replaced only if tson wrote it, or with `force`). `rgb` fits the three channels (σ and the
    specular weight shared, the albedo per channel); `model` is "tson", "on", "lambert" or
    "auto"; `band_mib` bounds the working memory of the pixels (larger sets fit band by band).

    Examples
    --------
    >>> import tempfile, os, tson
    >>> d = tempfile.mkdtemp()
    >>> s = tson.simulate(os.path.join(d, "brick"), preset="brick", size=16)
    >>> m = tson.fit(s, backend="cpu")
    >>> m["sigma"].shape
    (16, 16)
    """
    path = captures.path if isinstance(captures, CaptureSet) else Path(os.fspath(captures))
    width, height, layers, summary = _tson.fit_capture_set(
        os.fspath(path), rgb, model, backend, None if out is None else os.fspath(out), force, int(band_mib)
    )
    return Maps._from(width, height, layers, summary)


def render(
    maps: Union[Maps, PathLike],
    light: Tuple[float, float],
    view: Tuple[float, float],
    exposure: float = 2.0,
    light_distance: Optional[float] = None,
    camera_distance: Optional[float] = None,
    linear: bool = False,
) -> np.ndarray:
    """The sample relit under `light` and seen from `view` ((θ, φ) in degrees), drawn on the GPU
    with the viewer's and ``tson render``'s shader: a (height, width, 3) float32 image, one pixel
    per texel. Each texel's radiance is multiplied by `exposure`; the result is sRGB display values
    in [0, 1], or with `linear` the linear radiance × exposure. `light_distance` and
    `camera_distance` (mm from the sample's centre) make the lighting or the view near-field."""
    m = maps if isinstance(maps, Maps) else Maps.open(maps)
    layers = [(n, np.ascontiguousarray(v, dtype=np.float32).reshape(-1)) for n, v in m.layers.items()]
    return _tson.render_maps(
        m.width,
        m.height,
        layers,
        (float(light[0]), float(light[1])),
        (float(view[0]), float(view[1])),
        float(exposure),
        m.sample_size_mm(),
        light_distance,
        camera_distance,
        linear,
    )
