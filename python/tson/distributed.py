"""Fitting many capture sets, and sets larger than one machine, on a Dask cluster.

The units of work are coarse and file-backed: a task is given paths and writes its maps beside
them, so what crosses the network is paths and small JSON, never pixels. Every machine that runs
a worker must see the capture sets and the output folder at the same paths (a shared or network
file system).

- :func:`fit_many` fits every set of a list, one task per set, each writing ``OUT/<name>/``
  whole or not at all, and ``OUT/summary.json`` with a row per set.
- :func:`fit_large` splits one set into bands of texel rows, one task per band, and assembles the
  bands into the one ``maps.exr`` a single-machine fit of the set writes.
- :class:`TsonWorker`, a worker plugin, opens one GPU device per worker process (the adapter
  chosen by ``TSON_ADAPTER``: an index or a part of its name), so that a node with several GPUs
  runs one worker per GPU, each started with ``--resources GPU=1``. Tasks ask for
  ``resources={"GPU": 1}`` when GPU workers are present; on a cluster without them they fit on
  the workers' CPUs.

Faults: a worker that dies mid-task (killed, out of memory) leaves only a ``.partial-PID`` name,
which the retry removes, and Dask runs the task again elsewhere; a set that fails with an input
error is reported with its name and message and the others go on; a rerun skips every set whose
maps are complete and whose inputs have the digest recorded for them.

Also a command line: ``python -m tson.distributed DIRS... --out OUT --scheduler ADDRESS``
(or ``--local N``), which ``tson fit-many`` runs. See docs/scale-out.md.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Union

from . import _tson

PathLike = Union[str, "os.PathLike[str]"]

#: The worker resource that marks a GPU (``dask worker --resources GPU=1``).
GPU = "GPU"
#: The format of ``OUT/summary.json``.
SUMMARY_FORMAT = "tson-fit-many/1"
#: How a set's inputs are digested, as the summary records it: the engine's rule, the one that
#: maps record as their provenance.
DIGEST_RULE = _tson.DIGEST_RULE

try:
    from distributed import WorkerPlugin as _WorkerPlugin
except ImportError:  # the module imports without Dask; its functions say how to install it
    _WorkerPlugin = object


def _distributed():
    try:
        import distributed
    except ImportError:
        raise ImportError(
            "tson.distributed needs Dask distributed: pip install 'dask[distributed]' "
            "(or pip install './python[distributed]' from tson's repository)"
        ) from None
    return distributed


# ---- the worker side ---------------------------------------------------------------------------

_HERE: Dict[str, str] = {}


class TsonWorker(_WorkerPlugin):
    """Opens tson's GPU device once per worker process, on the adapter ``adapter`` names (an
    index or a part of its name; default: ``TSON_ADAPTER`` as the worker was started, else the
    first GPU). A worker without a ``GPU`` resource fits on its CPU and opens no device.

    Register it with ``client.register_plugin(TsonWorker())``; :func:`fit_many` and
    :func:`fit_large` register it themselves where it is missing. Worker processes must be
    started by ``spawn`` or ``forkserver`` (Dask's default), since a GPU device does not survive
    ``fork``.
    """

    name = "tson"

    def __init__(self, adapter: Optional[Union[int, str]] = None):
        self.adapter = adapter

    def setup(self, worker) -> None:
        if self.adapter is not None:
            os.environ["TSON_ADAPTER"] = str(self.adapter)
        gpus = worker.state.total_resources.get(GPU, 0)
        _HERE["backend"] = "gpu" if gpus > 0 else "cpu"
        # Opened now, so that a worker whose device cannot open says so when it starts.
        _HERE["device"] = _tson.describe_backend(_HERE["backend"])


def _backend_here(asked: Optional[str]) -> str:
    """The backend a task runs on: the one asked for, else the worker plugin's choice."""
    if asked is not None:
        return asked
    if "backend" not in _HERE:
        from distributed import get_worker

        _HERE["backend"] = "gpu" if get_worker().state.total_resources.get(GPU, 0) > 0 else "cpu"
    return _HERE["backend"]


def inputs_digest(captures: PathLike) -> str:
    """The digest of a capture set's inputs (:data:`DIGEST_RULE`): equal digests, equal inputs.
    It is the ``captures_sha256`` that the set's maps record in their provenance."""
    return _tson.capture_set_digest(os.fspath(captures))


def _fit_set_task(
    captures: str, out: str, rgb: bool, model: str, backend: Optional[str], band_mib: int, done_digest: Optional[str]
) -> Dict[str, Any]:
    """One set fitted into ``out`` on this worker (or skipped when its maps are complete and its
    inputs digest to `done_digest`). Input errors are the result, not an exception: the others go
    on, and a retry would fail alike."""
    started = time.perf_counter()
    row: Dict[str, Any] = {"captures": captures, "maps": out, "host": socket.gethostname(), "pid": os.getpid()}
    try:
        row["digest"] = inputs_digest(captures)
        if done_digest == row["digest"] and (Path(out) / "summary.json").is_file():
            summary = json.loads((Path(out) / "summary.json").read_text())
            return {**row, **_summary_row(summary), "status": "skipped", "seconds": time.perf_counter() - started}
        here = _backend_here(backend)
        _, _, _, text = _tson.fit_capture_set(captures, rgb, model, here, out, False, band_mib)
    except (ValueError, OSError) as e:
        return {**row, "status": "failed", "error": str(e), "seconds": time.perf_counter() - started}
    return {**row, **_summary_row(json.loads(text)), "status": "fitted", "seconds": time.perf_counter() - started}


def _summary_row(summary: Dict[str, Any]) -> Dict[str, Any]:
    stats = summary["stats"]
    t = summary["timings_s"]
    return {
        "texels": stats["texels"],
        "texels_per_s": summary["throughput"]["texels_per_s_end_to_end"],
        "fit_s": t["fit"],
        "load_s": t["load"],
        "status_counts": stats["status"],
        "backend": summary["backend"],
    }


def _fit_band_task(
    captures: str, first: int, end: int, file: str, rgb: bool, model: str, backend: Optional[str], band_mib: int
) -> Dict[str, Any]:
    started = time.perf_counter()
    fit = json.loads(_tson.fit_rows(captures, first, end, file, rgb, model, _backend_here(backend), band_mib))
    fit["seconds"] = time.perf_counter() - started
    fit["host"] = socket.gethostname()
    return fit


#: What a band task adds to the engine's band fit (`_fit_band_task`).
_BAND_TASK_KEYS = ("seconds", "host")


def _assemble_task(captures: str, bands: List[Dict[str, Any]], out: str, rgb: bool, model: str, force: bool,
                   bands_dir: str) -> Dict[str, Any]:
    # The engine's band fits, less what the band tasks added beside them.
    fits = [{k: v for k, v in b.items() if k not in _BAND_TASK_KEYS} for b in bands]
    try:
        return json.loads(_tson.assemble_rows(captures, json.dumps(fits), out, rgb, model, force))
    finally:
        # Assembled, or refused for good (an input error judged on the whole set): no retry needs them.
        shutil.rmtree(bands_dir, ignore_errors=True)


# ---- the client side ---------------------------------------------------------------------------


def _gpu_workers(client) -> int:
    workers = client.scheduler_info(n_workers=-1)["workers"].values()
    return sum(1 for w in workers if w.get("resources", {}).get(GPU, 0) > 0)


def _ensure_plugin(client) -> None:
    if "tson" not in client.run_on_scheduler(lambda dask_scheduler: list(dask_scheduler.worker_plugins)):
        client.register_plugin(TsonWorker())


def _task_options(client, backend: Optional[str]) -> Dict[str, Any]:
    """Tasks ask for a GPU where GPU workers are present and the CPU backend was not asked for."""
    if backend != "cpu" and _gpu_workers(client) > 0:
        return {"resources": {GPU: 1}}
    return {}


def _check_out(out: Path, inputs: Sequence[Path], what: str) -> None:
    target = out.resolve()
    for d in inputs:
        d = d.resolve()
        if target == d or d in target.parents or target in d.parents:
            raise ValueError(f"{what}: {out} overlaps the input {d}; an output never replaces or writes into an input")


@dataclass
class FitManyReport:
    """What :func:`fit_many` did: a row per set (``name``, ``status`` fitted|skipped|failed,
    ``error``, ``texels``, ``texels_per_s``, ``status_counts``, ``seconds``, ``digest``, …),
    also written as ``OUT/summary.json``."""

    out: Path
    sets: List[Dict[str, Any]] = field(default_factory=list)
    seconds: float = 0.0

    def failed(self) -> List[Dict[str, Any]]:
        return [s for s in self.sets if s["status"] == "failed"]

    def table(self) -> str:
        """The per-set table ``tson fit-many`` prints."""
        header = f"{'set':<24} {'status':<8} {'texels':>9} {'texels/s':>10} {'s':>7}  fit statuses / error"
        lines = [header, "-" * len(header)]
        for s in self.sets:
            detail = s.get("error") or ", ".join(f"{k} {v}" for k, v in sorted(s.get("status_counts", {}).items()))
            lines.append(
                f"{s['name']:<24} {s['status']:<8} {s.get('texels', 0):>9} {s.get('texels_per_s', 0):>10.0f} "
                f"{s.get('seconds', 0):>7.2f}  {detail}"
            )
        done = [s for s in self.sets if s["status"] != "failed"]
        lines.append(
            f"{len(self.sets)} sets: {sum(s['status'] == 'fitted' for s in self.sets)} fitted, "
            f"{sum(s['status'] == 'skipped' for s in self.sets)} skipped, {len(self.failed())} failed; "
            f"{sum(s.get('texels', 0) for s in done)} texels in {self.seconds:.2f} s"
        )
        return "\n".join(lines)


def _write_summary(report: FitManyReport) -> None:
    order = {s["name"]: s for s in report.sets}
    text = json.dumps(
        {"format": SUMMARY_FORMAT, "digest_rule": DIGEST_RULE, "seconds": report.seconds,
         "sets": [order[n] for n in sorted(order)]},
        indent=2,
    ) + "\n"
    path = report.out / "summary.json"
    partial = path.with_name(f"summary.json.partial-{os.getpid()}")
    with open(partial, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(partial, path)


def _read_summary(out: Path) -> Dict[str, Dict[str, Any]]:
    path = out / "summary.json"
    if not path.is_file():
        return {}
    try:
        d = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not JSON ({e}); move it away to start afresh") from None
    if d.get("format") != SUMMARY_FORMAT:
        raise ValueError(f"{path}: not a tson fit-many summary (format {d.get('format')!r})")
    return {s["name"]: s for s in d["sets"]}


def fit_many(
    capture_dirs: Sequence[PathLike],
    out_dir: PathLike,
    client,
    rgb: bool = False,
    model: str = "tson",
    backend: Optional[str] = None,
    band_mib: int = 512,
    progress: bool = False,
) -> FitManyReport:
    """Fits every capture set of `capture_dirs` on the cluster of `client`, one task per set, each
    writing its maps folder ``out_dir/<name>/`` (the name is the set's folder name) as ``tson
    fit`` does; returns the report, also written to ``out_dir/summary.json`` as each set ends.

    `backend` None runs on the GPU where the cluster has GPU workers (``resources={"GPU": 1}``)
    and on the CPU elsewhere; "cpu" or "gpu" forces one. A set that fails with an input error is
    reported with its message (``status`` "failed") and does not stop the others; a rerun skips
    every set whose maps are complete and whose inputs still have the recorded digest.
    `progress` shows Dask's progress bar.
    """
    distributed = _distributed()
    started = time.perf_counter()
    dirs = [Path(os.fspath(d)) for d in capture_dirs]
    if not dirs:
        raise ValueError("capture_dirs: no capture sets given")
    names: Dict[str, Path] = {}
    for d in dirs:
        name = d.resolve().name
        if name in names:
            raise ValueError(f"capture_dirs: {names[name]} and {d} have the same name {name!r}: "
                             "their maps would share out_dir/{name}; rename one")
        names[name] = d
    out = Path(os.fspath(out_dir))
    _check_out(out, dirs, "out_dir")
    if out.exists() and not out.is_dir():
        raise ValueError(f"out_dir: {out} exists and is not a folder")
    previous = _read_summary(out) if out.is_dir() else {}
    out.mkdir(parents=True, exist_ok=True)
    _ensure_plugin(client)
    options = _task_options(client, backend)
    futures = {}
    for name, d in names.items():
        done = previous.get(name, {})
        digest = done.get("digest") if done.get("status") in ("fitted", "skipped") else None
        fut = client.submit(_fit_set_task, str(d.resolve()), str(out.resolve() / name), rgb, model, backend,
                            int(band_mib), digest, key=f"tson-fit-{name}-{os.urandom(4).hex()}", pure=False, **options)
        futures[fut] = name
    if progress:
        distributed.progress(list(futures))
    report = FitManyReport(out=out)
    for fut in distributed.as_completed(list(futures)):
        name = futures[fut]
        try:
            row = fut.result()
        except Exception as e:  # the task's worker died more often than Dask allows, or the GPU failed
            row = {"captures": str(names[name]), "status": "failed", "error": f"{type(e).__name__}: {e}"}
        report.sets.append({"name": name, **row})
        report.seconds = time.perf_counter() - started
        _write_summary(report)
    report.sets.sort(key=lambda s: s["name"])
    return report


def fit_large(
    capture_dir: PathLike,
    out: PathLike,
    client,
    band_rows: int = 256,
    rgb: bool = False,
    model: str = "tson",
    backend: Optional[str] = None,
    band_mib: int = 512,
    force: bool = False,
) -> Dict[str, Any]:
    """Fits one capture set in bands of `band_rows` texel rows, one task per band, and assembles
    the bands into the maps folder `out`: the same ``maps.exr`` as ``tson fit`` of the whole set.
    The bands' files are written to ``<out>.bands/`` and removed once assembled. Returns the
    maps' summary (``summary.json``), with ``band_tasks``: each band's rows, host and seconds.

    A band task reads only its rows of a rectified OpenEXR image; other images (PNG, TIFF, JPEG,
    RAW, and views still to be rectified) it decodes whole, once per band, so `band_rows` should
    be as large as one worker's memory allows, or the set converted once
    (:meth:`tson.CaptureSet.convert`; docs/scale-out.md gives the figures).
    """
    distributed = _distributed()
    captures = Path(os.fspath(capture_dir)).resolve()
    target = Path(os.fspath(out))
    _check_out(target, [captures], "out")
    if band_rows < 1:
        raise ValueError(f"band_rows: must be at least 1, got {band_rows}")
    width, height, _ = _tson.capture_set_grid(str(captures))
    bands_dir = target.resolve().with_name(target.resolve().name + ".bands")
    bands_dir.mkdir(parents=True, exist_ok=True)
    _ensure_plugin(client)
    options = _task_options(client, backend)
    tag = os.urandom(4).hex()
    futures = []
    for first in range(0, height, band_rows):
        end = min(first + band_rows, height)
        file = str(bands_dir / f"rows-{first:06d}-{end:06d}.exr")
        futures.append(client.submit(_fit_band_task, str(captures), first, end, file, rgb, model, backend,
                                     int(band_mib), key=f"tson-band-{captures.name}-{first}-{tag}", pure=False,
                                     **options))
    bands = client.gather(futures)
    summary = client.submit(_assemble_task, str(captures), bands, str(target.resolve()), rgb, model, force,
                            str(bands_dir), key=f"tson-assemble-{captures.name}-{tag}", pure=False).result()
    summary["band_tasks"] = [{"rows": b["rows"], "host": b["host"], "seconds": b["seconds"]} for b in bands]
    return summary


# ---- the command line --------------------------------------------------------------------------


def _run(client, args) -> int:
    if args.progress and client.dashboard_link:
        print(f"Dask dashboard: {client.dashboard_link}", file=sys.stderr)
    try:
        report = fit_many(args.dirs, args.out, client, rgb=args.rgb, model=args.model, backend=args.backend,
                          progress=args.progress)
    except ValueError as e:
        print(f"tson fit-many: {e}", file=sys.stderr)
        return 2
    print(report.table())
    return 2 if report.failed() else 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(
        prog="tson fit-many",
        description="Fits many capture sets on a Dask cluster, one task per set, each into OUT/<name>/, "
        "with a table of the sets at the end and OUT/summary.json.",
        epilog="examples:\n  tson fit-many sets/* --out maps --local 2\n"
        "  tson fit-many sets/* --out maps --scheduler tcp://head:8786",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("dirs", nargs="+", metavar="DIR", help="capture-set folders (each with captures.json)")
    parser.add_argument("--out", required=True, help="folder of the maps folders, one per set, and summary.json")
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--scheduler", help="address of a running Dask scheduler (tcp://HOST:8786)")
    where.add_argument("--local", type=int, metavar="N", help="start a local cluster of N worker processes")
    parser.add_argument("--rgb", action="store_true", help="fit the three channels (σ and specular shared)")
    parser.add_argument("--model", default="tson", choices=["tson", "on", "lambert", "auto"],
                        help="the model to fit (default: tson)")
    parser.add_argument("--backend", choices=["gpu", "cpu"],
                        help="force a backend (default: the GPU where workers have GPU=1, else the CPU)")
    parser.add_argument("--progress", action="store_true", help="show Dask's progress bar")
    args = parser.parse_args(argv)
    if args.local is not None and args.local < 1:
        parser.error(f"--local: at least 1 worker, got {args.local}")
    distributed = _distributed()
    if args.scheduler:
        try:
            client = distributed.Client(args.scheduler, timeout=30)
        except (OSError, TimeoutError) as e:
            print(f"tson fit-many: --scheduler {args.scheduler}: cannot connect: {e}", file=sys.stderr)
            return 2
        with client:
            return _run(client, args)
    resources = {GPU: 1} if args.backend != "cpu" else None
    with distributed.LocalCluster(n_workers=args.local, threads_per_worker=1, processes=True,
                                  dashboard_address=":0", resources=resources) as cluster:
        with distributed.Client(cluster) as client:
            return _run(client, args)


if __name__ == "__main__":
    raise SystemExit(main())
