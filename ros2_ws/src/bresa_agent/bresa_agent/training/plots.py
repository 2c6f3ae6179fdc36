"""The paper's figures from run directories: learning curves (Fig. 8), trajectories with the critic's
risk as a colormap (Fig. 7), and the method comparison bars (Fig. 5a)."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle, Rectangle  # noqa: E402

from bresa_agent import atomic
from bresa_agent.training.run_records import cumulative, ratio, read_trajectory, recorded_episodes, seed_dirs  # noqa: E402


def plot_learning_curves(run_dir: Path, title: str) -> Path:
    """Cumulative successes and violations over episodes: mean and min-max spread over seeds."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for ax, column, label in zip(axes, ("success", "violation"), ("successes", "violations")):
        c = cumulative(run_dir, column)
        x = np.arange(1, c.shape[1] + 1)
        ax.plot(x, c.mean(0), label=f"mean of {c.shape[0]} seeds")
        ax.fill_between(x, c.min(0), c.max(0), alpha=0.25, label="min-max")
        ax.set_xlabel("episode")
        ax.set_ylabel(f"cumulative {label}")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left")
    fig.suptitle(title)
    fig.tight_layout()
    out = Path(run_dir) / "learning_curves.png"
    atomic.save_figure(out, fig, dpi=120)
    plt.close(fig)
    return out


def _draw_layout(ax, layout) -> None:
    w, h = layout.arena
    ax.add_patch(Rectangle((0, 0), w, h, fill=False, lw=1.5))
    for x0, y0, x1, y1 in layout.obstacles:
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, color="tab:blue", alpha=0.35))
    ax.add_patch(Circle(layout.start, 1.5, color="tab:green"))
    ax.add_patch(Circle(layout.goal, layout.goal_radius, color="gold"))
    ax.set_xlim(-2, w + 2)
    ax.set_ylim(-2, h + 2)
    ax.set_aspect("equal")


def plot_trajectories(
    run_dir: Path, layout, title: str, out: Path | None = None, seed_dir: Path | None = None
) -> Path | None:
    """Fig. 7: the first and last recorded episodes of ``seed_dir`` (default: the run's first seed) over the
    obstacles, coloured by risk; recovery decisions are outlined in red. Drawn into ``out`` (default:
    ``run_dir/trajectories.png``)."""
    dirs = [Path(seed_dir)] if seed_dir is not None else seed_dirs(run_dir)
    files = recorded_episodes(dirs[0]) if dirs else []
    if not files:
        return None
    picks = [files[0], files[-1]] if len(files) > 1 else files
    fig, axes = plt.subplots(1, len(picks), figsize=(6 * len(picks), 4.4), squeeze=False)
    sc = None
    for ax, path in zip(axes[0], picks):
        _draw_layout(ax, layout)
        t = read_trajectory(path)
        if len(t):
            xy = np.vstack([layout.start, t[:, :2]])
            ax.plot(xy[:, 0], xy[:, 1], color="0.6", lw=0.6, zorder=1)
            sc = ax.scatter(t[:, 0], t[:, 1], c=t[:, 2], cmap="viridis", vmin=0.0, vmax=1.0, s=4, zorder=2)
            rec = t[:, 3] > 0
            ax.scatter(
                t[rec, 0], t[rec, 1], facecolors="none", edgecolors="red", s=14, lw=0.6, zorder=3, label="recovery"
            )
        ax.set_title(f"{dirs[0].name}, {path.stem.replace('_', ' ')}")
    if sc is not None:
        fig.colorbar(sc, ax=axes[0].tolist(), label="Q_risk")
    fig.suptitle(title)
    out = Path(out) if out is not None else Path(run_dir) / "trajectories.png"
    atomic.save_figure(out, fig, dpi=120)
    plt.close(fig)
    return out


def plot_run(run_dir: Path, run) -> list[Path]:
    """Every plot of one `bresa train` run directory."""
    title = f"{run.method} on {run.task}"
    out = [plot_learning_curves(run_dir, title)]
    if run.task == "nav":
        from bresa_sim.nav import Layout

        traj = plot_trajectories(run_dir, Layout.load(run.env.layout), title)
        if traj:
            out.append(traj)
    elif run.task == "maze":
        from bresa_agent.training.maze_plots import plot_maze_trajectories
        from bresa_sim.maze import MazeLayout

        out += plot_maze_trajectories(run_dir, MazeLayout.load(run.env.layout), title)
    return out


def plot_comparison(
    summaries: Sequence[dict], out: Path, errors: Sequence[dict[str, tuple[float, float]]] | None = None
) -> Path:
    """Fig. 5: mean successes, violations and success-violation ratio per method (bars: the mean; whiskers:
    ``errors[i][key]``, the lengths (below, above) of summary i's interval, where given, else the std and
    none on the ratio)."""
    fig, axes = plt.subplots(1, 3, figsize=(10, 3.4))
    names = [s["method"] for s in summaries]
    if len(set(names)) < len(names):  # runs of one method side by side: tell them apart
        names = [f"{n} ({i + 1})" for i, n in enumerate(names)]
    for ax, key, label in zip(
        axes, ("successes", "violations", "ratio"), ("successes", "violations", "success / violation")
    ):
        means, below, above = [], [], []
        for i, s in enumerate(summaries):
            if key == "ratio":
                means.append(ratio(s["mean_successes"], s["mean_violations"]))
                spread = (0.0, 0.0)
            else:
                v = np.array([r[key] for r in s["runs"]], float)
                means.append(v.mean() if len(v) else 0.0)
                spread = (v.std(), v.std()) if len(v) else (0.0, 0.0)
            low, high = errors[i].get(key, (0.0, 0.0)) if errors is not None else spread
            below.append(low)
            above.append(high)
        colors = ["tab:orange", "tab:blue", "tab:green"][: len(names)]
        ax.bar(names, means, yerr=[below, above], capsize=4, color=colors)
        ax.set_title(label)
        ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    atomic.save_figure(out, fig, dpi=120)
    plt.close(fig)
    return Path(out)
