"""Measurement plans: the paper's 69 captures, equal-area hemisphere samplings, plan files.

A plan holds the hemisphere's faces, the incident (light) directions, the views left by
reciprocity and isotropy, and the captures (light, view), all in degrees — the file that
``tson plan --json`` writes and ``tson simulate --views`` and ``tson acquire --plan`` read.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

import numpy as np

from . import _tson

Direction = Tuple[float, float]


@dataclass(frozen=True)
class Plan:
    """A measurement plan; every direction is (θ, φ) in degrees."""

    hemisphere: List[Direction]
    incident: List[Direction]
    reduced: List[Direction]
    captures: List[Tuple[Direction, Direction]]

    @classmethod
    def _from_json(cls, text: str) -> "Plan":
        d = json.loads(text)
        a = lambda x: (float(x["theta"]), float(x["phi"]))  # noqa: E731
        return cls(
            hemisphere=[a(f) for f in d["hemisphere"]],
            incident=[a(x) for x in d["incident"]],
            reduced=[a(x) for x in d["reduced"]],
            captures=[(a(c["light"]), a(c["view"])) for c in d["captures"]],
        )

    def directions(self) -> np.ndarray:
        """The captures as an (n, 4) array of θi, φi, θr, φr in degrees."""
        return np.array([[l[0], l[1], v[0], v[1]] for l, v in self.captures], dtype=np.float64)

    def __len__(self) -> int:
        return len(self.captures)


def paper() -> Plan:
    """The paper's 69 captures (its Table 2 sampling reduced by reciprocity and isotropy)."""
    return Plan._from_json(_tson.plan_json(None, None))


def faces(n: int, incident: Optional[Sequence[Direction]] = None) -> Plan:
    """An equal-area sampling of the hemisphere in `n` faces, the views at each of the
    `incident` directions (the paper's by default), reduced by reciprocity and isotropy."""
    inc = None if incident is None else [(float(t), float(p)) for t, p in incident]
    return Plan._from_json(_tson.plan_json(int(n), inc))


def read(path: "os.PathLike[str] | str") -> Plan:
    """The plan file at `path`, checked as the command line checks it."""
    return Plan._from_json(_tson.plan_read(os.fspath(path)))


@dataclass(frozen=True)
class Pick:
    """One chosen capture: its directions (θ, φ) in degrees, the exposure to take it at, what
    the criterion expects it to gain, and the share of the area it would saturate."""

    light: Direction
    view: Direction
    exposure: Optional[float]
    gain: float
    saturated_share: float


@dataclass(frozen=True)
class NextCaptures:
    """What :func:`next` chose, and from what (as ``tson plan next --json`` prints it)."""

    picks: List[Pick]
    #: The picks as a plan (for ``tson acquire --plan`` once written with ``plan.write``).
    plan: Plan
    captures_in_set: int
    texels_fitted: int
    candidates: int
    repeats_left_out: int
    #: The representative texels: dicts of sigma (rad), k, scale, bright_scale, share, texels.
    representatives: List[dict]


def next(
    captures: "os.PathLike[str] | str | object",
    maps: "Optional[os.PathLike[str] | str]" = None,
    faces: int = 60,
    candidates: "Optional[os.PathLike[str] | str]" = None,
    count: int = 1,
    representatives: int = 16,
    exposure: Optional[float] = None,
    min_exposure: Optional[float] = None,
    criterion: str = "a",
    backend: str = "gpu",
    rig: "Optional[os.PathLike[str] | str]" = None,
) -> NextCaptures:
    """The next `count` captures of a capture set, chosen from its fit's own uncertainty as
    ``tson plan next`` chooses them (docs/planning.md).

    `captures` is a capture-set folder or a :class:`tson.CaptureSet`; `maps` its fit (a maps
    folder of the set as it is now), fitted on `backend` where left out. Candidates are every
    (light, view) pair of an equal-area sampling of `faces` faces, or the captures of the plan
    file `candidates`, kept to those the rig of the file `rig` (rig.toml) reaches. `criterion` is
    "a" (the relative decrease of the mean variances of σ and k) or "d" (D-optimal: the increase of
    log det of each texel's information).
    """
    path = getattr(captures, "path", captures)
    chosen, plan_json = _tson.plan_next(
        os.fspath(path),
        None if maps is None else os.fspath(maps),
        int(faces),
        None if candidates is None else os.fspath(candidates),
        int(count),
        int(representatives),
        None if exposure is None else float(exposure),
        None if min_exposure is None else float(min_exposure),
        criterion,
        backend,
        None if rig is None else os.fspath(rig),
    )
    d = json.loads(chosen)
    a = lambda x: (float(x["theta"]), float(x["phi"]))  # noqa: E731
    picks = [
        Pick(
            light=a(p["capture"]["light"]),
            view=a(p["capture"]["view"]),
            exposure=p["exposure"],
            gain=float(p["gain"]),
            saturated_share=float(p["saturated_share"]),
        )
        for p in d["picks"]
    ]
    return NextCaptures(
        picks=picks,
        plan=Plan._from_json(plan_json),
        captures_in_set=int(d["captures_in_set"]),
        texels_fitted=int(d["texels_fitted"]),
        candidates=int(d["candidates"]),
        repeats_left_out=int(d["repeats_left_out"]),
        representatives=list(d["representatives"]),
    )
