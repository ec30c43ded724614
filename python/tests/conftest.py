"""Shared fixtures of the package's tests: the tson binary the package is compared with, and a
small simulated capture set made once per session."""

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import tson

ROOT = Path(__file__).resolve().parents[2]
TSON = os.environ.get("TSON_BIN", str(ROOT / "target" / "release" / "tson"))


def run_cli(*args, check=True):
    """Runs the tson binary; returns the completed process."""
    p = subprocess.run([TSON, *map(str, args)], capture_output=True, text=True)
    if check and p.returncode != 0:
        raise AssertionError(f"tson {' '.join(map(str, args))} exited {p.returncode}: {p.stderr}")
    return p


@pytest.fixture(scope="session")
def capture_set(tmp_path_factory):
    """A 16×16 `mixed` capture set (brick beside a glazed tile) under the paper's 69 captures."""
    out = tmp_path_factory.mktemp("sets") / "mixed"
    run_cli("simulate", "--preset", "mixed", "--size", "16", "--out", out)
    return out


@pytest.fixture(scope="session")
def paper():
    return tson.plan.paper().directions()


def paper_values(directions, sigma, k, scale=1.0):
    """TSON at the paper's captures for each (σ, k) of the arrays given (CPU, f64)."""
    d = directions
    s = np.asarray(sigma, dtype=float).reshape(-1, 1)
    kk = np.asarray(k, dtype=float).reshape(-1, 1)
    return np.asarray(scale).reshape(-1, 1) * tson.eval(d[:, 0], d[:, 1], d[:, 2], d[:, 3], sigma=s, k=kk, backend="cpu")
