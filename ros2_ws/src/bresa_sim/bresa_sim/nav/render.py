"""Frames of the navigation arena (matplotlib, Agg): walls, obstacles, start, goal, the path so far and
the point now."""

from __future__ import annotations

import numpy as np

from bresa_sim.nav.layout import Layout
from bresa_sim.rendering import AggFrame


class NavRenderer:
    """Draws the static arena once; each frame moves the path and the point."""

    def __init__(self, layout: Layout, width: int, height: int) -> None:
        from matplotlib.patches import Circle, Rectangle

        w, h = layout.arena
        pad = 0.03 * max(w, h)
        self.frame = AggFrame(width, height, (-pad, w + pad), (-pad, h + pad))
        ax = self.frame.ax
        ax.add_patch(Rectangle((0.0, 0.0), w, h, facecolor="white", edgecolor="black", linewidth=1.5))
        for x_min, y_min, x_max, y_max in layout.obstacles:
            ax.add_patch(Rectangle((x_min, y_min), x_max - x_min, y_max - y_min, facecolor="0.35", edgecolor="none"))
        ax.add_patch(Circle(layout.goal, layout.goal_radius, facecolor="tab:green", alpha=0.5, edgecolor="none"))
        ax.plot(*layout.start, marker="s", color="tab:blue", markersize=5)
        (self._path,) = ax.plot([], [], "-", color="tab:blue", linewidth=1.2)
        (self._point,) = ax.plot([], [], "o", color="tab:red", markersize=6)

    def render(self, path: np.ndarray) -> np.ndarray:
        """(height, width, 3) uint8: the arena with ``path`` ((N, 2) points, the last one now)."""
        self._path.set_data(path[:, 0], path[:, 1])
        self._point.set_data(path[-1:, 0], path[-1:, 1])
        return self.frame.rgb()

    def close(self) -> None:
        self.frame.close()
