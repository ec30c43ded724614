"""Capture sets: a folder holding ``captures.json`` and the images it names, one image per
(light, view) direction (docs/capture-format.md)."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from . import _tson

PathLike = Union[str, "os.PathLike[str]"]


@dataclass(frozen=True)
class Observations:
    """Every image of a capture set decoded to linear radiance over exposure.

    ``values`` has shape (n_texels, n_captures) — (n_texels, n_captures, 3) with ``rgb`` — with
    texel i = y·width + x; a masked sample is +inf (saturated), −inf (at or below black) or NaN
    (missing). It is Fortran-ordered, the layout :func:`tson.fit_texels` reads in place.
    ``directions`` is (n_captures, 4): θi, φi, θr, φr in degrees (the nominal ones: a near-field
    set's texels each see their own).
    """

    values: np.ndarray
    directions: np.ndarray
    width: int
    height: int

    def image(self, capture: int, channel: int = 0) -> np.ndarray:
        """Capture `capture` as a (height, width) image (a view, not a copy)."""
        v = self.values if self.values.ndim == 2 else self.values[:, :, channel]
        return v[:, capture].reshape(self.height, self.width)


class CaptureSet:
    """A checked capture set.

    ``manifest`` is ``captures.json`` as Python objects (``format``, ``sample``, ``images``: each
    with ``file``, ``light`` and ``view`` as ``{"theta", "phi"}`` in degrees, ``exposure``, …).
    """

    def __init__(self, path: Path, manifest: Dict[str, Any]):
        self.path = path
        self.manifest = manifest

    @classmethod
    def open(cls, path: PathLike) -> "CaptureSet":
        """Reads and checks ``captures.json`` in `path` (errors name the file, image and field)."""
        p = Path(os.fspath(path))
        return cls(p, json.loads(_tson.capture_set_manifest(os.fspath(p))))

    def __repr__(self) -> str:
        return f"CaptureSet({str(self.path)!r}: {len(self)} captures of {self.manifest['sample']['name']!r})"

    def __len__(self) -> int:
        return len(self.manifest["images"])

    @property
    def sample(self) -> Dict[str, Any]:
        return self.manifest["sample"]

    def directions(self) -> np.ndarray:
        """(n_captures, 4): θi, φi, θr, φr of each image in degrees."""
        return np.array(
            [[im["light"]["theta"], im["light"]["phi"], im["view"]["theta"], im["view"]["phi"]] for im in self.manifest["images"]],
            dtype=np.float64,
        ).reshape(-1, 4)

    def check(self) -> Tuple[int, int, int]:
        """Reads every image's header and checks that they agree: returns (width, height, channels)."""
        return _tson.capture_set_grid(os.fspath(self.path))

    def observations(self, rgb: bool = False) -> Observations:
        """Every image decoded (all texels at once: mind the memory of large sets); the
        luminance, or the three channels with `rgb`."""
        flat, width, height, channels, captures = _tson.capture_set_observations(os.fspath(self.path), rgb)
        shape = (width * height, captures) if channels == 1 else (width * height, captures, channels)
        return Observations(flat.reshape(shape, order="F"), self.directions(), width, height)

    def convert(self, out: PathLike, force: bool = False) -> "CaptureSet":
        """Writes the set again as float OpenEXR into `out` (``tson captures convert``): the same
        values and levels, read by rows thereafter (a band of :func:`tson.distributed.fit_large`
        decodes only its rows of each rectified image), and the same maps. Returns the converted
        set."""
        _tson.capture_set_convert(os.fspath(self.path), os.fspath(out), force)
        return CaptureSet.open(out)


def simulate(
    out: PathLike,
    preset: str = "mixed",
    size: int = 64,
    noise: float = 0.01,
    seed: int = 1,
    bits: int = 16,
    views: Optional[Sequence[Tuple[Tuple[float, float], Tuple[float, float]]]] = None,
    unsaturated: bool = False,
    force: bool = False,
) -> CaptureSet:
    """Writes a simulated capture set of a procedural sample with known truth to `out` (as
    ``tson simulate``): its images, ``captures.json`` and ``truth.exr``, and returns it.

    `preset` is one of "brick", "painted-brick", "smooth-tile", "rough-tile", "mixed"; `views`
    the captures as ((θi, φi), (θr, φr)) in degrees (the paper's 69 by default); `bits` 16
    (linear PNG), 8 (sRGB PNG) or 32 (float OpenEXR). An existing `out` is replaced only if
    tson wrote it (or with `force`).
    """
    v = None if views is None else [((float(a), float(b)), (float(c), float(d))) for (a, b), (c, d) in views]
    _tson.simulate(os.fspath(out), preset, int(size), float(noise), int(seed), int(bits), v, unsaturated, force)
    return CaptureSet.open(out)
