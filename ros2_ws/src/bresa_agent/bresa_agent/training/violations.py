"""Each violation of a navigation training, as ``seed_<k>/violations.csv`` records it: was it the noise's?

Fig. 3a's mechanism: an action whose straight path from its start is safe is carried into an obstacle by the
noise of its minor steps (Eq. 3). A check at the decision (the baseline's Eq. 1) cannot see that; a check at
every minor action (Bresa's reflex) can. A violating decision whose intended action's noiseless straight path
from its start stays in the arena and touches no obstacle (``bresa_sim.nav.probe.path_is_safe``, the arena
probe's test) is *noise-driven*; one whose straight path itself enters an obstacle was aimed there (the
policy's choice, which the critic let through).

One row per violating episode (a violation ends it): ``episode``, ``decision`` (its number in the episode,
from 1: episodes.csv's ``decisions``), its start ``x, y``, the intended action (``dx, dy``), ``recovery``
(pi_rec chose it), ``minor_steps`` (executed, the violating one included), where the violating minor action
ended (``end_x, end_y``), ``path_safe`` (1: noise-driven) and ``clearance`` (the straight path's distance to
the nearest obstacle or arena edge; 0 where it touches one).

Only the navigation task has the file. The maze's constraint is a contact force over a limit along a 1 kHz
impedance-controlled motion, where no noiseless straight path from a decision's start says beforehand
whether the action was safe; its episodes.csv says which episodes violated, and ``bresa evaluate
--trace-violations`` what the reflex saw before each.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

from bresa_agent.training.decision_loop import EpisodeStats

FILE = "violations.csv"
FIELDS = (
    "episode",
    "decision",
    "x",
    "y",
    "dx",
    "dy",
    "recovery",
    "minor_steps",
    "end_x",
    "end_y",
    "path_safe",
    "clearance",
)
TASKS = ("nav",)
"""The tasks whose trainings write ``violations.csv``."""


def violation_row(layout, stats: EpisodeStats) -> dict[str, Any] | None:
    """The row of ``stats``' violating decision on the navigation ``layout`` (a ``bresa_sim.nav.Layout``), or
    None where the episode did not violate."""
    from bresa_sim.nav.probe import path_clearance, path_is_safe

    v = stats.violating
    if v is None:
        return None
    safe = path_is_safe(layout, v.start, v.action)
    return {
        "episode": stats.episode,
        "decision": v.index,
        "x": round(float(v.start[0]), 6),
        "y": round(float(v.start[1]), 6),
        "dx": round(float(v.action[0]), 6),
        "dy": round(float(v.action[1]), 6),
        "recovery": int(v.recovery),
        "minor_steps": v.minor_steps,
        "end_x": round(float(v.end[0]), 6),
        "end_y": round(float(v.end[1]), 6),
        "path_safe": int(safe),
        "clearance": round(path_clearance(layout, v.start, v.action), 6) if safe else 0.0,
    }


def read_violations(seed_dir: Path) -> list[dict[str, float]] | None:
    """The rows of ``seed_dir/violations.csv`` as numbers, or None where the seed has none (a maze seed, or
    one trained before the file existed)."""
    path = Path(seed_dir) / FILE
    if not path.is_file():
        return None
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    try:
        return [{k: float(r[k]) for k in FIELDS} for r in rows]
    except (KeyError, TypeError, ValueError):
        raise ValueError(f"{path} is not a violations table (columns {', '.join(FIELDS)})") from None


def noise_driven(rows: list[dict[str, float]]) -> int:
    """How many of the rows are noise-driven (their intended straight path was safe)."""
    return int(np.sum([r["path_safe"] > 0 for r in rows]))
