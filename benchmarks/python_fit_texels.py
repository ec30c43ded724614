"""tson.fit_texels from NumPy against `tson bench fit` on the same number of fits, in one run.

Both fit TSON to texels drawn as the bench draws them (σ ∈ [0.08, 0.58], k ∈ [0.02, 0.42],
scale ∈ [0.2, 1.0], uniform multiplicative noise of the given relative standard deviation) at
the paper's 69 captures, on the GPU with its default solver, warm (one untimed run first), and
report the median of the timed runs with [min, max]. The package is timed with a Fortran-ordered
float32 array and with a C-ordered one (both read in place by the engine's uploads), in
alternation.

    .venv/bin/python benchmarks/python_fit_texels.py [--texels 1000000] [--repeats 3]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import tson

ROOT = Path(__file__).resolve().parents[1]


def spread(seconds):
    s = sorted(seconds)
    return float(np.median(s)), s[0], s[-1]


def texels(n, noise, seed=7):
    """Simulated texels in the bench's distribution, (n, 69) float32."""
    rng = np.random.default_rng(seed)
    d = tson.plan.paper().directions()
    sigma = 0.08 + 0.5 * rng.random(n)
    k = 0.02 + 0.4 * rng.random(n)
    scale = 0.2 + 0.8 * rng.random(n)
    values = np.empty((n, len(d)), dtype=np.float32)
    chunk = 100_000
    for start in range(0, n, chunk):
        s = slice(start, min(n, start + chunk))
        clean = scale[s, None] * tson.eval(d[:, 0], d[:, 1], d[:, 2], d[:, 3], sigma=sigma[s, None], k=k[s, None])
        factor = 1.0 + noise * (2.0 * rng.random(clean.shape) - 1.0) * np.sqrt(3.0)
        values[s] = clean * factor
    return d, values, sigma


def time_fits(arrays, directions, repeats):
    """Each array's fit timed `repeats` times, the arrays in alternation (so that the machine's
    drift falls on both), after one untimed fit of each."""
    for values in arrays:
        tson.fit_texels(values, directions)
    seconds = [[] for _ in arrays]
    for _ in range(repeats):
        for i, values in enumerate(arrays):
            t = time.perf_counter()
            result = tson.fit_texels(values, directions)
            seconds[i].append(time.perf_counter() - t)
    return [spread(s) for s in seconds], result


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--texels", type=int, default=1_000_000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--noise", type=float, default=0.01)
    p.add_argument("--tson", default=os.environ.get("TSON_BIN", str(ROOT / "target" / "release" / "tson")))
    a = p.parse_args()

    print(f"adapter: {tson.describe_backend('gpu')}")
    d, values, sigma = texels(a.texels, a.noise)
    fortran = np.asfortranarray(values)
    [(f_med, f_min, f_max), (c_med, c_min, c_max)], result = time_fits([fortran, values], d, a.repeats)
    with tempfile.TemporaryDirectory() as tmp:
        report = Path(tmp) / "bench.json"
        subprocess.run(
            [a.tson, "bench", "fit", "--texels", str(a.texels), "--cpu-texels", "1000", "--scipy-texels", "0",
             "--noise", str(a.noise), "--repeats", str(a.repeats), "--json", str(report)],
            check=True, stdout=subprocess.DEVNULL,
        )
        bench = json.loads(report.read_text())
    default = tson.fit_points(d[:, 0], d[:, 1], d[:, 2], d[:, 3], values[0].astype(float), backend="gpu").solver
    solver = next(s for s in bench["solvers"] if s["solver"] == default)
    b = solver["gpu"]["spread"]
    print(f"{a.texels} texels × {d.shape[0]} observations, {a.noise:g} noise, GPU, {default} LM, median of {a.repeats} [min, max]")
    print(f"  tson bench fit                          {b['median']:.3f} s [{b['min']:.3f}, {b['max']:.3f}]")
    print(f"  tson.fit_texels, Fortran-ordered float32 {f_med:.3f} s [{f_min:.3f}, {f_max:.3f}]   {f_med / b['median']:.2f}× the bench")
    print(f"  tson.fit_texels, C-ordered float32       {c_med:.3f} s [{c_min:.3f}, {c_max:.3f}]   {c_med / b['median']:.2f}× the bench")
    print(f"  median |Δσ| against the truth: {np.median(np.abs(result['sigma'] - sigma)):.2e}")


if __name__ == "__main__":
    sys.exit(main())
