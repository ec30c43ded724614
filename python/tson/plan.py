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
