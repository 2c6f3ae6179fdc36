"""What the reflex saw before each violation of a model test (``bresa evaluate --trace-violations``).

The control loop's observer hook hands over every executed minor action: the risk the reflex read for
it (NaN for the baseline, which checks once per decision), a_hat, and the state after it. A ring buffer
keeps an episode's last ``TRACE_TICKS``; a violating episode's are written to ``violations/episode_K.csv``
with ``ticks_before`` (0: the minor action whose result violated). ``summarize`` gives the medians over
the traces at a few ticks before the violation: the risk, |a_hat| (its dx, dy) and, where the state holds
a force (the maze's s_hat[6:9]), |F|. An executed minor action always read a risk <= eps_safe (else the
reflex would have stopped it), so the question these answer is how far below, and why.
"""

from __future__ import annotations

import collections
import csv
import math
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from bresa_agent import atomic

TRACE_TICKS = 300
"""Executed minor actions kept per episode."""
TICKS_BEFORE = (0, 1, 5, 10, 20, 50, 100)
"""Where ``summarize`` reports the medians."""
FORCE = slice(6, 9)
"""The measured force in the maze's state s_hat."""


class ViolationTrace:
    """Ring buffer of the last ``ticks`` executed minor actions: ``ControlLoop.observer``."""

    def __init__(self, ticks: int = TRACE_TICKS):
        if ticks < 1:
            raise ValueError(f"ticks must be >= 1, got {ticks}")
        self._rows: collections.deque[tuple[float, np.ndarray, np.ndarray]] = collections.deque(maxlen=ticks)

    def __call__(self, state: np.ndarray, minor_action: np.ndarray, risk: float) -> None:
        self._rows.append((float(risk), np.array(minor_action, dtype=float), np.array(state, dtype=float)))

    def __len__(self) -> int:
        return len(self._rows)

    def clear(self) -> None:
        self._rows.clear()

    def write(self, path: Path) -> None:
        """The kept ticks as CSV (atomically): ticks_before, risk, a_hat_0.., s_0.. (oldest first)."""
        if not self._rows:
            raise ValueError("no tick to write")
        n_a, n_s = len(self._rows[0][1]), len(self._rows[0][2])
        fields = ["ticks_before", "risk", *(f"a_hat_{i}" for i in range(n_a)), *(f"s_{i}" for i in range(n_s))]
        last = len(self._rows) - 1
        rows = [
            {
                "ticks_before": last - i,
                "risk": risk,
                **{f"a_hat_{j}": v for j, v in enumerate(a)},
                **{f"s_{j}": v for j, v in enumerate(s)},
            }
            for i, (risk, a, s) in enumerate(self._rows)
        ]
        atomic.write_csv(path, rows, fields)


def read_trace(path: Path) -> dict[str, np.ndarray]:
    """A written trace: ``ticks_before`` (n,), ``risk`` (n,), ``a_hat`` (n, A), ``state`` (n, S)."""
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        fields = reader.fieldnames or []
        table = np.array([[float(r[k]) for k in fields] for r in reader]).reshape(-1, len(fields))
    a = [i for i, k in enumerate(fields) if k.startswith("a_hat_")]
    s = [i for i, k in enumerate(fields) if k.startswith("s_")]
    return {"ticks_before": table[:, 0].astype(int), "risk": table[:, 1], "a_hat": table[:, a], "state": table[:, s]}


def _median(values: list[float]) -> float | None:
    finite = [v for v in values if math.isfinite(v)]
    return round(float(np.median(finite)), 4) if finite else None


def summarize(paths: Iterable[Path], ticks_before: Iterable[int] = TICKS_BEFORE) -> dict[str, Any]:
    """Medians over the traces at each of ``ticks_before`` (traces shorter than that are left out there):
    ``risk``, ``a_hat_mm`` (|(dx, dy)| x 1000, in mm for the maze's metres) and ``force`` (N, if the
    state has one); ``max_risk_last_50`` (median over the traces of their largest risk from 50 ticks before
    on) and ``stopped_last_20`` (the share whose a_hat had dx = dy = 0 in each of its last 20 ticks)."""
    traces = [read_trace(Path(p)) for p in paths]
    out: dict[str, Any] = {"violations_traced": len(traces)}
    if not traces:
        return out
    has_force = all(t["state"].shape[1] >= FORCE.stop for t in traces)
    at: dict[str, dict[str, float | None]] = {}
    for k in ticks_before:
        picked = [t for t in traces if len(t["risk"]) > k]
        row = {
            "risk": _median([float(t["risk"][-1 - k]) for t in picked]),
            "a_hat_mm": _median([1e3 * float(np.hypot(*t["a_hat"][-1 - k, :2])) for t in picked]),
        }
        if has_force:
            row["force"] = _median([float(np.linalg.norm(t["state"][-1 - k, FORCE])) for t in picked])
        at[str(k)] = row
    out["ticks_before"] = at
    out["max_risk_last_50"] = _median(
        [float(np.nanmax(t["risk"][-51:])) if np.isfinite(t["risk"][-51:]).any() else math.nan for t in traces]
    )
    out["stopped_last_20"] = round(float(np.mean([np.all(t["a_hat"][-20:, :2] == 0.0) for t in traces])), 4)
    return out
