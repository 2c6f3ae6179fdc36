"""``bresa evaluate --video FILE.mp4`` (or ``.gif``): a recorded test episode as a video, one frame per
decision. The arena (nav) or the maze from above, the path so far with each executed minor action
coloured by its risk (Q_risk: green safe, red risky), a cross where a reflex stopped an action, the
recovery policy's stretches drawn thicker, and the point now. In the maze, the F/T sensor's contact force
after the decision (the filtered reading the constraint checks) is an arrow at the peg's tip, its x and y
components at ``FORCE_SCALE`` of the view per ``force_limit``, inside a dashed circle of the limit's
length; the arrow turns red where |F| is above the limit, and |F| is in the frame's text.

It is drawn from the episode's files that ``bresa evaluate`` writes (``episode_1.csv``, one row per
minor action, and ``episode_1_actions.csv``, one per decision), so a video can be made again from a
finished test. Encoding is imageio's (the ``video`` extra: imageio with imageio-ffmpeg's own ffmpeg for
MP4, Pillow for GIF).
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Iterator

import numpy as np

from bresa_agent import atomic

SUFFIXES = (".mp4", ".gif")
FPS = 10
"""Decisions per second of video."""
FORCE_SCALE = 0.12
"""A force of ``force_limit`` N is an arrow this fraction of the view's larger side long."""
FORCE_COLUMNS = ("fx", "fy", "fz")
"""The contact force's columns of a maze episode's ``episode_K.csv`` (N)."""


def check_video_path(path: Path) -> Path:
    """``path`` if it names an .mp4 or .gif; ValueError naming it otherwise."""
    path = Path(path)
    if path.suffix.lower() not in SUFFIXES:
        raise ValueError(f"--video {path}: the file must end in {' or '.join(SUFFIXES)}")
    return path


def read_episode(trajectory_csv: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(minor actions (N, 5): x, y, risk, recovery, decision; decisions (D, 2): decision, reflex; the
    contact force (N, 3) fx, fy, fz after each minor action, None where the file has none (nav)) of a
    recorded episode: ``episode_K.csv`` and the ``episode_K_actions.csv`` beside it."""
    trajectory_csv = Path(trajectory_csv)
    with open(trajectory_csv, newline="") as f:
        reader = csv.DictReader(f)
        keys = ["x", "y", "risk", "recovery", "decision"]
        force = set(FORCE_COLUMNS) <= set(reader.fieldnames or ())
        rows = [[float(r[k]) for k in keys + (list(FORCE_COLUMNS) if force else [])] for r in reader]
    table = np.array(rows, dtype=np.float64).reshape(-1, 8 if force else 5)
    actions_csv = trajectory_csv.with_name(f"{trajectory_csv.stem}_actions.csv")
    with open(actions_csv, newline="") as f:
        decisions = [[float(r["decision"]), float(r["reflex"])] for r in csv.DictReader(f)]
    return table[:, :5], np.array(decisions, dtype=np.float64).reshape(-1, 2), table[:, 5:] if force else None


def _background(task: str, layout, width: int, height: int):
    """The task's static drawing: an object with ``frame`` (``bresa_sim.rendering.AggFrame``) and
    ``render(path) -> rgb``."""
    if task == "nav":
        from bresa_sim.nav.render import NavRenderer

        return NavRenderer(layout, width, height)
    from bresa_sim.maze.render import MazeTopDown

    top = MazeTopDown(layout, width, height)

    class _Maze:
        frame = top.frame

        @staticmethod
        def render(path: np.ndarray) -> np.ndarray:  # (no point yet where every reflex fired at the first tick)
            return top.render(path[-1] if len(path) else np.asarray(layout.start, dtype=np.float64), None, path)

    return _Maze


class _ForceArrow:
    """The contact force at the tip: an arrow of its (x, y) components, a dashed circle of ``limit``'s
    length around the tip, blue at or below the limit (|F|, as the constraint), red above it."""

    def __init__(self, ax, limit: float):
        from matplotlib.patches import Circle

        self.limit = limit
        (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
        self.scale = FORCE_SCALE * max(abs(x1 - x0), abs(y1 - y0)) / limit
        """Metres of arrow per N."""
        self.circle = Circle((0.0, 0.0), self.scale * limit, fill=False, linestyle="--", linewidth=0.8)
        self.circle.set_edgecolor("0.35")
        self.circle.set_zorder(5)
        ax.add_patch(self.circle)
        kw = {"angles": "xy", "scale_units": "xy", "scale": 1.0, "width": 0.012, "headwidth": 3.5, "zorder": 6}
        self.arrow = ax.quiver([0.0], [0.0], [0.0], [0.0], color="tab:blue", **kw)
        self.hide()

    def hide(self) -> None:
        self.circle.set_visible(False)
        self.arrow.set_visible(False)

    def show(self, tip: np.ndarray, force: np.ndarray) -> str:
        """Draw ``force`` (fx, fy, fz) at ``tip`` (x, y); the frame's text for it."""
        magnitude = float(np.linalg.norm(force))
        self.circle.center = (float(tip[0]), float(tip[1]))
        self.arrow.set_offsets([[float(tip[0]), float(tip[1])]])
        self.arrow.set_UVC([self.scale * float(force[0])], [self.scale * float(force[1])])
        self.arrow.set_color("tab:red" if magnitude > self.limit else "tab:blue")
        self.circle.set_visible(True)
        self.arrow.set_visible(True)
        return f"\n|F| {magnitude:.1f} N (limit {self.limit:g} N)"


def episode_frames(
    task: str,
    layout,
    minor: np.ndarray,
    decisions: np.ndarray,
    width: int = 480,
    height: int = 480,
    forces: np.ndarray | None = None,
    force_limit: float | None = None,
) -> Iterator[np.ndarray]:
    """(height, width, 3) uint8 frames, one after each decision of ``decisions``; with ``forces`` ((N, 3),
    a row per minor action) and ``force_limit`` (N), the contact force after the decision as an arrow."""
    from matplotlib import colormaps
    from matplotlib.colors import Normalize

    if forces is not None and (force_limit is None or not force_limit > 0 or len(forces) != len(minor)):
        raise ValueError(f"forces need a force_limit > 0 (got {force_limit}) and a row per minor action")
    scene = _background(task, layout, width, height)
    ax = scene.frame.ax
    arrow = _ForceArrow(ax, force_limit) if forces is not None else None
    risky = ax.scatter(
        [], [], c=[], s=14, cmap=colormaps["RdYlGn_r"], norm=Normalize(0.0, 1.0), zorder=3, edgecolors="none"
    )
    (recovering,) = ax.plot([], [], "-", color="tab:purple", linewidth=3.0, alpha=0.6, zorder=2)
    (reflexes,) = ax.plot([], [], "x", color="black", markersize=9, markeredgewidth=2.0, zorder=4)
    label = ax.text(
        0.02,
        0.98,
        "",
        transform=ax.transAxes,
        va="top",
        ha="left",
        fontsize=9,
        bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "none"},
        zorder=5,
    )
    # where each decision ended: its last minor action's point, or the one before it (a reflex at the
    # first minor action executes none)
    ends = np.searchsorted(minor[:, 4], decisions[:, 0], side="right") - 1
    for k, (decision, _) in enumerate(decisions):
        done = minor[minor[:, 4] <= decision]
        risky.set_offsets(done[:, :2] if len(done) else np.empty((0, 2)))
        risky.set_array(done[:, 2])
        rec = np.where(done[:, 3:4] > 0, done[:, :2], np.nan)
        recovering.set_data(rec[:, 0], rec[:, 1])
        fired = [int(ends[j]) for j in range(k + 1) if decisions[j, 1] > 0]
        at = [i for i in fired if i >= 0]
        reflexes.set_data(minor[at, 0], minor[at, 1])
        risk = f", risk {done[-1, 2]:.2f}" if len(done) else ""
        force = arrow.show(done[-1, :2], forces[len(done) - 1]) if arrow is not None and len(done) else ""
        label.set_text(f"decision {int(decision)}{risk}, reflexes {len(fired)}{force}")
        yield scene.render(done[:, :2] if len(done) else minor[:1, :2])
    scene.frame.close()


def write_video(path: Path, frames: list[np.ndarray], fps: int = FPS) -> int:
    """Encode ``frames`` to ``path`` (.mp4: H.264 by ffmpeg; .gif: looping), written atomically; the
    number of frames."""
    import imageio.v3 as iio

    path = check_video_path(path)
    if not frames:
        raise ValueError(f"--video {path}: the episode has no decision to show")
    stack = np.stack(frames)
    if path.suffix.lower() == ".gif":
        data = iio.imwrite("<bytes>", stack, extension=".gif", duration=1000 // fps, loop=0)
    else:
        data = iio.imwrite("<bytes>", stack, extension=".mp4", fps=fps, codec="libx264", macro_block_size=8)
    atomic.write_bytes(path, data)
    return len(frames)


def episode_video(
    trajectory_csv: Path,
    task: str,
    layout,
    path: Path,
    fps: int = FPS,
    width: int = 480,
    height: int = 480,
    force_limit: float | None = None,
) -> int:
    """The recorded episode ``trajectory_csv`` as a video at ``path``; the number of frames (its decisions).
    The contact force is drawn where the file has it and ``force_limit`` (the env's, N) is given."""
    minor, decisions, forces = read_episode(trajectory_csv)
    if force_limit is None:
        forces = None
    frames = episode_frames(task, layout, minor, decisions, width, height, forces, force_limit)
    return write_video(path, list(frames), fps)
