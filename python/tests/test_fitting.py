"""tson.fit_points against `tson fit-points`, tson.fit_texels on both backends and every layout,
masks and weights, errors, the GIL released and worker processes."""

import json
import multiprocessing
import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import tson
from conftest import paper_values, run_cli


def noisy(values, rng, level=0.01):
    return values * (1.0 + level * rng.standard_normal(values.shape))


@pytest.mark.parametrize("backend", ["cpu", "gpu"])
@pytest.mark.parametrize("model", ["tson", "on", "auto"])
def test_fit_points_is_the_command_lines(tmp_path, paper, backend, model):
    rng = np.random.default_rng(1)
    values = noisy(paper_values(paper, 0.3, 0.15, 0.8)[0], rng)
    weights = np.ones(len(values))
    weights[::7] = 0.0
    csv = tmp_path / "points.csv"
    with open(csv, "w") as f:
        f.write("theta_i,phi_i,theta_r,phi_r,value,weight\n")
        for row, v, w in zip(paper, values, weights):
            f.write(",".join(repr(float(x)) for x in [*row, v, w]) + "\n")
    cli = json.loads(run_cli("fit-points", "--model", model, "--backend", backend, csv).stdout)
    d = paper
    r = tson.fit_points(d[:, 0], d[:, 1], d[:, 2], d[:, 3], values, weights, model=model, backend=backend)
    for name in ["model", "sigma", "k", "scale", "cost", "rms", "iterations", "status", "n_valid", "bic", "at_bound", "stderr"]:
        assert getattr(r, name) == cli[name], name
    assert r.covariance is not None and cli["covariance"] is not None
    np.testing.assert_array_equal(r.covariance, np.asarray(cli["covariance"]))
    assert r.starts == cli["starts"] and r.solver == cli["solver"] and r.backend == cli["backend"]
    # The covariance's diagonal is the squared standard errors of the fitted parameters.
    for i, name in enumerate(["sigma", "k", "scale"]):
        if r.stderr[name] is not None:
            assert r.covariance[i, i] == pytest.approx(r.stderr[name] ** 2, rel=1e-12)


def test_fit_points_refuses_bad_input(paper):
    d = paper
    v = paper_values(d, 0.3, 0.1)[0]
    with pytest.raises(ValueError, match=r"values: 2 finite observations with weight > 0; the model has 3 parameters"):
        w = np.zeros(len(v))
        w[:2] = 1
        tson.fit_points(d[:, 0], d[:, 1], d[:, 2], d[:, 3], v, w)
    with pytest.raises(ValueError, match=r"weights\[3\]: must be finite and ≥ 0"):
        w = np.ones(len(v))
        w[3] = -1
        tson.fit_points(d[:, 0], d[:, 1], d[:, 2], d[:, 3], v, w)
    with pytest.raises(ValueError, match=r"--sigma-min: must lie in \(0, 1.5\)"):
        tson.fit_points(d[:, 0], d[:, 1], d[:, 2], d[:, 3], v, sigma_min=2)
    with pytest.raises(ValueError, match=r"directions\[0\]: θi = 95° is outside \[0°, 90°\]"):
        tson.fit_points(95, 0, 0, 0, 1.0)
    with pytest.raises(ValueError, match=r"--backend gpu: the normalized form is fitted on the CPU"):
        tson.fit_points(d[:, 0], d[:, 1], d[:, 2], d[:, 3], v, form="normalized", backend="gpu")
    with pytest.raises(ValueError, match=r"solver: 'separable' or 'plain'"):
        tson.fit_points(d[:, 0], d[:, 1], d[:, 2], d[:, 3], v, solver="newton")


@pytest.fixture(scope="module")
def batch(paper):
    rng = np.random.default_rng(7)
    n = 600
    sigma, k, scale = rng.uniform(0.1, 0.6, n), rng.uniform(0.02, 0.4, n), rng.uniform(0.5, 1.5, n)
    values = noisy(paper_values(paper, sigma, k, scale), rng)
    return values, sigma, k


def test_fit_texels_recovers_the_truth_on_both_backends(paper, batch):
    values, sigma, k = batch
    cpu = tson.fit_texels(values, paper, backend="cpu")
    gpu = tson.fit_texels(values, paper, backend="gpu")
    for r in (cpu, gpu):
        assert (r["status"] == 0).all()
        assert np.median(np.abs(r["sigma"] - sigma)) < 0.01
        assert np.median(np.abs(r["k"] - k)) < 0.01
        assert r["covariance"].shape == (len(sigma), 3, 3)
        np.testing.assert_allclose(r["covariance"][:, 0, 0], r["sigma_stderr"] ** 2, rtol=1e-9)
    assert np.median(np.abs(cpu["sigma"] - gpu["sigma"])) < 1e-4


def test_fit_texels_reads_every_layout_and_dtype_the_same(paper, batch):
    values = batch[0][:200]
    reference = tson.fit_texels(np.asfortranarray(values, dtype=np.float32), paper)
    for variant in [
        np.ascontiguousarray(values, dtype=np.float32),
        values,  # float64, C order
        values.astype(">f4"),
        np.asfortranarray(values)[:, :],  # float64, Fortran order
        np.repeat(values.astype(np.float32), 2, axis=0)[::2],  # strided
    ]:
        got = tson.fit_texels(variant, paper)
        np.testing.assert_array_equal(got["sigma"], reference["sigma"])
        np.testing.assert_array_equal(got["k"], reference["k"])


def test_c_ordered_batches_are_reordered_across_blocks(paper, batch):
    # 600 fits: the engine reorders C-ordered input in blocks of fits, the last one partial.
    values = batch[0].astype(np.float32)
    grey = tson.fit_texels(values, paper)
    in_place = tson.fit_texels(np.asfortranarray(values), paper)
    for layer in ["sigma", "k", "scale", "status"]:
        np.testing.assert_array_equal(grey[layer], in_place[layer])
    colour = np.stack([values, 0.5 * values, 0.25 * values], axis=2)
    rgb = tson.fit_texels(colour, paper)
    rgb_in_place = tson.fit_texels(np.asfortranarray(colour), paper)
    np.testing.assert_array_equal(rgb["sigma"], rgb_in_place["sigma"])
    np.testing.assert_array_equal(rgb["albedo"], rgb_in_place["albedo"])
    # With weights a C-ordered batch is reordered by the engine, block by block.
    for v in [values, colour]:
        w = np.linspace(0.5, 1.5, v.size, dtype=np.float32).reshape(v.shape)
        c_ordered = tson.fit_texels(v, paper, weights=w)
        f_ordered = tson.fit_texels(np.asfortranarray(v), paper, weights=np.asfortranarray(w))
        np.testing.assert_array_equal(c_ordered["sigma"], f_ordered["sigma"])


@pytest.mark.parametrize("backend", ["cpu", "gpu"])
def test_non_finite_values_are_masked_and_weights_apply(paper, batch, backend):
    values = batch[0][:100].copy()
    masked = values.copy()
    masked[::3, 10] = np.inf
    masked[1::3, 20] = np.nan
    weights = np.isfinite(masked).astype(np.float32)
    a = tson.fit_texels(masked, paper, backend=backend)
    b = tson.fit_texels(np.where(np.isfinite(masked), masked, 0.0), paper, weights=weights, backend=backend)
    assert (a["n_valid"][::3] == 68).all() and (a["n_valid"][2::3] == 69).all()
    np.testing.assert_array_equal(a["n_valid"], b["n_valid"])
    np.testing.assert_allclose(a["sigma"], b["sigma"], atol=1e-4)


def test_colour_fits_share_sigma(paper):
    rng = np.random.default_rng(11)
    n = 120
    sigma, specular = rng.uniform(0.1, 0.6, n), rng.uniform(0.05, 0.3, n)
    albedo = rng.uniform(0.2, 0.9, (n, 3))
    values = np.stack(
        [paper_values(paper, sigma, specular / (specular + albedo[:, c]), specular + albedo[:, c]) for c in range(3)],
        axis=2,
    )
    for backend in ["cpu", "gpu"]:
        r = tson.fit_texels(values, paper, backend=backend)
        assert r["albedo"].shape == (n, 3) and (r["status"] == 0).all()
        np.testing.assert_allclose(r["sigma"], sigma, rtol=1e-3)
        np.testing.assert_allclose(r["albedo"], albedo, rtol=1e-3)


def test_fit_texels_refuses_bad_shapes(paper):
    with pytest.raises(ValueError, match=r"values: 5 observations per texel for 69 directions"):
        tson.fit_texels(np.ones((3, 5)), paper)
    with pytest.raises(ValueError, match=r"must have shape \(n_texels, n_obs\)"):
        tson.fit_texels(np.ones((3, 69, 2)), paper)
    with pytest.raises(ValueError, match=r"weights\[0, 4\]: must be finite and ≥ 0, got nan"):
        w = np.ones((2, 69))
        w[0, 4] = np.nan
        tson.fit_texels(np.ones((2, 69)), paper, weights=w)
    with pytest.raises(ValueError, match=r"model: one of tson, on, lambert, auto"):
        tson.fit_texels(np.ones((2, 69)), paper, model="ggx")


def test_the_gil_is_released_during_a_fit(paper):
    values = np.tile(paper_values(paper, 0.3, 0.1), (60_000, 1)).astype(np.float32)
    ticks = []
    done = threading.Event()

    def count():
        while not done.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    tson.fit_texels(values[:10], paper)  # compiles the kernel
    thread = threading.Thread(target=count)
    started = time.perf_counter()
    thread.start()
    tson.fit_texels(values, paper)
    ended = time.perf_counter()
    done.set()
    thread.join()
    during = [t for t in ticks if started < t < ended]
    # A thread kept from running would tick at most once or twice.
    assert len(during) >= 10, f"{len(during)} ticks of the other thread during {ended - started:.2f} s"


def _fit_in_worker(args):
    values, directions, backend = args
    return tson.fit_texels(values, directions, backend=backend)["sigma"]


@pytest.mark.parametrize("method", ["spawn", "forkserver"])
def test_worker_processes_fit_on_the_gpu(paper, batch, method):
    values = batch[0][:50]
    expected = tson.fit_texels(values, paper)["sigma"]
    ctx = multiprocessing.get_context(method)
    with ctx.Pool(2) as pool:
        results = pool.map(_fit_in_worker, [(values, paper, "gpu"), (values, paper, "cpu")])
    np.testing.assert_array_equal(results[0], expected)
    assert np.max(np.abs(results[1] - expected)) < 1e-3


def test_a_forked_process_is_told_to_use_spawn(paper):
    code = (
        "import os, sys, numpy as np, tson\n"
        "d = tson.plan.paper().directions()\n"
        "tson.fit_texels(np.ones((1, 69)), d)\n"
        "pid = os.fork()\n"
        "if pid == 0:\n"
        "    try:\n"
        "        tson.fit_texels(np.ones((1, 69)), d)\n"
        "        os._exit(1)\n"
        "    except RuntimeError as e:\n"
        "        os._exit(0 if 'spawn' in str(e) else 2)\n"
        "_, status = os.waitpid(pid, 0)\n"
        "sys.exit(os.waitstatus_to_exitcode(status))\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr


def test_without_an_adapter_the_gpu_is_a_clear_runtime_error_and_the_cpu_works(tmp_path):
    code = (
        "import numpy as np, tson\n"
        "d = tson.plan.paper().directions()\n"
        "print(tson.fit_texels(np.ones((1, 69)), d, backend='cpu')['status'][0])\n"
        "try:\n"
        "    tson.fit_texels(np.ones((1, 69)), d, backend='gpu')\n"
        "except RuntimeError as e:\n"
        "    print('RuntimeError:', e)\n"
    )
    env = dict(os.environ, VK_ICD_FILENAMES=str(tmp_path / "none.json"), VK_DRIVER_FILES=str(tmp_path / "none.json"))
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    assert lines[0] == "0"
    assert lines[1].startswith("RuntimeError:") and "backend='cpu'" in lines[1], p.stdout
