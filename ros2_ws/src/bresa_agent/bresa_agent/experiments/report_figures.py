"""The report's figures over a study's groups: Fig. 6 (the success-violation ratio per setting and method) and
Fig. 8 (cumulative learning curves with their spread over the seeds).

Fig. 5's bars are ``training.plots.plot_comparison``'s, shared with ``bresa compare``. matplotlib is imported
inside each function (Agg backend), so importing the report costs nothing until a figure is drawn.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bresa_agent import atomic
from bresa_agent.experiments.report_groups import Group, setting_names
from bresa_agent.experiments.seed_stats import SeedFigure
from bresa_agent.training.run_records import cumulative

COLORS = {"bresa": "tab:orange", "baseline": "tab:blue"}
"""Each method's colour, the same in every figure."""


def interval_errors(figure: SeedFigure, center: float) -> tuple[float, float]:
    """The whisker lengths (below, above) of ``figure``'s bootstrap interval around ``center`` (0, 0 where
    there is none: one seed)."""
    i = figure.interval
    return (max(center - i.low, 0.0), max(i.high - center, 0.0)) if i.exists else (0.0, 0.0)


def plot_parameter_study(groups: list[Group], out: Path, xlabel: str) -> Path:
    """Fig. 6: the success-violation ratio per setting (x) and method (bars), whiskers its bootstrap 95%
    interval over the seeds (none with one seed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    settings = setting_names(groups)
    methods = list(dict.fromkeys(g.method for g in groups))
    width = 0.8 / len(methods)
    fig, ax = plt.subplots(figsize=(max(5.0, 1.3 * len(settings) + 2), 3.6))
    x = np.arange(len(settings))
    for i, method in enumerate(methods):
        by_setting = {g.setting: g for g in groups if g.method == method}
        bars = [by_setting[s].ratio if s in by_setting else np.nan for s in settings]  # (none: no such group)
        errors = [interval_errors(by_setting[s].stats["ratio"], by_setting[s].ratio) if s in by_setting and
                  by_setting[s].seeds else (0.0, 0.0) for s in settings]  # fmt: skip
        ax.bar(
            x + (i - (len(methods) - 1) / 2) * width,
            bars,
            width,
            yerr=np.array(errors).T,
            capsize=3,
            label=method,
            color=COLORS.get(method),
        )
    ax.set_xticks(x, settings, rotation=20 if len(settings) > 4 else 0)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("success / violation")
    ax.grid(axis="y", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    atomic.save_figure(out, fig, dpi=120)
    plt.close(fig)
    return out


def plot_curves(groups: list[Group], out: Path, title: str) -> Path | None:
    """Fig. 8: cumulative successes and violations over episodes per method, mean and min-max over seeds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    drawn = False
    for g in groups:
        for ax, column, label in zip(axes, ("success", "violation"), ("successes", "violations")):
            try:
                c = cumulative(g.dir, column)
            except FileNotFoundError:
                continue
            drawn = True
            x = np.arange(1, c.shape[1] + 1)
            ax.plot(x, c.mean(0), color=COLORS.get(g.method), label=f"{g.method} (mean of {c.shape[0]} seeds)")
            ax.fill_between(x, c.min(0), c.max(0), color=COLORS.get(g.method), alpha=0.2)
            ax.set_xlabel("episode")
            ax.set_ylabel(f"cumulative {label}")
    if not drawn:
        plt.close(fig)
        return None
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left")
    fig.suptitle(title)
    fig.tight_layout()
    atomic.save_figure(out, fig, dpi=120)
    plt.close(fig)
    return out
