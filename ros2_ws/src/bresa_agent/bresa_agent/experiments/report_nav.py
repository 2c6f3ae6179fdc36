"""The report's sections on how each seed learned and why it violated (issue 35), and the arena choice's.

- **First success in every seed**: per (setting, method), the episode of each seed's first success
  (``episodes.csv``) and how many seeds had one.
- **Noise-driven violations** (navigation): per (setting, method) and per seed, how many of the violations
  were the noise's, from ``violations.csv`` (``training.violations``: the violating decision's intended
  straight path was safe), with a map of the violating decisions over the arena.
- **Fig. 7**: the first and the last recorded episode over the arena, coloured by Q_risk, of the seed whose
  trajectories the results hold (``trajectory_files``: one seed per setting and method, to keep
  ``results/`` small).
- **The best setting** of a parameter study (Fig. 6): per method, the setting with the best success-violation
  ratio, whether its interval overlaps the next best's, and the paper's best for the method
  (``PAPER_BEST_SETTINGS``, with Sec. IV-D's one value for both methods: ``PAPER_BEST_BOTH``).
- **The default arena** (the study ``nav_arena``, issue 35 step 2): ``arena_choice``'s section.

Everything is read from the study's files (a study directory or its ``results/<study>`` folder).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from bresa_agent import atomic
from bresa_agent.experiments import seed_stats
from bresa_agent.experiments.arena_choice import arena_section
from bresa_agent.experiments.nav_records import SeedRecord, noise_total, seed_records
from bresa_agent.experiments.paper_numbers import PAPER_BEST_BOTH, PAPER_BEST_SETTINGS
from bresa_agent.experiments.report_groups import CI, Group, setting_names
from bresa_agent.experiments.report_tables import markdown_table
from bresa_agent.training.run_records import recorded_episodes, seed_dirs
from bresa_agent.training.violations import TASKS as VIOLATION_TASKS
from bresa_agent.training.violations import read_violations


def _first_cell(records: list[SeedRecord]) -> str:
    return ", ".join(f"{r.seed}: {r.first_success if r.first_success is not None else 'never'}" for r in records)


def _noise_cell(r: SeedRecord) -> str:
    if r.noise_driven is None:
        return f"{r.seed}: not recorded ({r.violations} violations)"
    return f"{r.seed}: {r.noise_driven} of {r.violations}"


def first_success_section(groups: list[Group]) -> list[str]:
    """The episode of each seed's first success, and the seeds with one."""
    md = ["## First success in every seed", ""]
    md += [
        "Per seed (`seed: episode`), the episode of its first success in training (`episodes.csv`); `never`: "
        "no success in its episodes.",
        "",
    ]
    rows = []
    for g in groups:
        records = seed_records(g)
        done = sum(r.first_success is not None for r in records)
        rows.append([g.setting, g.method, f"{done}/{len(records)}", _first_cell(records) or "-"])
    return md + markdown_table(["setting", "method", "seeds with a success", "first success per seed"], rows)


def noise_section(groups: list[Group], figures: Path) -> list[str]:
    """How many violations were the noise's, per (setting, method) and per seed, and their map."""
    if groups[0].summary["task"] not in VIOLATION_TASKS:
        return []
    md = ["## Violations: noise-driven or aimed", ""]
    md += [
        "A violation is *noise-driven* when the intended action of the decision that violated had a safe "
        "straight path from its start (it stays in the arena and touches no obstacle): the noise of its minor "
        "steps (Eq. 3) carried it in, which a check at the decision (the baseline's Eq. 1) cannot see and a "
        "check at every minor action (Bresa's reflex) can. Otherwise the action was aimed into the obstacle. "
        "From each seed's `violations.csv`; `not recorded`: a seed trained before the file existed.",
        "",
    ]
    rows = []
    for g in groups:
        records = seed_records(g)
        total, noise = sum(r.violations for r in records), noise_total(records)
        cell = f"{noise} of {total}" if noise is not None else "not recorded for every seed"
        rows.append([g.setting, g.method, total, cell, "; ".join(_noise_cell(r) for r in records) or "-"])
    md += markdown_table(["setting", "method", "violations", "noise-driven", "per seed (noise-driven of all)"], rows)
    for s in setting_names(groups):
        path = plot_violations([g for g in groups if g.setting == s], figures / f"violations_{s}.png", s)
        if path:
            md += [f"![Violations, {s}](figures/{path.name})", ""]
    return md


def group_layout(g: Group):
    """The group's arena: its ``layout.json`` (the layout's contents when it ran), else its config's file;
    None where it has neither."""
    from bresa_sim.nav import Layout

    held = g.dir / "layout.json"
    if held.is_file():
        data = json.loads(held.read_text())["layout"]
        return Layout(
            arena=tuple(data["arena"]),
            start=tuple(data["start"]),
            goal=tuple(data["goal"]),
            goal_radius=float(data["goal_radius"]),
            obstacles=np.asarray(data["obstacles"], dtype=np.float64),
        )
    if not (g.dir / "config.yaml").is_file():
        return None
    import yaml

    return Layout.load(yaml.safe_load((g.dir / "config.yaml").read_text())["env"]["layout"])


def plot_violations(groups: list[Group], out: Path, title: str) -> Path | None:
    """Each method's violating decisions over the arena (a panel per method): the intended straight path
    from the decision's start, green where it was safe (noise-driven), red where it was aimed, and a cross
    where the violating minor action ended."""
    rows = {g.method: [r for d in seed_dirs(g.dir) for r in (read_violations(d) or [])] for g in groups}
    layouts = [group_layout(g) for g in groups]
    if not any(rows.values()) or any(layout is None for layout in layouts):
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from bresa_agent.training.plots import _draw_layout

    fig, axes = plt.subplots(1, len(groups), figsize=(6 * len(groups), 4.4), squeeze=False)
    for ax, g, layout in zip(axes[0], groups, layouts):
        _draw_layout(ax, layout)
        for r in rows[g.method]:
            color = "tab:green" if r["path_safe"] else "tab:red"
            ax.plot([r["x"], r["x"] + r["dx"]], [r["y"], r["y"] + r["dy"]], color=color, lw=1.0)
            ax.plot(r["end_x"], r["end_y"], marker="x", color=color, ms=5)
        noise = sum(r["path_safe"] > 0 for r in rows[g.method])
        ax.set_title(f"{g.method}: {noise} of {len(rows[g.method])} noise-driven (green)")
    fig.suptitle(f"violating decisions, {title}")
    fig.tight_layout()
    atomic.save_figure(out, fig, dpi=120)
    plt.close(fig)
    return out


def trajectory_seed(g: Group) -> Path | None:
    """The group's first finished seed with recorded trajectories (None: none)."""
    return next((d for d in seed_dirs(g.dir) if recorded_episodes(d)), None)


def fig7_section(groups: list[Group], figures: Path) -> list[str]:
    """Fig. 7 per (setting, method) whose results hold a seed's recorded trajectories."""
    if groups[0].summary["task"] != "nav":
        return []
    from bresa_agent.training.plots import plot_trajectories

    md = []
    for g in groups:
        seed_dir, layout = trajectory_seed(g), group_layout(g)
        if seed_dir is None or layout is None:
            continue
        out = figures / f"fig7_{g.setting}_{g.method}.png"
        if plot_trajectories(g.dir, layout, f"{g.method}, {g.setting}", out=out, seed_dir=seed_dir):
            md += [f"![Fig. 7, {g.setting} / {g.method}](figures/{out.name})", ""]
    if not md:
        return []
    head = [
        "## Trajectories over the arena (Fig. 7)",
        "",
        "The first and the last training episode of one seed per setting and method (the first seed whose "
        "trajectories the results hold), every executed minor action coloured by Q_risk; recovery decisions "
        "outlined in red.",
        "",
    ]
    return head + md


def paper_best_cell(sweep: str, method: str, ours: Any) -> str:
    """The paper's best ``sweep`` for ``method`` and its section (``PAPER_BEST_SETTINGS``), then the one value
    for both methods that Sec. IV-D names, where it names one (``PAPER_BEST_BOTH``); "ours too" beside each
    that is ``ours`` (our best setting's value)."""

    def named(value: float, where: str, both: bool = False) -> str:
        notes = [where, *(["both methods"] if both else []), *(["ours too"] if ours == value else [])]
        return f"{value:g} ({'; '.join(notes)})"

    cells = []
    if method in PAPER_BEST_SETTINGS.get(sweep, {}):
        cells.append(named(*PAPER_BEST_SETTINGS[sweep][method]))
    if sweep in PAPER_BEST_BOTH:
        cells.append(named(*PAPER_BEST_BOTH[sweep], both=True))
    return ", ".join(cells) or "none named"


def optimum_section(groups: list[Group], study: dict[str, Any]) -> list[str]:
    """A parameter study's best setting per method (by the ratio), against the next best and the paper's."""
    sweep = study.get("sweep_key")
    if not sweep:
        return []
    values = {s["name"]: s.get("value") for s in study.get("settings", []) if isinstance(s, dict)}
    rows = []
    for method in dict.fromkeys(g.method for g in groups):
        ranked = sorted((g for g in groups if g.method == method and g.seeds), key=lambda g: -g.ratio)  # (stable)
        if not ranked:
            continue
        best, runner = ranked[0], (ranked[1] if len(ranked) > 1 else None)
        interval = best.stats["ratio"].interval
        rows.append(
            [
                method,
                f"{values.get(best.setting, best.setting)}",
                f"{best.ratio:.2f} {interval.text()}",
                f"{values.get(runner.setting, runner.setting)}: {runner.ratio:.2f} {runner.stats['ratio'].interval.text()}"
                if runner
                else "-",
                seed_stats.overlap_text(interval, runner.stats["ratio"].interval) if runner else "-",
                paper_best_cell(sweep, method, values.get(best.setting)),
            ]
        )
    md = [f"## The best setting of `{sweep}` per method (Fig. 6)", ""]
    md += [
        f"By the success-violation ratio (of the mean successes to the mean violations); its {CI} beside the next "
        "best's, and whether they overlap (where they do, these seeds do not tell the two apart). The paper's "
        "best is the value it names for the method, with its section (Sec. IV-B.1b names the discounts per "
        "method), and beside it the one value for both methods that Sec. IV-D's discussion of Fig. 6 names "
        "where it names one.",
        "",
    ]
    head = ["method", f"our best {sweep}", f"its ratio, {CI}", f"next best: ratio, {CI}", "intervals overlap"]
    return md + markdown_table([*head, "the paper's best"], rows)


def trajectory_files(src: Path, task: str, seeds: list[int]) -> list[Path]:
    """The recorded trajectories a (setting, method) exports, relative to ``src``: navigation only (the
    maze's are 1 kHz ticks, megabytes an episode), of the lowest of ``seeds`` (its finished ones, those the
    results hold included) and only where ``src`` has that seed's (``trajectories/episode_<n>*.csv``: the
    first and the last episode, a few hundred kB)."""
    if task != "nav" or not seeds:
        return []
    folder = Path(src) / f"seed_{min(seeds)}" / "trajectories"
    return sorted(p.relative_to(src) for p in folder.glob("episode_*.csv")) if folder.is_dir() else []


def nav_sections(groups: list[Group], study: dict[str, Any], figures: Path) -> list[str]:
    """The sections of this module, in the report's order."""
    return [
        *optimum_section(groups, study),
        *first_success_section(groups),
        *noise_section(groups, figures),
        *fig7_section(groups, figures),
        *arena_section(groups, study),
    ]
