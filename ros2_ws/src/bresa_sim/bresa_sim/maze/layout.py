"""The maze: a channel around a polyline centerline, its walls, spheres, start and goal (YAML).

The walls are boxes along both sides of the centerline, offset by half the channel width plus half the
wall thickness (mitred at the turns, so the corners close), and one cap at each end of the channel.
Progress is measured as arc length along the centerline (the dense reward of the maze task).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from bresa_msgs_py.share import config_file


@dataclass(frozen=True)
class Wall:
    """A box wall: center (x, y) in the world, half sizes (along, across), yaw (rad)."""

    center: tuple[float, float]
    half_size: tuple[float, float]
    yaw: float


@dataclass(frozen=True)
class MazeLayout:
    """A maze channel in world coordinates (metres)."""

    centerline: np.ndarray
    """(N, 2) world points of the channel's centerline, N >= 2."""
    channel_width: float
    wall_thickness: float
    wall_height: float
    floor_z: float
    """World z of the maze floor."""
    tip_height: float
    """Peg tip height above the floor (the impedance target's z)."""
    start_arc: float
    goal_radius: float
    sphere_radius: float
    sphere_mass: float
    sphere_arc: tuple[float, ...]
    """Default sphere positions, as fractions of the centerline length."""
    offline_areas: tuple[float, ...]
    """Centers of the offline-data areas, as fractions of the length (Sec. IV-B.2a)."""
    offline_area_length: float

    def __post_init__(self) -> None:
        pts = np.asarray(self.centerline, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
            raise ValueError(f"centerline must be >= 2 points (x, y), got shape {pts.shape}")
        if not (np.all(np.isfinite(pts)) and np.isfinite(self.floor_z) and np.isfinite(self.start_arc)):
            raise ValueError(
                f"maze centerline, floor_z and start must be finite, got {pts.tolist()}, "
                f"{self.floor_z}, {self.start_arc}"
            )
        seg = np.diff(pts, axis=0)
        lengths = np.linalg.norm(seg, axis=1)
        if np.any(lengths <= 1e-9):
            raise ValueError("centerline has repeated points")
        object.__setattr__(self, "centerline", pts)
        for name in (
            "channel_width",
            "wall_thickness",
            "wall_height",
            "goal_radius",
            "sphere_radius",
            "sphere_mass",
            "offline_area_length",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"maze {name} must be > 0, got {getattr(self, name)}")
        if not 0 < self.tip_height < self.wall_height:
            raise ValueError(f"tip_height must be in (0, wall_height={self.wall_height}), got {self.tip_height}")
        if not 0 <= self.start_arc < self.length:
            raise ValueError(f"start must be an arc length in [0, {self.length:.4f}), got {self.start_arc}")
        if 2 * self.sphere_radius >= self.channel_width:
            raise ValueError("spheres must be narrower than the channel")
        for name in ("sphere_arc", "offline_areas"):
            if any(not 0.0 <= f <= 1.0 for f in getattr(self, name)):
                raise ValueError(f"maze {name} must be fractions in [0, 1], got {getattr(self, name)}")

    @classmethod
    def load(cls, name_or_path: str | Path) -> "MazeLayout":
        """A layout from a YAML path, or by file name from bresa_sim's config folder."""
        if not isinstance(name_or_path, (str, Path)):
            raise ValueError(f"maze layout {name_or_path!r}: expected a YAML path or a file name")
        path = Path(name_or_path)
        if not path.is_file():
            path = config_file("bresa_sim", str(name_or_path))
        try:
            data = yaml.safe_load(path.read_text())
        except yaml.YAMLError as exc:
            raise ValueError(f"maze layout {path}: not YAML: {str(exc).splitlines()[0]}") from None
        try:
            origin = np.asarray(data["origin"], dtype=np.float64)
            spheres = data["spheres"]
            return cls(
                centerline=np.asarray(data["centerline"], dtype=np.float64) + origin,
                channel_width=float(data["channel_width"]),
                wall_thickness=float(data["wall_thickness"]),
                wall_height=float(data["wall_height"]),
                floor_z=float(data["floor_z"]),
                tip_height=float(data["tip_height"]),
                start_arc=float(data["start"]),
                goal_radius=float(data["goal_radius"]),
                sphere_radius=float(spheres["radius"]),
                sphere_mass=float(spheres["mass"]),
                sphere_arc=tuple(map(float, spheres["arc"])),
                offline_areas=tuple(map(float, data["offline_areas"])),
                offline_area_length=float(data["offline_area_length"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"maze layout {path}: {exc}") from exc

    # -- geometry ---------------------------------------------------------------------------------
    @property
    def _segments(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(starts (N-1, 2), unit directions (N-1, 2), cumulative arc length at each start (N-1,))."""
        d = np.diff(self.centerline, axis=0)
        lengths = np.linalg.norm(d, axis=1)
        return self.centerline[:-1], d / lengths[:, None], np.concatenate([[0.0], np.cumsum(lengths)[:-1]])

    @property
    def length(self) -> float:
        return float(np.linalg.norm(np.diff(self.centerline, axis=0), axis=1).sum())

    @property
    def goal(self) -> np.ndarray:
        return self.centerline[-1]

    @property
    def start(self) -> np.ndarray:
        return self.point_at(self.start_arc)

    def point_at(self, arc: float, lateral: float = 0.0) -> np.ndarray:
        """The world (x, y) at arc length ``arc`` (clamped to the line), ``lateral`` to its left."""
        starts, dirs, cum = self._segments
        arc = float(np.clip(arc, 0.0, self.length))
        i = int(np.clip(np.searchsorted(cum, arc, side="right") - 1, 0, len(cum) - 1))
        normal = np.array([-dirs[i, 1], dirs[i, 0]])
        return starts[i] + (arc - cum[i]) * dirs[i] + lateral * normal

    def project(self, p: np.ndarray) -> tuple[float, float]:
        """(arc length of the closest centerline point, distance to it) for a world (x, y)."""
        starts, dirs, cum = self._segments
        rel = np.asarray(p[:2], dtype=np.float64) - starts
        seg_len = np.linalg.norm(np.diff(self.centerline, axis=0), axis=1)
        t = np.clip(np.einsum("ij,ij->i", rel, dirs), 0.0, seg_len)
        dist = np.linalg.norm(rel - t[:, None] * dirs, axis=1)
        i = int(np.argmin(dist))
        return float(cum[i] + t[i]), float(dist[i])

    def in_channel(self, p: np.ndarray, margin: float = 0.0) -> bool:
        """Whether the point lies in the channel, at least ``margin`` from the side walls."""
        _, dist = self.project(p)
        return dist <= self.channel_width / 2 - margin

    def at_goal(self, p) -> bool:
        """Whether the point p (x, y) is within ``goal_radius`` of the goal (an array or floats: the env's
        1 kHz check passes floats, whose arithmetic is several times faster than numpy scalars')."""
        gx, gy = self._goal_xy
        return math.hypot(float(p[0]) - gx, float(p[1]) - gy) <= self.goal_radius

    @functools.cached_property
    def _goal_xy(self) -> tuple[float, float]:
        x, y = self.goal.tolist()
        return x, y

    def walls(self) -> list[Wall]:
        """The side walls (mitred offsets of the centerline) and the two end caps."""
        pts = self.centerline
        d = np.diff(pts, axis=0)
        dirs = d / np.linalg.norm(d, axis=1)[:, None]
        normals = np.stack([-dirs[:, 1], dirs[:, 0]], axis=1)
        w, t = self.channel_width, self.wall_thickness
        ext = w / 2  # the channel runs half a width past its end points
        walls: list[Wall] = []
        for side in (1.0, -1.0):
            off = side * (w / 2 + t / 2)
            verts = [pts[0] - ext * dirs[0] + off * normals[0]]
            for i in range(1, len(pts) - 1):
                n = normals[i - 1] + normals[i]
                verts.append(pts[i] + off * n / (1.0 + normals[i - 1] @ normals[i]))  # mitre
            verts.append(pts[-1] + ext * dirs[-1] + off * normals[-1])
            for a, b in zip(verts[:-1], verts[1:]):
                along = b - a
                length = float(np.linalg.norm(along))
                walls.append(Wall(tuple((a + b) / 2), ((length + t) / 2, t / 2), float(np.arctan2(along[1], along[0]))))
        for p, u in ((pts[0], -dirs[0]), (pts[-1], dirs[-1])):
            c = p + (ext + t / 2) * u
            walls.append(Wall(tuple(c), (t / 2, w / 2 + t), float(np.arctan2(u[1], u[0]))))
        return walls

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """World (x, y) box around the maze, walls included."""
        pad = self.channel_width + self.wall_thickness
        return self.centerline.min(axis=0) - pad, self.centerline.max(axis=0) + pad

    def sphere_positions(
        self, rng: np.random.Generator | None = None, avoid: np.ndarray | None = None, clearance: float = 0.0
    ) -> np.ndarray:
        """(k, 2) sphere centers: the defaults, or with ``rng`` random arc lengths and lateral offsets in
        the channel, each at least ``clearance`` from ``avoid`` (x, y) (the peg's start)."""
        if rng is None:
            return np.array([self.point_at(f * self.length) for f in self.sphere_arc])
        lat = self.channel_width / 2 - self.sphere_radius - 1e-3
        end = self.length - self.goal_radius - self.sphere_radius
        out: list[np.ndarray] = []
        while len(out) < len(self.sphere_arc):
            p = self.point_at(rng.uniform(0.0, end), rng.uniform(-lat, lat))
            near = [q for q in out if np.hypot(*(p - q)) < 2 * self.sphere_radius]
            if not near and (avoid is None or np.hypot(*(p - np.asarray(avoid)[:2])) >= clearance):
                out.append(p)
        return np.array(out)
