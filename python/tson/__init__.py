"""tson: the TSON reflectance model (Torrance–Sparrow specular plus Oren–Nayar rough diffuse,
L = k·S + (1 − k)·D) on the GPU and the CPU, from Python.

The same engine and kernels as the ``tson`` command, with NumPy arrays in and out:

- :func:`eval` and :func:`grid` evaluate the model;
- :func:`fit_points` fits one sample's measurements, :func:`fit_texels` a batch of texels;
- :class:`CaptureSet`, :func:`fit`, :class:`Maps`, :func:`simulate` and :func:`render` work with
  capture sets and maps folders as the command line writes them;
- :mod:`tson.plan` gives measurement plans.

Angles are in degrees at every argument (θ from the surface normal, φ the azimuth); σ, the
roughness, is in radians. ``backend="gpu"`` runs on the first Vulkan adapter (Mesa's lavapipe on a
machine without a GPU); ``backend="cpu"`` runs in f64 on every core and always works. One GPU
device is opened per process at its first use and kept until the process ends; worker processes
must be started with multiprocessing's ``spawn`` or ``forkserver`` method once it is open.

Every call releases the GIL while it computes. Bad arguments raise ``ValueError`` with the message
the command line prints; a file that cannot be read or written raises ``OSError``; a missing GPU
raises ``RuntimeError`` naming the fix.
"""

from __future__ import annotations

import os as _os

# Mesa's device-select layer complains on every Vulkan instance about what it does not need.
_os.environ.setdefault("NODEVICE_SELECT", "1")

from . import plan
from ._tson import __version__
from .captures import CaptureSet, Observations, simulate
from .maps import Maps, fit, render
from .model import eval, grid
from .fitting import STATUS_NAMES, MODEL_NAMES, FitResult, fit_points, fit_texels, describe_backend

__all__ = [
    "__version__",
    "eval",
    "grid",
    "fit_points",
    "fit_texels",
    "FitResult",
    "STATUS_NAMES",
    "MODEL_NAMES",
    "CaptureSet",
    "Observations",
    "simulate",
    "fit",
    "Maps",
    "render",
    "plan",
    "describe_backend",
]
