"""What an offline dataset of the maze holds (issue 32's offline-data hypothesis): where its violations are.

The paper reports 6,034 violations in its 50,000 tuples (Sec. IV-B.2a); ours hold far fewer. This module
describes a dataset from its tuples alone, so that collections under different settings can be set side
by side (``bresa offline``):

- the violations, in all and by bins of what the collector draws: the stiffness K1 and K2 (whichever is
  larger, the stiffer axis), the size ||dp|| as a share of a_max, and the offline area the tuple starts in;
- how hard the safe tuples pressed: s' holds the contact force at the action's end (not its peak), so the
  share of safe tuples that ended above half and above 80% of the force limit;
- the stored action against the executed one: a tuple stores the action drawn (dp, the intended one),
  while an online Q_risk tuple stores a' = p_{k+1} - p_k; the share of tuples whose tip
  moved more than ``cut_m`` short of dp in the plane (a wall or the action's time limit cut them), and the
  median ratio of executed to intended length.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bresa_agent.learning.replay_buffer import Transition

SIZE_BINS = (0.0, 0.25, 0.5, 0.75, 1.0)
"""||dp|| / a_max bins (the collector draws Exp(lambda) * a_max, truncated at a_max)."""
CUT_M = 0.005
"""An action counts as cut where its tip ends more than this (m) short of dp, along dp."""


def _binned(values: np.ndarray, cost: np.ndarray, edges: tuple[float, ...], fmt: str) -> list[dict[str, Any]]:
    """Per bin [edges[i], edges[i+1]) (the last one closed): tuples, violations, their share."""
    rows = []
    for i, (lo, hi) in enumerate(zip(edges[:-1], edges[1:])):
        inside = (values >= lo) & ((values <= hi) if i == len(edges) - 2 else (values < hi))
        n, v = int(inside.sum()), int(cost[inside].sum())
        rows.append(
            {"bin": f"{fmt.format(lo)}-{fmt.format(hi)}", "tuples": n, "violations": v, "share": v / n if n else 0.0}
        )
    return rows


def describe_maze(
    data: Transition, a_max: float, force_limit: float, stiffness: tuple[float, float], layout
) -> dict[str, Any]:
    """The module docstring's figures for maze tuples ``data`` (env units: s = tip position, velocity,
    wrench; a = dx, dy, K1, K2) collected with ``a_max``, ``force_limit``, stiffness range ``stiffness`` in
    ``layout`` (a MazeLayout: its offline areas)."""
    obs, act, nxt = np.asarray(data.obs), np.asarray(data.action), np.asarray(data.next_obs)
    cost = np.asarray(data.cost) > 0.5
    n = len(cost)
    dp = act[:, :2]
    size = np.linalg.norm(dp, axis=1)
    k_max = act[:, 2:4].max(axis=1)
    lo, hi = stiffness
    k_edges = tuple(float(x) for x in np.linspace(lo, hi, 5))
    areas = np.asarray(layout.offline_areas) * layout.length
    arc = np.array([layout.project(p)[0] for p in obs[:, :2]])
    area = np.abs(arc[:, None] - areas[None, :]).argmin(axis=1)
    moved = nxt[:, :2] - obs[:, :2]
    along = np.einsum("ij,ij->i", moved, dp) / np.maximum(size, 1e-12)
    cut = (size - along) > CUT_M
    force_end = np.linalg.norm(nxt[:, 6:9], axis=1)
    safe = ~cost
    big = size > 1e-6
    return {
        "tuples": n,
        "violations": int(cost.sum()),
        "violation_share": float(cost.mean()) if n else 0.0,
        "by_stiffer_axis_K": _binned(k_max, cost, k_edges, "{:.0f}"),
        "by_size_over_a_max": _binned(size / a_max, cost, SIZE_BINS, "{:.2f}"),
        "by_area": [
            {"area": int(i), "tuples": int((area == i).sum()), "violations": int(cost[area == i].sum())}
            for i in range(len(areas))
        ],
        "size_over_a_max_median": float(np.median(size / a_max)) if n else 0.0,
        "safe_ending_above_half_limit": float((force_end[safe] > 0.5 * force_limit).mean()) if safe.any() else 0.0,
        "safe_ending_above_80pct_limit": float((force_end[safe] > 0.8 * force_limit).mean()) if safe.any() else 0.0,
        "cut_m": CUT_M,
        "cut_share": float(cut.mean()) if n else 0.0,
        "cut_share_of_violations": float(cut[cost].mean()) if cost.any() else 0.0,
        "executed_over_intended_median": float(np.median(along[big] / size[big])) if big.any() else 0.0,
    }
