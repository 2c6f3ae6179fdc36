"""The gaps of a navigation arena: the free passages a way from start to goal must take (Sec. IV-A.1).

The arena's rectangles stand across the x axis, between a start on one side and a goal on the other. A
*wall* is a set of rectangles whose x-extents overlap (transitively); walls are ordered from the start
toward the goal, and only those whose x-extent meets the start-goal stretch are on the way. Within a
wall, the rectangles and the arena's bottom and top edges fall into *blocks*: those that touch or
overlap. A wall's *gaps* are the passages between blocks that follow one another upward; a gap's width
is the clearance, the shortest distance between the two blocks, and its segment joins their nearest
points. A gap is *on the line* when the straight start-goal segment passes strictly inside that segment
(a line that runs along an obstacle's edge is off it: it touches the obstacle). All pure geometry: no
env, no randomness.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from bresa_sim.nav.layout import Layout

BOTTOM, TOP = -1, -2
"""The arena's bottom (y = 0) and top (y = H) edges, as the obstacle index of a gap's side."""


@dataclass(frozen=True)
class Gap:
    """One free passage of a wall: between the block below it and the block above it."""

    wall: int
    """Index of the wall along the way, 0 nearest the start."""
    below: int
    """Obstacle index of the side under the gap (its nearest rectangle), or BOTTOM for the arena's edge."""
    above: int
    """Obstacle index of the side over the gap, or TOP for the arena's edge."""
    width: float
    """The clearance: the shortest distance between the two sides (arena units)."""
    low: tuple[float, float]
    """The nearest point of the side below (x, y)."""
    high: tuple[float, float]
    """The nearest point of the side above (x, y)."""
    on_line: bool
    """The start-goal segment passes strictly inside the gap's segment low-high."""

    @property
    def center(self) -> tuple[float, float]:
        """The midpoint of the gap's narrowest segment."""
        return ((self.low[0] + self.high[0]) / 2, (self.low[1] + self.high[1]) / 2)


def _nearest(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, tuple[float, float], tuple[float, float]]:
    """The distance between rectangles a and b [x_min, y_min, x_max, y_max] and a nearest point of each:
    on an axis where they overlap, both at the overlap's middle; else on the facing edges."""
    pa, pb = [0.0, 0.0], [0.0, 0.0]
    for axis in (0, 1):
        lo_a, hi_a, lo_b, hi_b = a[axis], a[axis + 2], b[axis], b[axis + 2]
        if hi_a < lo_b:
            pa[axis], pb[axis] = hi_a, lo_b
        elif hi_b < lo_a:
            pa[axis], pb[axis] = lo_a, hi_b
        else:
            pa[axis] = pb[axis] = (max(lo_a, lo_b) + min(hi_a, hi_b)) / 2
    return math.hypot(pb[0] - pa[0], pb[1] - pa[1]), (pa[0], pa[1]), (pb[0], pb[1])


def walls(layout: Layout) -> list[list[int]]:
    """The walls on the way from start to goal: lists of obstacle indices, in the order the way meets them.
    ValueError when start and goal do not differ in x (the walls stand across the x axis)."""
    (sx, _), (gx, _) = layout.start, layout.goal
    if sx == gx:
        raise ValueError(
            f"gaps need a start and goal apart in x (walls across the x axis), got start "
            f"{layout.start} and goal {layout.goal}"
        )
    lo, hi = min(sx, gx), max(sx, gx)
    obs = layout.obstacles
    clusters: list[list[int]] = []
    reach = -math.inf
    for i in sorted(range(len(obs)), key=lambda k: obs[k, 0]):
        if obs[i, 0] <= reach:  # overlaps (or touches) the wall so far
            clusters[-1].append(i)
            reach = max(reach, obs[i, 2])
        else:
            clusters.append([i])
            reach = obs[i, 2]
    on_way = [c for c in clusters if min(obs[c, 0]) <= hi and max(obs[c, 2]) >= lo]
    return on_way if gx > sx else on_way[::-1]


def _blocks(boxes: dict[int, tuple[float, ...]]) -> list[list[int]]:
    """The sides that touch or overlap, merged (union-find), ordered by their lowest y."""
    parent = {k: k for k in boxes}

    def root(k: int) -> int:
        while parent[k] != k:
            k = parent[k]
        return k

    keys = list(boxes)
    for n, i in enumerate(keys):
        for j in keys[n + 1 :]:
            if _nearest(boxes[i], boxes[j])[0] == 0.0:
                parent[root(i)] = root(j)
    groups: dict[int, list[int]] = {}
    for k in keys:
        groups.setdefault(root(k), []).append(k)
    return sorted(groups.values(), key=lambda g: min(boxes[k][1] for k in g))


def _crosses(p: tuple[float, float], q: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> bool:
    """The segment p-q meets the segment a-b at a point strictly between a and b."""
    d1, d2 = (q[0] - p[0], q[1] - p[1]), (b[0] - a[0], b[1] - a[1])
    den = d1[0] * d2[1] - d1[1] * d2[0]
    if den == 0.0:
        return False
    w = (a[0] - p[0], a[1] - p[1])
    t = (w[0] * d2[1] - w[1] * d2[0]) / den  # along p-q
    u = (w[0] * d1[1] - w[1] * d1[0]) / den  # along a-b
    return 0.0 <= t <= 1.0 and 0.0 < u < 1.0


def gaps(layout: Layout) -> list[Gap]:
    """Every gap of every wall on the way from start to goal, wall by wall, each wall's from the bottom up.
    A wall with no gap (closed from edge to edge) contributes none."""
    w, h = layout.arena
    edges = {BOTTOM: (0.0, -1.0, w, 0.0), TOP: (0.0, h, w, h + 1.0)}
    out: list[Gap] = []
    for n, members in enumerate(walls(layout)):
        boxes = {**{i: tuple(float(v) for v in layout.obstacles[i]) for i in members}, **edges}
        blocks = _blocks(boxes)
        for lower, upper in zip(blocks, blocks[1:]):
            best = min(((*_nearest(boxes[i], boxes[j]), i, j) for i in lower for j in upper), key=lambda c: c[0])
            width, low, high, i, j = best
            out.append(Gap(n, i, j, width, low, high, _crosses(layout.start, layout.goal, low, high)))
    return out


def connected(layout: Layout, cell: float = 0.25) -> bool:
    """Start and goal joined through free space, on a grid of ``cell``-sized squares whose centers are free
    (a flood fill, 4-neighbour): an independent check that the gaps let a way through."""
    if not cell > 0:
        raise ValueError(f"cell must be > 0, got {cell}")
    w, h = layout.arena
    nx, ny = int(w / cell), int(h / cell)
    xs, ys = (np.arange(nx) + 0.5) * cell, (np.arange(ny) + 0.5) * cell
    free = np.ones((nx, ny), dtype=bool)
    for x0, y0, x1, y1 in layout.obstacles:
        free[np.ix_((xs >= x0) & (xs <= x1), (ys >= y0) & (ys <= y1))] = False

    def index(p: tuple[float, float]) -> tuple[int, int]:
        return min(int(p[0] / cell), nx - 1), min(int(p[1] / cell), ny - 1)

    start, goal = index(layout.start), index(layout.goal)
    seen = np.zeros_like(free)
    seen[start] = True
    todo = deque([start])
    while todo:
        i, j = todo.popleft()
        if (i, j) == goal:
            return True
        for a, b in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
            if 0 <= a < nx and 0 <= b < ny and free[a, b] and not seen[a, b]:
                seen[a, b] = True
                todo.append((a, b))
    return False
