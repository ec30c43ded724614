"""Times scipy.optimize.least_squares per texel, for `tson bench fit`: the same model (tson_numpy),
the same directions and values, 6 starts per texel (docs/fitting.md#the-scipy-peer). Reads a JSON file
{"theta_i", "phi_i", "theta_r", "phi_r" (radians), "values": [[...], ...], "starts": [σ...]} and
prints {"fits", "seconds", "fits_per_s", "sigma", "k", "scale"}."""

import json
import sys
import time

import numpy as np
from scipy.optimize import least_squares

from tson_numpy import Geometry

SIGMA_MIN, SIGMA_MAX = 1e-3, 1.5


def linear_start(geometry, sigma, y):
    s, _ = geometry.specular(sigma)
    d, _ = geometry.diffuse(sigma)
    a, *_ = np.linalg.lstsq(np.stack([s, d], axis=1), y, rcond=None)
    a = np.maximum(a, 1e-9)
    return [sigma, a[0] / a.sum(), a.sum()]


def main(path):
    spec = json.load(open(path))
    g = Geometry(*(np.array(spec[k]) for k in ("theta_i", "phi_i", "theta_r", "phi_r")), brdf=False)
    out = {"sigma": [], "k": [], "scale": []}
    t0 = time.perf_counter()
    for y in spec["values"]:
        y = np.array(y)
        best = None
        for s in spec["starts"]:
            x0 = np.clip(linear_start(g, s, y), [SIGMA_MIN * 1.000001, 1e-9, 1e-9], [SIGMA_MAX * 0.999999, 1 - 1e-9, np.inf])
            r = least_squares(g.residuals, x0, jac=g.jacobian, args=(y,), bounds=([SIGMA_MIN, 0, 0], [SIGMA_MAX, 1, np.inf]))
            if best is None or r.cost < best.cost:
                best = r
        for k, v in zip(("sigma", "k", "scale"), best.x):
            out[k].append(float(v))
    seconds = time.perf_counter() - t0
    n = len(spec["values"])
    print(json.dumps({"fits": n, "seconds": seconds, "fits_per_s": n / seconds, **out}))


if __name__ == "__main__":
    main(sys.argv[1])
