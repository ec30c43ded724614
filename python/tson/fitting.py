"""Fits: one sample's measurements (:func:`fit_points`) and batches of texels (:func:`fit_texels`)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence

import numpy as np

from . import _tson
from .model import _broadcast_flat

_CODES = _tson.codes()
#: Status codes of the fits (the ``status`` layer of maps and of :func:`fit_texels`) and their names.
STATUS_NAMES: Dict[int, str] = dict(sorted(_CODES["status"].items()))
#: Model codes (the ``model`` layer) and their names.
MODEL_NAMES: Dict[int, str] = dict(sorted(_CODES["model"].items()))

_DEFAULT_SIGMA_MIN = 1e-3


def describe_backend(backend: str = "gpu") -> str:
    """One line naming the backend (the adapter, for the GPU), as ``tson --verbose`` prints it."""
    return _tson.describe_backend(backend)


@dataclass(frozen=True)
class FitResult:
    """One fit, with the fields ``tson fit-points`` prints.

    ``sigma`` (radians), ``k`` and ``scale`` are the parameters (the diffuse albedo is
    ``scale·(1 − k)``); ``cost`` is ½Σw·r², ``rms`` √(Σw·r²/Σw); ``stderr`` maps each fitted
    parameter to its standard error (None where it is on a bound or undetermined);
    ``covariance`` is s²(JᵀJ)⁻¹ over (σ, k, scale) as a 3 × 3 array (zero rows and columns for
    parameters not fitted or on a bound; None where undefined); ``bic`` the Bayesian information
    criterion the ``auto`` model choice compares.
    """

    model: str
    sigma: float
    k: float
    scale: float
    cost: float
    rms: float
    iterations: int
    status: str
    stderr: Dict[str, Optional[float]]
    at_bound: List[str]
    n_valid: int
    bic: float
    covariance: Optional[np.ndarray]
    form: str
    solver: str
    backend: str
    n_observations: int
    starts: List[Dict[str, float]] = field(default_factory=list)

    @property
    def albedo(self) -> float:
        """The diffuse albedo scale·(1 − k)."""
        return self.scale * (1.0 - self.k)


def _directions(theta_i, phi_i, theta_r, phi_r) -> np.ndarray:
    _, columns = _broadcast_flat((theta_i, phi_i, theta_r, phi_r), "directions:")
    return np.ascontiguousarray(np.stack(columns, axis=1))


def fit_points(
    theta_i,
    phi_i,
    theta_r,
    phi_r,
    values,
    weights=None,
    model: str = "tson",
    form: str = "scaled",
    brdf: bool = False,
    solver: Optional[str] = None,
    starts: Optional[Sequence[float]] = None,
    sigma_min: float = _DEFAULT_SIGMA_MIN,
    max_iterations: int = 200,
    interreflection: bool = False,
    refine: str = "all",
    backend: str = "cpu",
) -> FitResult:
    """Fits a model to one sample's measurements, as ``tson fit-points`` does.

    Parameters
    ----------
    theta_i, phi_i, theta_r, phi_r : array_like
        The light and view directions in degrees, one per measurement (they broadcast).
    values : array_like
        The measurements: relative radiance (``form="scaled"``; BRDF with ``brdf=True``) or
        radiance over the value at θr = 0 for the same light (``form="normalized"``).
    weights : array_like, optional
        ≥ 0 per measurement; 0 masks it out.
    model : {"tson", "on", "lambert", "auto"}
        ``auto`` fits all three and keeps the lowest BIC.
    solver : {"separable", "plain"}, optional
        The backend's faster one by default (separable on the CPU, plain on the GPU).
    starts : sequence of float, optional
        σ starts in radians; every start is run and the lowest cost kept.
    sigma_min : float
        Lower bound of σ, radians.
    refine : {"all", "best"}
        Run every start to convergence (as ``tson fit-points``), or only the one of lowest cost.
    backend : {"cpu", "gpu"}
        The CPU fits in f64 (the reference); the GPU runs the batched f32 kernel (scaled forms).

    Examples
    --------
    >>> import numpy as np, tson
    >>> plan = tson.plan.paper()
    >>> d = plan.directions()
    >>> v = tson.eval(d[:, 0], d[:, 1], d[:, 2], d[:, 3], sigma=0.3, k=0.1, backend="cpu")
    >>> r = tson.fit_points(d[:, 0], d[:, 1], d[:, 2], d[:, 3], v)
    >>> round(r.sigma, 4), r.status
    (0.3, 'converged')
    """
    directions = _directions(theta_i, phi_i, theta_r, phi_r)
    n = directions.shape[0]
    y = np.ascontiguousarray(np.broadcast_to(np.asarray(values, dtype=np.float64), (n,)))
    w = None if weights is None else np.ascontiguousarray(np.broadcast_to(np.asarray(weights, dtype=np.float64), (n,)))
    text = _tson.fit_points_json(
        directions,
        y,
        w,
        model,
        form,
        brdf,
        solver,
        None if starts is None else [float(s) for s in starts],
        float(sigma_min),
        int(max_iterations),
        interreflection,
        refine,
        backend,
    )
    d = json.loads(text)
    cov = d.pop("covariance")
    return FitResult(covariance=None if cov is None else np.asarray(cov), **d)


def _batch_layout(a: np.ndarray, name: str, channels: int):
    """`a` as the float32 buffer the batch reads, read in place where its layout allows: a
    Fortran-ordered float32 array is observation-major, a C-ordered one fit-major (the engine
    reads both where they lie); anything else is made C-ordered float32 (converting dtype,
    byte order or strides)."""
    if a.dtype == np.float32 and a.dtype.isnative and a.flags.f_contiguous:
        return a.reshape(-1, order="F"), False
    c = np.ascontiguousarray(a, dtype=np.float32)
    return c.reshape(-1), True


def fit_texels(
    values,
    directions,
    weights=None,
    model: str = "tson",
    brdf: bool = False,
    solver: Optional[str] = None,
    starts: Optional[Sequence[float]] = None,
    sigma_min: float = _DEFAULT_SIGMA_MIN,
    max_iterations: int = 200,
    interreflection: bool = False,
    refine: str = "best",
    backend: str = "gpu",
) -> Dict[str, np.ndarray]:
    """Fits every texel of a batch at once: the GPU's batched LM (f32), or the CPU's f64 LM on every core.

    Parameters
    ----------
    values : array_like, shape (n_texels, n_obs) or (n_texels, n_obs, 3)
        Relative radiance (BRDF with ``brdf=True``) per texel and observation; a third axis of 3
        fits colour (σ and the specular weight shared, the albedo per channel). A C- or
        Fortran-ordered float32 array is read in place (with ``weights``, a C-ordered one is
        reordered); other layouts and dtypes are converted (big-endian included). Without ``weights``, a value that is not finite (NaN, ±inf: a saturated,
        black or missing sample) is a masked observation.
    directions : array_like, shape (n_obs, 4)
        θi, φi, θr, φr of each observation in degrees.
    weights : array_like, optional
        ≥ 0, the shape of ``values``; 0 masks an observation.
    model : {"tson", "on", "lambert", "auto"}
    refine : {"best", "all"}
        Refine only the start of lowest cost (as ``tson fit`` does per texel), or every start.
    backend : {"gpu", "cpu"}
        The GPU's batched f32 LM, or the CPU's f64 LM on every core.

    Returns
    -------
    dict of ndarray
        Grey: ``sigma``, ``k``, ``scale``, ``albedo`` (scale·(1−k)), ``cost``, ``rms``, ``bic``,
        ``sigma_stderr``, ``k_stderr``, ``scale_stderr`` (NaN where undefined), ``covariance``
        (n, 3, 3) over (σ, k, scale), ``status`` and ``model`` (uint8 codes: :data:`STATUS_NAMES`,
        :data:`MODEL_NAMES`), ``iterations``, ``n_valid``. Colour: ``sigma``, ``specular``,
        ``albedo`` (n, 3), ``k`` (n, 3), ``cost``, ``rms``, ``bic``, ``sigma_stderr``,
        ``specular_stderr``, ``albedo_stderr`` (n, 3), ``status``, ``model``, ``iterations``,
        ``n_valid``.

    Examples
    --------
    >>> import numpy as np, tson
    >>> d = tson.plan.paper().directions()
    >>> v = tson.eval(d[:, 0], d[:, 1], d[:, 2], d[:, 3], sigma=np.array([[0.2], [0.4]]), k=0.1, backend="cpu")
    >>> np.round(tson.fit_texels(v, d, backend="cpu")["sigma"], 3)
    array([0.2, 0.4])
    """
    a = np.asarray(values)
    if a.ndim not in (2, 3) or (a.ndim == 3 and a.shape[2] != 3):
        raise ValueError(f"values: must have shape (n_texels, n_obs) or (n_texels, n_obs, 3), got {a.shape}")
    channels = 1 if a.ndim == 2 else 3
    d = np.ascontiguousarray(np.asarray(directions, dtype=np.float64))
    if d.ndim != 2 or d.shape[1] != 4:
        raise ValueError(f"directions: must have shape (n_obs, 4): θi, φi, θr, φr in degrees; got {d.shape}")
    if a.shape[1] != d.shape[0]:
        raise ValueError(f"values: {a.shape[1]} observations per texel for {d.shape[0]} directions")
    flat, fit_major = _batch_layout(a, "values", channels)
    w_flat = None
    if weights is not None:
        w = np.asarray(weights)
        if w.shape != a.shape:
            raise ValueError(f"weights: must have the shape of values {a.shape}, got {w.shape}")
        bad = ~(np.isfinite(w) & (w >= 0))
        if bad.any():
            at = tuple(int(i) for i in np.argwhere(bad)[0])
            raise ValueError(f"weights[{', '.join(map(str, at))}]: must be finite and ≥ 0, got {w[at]}")
        w_flat = np.ascontiguousarray(w, dtype=np.float32).reshape(-1) if fit_major else (
            np.asfortranarray(w, dtype=np.float32).reshape(-1, order="F")
        )
    return _tson.fit_batch(
        flat,
        w_flat,
        fit_major,
        a.shape[0],
        channels,
        d,
        model,
        brdf,
        solver,
        None if starts is None else [float(s) for s in starts],
        float(sigma_min),
        int(max_iterations),
        interreflection,
        refine,
        backend,
    )
