"""What both tasks' ``render_mode="rgb_array"`` share: the checks, the path so far, an Agg canvas.

matplotlib is imported only when a frame is first drawn: training never renders.
"""

from __future__ import annotations

from typing import Any

import numpy as np

RENDER_MODES = ("rgb_array",)
RENDER_FPS = 10
"""Frames per second of a video of the decisions (one frame per decision)."""
MAX_SIDE = 4096
"""Largest frame width or height (pixels)."""


def check_render(render_mode: str | None, width: int, height: int) -> None:
    """ValueError naming the bad value: a render mode other than None or "rgb_array", a size out of range."""
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode must be None or one of {list(RENDER_MODES)}, got {render_mode!r}")
    for name, value in (("width", width), ("height", height)):
        if not (isinstance(value, (int, np.integer)) and not isinstance(value, bool) and 16 <= value <= MAX_SIDE):
            raise ValueError(f"{name} must be an integer in [16, {MAX_SIDE}] pixels, got {value!r}")


class Path2D:
    """The (x, y) after each decision of this episode, kept only while the env renders."""

    def __init__(self, on: bool) -> None:
        self.on = on
        self.points: list[tuple[float, float]] = []

    def restart(self, p: np.ndarray) -> None:
        if self.on:
            self.points = [(float(p[0]), float(p[1]))]

    def add(self, p: np.ndarray) -> None:
        if self.on:
            self.points.append((float(p[0]), float(p[1])))

    def xy(self) -> np.ndarray:
        """(N, 2) points (N may be 0)."""
        return np.asarray(self.points, dtype=np.float64).reshape(-1, 2)


class AggFrame:
    """A matplotlib figure of exactly ``width`` x ``height`` pixels on the Agg canvas (no pyplot, no
    window) with one axes over it, equal aspect, no ticks."""

    def __init__(self, width: int, height: int, xlim: tuple[float, float], ylim: tuple[float, float]) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        dpi = 100
        self.size = (height, width)
        self.figure = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.figure)
        self.ax = self.figure.add_axes((0.0, 0.0, 1.0, 1.0))
        self.ax.set_xlim(*xlim)
        self.ax.set_ylim(*ylim)
        self.ax.set_aspect("equal", adjustable="box")
        self.ax.set_axis_off()

    def rgb(self) -> np.ndarray:
        """The figure now as an (height, width, 3) uint8 array."""
        self.canvas.draw()
        rgba = np.asarray(self.canvas.buffer_rgba())
        frame = np.ascontiguousarray(rgba[..., :3])
        if frame.shape[:2] != self.size:  # (a figure size that is not a whole number of pixels at this dpi)
            frame = _fit(frame, self.size)
        return frame

    def close(self) -> None:
        self.figure.clear()


def _fit(frame: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """``frame`` cropped or edge-padded to (height, width) = ``size``."""
    h, w = size
    frame = frame[:h, :w]
    pad = ((0, h - frame.shape[0]), (0, w - frame.shape[1]), (0, 0))
    return np.pad(frame, pad, mode="edge") if any(p[1] for p in pad) else frame


def render_off_warning(env: Any) -> None:
    """Gymnasium's warning for ``render()`` on an env made without a render mode."""
    from gymnasium import logger

    spec = getattr(env, "spec", None)
    logger.warn(
        'render() was called without a render mode; make the env with render_mode="rgb_array"'
        + (f', e.g. gymnasium.make({spec.id!r}, render_mode="rgb_array")' if spec is not None else "")
    )
