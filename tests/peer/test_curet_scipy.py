"""SciPy peer of the fitting core (docs/fitting.md): on the 61 real CUReT samples, in the scaled BRDF form,
`tson fit-points` must reach a cost no higher than scipy.optimize.least_squares from the same starts,
within 1e-6 relative (CPU). Run by scripts/test.sh inside its virtual environment."""

import json
import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import least_squares

from tson_numpy import Geometry

ROOT = Path(__file__).resolve().parents[2]
CURET = ROOT / "tests" / "data" / "curet"
TSON = os.environ.get("TSON_BIN", str(ROOT / "target" / "release" / "tson"))
SIGMA_MIN, SIGMA_MAX = 1e-3, 1.5


def load_curet():
    table = np.loadtxt(CURET / "table.txt")
    data = np.loadtxt(CURET / "abrdf.dat")
    # table columns: index, theta_v, phi_v, theta_i, phi_i (radians)
    return table[:, 3], table[:, 4], table[:, 1], table[:, 2], data[:, 0].astype(int), data[:, 1:]


THETA_I, PHI_I, THETA_R, PHI_R, SAMPLES, VALUES = load_curet()
GEOMETRY = Geometry(THETA_I, PHI_I, THETA_R, PHI_R, brdf=True)


def tson_fit(values, *extra):
    with tempfile.NamedTemporaryFile("w", suffix=".csv", delete=False) as f:
        f.write("theta_i,phi_i,theta_r,phi_r,value\n")
        for row in zip(np.degrees(THETA_I), np.degrees(PHI_I), np.degrees(THETA_R), np.degrees(PHI_R), values):
            f.write(",".join(repr(float(x)) for x in row) + "\n")
        path = f.name
    try:
        out = subprocess.run([TSON, "fit-points", "--brdf", *extra, path], capture_output=True, text=True, check=True)
    finally:
        os.unlink(path)
    return json.loads(out.stdout)


def scipy_best(values, starts):
    best = None
    for s in starts:
        x0 = np.clip([s["sigma"], s["k"], s["scale"]], [SIGMA_MIN, 0, 0], [SIGMA_MAX, 1, np.inf])
        # Starts on a bound are nudged inside: least_squares requires a strictly feasible x0.
        x0 = np.clip(x0, [SIGMA_MIN * (1 + 1e-9), 1e-12, 1e-12], [SIGMA_MAX * (1 - 1e-12), 1 - 1e-12, np.inf])
        r = least_squares(
            GEOMETRY.residuals, x0, jac=GEOMETRY.jacobian, args=(values,),
            bounds=([SIGMA_MIN, 0, 0], [SIGMA_MAX, 1, np.inf]), method="trf",
            xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000,
        )
        if best is None or r.cost < best.cost:
            best = r
    return best


# Every sample: the CPU's (f64) cost within 1e-6 of SciPy's or lower, the GPU kernel's (f32) within 1e-3.
CASES = [(i, backend, tol) for i in range(len(SAMPLES)) for backend, tol in (("cpu", 1e-6), ("gpu", 1e-3))]


@pytest.mark.parametrize("solver", ["separable", "plain"])
@pytest.mark.parametrize("index,backend,tolerance", CASES)
def test_cost_no_higher_than_scipy(index, solver, backend, tolerance):
    values = VALUES[index]
    fit = tson_fit(values, "--solver", solver, "--backend", backend)
    assert fit["status"] in ("converged", "singular"), fit
    # Both sides compute the same model: NumPy's cost at tson's parameters is tson's cost (the GPU's
    # cost is an f32 sum).
    params = np.array([fit["sigma"], fit["k"], fit["scale"]])
    numpy_cost = 0.5 * np.sum(GEOMETRY.residuals(params, values) ** 2)
    assert numpy_cost == pytest.approx(fit["cost"], rel=1e-9 if backend == "cpu" else 1e-4, abs=1e-15)
    peer = scipy_best(values, fit["starts"])
    assert numpy_cost <= peer.cost * (1 + tolerance) + 1e-15, (
        f"sample {SAMPLES[index]}: tson {numpy_cost} (σ {fit['sigma']}, k {fit['k']}) vs SciPy {peer.cost} (x {peer.x})"
    )
