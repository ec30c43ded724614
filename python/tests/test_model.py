"""tson.eval and tson.grid against the command line on the same inputs, broadcasting, dtypes and
bad arguments."""

import io

import numpy as np
import pytest

import tson
from conftest import run_cli


def cli_eval(tmp_path, rows, *flags, backend="cpu"):
    path = tmp_path / "rows.csv"
    path.write_text("theta_i,phi_i,theta_r,phi_r\n" + "".join(",".join(repr(float(x)) for x in r) + "\n" for r in rows))
    out = run_cli("eval", *flags, "--backend", backend, path).stdout
    return np.loadtxt(io.StringIO(out), delimiter=",", skiprows=1)[:, -1]


@pytest.mark.parametrize("backend", ["cpu", "gpu"])
@pytest.mark.parametrize(
    "model,flags,kwargs",
    [
        ("tson", ["--sigma", "0.3", "--k", "0.2"], dict(sigma=0.3, k=0.2)),
        ("on", ["--model", "on", "--sigma", "0.5", "--brdf"], dict(model="on", sigma=0.5, brdf=True)),
        ("ts", ["--model", "ts", "--sigma", "0.2", "--normalized"], dict(model="ts", sigma=0.2, normalized=True)),
        ("lambert", ["--model", "lambert"], dict(model="lambert")),
    ],
)
def test_eval_is_the_command_lines(tmp_path, paper, backend, model, flags, kwargs):
    rows = paper[:20]
    expected = cli_eval(tmp_path, rows, *flags, backend=backend)
    got = tson.eval(rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3], backend=backend, **kwargs)
    # The command line prints the same f64 (CPU) or f32 (GPU) values in their shortest exact form.
    if backend == "cpu":
        np.testing.assert_array_equal(got, expected)
    else:
        np.testing.assert_array_equal(got.astype(np.float32), expected.astype(np.float32))


def test_arguments_broadcast_like_ufuncs():
    theta_r = np.linspace(0, 80, 7)
    sigma = np.array([[0.1], [0.3], [0.6]])
    v = tson.eval(30, 0, theta_r, 180, sigma=sigma, k=0.1, backend="cpu")
    assert v.shape == (3, 7)
    for i, s in enumerate(sigma[:, 0]):
        np.testing.assert_array_equal(v[i], tson.eval(30, 0, theta_r, 180, sigma=s, k=0.1, backend="cpu"))
    scalar = tson.eval(30, 0, 20, 180, sigma=0.3, k=0.1, backend="cpu")
    assert np.ndim(scalar) == 0
    assert scalar == tson.eval(30, 0, [20.0], 180, sigma=[0.3], k=0.1, backend="cpu")[0]
    with pytest.raises(ValueError, match="broadcast"):
        tson.eval([0, 10, 20], 0, [0, 10], 0, sigma=0.3, k=0.1, backend="cpu")


def test_any_dtype_and_layout_gives_the_same_values():
    rng = np.random.default_rng(3)
    theta = rng.uniform(0, 85, (6, 5))
    reference = tson.eval(theta, 10.0, theta, 200.0, sigma=0.4, k=0.3, backend="cpu")
    strided = np.zeros((6, 10))
    strided[:, ::2] = theta
    for same in [np.asfortranarray(theta), theta.astype(">f8"), strided[:, ::2], theta.tolist()]:
        np.testing.assert_array_equal(tson.eval(same, 10.0, same, 200.0, sigma=0.4, k=0.3, backend="cpu"), reference)
    single = theta.astype(np.float32)
    np.testing.assert_allclose(tson.eval(single, 10.0, single, 200.0, sigma=0.4, k=0.3, backend="cpu"), reference, rtol=1e-5)
    assert tson.eval([10, 20], 0, 0, 0, sigma=[0.2, 0.3], model="on", backend="cpu").dtype == np.float64


@pytest.mark.parametrize(
    "kwargs,message",
    [
        (dict(theta_i=95.0), r"theta_i: 95"),
        (dict(phi_r=[0, 400.0]), r"phi_r\[1\]: 400"),
        (dict(sigma=-0.1), r"sigma: must be a finite number > 0"),
        (dict(k=1.5), r"k: must lie in \[0, 1\]"),
        (dict(model="phong"), r"model: one of tson, ts, on, lambert"),
        (dict(backend="tpu"), r"backend: 'gpu' or 'cpu'"),
        (dict(theta_i=90.0, brdf=True), r"theta_i: the BRDF is undefined at θi = 90°"),
        (dict(sigma=None), r"sigma: required"),
    ],
)
def test_bad_arguments_raise_value_error_naming_them(kwargs, message):
    args = dict(theta_i=30.0, phi_i=0.0, theta_r=20.0, phi_r=180.0, sigma=0.3, k=0.1, backend="cpu")
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        tson.eval(**args)


@pytest.mark.parametrize("backend", ["cpu", "gpu"])
def test_grid_is_the_command_lines(tmp_path, backend):
    npy = tmp_path / "grid.npy"
    run_cli(
        "grid", "--sigma", "0.25", "--k", "0.4", "--theta-i", "0:80:5", "--phi-i", "0:0:1",
        "--theta-r", "0:85:6", "--phi-r", "0:180:4", "--backend", backend, "--out", npy,
    )
    values, axes = tson.grid((0, 80, 5), 0, (0, 85, 6), np.linspace(0, 180, 4), sigma=0.25, k=0.4, backend=backend)
    assert values.shape == (5, 1, 6, 4) and values.dtype == np.float32
    np.testing.assert_array_equal(values, np.load(npy))
    np.testing.assert_allclose(axes[2], np.linspace(0, 85, 6))
    with pytest.raises(ValueError, match="equally spaced"):
        tson.grid([0, 10, 30], 0, 0, 0, sigma=0.3, k=0.1)
    with pytest.raises(ValueError, match=r"--theta-r: θ must lie in \[0°, 90°\]"):
        tson.grid(0, 0, (0, 100, 3), 0, sigma=0.3, k=0.1, backend=backend)
