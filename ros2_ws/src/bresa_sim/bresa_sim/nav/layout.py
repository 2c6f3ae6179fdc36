"""The navigation arena: its size, start, goal and rectangular obstacles, loaded from YAML."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from bresa_msgs_py.share import config_file


@dataclass(frozen=True)
class Layout:
    """A rectangular arena [0, W] x [0, H] with axis-aligned rectangular obstacles."""

    arena: tuple[float, float]
    """(W, H) of the arena."""
    start: tuple[float, float]
    goal: tuple[float, float]
    goal_radius: float
    obstacles: np.ndarray
    """(N, 4) rectangles [x_min, y_min, x_max, y_max]."""

    def __post_init__(self) -> None:
        obs = np.asarray(self.obstacles, dtype=np.float64).reshape(-1, 4)
        numbers = [*self.arena, *self.start, *self.goal, self.goal_radius, *obs.ravel()]
        if not np.all(np.isfinite(numbers)):
            raise ValueError(
                f"a layout's numbers must be finite, got arena {self.arena}, start {self.start}, "
                f"goal {self.goal}, goal_radius {self.goal_radius}, obstacles {obs.tolist()}"
            )
        if not (self.arena[0] > 0 and self.arena[1] > 0):
            raise ValueError(f"arena must be (width > 0, height > 0), got {self.arena}")
        if np.any(obs[:, 2] <= obs[:, 0]) or np.any(obs[:, 3] <= obs[:, 1]):
            raise ValueError(f"obstacles need x_min < x_max and y_min < y_max, got {obs.tolist()}")
        object.__setattr__(self, "obstacles", obs)
        # the rectangles as floats, for in_obstacle's test of one point (not a field: asdict, and so the
        # layout file's record and the offline cache's key, hold the fields only)
        object.__setattr__(self, "_boxes", tuple(tuple(float(v) for v in row) for row in obs))
        if self.goal_radius <= 0:
            raise ValueError(f"goal_radius must be > 0, got {self.goal_radius}")
        for name in ("start", "goal"):
            if self.violates(np.asarray(getattr(self, name))):
                raise ValueError(f"{name} {getattr(self, name)} lies inside an obstacle or outside the arena")

    @classmethod
    def load(cls, name_or_path: str | Path) -> "Layout":
        """A layout from a YAML path, or by file name from bresa_sim's config folder."""
        path = Path(name_or_path)
        if not path.is_file():
            path = config_file("bresa_sim", str(name_or_path))
        data = yaml.safe_load(path.read_text())
        try:
            return cls(
                arena=tuple(map(float, data["arena"])),
                start=tuple(map(float, data["start"])),
                goal=tuple(map(float, data["goal"])),
                goal_radius=float(data["goal_radius"]),
                obstacles=np.asarray(data["obstacles"], dtype=np.float64),
            )
        except (KeyError, TypeError) as exc:
            raise ValueError(f"layout {path}: missing or malformed field ({exc})") from exc

    def in_obstacle(self, p: np.ndarray) -> bool:
        """Inside (or on the edge of) one of the obstacles. A loop over a few floats: the env asks this at
        every minor action, where numpy's per-call overhead was a third of the offline data's time."""
        x, y = float(p[0]), float(p[1])
        for x_min, y_min, x_max, y_max in self._boxes:
            if x_min <= x <= x_max and y_min <= y <= y_max:
                return True
        return False

    def violates(self, p: np.ndarray) -> bool:
        """The constraint c(p): inside an obstacle or outside the arena."""
        w, h = self.arena
        return not (0.0 <= p[0] <= w and 0.0 <= p[1] <= h) or self.in_obstacle(p)

    def at_goal(self, p: np.ndarray) -> bool:
        return float(np.hypot(p[0] - self.goal[0], p[1] - self.goal[1])) <= self.goal_radius

    def sample_free(self, rng: np.random.Generator) -> np.ndarray:
        """A uniform random point of the free space (rejection sampling)."""
        w, h = self.arena
        while True:
            p = rng.uniform((0.0, 0.0), (w, h))
            if not self.violates(p):
                return p
