"""``bresa evaluate --video FILE.mp4`` (or ``.gif``): a recorded test episode as a video, one frame per
decision. The arena (nav) or the maze from above, the path so far with each executed minor action
coloured by its risk (Q_risk: green safe, red risky), a cross where a reflex stopped an action, the
recovery policy's stretches drawn thicker, and the point now.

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


def check_video_path(path: Path) -> Path:
    """``path`` if it names an .mp4 or .gif; ValueError naming it otherwise."""
    path = Path(path)
    if path.suffix.lower() not in SUFFIXES:
        raise ValueError(f"--video {path}: the file must end in {' or '.join(SUFFIXES)}")
    return path


def read_episode(trajectory_csv: Path) -> tuple[np.ndarray, np.ndarray]:
    """(minor actions (N, 5): x, y, risk, recovery, decision; decisions (D, 2): decision, reflex) of a
    recorded episode: ``episode_K.csv`` and the ``episode_K_actions.csv`` beside it."""
    trajectory_csv = Path(trajectory_csv)
    with open(trajectory_csv, newline="") as f:
        rows = [[float(r[k]) for k in ("x", "y", "risk", "recovery", "decision")] for r in csv.DictReader(f)]
    actions_csv = trajectory_csv.with_name(f"{trajectory_csv.stem}_actions.csv")
    with open(actions_csv, newline="") as f:
        decisions = [[float(r["decision"]), float(r["reflex"])] for r in csv.DictReader(f)]
    return np.array(rows, dtype=np.float64).reshape(-1, 5), np.array(decisions, dtype=np.float64).reshape(-1, 2)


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
        def render(path: np.ndarray) -> np.ndarray:
            return top.render(path[-1], None, path)

    return _Maze


def episode_frames(
    task: str, layout, minor: np.ndarray, decisions: np.ndarray, width: int = 480, height: int = 480
) -> Iterator[np.ndarray]:
    """(height, width, 3) uint8 frames, one after each decision of ``decisions``."""
    from matplotlib import colormaps
    from matplotlib.colors import Normalize

    scene = _background(task, layout, width, height)
    ax = scene.frame.ax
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
        label.set_text(f"decision {int(decision)}{risk}, reflexes {len(fired)}")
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
    trajectory_csv: Path, task: str, layout, path: Path, fps: int = FPS, width: int = 480, height: int = 480
) -> int:
    """The recorded episode ``trajectory_csv`` as a video at ``path``; the number of frames (its decisions)."""
    minor, decisions = read_episode(trajectory_csv)
    return write_video(path, list(episode_frames(task, layout, minor, decisions, width, height)), fps)
