"""The extension module under `tson`: the engine's calls with flat, already-checked arguments.
Use the `tson` package's functions; these signatures are what they call."""

from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

__version__: str
DIGEST_RULE: str

F64 = npt.NDArray[np.float64]
F32 = npt.NDArray[np.float32]
Layers = List[Tuple[str, F32]]

def describe_backend(backend: str) -> str: ...
def eval_rows(
    theta_i: F64, phi_i: F64, theta_r: F64, phi_r: F64, sigma: F64, k: F64,
    model: str, brdf: bool, normalized: bool, interreflection: bool, backend: str,
) -> F64: ...
def grid_values(
    axes: Sequence[Tuple[float, float, int]], sigma: float, k: float, model: str,
    brdf: bool, normalized: bool, interreflection: bool, backend: str,
) -> F32: ...
def fit_points_json(
    directions: F64, values: F64, weights: Optional[F64], model: str, form: str, brdf: bool,
    solver: Optional[str], starts: Optional[List[float]], sigma_min: float, max_iterations: int,
    interreflection: bool, backend: str,
) -> str: ...
def fit_batch(
    values: F32, weights: Optional[F32], fit_major: bool, n_fits: int, channels: int, directions: F64,
    model: str, brdf: bool, solver: Optional[str], starts: Optional[List[float]], sigma_min: float,
    max_iterations: int, interreflection: bool, backend: str,
) -> Dict[str, np.ndarray]: ...
def codes() -> Dict[str, Dict[int, str]]: ...
def capture_set_manifest(dir: str) -> str: ...
def capture_set_digest(dir: str) -> str: ...
def capture_set_convert(dir: str, out: str, force: bool) -> int: ...
def capture_set_grid(dir: str) -> Tuple[int, int, int]: ...
def capture_set_observations(dir: str, rgb: bool) -> Tuple[F32, int, int, int, int]: ...
def fit_capture_set(
    dir: str, rgb: bool, model: str, backend: str, out: Optional[str] = None, force: bool = False, band_mib: int = 512,
) -> Tuple[int, int, Layers, str]: ...
def maps_open(dir: str) -> Tuple[int, int, Layers, Optional[str]]: ...
def maps_save(
    dir: str, width: int, height: int, layers: Layers, summary: str, previews: bool = True, force: bool = False,
) -> None: ...
def simulate(
    out: str, preset: str, size: int, noise: float, seed: int, bits: int,
    views: Optional[List[Tuple[Tuple[float, float], Tuple[float, float]]]] = None,
    unsaturated: bool = False, force: bool = False,
) -> None: ...
def render_maps(
    width: int, height: int, layers: Layers, light: Tuple[float, float], view: Tuple[float, float],
    exposure: float, size_mm: Tuple[float, float], light_distance: Optional[float] = None,
    camera_distance: Optional[float] = None, linear: bool = False,
) -> F32: ...
def plan_json(faces: Optional[int] = None, incident: Optional[List[Tuple[float, float]]] = None) -> str: ...
def plan_read(path: str) -> str: ...
def plan_next(
    dir: str,
    maps: Optional[str] = None,
    faces: int = 60,
    candidates: Optional[str] = None,
    count: int = 1,
    representatives: int = 16,
    exposure: Optional[float] = None,
    min_exposure: Optional[float] = None,
    criterion: str = "a",
    backend: str = "gpu",
    rig: Optional[str] = None,
) -> Tuple[str, str]: ...
def export_maps(
    maps: str,
    to: str,
    out: str,
    light: Tuple[float, float],
    view: Tuple[float, float],
    force: bool = False,
    backend: str = "gpu",
) -> Tuple[List[str], Optional[str]]: ...
def fit_rows(
    dir: str, first: int, end: int, file: str, rgb: bool, model: str, backend: str, band_mib: int = 512,
) -> str: ...
def assemble_rows(dir: str, bands: str, out: str, rgb: bool, model: str, force: bool = False) -> str: ...
