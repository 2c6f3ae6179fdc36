"""Frames of the maze: MuJoCo's own renderer where a GL backend exists, else a top-down matplotlib view
of the same scene (walls, spheres where the simulation has them, goal, peg tip and its path).

MuJoCo picks its GL backend from ``MUJOCO_GL`` (``egl`` or ``osmesa`` render without a display;
``glfw``, its default, needs one). Without one the fallback is used and the reason logged once.
"""

from __future__ import annotations

import logging
import math
import os

import mujoco
import numpy as np

from bresa_sim.maze.layout import MazeLayout
from bresa_sim.rendering import AggFrame

log = logging.getLogger(__name__)
_said: set[str] = set()
"""The fallback reasons logged so far in this process."""

PATH_RGBA = np.array([0.1, 0.3, 0.9, 1.0], np.float32)


def gl_unavailable() -> str | None:
    """Why MuJoCo's renderer cannot be tried here (None: it can): no headless backend and no display."""
    gl = os.environ.get("MUJOCO_GL", "").strip().lower()
    if gl in ("egl", "osmesa", "glx"):
        return None
    if gl in ("disable", "disabled", "off", "false", "0"):
        return f"MUJOCO_GL={gl} turns MuJoCo's rendering off"
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        return (
            f"MUJOCO_GL is {gl or 'unset'} (glfw) and there is no display; set MUJOCO_GL=egl or osmesa "
            "before mujoco is imported"
        )
    return None


def _log_once(reason: str) -> None:
    if reason not in _said:
        _said.add(reason)
        log.warning("maze render: %s; drawing a top-down matplotlib view instead", reason)


class MazeRenderer:
    """``render(physics, path)`` -> (height, width, 3) uint8; ``backend`` is "mujoco" or "matplotlib",
    ``reason`` why the fallback is used (None with MuJoCo's renderer)."""

    def __init__(self, model: mujoco.MjModel, layout: MazeLayout, width: int, height: int) -> None:
        self.layout, self.width, self.height = layout, width, height
        self.reason = gl_unavailable()
        self._gl: mujoco.Renderer | None = None
        self._top: MazeTopDown | None = None
        if self.reason is None:
            try:
                self._gl = _open_gl(model, width, height)
            except Exception as exc:  # (each backend has its own: FatalError, NullFunctionError, ImportError)
                self.reason = f"mujoco.Renderer failed ({type(exc).__name__}: {str(exc).splitlines()[0]})"
        if self._gl is None:
            _log_once(self.reason)
            self._top = MazeTopDown(layout, width, height)
        self.backend = "mujoco" if self._gl is not None else "matplotlib"
        self._camera = _camera(layout, model)

    def render(self, data: mujoco.MjData, tip: np.ndarray, spheres: np.ndarray, path: np.ndarray) -> np.ndarray:
        """The scene of ``data`` with the tip's ``path`` ((N, 2) x, y, at the tip's height)."""
        if self._gl is None:
            return self._top.render(tip, spheres, path)
        self._gl.update_scene(data, camera=self._camera)
        scene = self._gl.scene
        z = float(tip[2])
        for a, b in zip(path[:-1], path[1:]):
            if scene.ngeom >= scene.maxgeom:
                break
            geom = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3), np.zeros(9), PATH_RGBA)
            mujoco.mjv_connector(
                geom, mujoco.mjtGeom.mjGEOM_LINE, 3.0, np.array([a[0], a[1], z]), np.array([b[0], b[1], z])
            )
            scene.ngeom += 1
        return self._gl.render().copy()

    def close(self) -> None:
        if self._gl is not None:
            self._gl.close()
            self._gl = None
        if self._top is not None:
            self._top.close()
            self._top = None


def _open_gl(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """MuJoCo's offscreen renderer, its framebuffer grown to the frame when the model's is smaller."""
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    return mujoco.Renderer(model, height, width)


def _camera(layout: MazeLayout, model: mujoco.MjModel) -> mujoco.MjvCamera:
    """A free camera over the maze's centre, looking down at 60 degrees, the maze's extent in view."""
    low, high = layout.bounds()
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = [(low[0] + high[0]) / 2, (low[1] + high[1]) / 2, layout.floor_z]
    extent = float(max(high - low))
    cam.distance = 0.75 * extent / math.tan(math.radians(model.vis.global_.fovy) / 2)
    cam.azimuth, cam.elevation = 90.0, -60.0  # +x to the right, +y up the frame, as the top-down view
    return cam


class MazeTopDown:
    """The maze from above in matplotlib: walls, goal region, spheres, the tip and its path."""

    def __init__(self, layout: MazeLayout, width: int, height: int) -> None:
        from matplotlib.patches import Circle, Rectangle

        low, high = layout.bounds()
        self.frame = AggFrame(width, height, (low[0], high[0]), (low[1], high[1]))
        ax = self.frame.ax
        ax.add_patch(Rectangle(low, *(high - low), facecolor="0.93", edgecolor="none"))
        for wall in layout.walls():
            (cx, cy), (ha, hc) = wall.center, wall.half_size
            ax.add_patch(
                Rectangle(
                    (cx - ha, cy - hc),
                    2 * ha,
                    2 * hc,
                    angle=math.degrees(wall.yaw),
                    rotation_point="center",
                    facecolor="0.3",
                    edgecolor="none",
                )
            )
        ax.add_patch(Circle(layout.goal, layout.goal_radius, facecolor="tab:green", alpha=0.5, edgecolor="none"))
        ax.plot(*layout.start, marker="s", color="tab:blue", markersize=4)
        self._spheres = [
            Circle((0.0, 0.0), layout.sphere_radius, facecolor="tab:orange", edgecolor="black", linewidth=0.5)
            for _ in layout.sphere_arc
        ]
        for circle in self._spheres:
            ax.add_patch(circle)
        (self._path,) = ax.plot([], [], "-", color="tab:blue", linewidth=1.2)
        (self._tip,) = ax.plot([], [], "o", color="tab:red", markersize=5)

    def render(self, tip: np.ndarray, spheres: np.ndarray | None, path: np.ndarray) -> np.ndarray:
        """The frame with the spheres at ``spheres`` ((k, 2+), None: not drawn), the tip and its ``path``."""
        for k, circle in enumerate(self._spheres):
            circle.set_visible(spheres is not None and k < len(spheres))
            if circle.get_visible():
                circle.center = (float(spheres[k][0]), float(spheres[k][1]))
        self._path.set_data(path[:, 0], path[:, 1])
        self._tip.set_data([tip[0]], [tip[1]])
        return self.frame.rgb()

    def close(self) -> None:
        self.frame.close()
