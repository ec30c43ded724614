"""The model evaluated: at given directions (:func:`eval`) and over a dense grid (:func:`grid`)."""

from __future__ import annotations

from typing import List, Optional, Tuple, Union

import numpy as np

from . import _tson

ArrayLike = Union[float, np.ndarray, list]
Axis = Union[Tuple[float, float, int], np.ndarray, list]


def _broadcast_flat(arguments, what: str) -> Tuple[Tuple[int, ...], List[np.ndarray]]:
    """The arguments as float64, broadcast together as NumPy's ufuncs do: their common shape and
    each one flattened, C-contiguous. `what` names them in the error."""
    try:
        broadcast = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in arguments))
    except ValueError as e:
        raise ValueError(f"{what} do not broadcast together: {e}") from None
    return broadcast[0].shape, [np.ascontiguousarray(a).reshape(-1) for a in broadcast]


def eval(
    theta_i: ArrayLike,
    phi_i: ArrayLike,
    theta_r: ArrayLike,
    phi_r: ArrayLike,
    sigma: Optional[ArrayLike] = None,
    k: Optional[ArrayLike] = None,
    model: str = "tson",
    brdf: bool = False,
    normalized: bool = False,
    interreflection: bool = False,
    backend: str = "gpu",
):
    """The model's value at light (θi, φi) and view (θr, φr), in degrees.

    Every argument broadcasts against the others as NumPy's ufuncs do, σ (radians) and k
    included; the result has the broadcast shape (a NumPy scalar for scalar arguments).

    Parameters
    ----------
    theta_i, phi_i, theta_r, phi_r : array_like
        Directions in degrees: θ in [0, 90] from the normal, φ in [−360, 360].
    sigma : array_like
        Roughness σ in radians (> 0); needed by every model but ``lambert``.
    k : array_like
        Specular fraction in [0, 1]; needed by ``tson``.
    model : {"tson", "ts", "on", "lambert"}
        TSON L = kS + (1−k)D, Torrance–Sparrow S alone, Oren–Nayar D alone, or Lambert cos θi/π.
    brdf : bool
        The BRDF (radiance / cos θi) instead of the radiance for unit head-on irradiance.
    normalized : bool
        Divided by the value at the normal view θr = 0 for the same light (the paper's form).
    interreflection : bool
        Add Oren–Nayar's interreflection term to D.
    backend : {"gpu", "cpu"}
        The GPU computes in f32, the CPU in f64.

    Examples
    --------
    >>> import numpy as np, tson
    >>> tson.eval(30, 0, np.linspace(0, 80, 5), 180, sigma=0.35, k=0.03, backend="cpu").shape
    (5,)
    """
    uses_sigma = model != "lambert"
    uses_k = model == "tson"
    if uses_sigma and sigma is None:
        raise ValueError(f"sigma: required for model={model!r}")
    if uses_k and k is None:
        raise ValueError(f"k: required for model={model!r}")
    arguments = (theta_i, phi_i, theta_r, phi_r, sigma if uses_sigma else 0.0, k if uses_k else 0.0)
    shape, flat = _broadcast_flat(arguments, "eval: the arguments")
    values = _tson.eval_rows(*flat, model, brdf, normalized, interreflection, backend)
    values = values.reshape(shape)
    return values[()] if shape == () else values


def _axis(name: str, axis: Axis) -> Tuple[float, float, int]:
    if isinstance(axis, tuple) and len(axis) == 3:
        start, stop, count = axis
        if int(count) != count or count < 1:
            raise ValueError(f"{name}: the count must be a positive integer, got {count}")
        return float(start), float(stop), int(count)
    values = np.asarray(axis, dtype=np.float64).reshape(-1)
    if values.size == 1:
        return float(values[0]), float(values[0]), 1
    steps = np.diff(values)
    if values.size < 2 or not np.allclose(steps, steps[0], rtol=1e-9, atol=1e-12):
        raise ValueError(f"{name}: give (start, stop, count) or equally spaced values")
    return float(values[0]), float(values[-1]), int(values.size)


def grid(
    theta_i: Axis,
    phi_i: Axis,
    theta_r: Axis,
    phi_r: Axis,
    sigma: Optional[float] = None,
    k: Optional[float] = None,
    model: str = "tson",
    brdf: bool = False,
    normalized: bool = False,
    interreflection: bool = False,
    backend: str = "gpu",
):
    """The model over the dense grid θi × φi × θr × φr.

    Each axis is ``(start, stop, count)`` in degrees (both ends included) or an array of equally
    spaced values. Returns ``(values, axes)``: a float32 array of shape
    (len θi, len φi, len θr, len φr) in C order, and the four axes as float64 arrays in degrees.
    The grid must fit in memory (``tson grid`` streams larger ones to a file).

    Examples
    --------
    >>> import tson
    >>> values, axes = tson.grid((0, 80, 5), 0, (0, 80, 9), (0, 180, 3), sigma=0.3, k=0.1, backend="cpu")
    >>> values.shape
    (5, 1, 9, 3)
    """
    uses_sigma = model != "lambert"
    uses_k = model == "tson"
    if uses_sigma and sigma is None:
        raise ValueError(f"sigma: required for model={model!r}")
    if uses_k and k is None:
        raise ValueError(f"k: required for model={model!r}")
    axes = [_axis(n, a) for n, a in zip(("theta_i", "phi_i", "theta_r", "phi_r"), (theta_i, phi_i, theta_r, phi_r))]
    values = _tson.grid_values(
        axes, float(sigma or 0.0), float(k or 0.0), model, brdf, normalized, interreflection, backend
    )
    return values, tuple(np.linspace(a, b, n) for a, b, n in axes)
