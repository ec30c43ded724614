"""tson.distributed on a real Dask LocalCluster of worker processes: many sets equal their
single-machine fits, one set in bands equals ``tson fit`` of the whole, a worker killed mid-task
loses nothing, a bad set is reported and the others fitted, and a rerun skips what is done."""

import json
import os
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import distributed
import tson
import tson.distributed as td

from conftest import run_cli, TSON


def _cluster(gpu: bool):
    return distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
        resources={"GPU": 1} if gpu else None,
    )


@pytest.fixture(scope="module")
def cpu_client():
    with _cluster(False) as cluster, distributed.Client(cluster) as client:
        yield client


@pytest.fixture(scope="module")
def gpu_client():
    with _cluster(True) as cluster, distributed.Client(cluster) as client:
        yield client


@pytest.fixture(scope="module")
def six_sets(tmp_path_factory):
    root = tmp_path_factory.mktemp("many")
    presets = ["brick", "painted-brick", "smooth-tile", "rough-tile", "mixed", "mixed"]
    sets = []
    for i, preset in enumerate(presets):
        out = root / f"s{i}-{preset}"
        run_cli("simulate", "--preset", preset, "--size", "12", "--seed", i + 1, "--out", out)
        sets.append(out)
    return sets


def _layers(path):
    m = tson.Maps.open(path)
    return {name: m[name] for name in m.layers}


def _assert_maps_equal(a, b, tolerance=0.0):
    la, lb = _layers(a), _layers(b)
    assert sorted(la) == sorted(lb)
    for name in la:
        if tolerance == 0.0:
            assert np.array_equal(la[name], lb[name], equal_nan=True), f"{name} differs: {a} vs {b}"
        else:
            np.testing.assert_allclose(la[name], lb[name], rtol=0, atol=tolerance, err_msg=name)


def _no_partials(folder: Path):
    return [p for p in folder.rglob("*") if ".partial-" in p.name]


def test_many_sets_on_cpu_workers_equal_their_single_machine_fits_and_a_rerun_skips_them(cpu_client, six_sets, tmp_path):
    out = tmp_path / "maps"
    report = td.fit_many(six_sets, out, cpu_client)
    assert [s["status"] for s in report.sets] == ["fitted"] * 6, report.table()
    assert {s["pid"] for s in report.sets} != {os.getpid()}, "the fits ran in the workers"
    for s in six_sets:
        single = tmp_path / f"single-{s.name}"
        run_cli("fit", s, "--backend", "cpu", "--out", single)
        _assert_maps_equal(out / s.name / "maps.exr", single / "maps.exr")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["format"] == td.SUMMARY_FORMAT and len(summary["sets"]) == 6
    row = summary["sets"][0]
    assert row["texels"] == 144 and sum(row["status_counts"].values()) == 144 and row["texels_per_s"] > 0
    assert row["backend"].startswith("cpu"), "no GPU workers: the CPU backend"
    assert "144" in report.table() and "6 fitted" in report.table()
    # The digest a rerun compares is the one the maps record (one rule, the engine's).
    provenance = json.loads((out / six_sets[0].name / "summary.json").read_text())["provenance"]
    assert row["digest"] == provenance["captures_sha256"] and summary["digest_rule"] == provenance["captures_digest_rule"]

    again = td.fit_many(six_sets, out, cpu_client)
    assert [s["status"] for s in again.sets] == ["skipped"] * 6
    # A changed input is fitted again; the others are not.
    manifest = six_sets[2] / "captures.json"
    text = manifest.read_text()
    try:
        manifest.write_text(text + "\n")
        third = td.fit_many(six_sets, out, cpu_client)
        assert [s["status"] for s in third.sets] == ["skipped", "skipped", "fitted", "skipped", "skipped", "skipped"]
    finally:
        manifest.write_text(text)
    assert not _no_partials(out)


def test_a_bad_set_is_reported_by_name_and_the_others_are_fitted(cpu_client, six_sets, tmp_path):
    bad = tmp_path / "broken"
    bad.mkdir()
    (bad / "captures.json").write_text('{"sample": {"name": "x"}, "images": [}')
    missing = tmp_path / "nowhere"
    report = td.fit_many([six_sets[0], bad, missing, six_sets[1]], tmp_path / "maps", cpu_client)
    by = {s["name"]: s for s in report.sets}
    assert by[six_sets[0].name]["status"] == by[six_sets[1].name]["status"] == "fitted"
    assert by["broken"]["status"] == "failed" and "captures.json" in by["broken"]["error"], by["broken"]
    assert by["nowhere"]["status"] == "failed" and "nowhere" in by["nowhere"]["error"], by["nowhere"]
    assert not (tmp_path / "maps" / "broken").exists()
    assert "2 failed" in report.table()


def test_bad_arguments_are_refused_before_any_work(cpu_client, six_sets, tmp_path):
    with pytest.raises(ValueError, match="same name"):
        td.fit_many([six_sets[0], six_sets[0]], tmp_path / "o", cpu_client)
    with pytest.raises(ValueError, match="overlaps the input"):
        td.fit_many([six_sets[0]], six_sets[0] / "maps", cpu_client)
    with pytest.raises(ValueError, match="no capture sets"):
        td.fit_many([], tmp_path / "o", cpu_client)
    with pytest.raises(ValueError, match="band_rows"):
        td.fit_large(six_sets[0], tmp_path / "l", cpu_client, band_rows=0)
    (tmp_path / "o2").mkdir()
    (tmp_path / "o2" / "summary.json").write_text('{"format": "tson-maps/1"}')
    with pytest.raises(ValueError, match="not a tson fit-many summary"):
        td.fit_many([six_sets[0]], tmp_path / "o2", cpu_client)


def test_a_large_set_in_bands_equals_tson_fit_of_the_whole(cpu_client, tmp_path):
    captures = tmp_path / "large"
    run_cli("simulate", "--preset", "mixed", "--size", "256", "--out", captures)
    whole = tmp_path / "whole"
    run_cli("fit", captures, "--backend", "cpu", "--out", whole)
    out = tmp_path / "banded"
    summary = td.fit_large(captures, out, cpu_client, band_rows=60)
    assert summary["bands"] == 5 and [b["rows"]["start"] for b in summary["band_tasks"]] == [0, 60, 120, 180, 240]
    _assert_maps_equal(whole / "maps.exr", out / "maps.exr")
    written = json.loads((out / "summary.json").read_text())
    assert written["stats"] == json.loads((whole / "summary.json").read_text())["stats"]
    assert not (tmp_path / "banded.bands").exists(), "the bands' files are removed once assembled"
    # Converted once to OpenEXR, each band decodes only its rows: the same maps.
    converted = tson.CaptureSet.open(captures).convert(tmp_path / "large-exr")
    from_exr = td.fit_large(converted.path, tmp_path / "banded-exr", cpu_client, band_rows=60)
    _assert_maps_equal(whole / "maps.exr", tmp_path / "banded-exr" / "maps.exr")
    assert from_exr["stats"] == written["stats"]
    assert not _no_partials(tmp_path)


def test_gpu_workers_fit_on_their_own_device_within_1e_6_of_single_machine_fits(gpu_client, six_sets, tmp_path):
    gpu_client.register_plugin(td.TsonWorker(adapter=0))
    devices = gpu_client.run(lambda: td._HERE.get("device"))
    assert all(d and d.startswith("gpu") for d in devices.values()), devices
    out = tmp_path / "maps"
    report = td.fit_many(six_sets[:3], out, gpu_client)
    assert [s["status"] for s in report.sets] == ["fitted"] * 3, report.table()
    for s in six_sets[:3]:
        assert report.sets[six_sets.index(s)]["backend"].startswith("gpu")
        single = tmp_path / f"single-{s.name}"
        run_cli("fit", s, "--out", single)
        _assert_maps_equal(out / s.name / "maps.exr", single / "maps.exr", tolerance=1e-6)
    banded = tmp_path / "banded"
    summary = td.fit_large(six_sets[4], banded, gpu_client, band_rows=5)
    assert summary["bands"] == 3 and summary["backend"].startswith("gpu")
    run_cli("fit", six_sets[4], "--out", tmp_path / "single-mixed")
    _assert_maps_equal(banded / "maps.exr", tmp_path / "single-mixed" / "maps.exr", tolerance=1e-6)


def test_an_adapter_that_does_not_exist_is_named_when_the_worker_starts(tmp_path):
    p = run_cli("fit", "nowhere", check=False)
    assert p.returncode == 2
    env = dict(os.environ, TSON_ADAPTER="no-such-adapter")
    import subprocess

    sim = tmp_path / "s"
    run_cli("simulate", "--preset", "brick", "--size", "8", "--out", sim)
    p = subprocess.run([TSON, "fit", str(sim), "--out", str(tmp_path / "m")], capture_output=True, text=True, env=env)
    assert p.returncode == 2 and "TSON_ADAPTER" in p.stderr and "no-such-adapter" in p.stderr, p.stderr
    assert not (tmp_path / "m").exists()


def test_a_worker_killed_mid_task_loses_nothing_and_the_maps_are_complete(six_sets, tmp_path):
    sets = []
    for i in range(4):
        s = tmp_path / f"k{i}"
        run_cli("simulate", "--preset", "mixed", "--size", "64", "--seed", i + 1, "--out", s)
        sets.append(s)
    out = tmp_path / "maps"
    with _cluster(False) as cluster, distributed.Client(cluster) as client:
        pids = client.run(os.getpid)
        killed = {}

        def kill_one_while_it_fits():
            deadline = time.time() + 60
            while time.time() < deadline and not killed:
                for worker, tasks in client.processing().items():
                    if any(str(t).startswith("tson-fit-") for t in tasks) and worker in pids:
                        os.kill(pids[worker], signal.SIGKILL)
                        killed[worker] = list(tasks)
                        return
                time.sleep(0.005)

        killer = threading.Thread(target=kill_one_while_it_fits)
        killer.start()
        report = td.fit_many(sets, out, client, backend="cpu")
        killer.join()
    assert killed, "a worker was killed while it held a fit"
    assert [s["status"] for s in report.sets] == ["fitted"] * 4, report.table()
    assert not _no_partials(out), _no_partials(out)
    for s in sets:
        single = tmp_path / f"single-{s.name}"
        run_cli("fit", s, "--backend", "cpu", "--out", single)
        _assert_maps_equal(out / s.name / "maps.exr", single / "maps.exr")


def test_tson_fit_many_runs_a_local_cluster_and_prints_the_table(six_sets, tmp_path, monkeypatch):
    monkeypatch.setenv("TSON_PYTHON", sys.executable)
    out = tmp_path / "cli"
    p = run_cli("fit-many", *six_sets[:2], "--out", out, "--local", "2", "--backend", "cpu")
    assert "2 fitted" in p.stdout and six_sets[0].name in p.stdout, p.stdout
    assert (out / six_sets[1].name / "maps.exr").is_file()
    p = run_cli("fit-many", six_sets[0], "--out", out, check=False)
    assert p.returncode == 2 and "--scheduler" in p.stderr, p.stderr
    p = run_cli("fit-many", six_sets[0], tmp_path / "nowhere", "--out", out, "--local", "1", "--backend", "cpu",
                check=False)
    assert p.returncode == 2 and "nowhere" in p.stdout and "1 failed" in p.stdout, p.stdout
    monkeypatch.setenv("TSON_PYTHON", str(tmp_path / "no-python"))
    p = run_cli("fit-many", six_sets[0], "--out", out, "--local", "1", check=False)
    assert p.returncode == 2 and "TSON_PYTHON" in p.stderr and "pip install" in p.stderr, p.stderr


def test_a_real_scheduler_and_gpu_workers_started_as_docs_scale_out_says(six_sets, tmp_path, monkeypatch):
    """`dask scheduler` and `dask worker --resources GPU=1` processes, each worker told its adapter
    by TSON_ADAPTER, and `tson fit-many --scheduler`: what docs/scale-out.md tells a lab to run."""
    import subprocess

    dask = str(Path(sys.executable).with_name("dask"))
    file = tmp_path / "scheduler.json"
    env = dict(os.environ, TSON_ADAPTER="0")
    procs = [subprocess.Popen([dask, "scheduler", "--port", "0", "--dashboard-address", ":0", "--scheduler-file",
                               str(file)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.time() + 60
        while not file.exists() and time.time() < deadline:
            time.sleep(0.1)
        address = json.loads(file.read_text())["address"]
        for _ in range(2):
            procs.append(subprocess.Popen([dask, "worker", address, "--nthreads", "1", "--resources", "GPU=1"],
                                          env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        with distributed.Client(address) as client:
            client.wait_for_workers(2, timeout=60)
        monkeypatch.setenv("TSON_PYTHON", sys.executable)
        out = tmp_path / "maps"
        p = run_cli("fit-many", *six_sets[:2], "--out", out, "--scheduler", address)
        assert "2 fitted" in p.stdout, p.stdout
        rows = json.loads((out / "summary.json").read_text())["sets"]
        assert all(r["backend"].startswith("gpu") and r["pid"] != os.getpid() for r in rows), rows
    finally:
        for p in procs[::-1]:
            p.terminate()
        for p in procs:
            p.wait(timeout=30)


def test_the_slurm_example_of_docs_scale_out_builds_the_job_it_describes():
    """The dask-jobqueue example runs as written (up to submitting jobs, which needs Slurm) and
    asks for what the text says: one GPU per job, one worker with GPU=1; the usage block parses."""
    import ast
    import re

    from conftest import ROOT

    text = (ROOT / "docs" / "scale-out.md").read_text()
    after = text.split("<!-- tested: slurm cluster", 1)[1]
    blocks = re.findall(r"```python\n(.*?)```", after, flags=re.S)
    namespace = {}
    exec(compile(blocks[0], "docs/scale-out.md", "exec"), namespace)
    cluster = namespace["cluster"]
    try:
        script = cluster.job_script()
    finally:
        cluster.close()
    assert "#SBATCH --gres=gpu:1" in script and "--resources GPU=1" in script, script
    assert "source ~/tson/.venv/bin/activate" in script and "#SBATCH -p gpu" in script
    ast.parse(blocks[1])
